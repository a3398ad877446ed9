"""The node model compiled with Numba: right-hand side, Jacobian, joint kernel and the Radau loop.

The same model as :class:`~tensegrity_mj.analytic.model.NodeModel` (Eq. ODE) and the same method
as SciPy's ``Radau`` (Radau IIA of order 5, Hairer & Wanner, Solving ODEs II, Sec. IV.8), written
as loops over members, joints and nodes that Numba compiles (``@njit(cache=True)``: the machine
code is cached on disk next to this file, so only the first process compiles it):

- :func:`accelerations`: members, bending joints (:func:`joint_forces`, the kernel of
  ``forces._joint_terms`` for one joint), penalty half-spaces and gravity;
- :func:`jacobian_blocks`: the lower half [K | C] / m of the Jacobian, analytic for members and
  obstacles (with the contact look-ahead of ``NodeModel.jac``), forward differences of the joint
  kernel for the joints, as ``NodeModel.jac``;
- :func:`radau_loop`: SciPy Radau's ``_step_impl`` and ``solve_collocation_system`` step for step
  (SciPy's constants, simplified Newton iteration in the transformed variables, embedded error
  estimate, step-size prediction, Jacobian reuse rule, cubic dense output), with the iteration
  matrix reduced to its Schur complement as ``solver._Radau`` does, factorised by the sparse LU
  below (the LAPACK ``getrf`` SciPy calls where that declines). It stops at the end time or at
  the first step over which a terminal event changes sign; the event root itself is found in
  Python with SciPy's ``brentq`` on the last step's dense output evaluated as SciPy's
  ``RadauDenseOutput`` evaluates it (:func:`solve`, :func:`_last_step`), exactly as ``solve_ivp``
  does;
- :func:`elimination_structure`, :func:`_sparse_factor_real`, :func:`_block_solve`: the Schur
  complement is factorised on the node graph in 3 x 3 node blocks (minimum-degree order, pivoting
  inside a node's block, the dense LAPACK LU where that declines), about 4x fewer flops than the
  dense LU on the paper's tensegrity and 270x fewer with rods as beams at N = 16; K and C are
  gathered into contiguous blocks once per Jacobian (:func:`_gather_blocks`).
  :data:`BLOCK_MIN_NODES` brings the dense LU back below a node count, to compare.

The compiled path follows the numpy path's steps; the two round differently (summation order in
the scatter, the norms, the triangular solves), and Radau's step-size control amplifies a last-bit
difference into a drifting step sequence, so their peaks agree to between 1e-11 and a few 1e-3
relative, the spread the numpy path shows itself when its input moves by one ulp
(docs/node_model.md, "Compiled kernels").
"""

from __future__ import annotations

import logging
import math
import time
from collections import namedtuple
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic, overload
from numba.np.linalg import _LAPACK
from scipy.integrate._ivp import radau as _scipy_radau
from scipy.optimize import brentq

from .. import jitcache  # noqa: F401 (the kernels' cache stamp, before any cached kernel)
from ..forces import _joint_constants, _slack_floor
from ..network import Network
from ..scenario import GRAVITY_MPS2

KERNELS = ("numba", "numpy")
"""The ``kernel`` choices of the analytic backend: compiled (this module) or numpy (SciPy Radau on
:class:`~tensegrity_mj.analytic.model.NodeModel`, the reference)."""

_GETRF_D = _LAPACK().numba_xxgetrf(types.float64)
_GETRF_Z = _LAPACK().numba_xxgetrf(types.complex128)
_KIND_D = ord("d")
_KIND_Z = ord("z")

# SciPy Radau's constants, read from SciPy (the compiled loop must use the same numbers).
_C = np.asarray(_scipy_radau.C, float)
_E = np.asarray(_scipy_radau.E, float)
_T = np.asarray(_scipy_radau.T, float)
_TI = np.asarray(_scipy_radau.TI, float)
_P = np.asarray(_scipy_radau.P, float)
_MU_REAL = float(_scipy_radau.MU_REAL)
_MU_COMPLEX = complex(_scipy_radau.MU_COMPLEX)
_NEWTON_MAXITER = int(_scipy_radau.NEWTON_MAXITER)
_MIN_FACTOR = float(_scipy_radau.MIN_FACTOR)
_MAX_FACTOR = float(_scipy_radau.MAX_FACTOR)
_EPS = float(np.finfo(float).eps)

# radau_loop's exit codes
FINISHED, EVENT, TOO_SMALL_STEP, NOT_FINITE, TOO_MANY_EVALS, SINGULAR = range(6)


def kernel_params(net: Network, obstacles: tuple = (), gravity: bool = False) -> tuple:
    """The design and obstacles as the flat arrays the compiled functions read."""
    rest, alpha, beta, xi, c = _joint_constants(net)
    joints = np.asarray(net.joints, np.int64).reshape(-1, 3)
    if obstacles:
        normal = np.array([o.normal for o in obstacles], float).reshape(-1, 3)
        offset = np.array([o.offset for o in obstacles], float)
        k_ob = np.array([o.stiffness for o in obstacles], float)
    else:
        normal, offset, k_ob = np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    g = np.array([0.0, 0.0, -GRAVITY_MPS2]) if gravity else np.zeros(3)
    p = (
        np.ascontiguousarray(net.members[:, 0], np.int64),
        np.ascontiguousarray(net.members[:, 1], np.int64),
        np.asarray(net.rest_length, float),
        np.asarray(net.stiffness, float),
        np.asarray(net.damping, float),
        np.asarray(_slack_floor(net), float),
        np.ascontiguousarray(joints[:, 0]),
        np.ascontiguousarray(joints[:, 1]),
        np.ascontiguousarray(joints[:, 2]),
        np.asarray(rest, float),
        np.asarray(alpha, float),
        np.asarray(beta, float),
        np.asarray(xi, float),
        np.asarray(c, float),
        1.0 / np.asarray(net.mass, float),
        g,
        np.ascontiguousarray(normal),
        offset,
        k_ob,
        1.0 if gravity else 0.0,
        # p[20]: 1 for a member under the "cable" damping law (forces.cable_damping), else 0
        np.asarray(net.is_string & (net.string_damping_law == "cable"), float),
        *_law_params(net),
    )
    return _with_packed(p)


def _with_packed(p: tuple) -> tuple:
    """``p`` with p[28], the same parameters packed into nine arrays for the hot loops
    (:func:`rhs_packed`, :func:`update_history_packed`): (mint (M, 2) member ends, mflt (M, 7)
    [rest length, stiffness, damping, slack floor, cable law, string law, area], jint (J, 3)
    joint nodes, jflt (J, 5) [rest angle, alpha, beta, xi, c], node (N + 3) [1 / mass..., g],
    obs (O, 5) [normal, offset, stiffness], curve (2, K) the law's strains and stresses, lawset
    (3,) p[24], hist (2, M) the law history, whose rows p[25] and p[26] now are).

    Numba counts a reference for every array of a tuple handed to a compiled function at each
    call (about 10 ns an array): the 28 arrays of ``p`` cost a right-hand side about 0.3 us, a
    third of a paper layout's whole evaluation; nine cost a third of that."""
    hist = np.stack([p[25], p[26]])
    p = p[:25] + (hist[0], hist[1]) + p[27:]
    packed = (
        np.ascontiguousarray(np.stack([p[0], p[1]], axis=1), np.int64).reshape(-1, 2),
        np.ascontiguousarray(np.stack([p[2], p[3], p[4], p[5], p[20], p[21], p[27]], axis=1)),
        np.ascontiguousarray(np.stack([p[6], p[7], p[8]], axis=1), np.int64).reshape(-1, 3),
        np.ascontiguousarray(np.stack([p[9], p[10], p[11], p[12], p[13]], axis=1)).reshape(-1, 5),
        np.concatenate([p[14], p[15]]),
        np.ascontiguousarray(np.concatenate([p[16], p[17][:, None], p[18][:, None]], axis=1)),
        np.ascontiguousarray(np.stack([p[22], p[23]])),
        p[24],
        hist,
    )
    return p + (packed,)


def solve_params(net: Network, obstacles: tuple = (), gravity: bool = False) -> tuple:
    """:func:`kernel_params` for a run, from a cache: the arrays of a design and its obstacles are
    built once (about 0.1 ms a case in a study, 29 numpy calls), and each call gets its own law
    history (the only arrays a run writes, rows of p[28][8]) copied from the cached, unrun one.

    The key is the network object (``Network`` is frozen and compares by identity, as
    ``forces._slack_floor``'s cache does; the cache holds it, so its id is not reused) and the
    obstacles' normals, offsets and stiffnesses by their exact bits (a -0.0 normal component is
    not a 0.0 one), with the gravity flag."""
    ob = np.array([[*o.normal, o.offset, o.stiffness] for o in obstacles], float).tobytes()
    key = (net, ob, bool(gravity))
    p = _PARAMS.get(key)
    if p is None:
        if len(_PARAMS) >= 64:
            _PARAMS.clear()
        p = _PARAMS[key] = kernel_params(net, obstacles, gravity)
    hist = p[28][8].copy()
    return p[:25] + (hist[0], hist[1]) + p[27:28] + (p[28][:8] + (hist,),)


_PARAMS: dict = {}
"""solve_params' unrun parameter tuples by (network, obstacles' bits, gravity). Their arrays other
than the law history are shared by every run of the key: the kernels read them, never write."""


def copy_params(p: tuple) -> tuple:
    """A copy of :func:`kernel_params`' tuple with its own law history (a run updates the
    history in place, so a replayed run needs a fresh copy; ``copy.deepcopy`` would cut p[25],
    p[26] from the packed history they are views of)."""
    return _with_packed(tuple(np.copy(x) if isinstance(x, np.ndarray) else x for x in p[:28]))


def _law_params(net: Network) -> tuple:
    """p[21:27], a string law (``net.string_law``, forces.law_stress) for the compiled kernels:
    p[21] 1 for a member on the law, else 0 (all 0 without a law); p[22], p[23] the curve's
    strains and stresses (Pa); p[24] [set_fraction, break_strain, 1 for "linear_set"];
    p[25] eps_max and p[26] broken (0/1) per member: the history, updated in place between
    steps by :func:`update_history`; p[27] the members' areas (m^2)."""
    m = net.n_members
    law = net.string_law
    if law is None:
        z = np.zeros(2)
        return (np.zeros(m), z, z.copy(), np.zeros(3), np.zeros(m), np.zeros(m), np.zeros(m))
    return (
        np.asarray(net.is_string, float),
        np.asarray(law.strain, float),
        np.asarray(law.stress_Pa, float),
        np.array([law.set_fraction, law.break_strain, float(law.unloading == "linear_set")]),
        np.full(m, -np.inf),
        np.zeros(m),
        np.asarray(net.area, float),
    )


# ------------------------------------------------------------------------------------------------
# Forces


@njit(cache=True, inline="always")
def _joint_shape(u0, u1, u2, w0, w1, w2, rest, alpha, beta, xi, c):
    """The terms of :func:`_joint_force` that the pieces u = x_b - x_m, w = x_e - x_m decide
    alone: (1/|u|^2, 1/|w|^2, the bending axis n = u x w / |u x w|, the axial damping c_axis, the
    elastic moment xi (phi - rest), c - c_axis). A forward difference in a rate (the Jacobian's
    C) leaves them as they are, so it reuses them instead of another square root and atan2."""
    cx0 = u1 * w2 - u2 * w1  # u x w
    cx1 = u2 * w0 - u0 * w2
    cx2 = u0 * w1 - u1 * w0
    inv_u = 1.0 / (u0 * u0 + u1 * u1 + u2 * u2)
    inv_w = 1.0 / (w0 * w0 + w1 * w1 + w2 * w2)
    uw = u0 * w0 + u1 * w1 + u2 * w2
    sin_lulw = math.sqrt(cx0 * cx0 + cx1 * cx1 + cx2 * cx2)
    phi = math.atan2(sin_lulw, uw)
    den = sin_lulw + 1e-300
    dev = math.pi - phi
    theta2 = alpha * (dev * dev)
    c_axis = c * theta2 / (theta2 + beta)
    return inv_u, inv_w, cx0 / den, cx1 / den, cx2 / den, c_axis, xi * (phi - rest), c - c_axis


@njit(cache=True, inline="always")
def _joint_rate_force(
    u0, u1, u2, w0, w1, w2, du0, du1, du2, dw0, dw1, dw2, inv_u, inv_w, n0, n1, n2, c_axis, bend, cr
):
    """The end-node forces of :func:`_joint_force` from the pieces, their rates and the pieces'
    :func:`_joint_shape` terms."""
    wd0 = w1 * dw2 - w2 * dw1  # w x dw
    wd1 = w2 * dw0 - w0 * dw2
    wd2 = w0 * dw1 - w1 * dw0
    ud0 = u1 * du2 - u2 * du1  # u x du
    ud1 = u2 * du0 - u0 * du2
    ud2 = u0 * du1 - u1 * du0
    r0 = wd0 * inv_w - ud0 * inv_u
    r1 = wd1 * inv_w - ud1 * inv_u
    r2 = wd2 * inv_w - ud2 * inv_u
    along = r0 * n0 + r1 * n1 + r2 * n2
    s = bend + c_axis * along
    m0, m1, m2 = s * n0 + cr * r0, s * n1 + cr * r1, s * n2 + cr * r2
    return (
        (m1 * u2 - m2 * u1) * inv_u,  # f_b = M x u / |u|^2
        (m2 * u0 - m0 * u2) * inv_u,
        (m0 * u1 - m1 * u0) * inv_u,
        (w1 * m2 - w2 * m1) * inv_w,  # f_e = w x M / |w|^2
        (w2 * m0 - w0 * m2) * inv_w,
        (w0 * m1 - w1 * m0) * inv_w,
    )


@njit(cache=True, inline="always")
def _joint_force(u0, u1, u2, w0, w1, w2, du0, du1, du2, dw0, dw1, dw2, rest, alpha, beta, xi, c):
    """One joint of ``forces._joint_terms`` on scalars: the end-node forces (f_b, f_e) as six
    numbers from the pieces u = x_b - x_m, w = x_e - x_m and their rates (Eq. bendingMoment,
    bending_force_j): :func:`_joint_shape`, then :func:`_joint_rate_force`. Scalars, so the
    right-hand side's joint loop allocates nothing."""
    inv_u, inv_w, n0, n1, n2, c_axis, bend, cr = _joint_shape(
        u0, u1, u2, w0, w1, w2, rest, alpha, beta, xi, c
    )
    return _joint_rate_force(
        u0, u1, u2, w0, w1, w2, du0, du1, du2, dw0, dw1, dw2, inv_u, inv_w, n0, n1, n2, c_axis,
        bend, cr,
    )  # fmt: skip


@njit(cache=True, inline="always")
def joint_forces(u, w, du, dw, rest, alpha, beta, xi, c, fb, fe):
    """:func:`_joint_force` on 3-vectors: f_b, f_e written to fb, fe."""
    fb[0], fb[1], fb[2], fe[0], fe[1], fe[2] = _joint_force(
        u[0], u[1], u[2], w[0], w[1], w[2], du[0], du[1], du[2], dw[0], dw[1], dw[2],
        rest, alpha, beta, xi, c,
    )  # fmt: skip


@njit(cache=True)
def cable_damping(spring, viscous):
    """One member of ``forces.cable_damping``: (D, dD/dspring, dD/dviscous)."""
    cap = 1.0 if viscous < 0.0 else 2.0
    f = cap * spring
    r2 = f * f + viscous * viscous
    if r2 <= 0.0:
        return 0.0, 0.0, 0.0
    inv = 1.0 / math.sqrt(r2)
    inv3 = inv * inv * inv
    return viscous * f * inv, cap * viscous * viscous * viscous * inv3, f * f * f * inv3


@njit(cache=True, inline="always")
def law_stress(p, m, eps):
    """One member of ``forces.law_stress`` (history p[25][m], p[26][m]): (sigma, d sigma/d eps)."""
    pk = p[28]
    return _law_stress(pk[6], pk[7], pk[8], m, eps)


@njit(cache=True, inline="always")
def _law_stress(curve, lawset, hist, m, eps):
    """:func:`law_stress` on the packed arrays (p[28][6:9]: curve, settings, history)."""
    if hist[1, m] > 0.0 or eps <= 0.0 or eps >= lawset[1]:  # broken, slack, at its break strain
        return 0.0, 0.0
    set_fraction = lawset[0]
    eps_max = hist[0, m]
    if lawset[2] > 0.0 and eps < eps_max:  # "linear_set": unloading / reloading line to the set
        eps_set = set_fraction * eps_max
        if eps <= eps_set or eps_max <= eps_set:
            return 0.0, 0.0
        top = _backbone(curve, eps_max)[0]
        slope = top / (eps_max - eps_set)
        return slope * (eps - eps_set), slope
    return _backbone(curve, eps)


@njit(cache=True, inline="always")
def _law_scalars(lawset, hist, curve, m):
    """The parts of :func:`_law_stress` for member m that do not depend on its strain: (broken
    1/0, the break strain, linear_set 1/0, eps_max, eps_set = set fraction x eps_max, the
    unloading line's slope top / (eps_max - eps_set), 0 where no strain can reach that line)."""
    eps_max = hist[0, m]
    eps_set = lawset[0] * eps_max
    slope = 0.0
    if lawset[2] > 0.0 and eps_max > eps_set:
        slope = _backbone(curve, eps_max)[0] / (eps_max - eps_set)
    broken = 1.0 if hist[1, m] > 0.0 else 0.0
    return broken, lawset[1], 1.0 if lawset[2] > 0.0 else 0.0, eps_max, eps_set, slope


@njit(cache=True, inline="always")
def _backbone(curve, eps):
    """The loading curve (forces.law_backbone) at eps > 0: (sigma, slope); ``curve`` (2, K): the
    strains, then the stresses (read in place: a row view would cost a reference count a call)."""
    k = 0
    last = curve.shape[1] - 2
    while k < last and curve[0, k + 1] <= eps:
        k += 1
    e0, e1, s0, s1 = curve[0, k], curve[0, k + 1], curve[1, k], curve[1, k + 1]
    slope = (s1 - s0) / (e1 - e0)
    return s0 + slope * (eps - e0), slope


@njit(cache=True, inline="always")
def update_history(p, y):
    """Take an accepted state into the law history: eps_max = max(eps_max, eps), broken once
    eps_max reaches the break strain (``NodeModel.update_history``)."""
    update_history_packed(p[28], y)


@njit(cache=True)
def update_history_packed(pk, y):
    """:func:`update_history` on the packed parameters p[28]."""
    mint, mflt, lawset, hist = pk[0], pk[1], pk[7], pk[8]
    brk = lawset[1]
    for m in range(mint.shape[0]):
        if mflt[m, 5] > 0.0:
            i3, j3 = 3 * mint[m, 0], 3 * mint[m, 1]
            d0 = y[j3] - y[i3]
            d1 = y[j3 + 1] - y[i3 + 1]
            d2 = y[j3 + 2] - y[i3 + 2]
            rest_len = mflt[m, 0]
            eps = (math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - rest_len) / rest_len
            if eps > hist[0, m]:
                hist[0, m] = eps
            if hist[0, m] >= brk:
                hist[1, m] = 1.0


@njit(cache=True, inline="always")
def _member_scale(length, elastic, d0, d1, d2, e0, e1, e2, damp, cable):
    """A member's axial force over its length, -(elastic + damping) / L, from its length, elastic
    force, end-to-end vector d, its rate e, damping coefficient and cable law (1/0): the end j's
    force is that times d. Scalars only: an inlined function's array arguments cost Numba a
    reference count each per call."""
    damping = damp * ((e0 * d0 + e1 * d1 + e2 * d2) / length)
    if cable > 0.0:
        damping = cable_damping(elastic, damping)[0]
    return -(elastic + damping) / length


@njit(cache=True)
def rhs_packed(pk, y, dy):
    """dy/dt of the state y = [x (3N), v (3N)] into dy from the packed parameters p[28]
    (:func:`_with_packed`); returns the accelerations' sum (non-finite if any acceleration is
    NaN or inf): members, bending joints, penalty half-spaces and gravity (Eq. ODE).

    Flat indices throughout (node a's position at 3a..3a+2, its velocity and acceleration n3 on):
    a reshape of y or dy into (N, 3) views costs a runtime call per view."""
    mint, mflt, jint, jflt, _, _, curve, lawset, hist = pk
    n3 = y.shape[0] // 2
    for k in range(n3):
        dy[k] = y[n3 + k]
        dy[n3 + k] = 0.0
    for m in range(mint.shape[0]):
        i3, j3 = 3 * mint[m, 0], 3 * mint[m, 1]
        d0, d1, d2 = y[j3] - y[i3], y[j3 + 1] - y[i3 + 1], y[j3 + 2] - y[i3 + 2]
        e0 = y[n3 + j3] - y[n3 + i3]
        e1 = y[n3 + j3 + 1] - y[n3 + i3 + 1]
        e2 = y[n3 + j3 + 2] - y[n3 + i3 + 2]
        rest_len = mflt[m, 0]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        elastic = mflt[m, 1] * max(length - rest_len, mflt[m, 3])
        if mflt[m, 5] > 0.0:
            strain = (length - rest_len) / rest_len
            elastic = mflt[m, 6] * _law_stress(curve, lawset, hist, m, strain)[0]
        s = _member_scale(length, elastic, d0, d1, d2, e0, e1, e2, mflt[m, 2], mflt[m, 4])
        dy[n3 + j3] += s * d0
        dy[n3 + j3 + 1] += s * d1
        dy[n3 + j3 + 2] += s * d2
        dy[n3 + i3] -= s * d0
        dy[n3 + i3 + 1] -= s * d1
        dy[n3 + i3 + 2] -= s * d2
    for q in range(jint.shape[0]):
        b3, m3, e3 = 3 * jint[q, 0], 3 * jint[q, 1], 3 * jint[q, 2]
        xm0, xm1, xm2 = y[m3], y[m3 + 1], y[m3 + 2]
        vm0, vm1, vm2 = y[n3 + m3], y[n3 + m3 + 1], y[n3 + m3 + 2]
        fb0, fb1, fb2, fe0, fe1, fe2 = _joint_force(
            y[b3] - xm0, y[b3 + 1] - xm1, y[b3 + 2] - xm2,
            y[e3] - xm0, y[e3 + 1] - xm1, y[e3 + 2] - xm2,
            y[n3 + b3] - vm0, y[n3 + b3 + 1] - vm1, y[n3 + b3 + 2] - vm2,
            y[n3 + e3] - vm0, y[n3 + e3 + 1] - vm1, y[n3 + e3 + 2] - vm2,
            jflt[q, 0], jflt[q, 1], jflt[q, 2], jflt[q, 3], jflt[q, 4],
        )  # fmt: skip
        dy[n3 + b3] += fb0
        dy[n3 + b3 + 1] += fb1
        dy[n3 + b3 + 2] += fb2
        dy[n3 + e3] += fe0
        dy[n3 + e3 + 1] += fe1
        dy[n3 + e3 + 2] += fe2
        dy[n3 + m3] -= fb0 + fe0
        dy[n3 + m3 + 1] -= fb1 + fe1
        dy[n3 + m3 + 2] -= fb2 + fe2
    return _obstacles_and_masses(pk, y, dy)


@njit(cache=True, inline="always")
def _obstacles_and_masses(pk, y, dy):
    """Add the penalty half-spaces' forces to the node forces in dy[3N:], divide them by the
    masses and add gravity; returns the accelerations' sum."""
    node, obs = pk[4], pk[5]
    n3 = y.shape[0] // 2
    n = n3 // 3
    for o in range(obs.shape[0]):
        o0, o1, o2, off, k_ob = obs[o, 0], obs[o, 1], obs[o, 2], obs[o, 3], obs[o, 4]
        for a in range(n):
            a3 = 3 * a
            depth = off - (y[a3] * o0 + y[a3 + 1] * o1 + y[a3 + 2] * o2)
            if depth > 0.0:
                fk = depth * k_ob
                dy[n3 + a3] += fk * o0
                dy[n3 + a3 + 1] += fk * o1
                dy[n3 + a3 + 2] += fk * o2
    total = 0.0
    for a in range(n):
        im = node[a]
        for k in range(3):
            r = n3 + 3 * a + k
            dy[r] = dy[r] * im + node[n + k]
            total += dy[r]
    return total


def stage_scratch(n: int) -> np.ndarray:
    """:func:`rhs_stages`' scratch for n unknowns: the three stage states and their right-hand
    sides on four lanes, (2, n, 4)."""
    return np.empty((2, n, LANES))


@njit(cache=True, inline="always")
def rhs_stages(pk, y, z, lanes, out):
    """:func:`rhs_packed` of the three Radau stages y + z[i] into out[i], the same numbers as three
    calls. Returns (the stages' acceleration sums).

    ``lanes`` (:func:`stage_scratch`) holds the stage states and their node forces with the
    stages side by side, unknown k's row [stage 0, 1, 2, stage 2 again], so that a member's or a
    joint's arithmetic for all three stages is one pass of four-lane vector instructions
    (:func:`_member_lanes`, :func:`_law_member_lanes` on a string law, :func:`_joint_lanes`:
    each lane rounds as the scalar code does, the branches per stage are selects), members and
    joints in :func:`rhs_packed`'s order, so every node's sum adds its terms in the same order."""
    mint, mflt, jint, jflt, node, obs, curve, lawset, hist = pk
    ys, fs = lanes[0], lanes[1]
    n = y.shape[0]
    n3 = n // 2
    for k in range(n):
        a2 = y[k] + z[2, k]
        ys[k, 0] = y[k] + z[0, k]
        ys[k, 1] = y[k] + z[1, k]
        ys[k, 2] = a2
        ys[k, 3] = a2
    for k in range(n3, n):
        for q in range(LANES):
            fs[k, q] = 0.0
    for m in range(mint.shape[0]):
        i3, j3 = 3 * mint[m, 0], 3 * mint[m, 1]
        rest_len, stiff, damp, floor = mflt[m, 0], mflt[m, 1], mflt[m, 2], mflt[m, 3]
        cable, law, area = mflt[m, 4], mflt[m, 5], mflt[m, 6]
        if law <= 0.0:
            _member_lanes(ys, fs, i3, j3, n3, rest_len, stiff, damp, floor, cable)
        else:
            scalars = _law_scalars(lawset, hist, curve, m)
            _law_member_lanes(ys, fs, i3, j3, n3, rest_len, area, damp, cable, curve, scalars)
    for q in range(jint.shape[0]):
        _joint_lanes(
            ys, fs, 3 * jint[q, 0], 3 * jint[q, 1], 3 * jint[q, 2], n3,
            jflt[q, 0], jflt[q, 1], jflt[q, 2], jflt[q, 3], jflt[q, 4],
        )  # fmt: skip
    n_nodes = n3 // 3
    for o in range(obs.shape[0]):  # _obstacles_and_masses, stage by stage
        o0, o1, o2, off, k_ob = obs[o, 0], obs[o, 1], obs[o, 2], obs[o, 3], obs[o, 4]
        for a in range(n_nodes):
            a3 = 3 * a
            for i in range(3):
                depth = off - (ys[a3, i] * o0 + ys[a3 + 1, i] * o1 + ys[a3 + 2, i] * o2)
                if depth > 0.0:
                    fk = depth * k_ob
                    fs[n3 + a3, i] += fk * o0
                    fs[n3 + a3 + 1, i] += fk * o1
                    fs[n3 + a3 + 2, i] += fk * o2
    t0 = t1 = t2 = 0.0
    for k in range(n3):
        out[0, k] = ys[n3 + k, 0]
        out[1, k] = ys[n3 + k, 1]
        out[2, k] = ys[n3 + k, 2]
    for a in range(n_nodes):
        im = node[a]
        for c in range(3):
            r = n3 + 3 * a + c
            g = node[n_nodes + c]
            v0 = fs[r, 0] * im + g
            v1 = fs[r, 1] * im + g
            v2 = fs[r, 2] * im + g
            out[0, r], out[1, r], out[2, r] = v0, v1, v2
            t0 += v0
            t1 += v1
            t2 += v2
    return t0, t1, t2


@njit(cache=True, inline="always")
def rhs(p, y, dy):
    """dy/dt of the state y = [x (3N), v (3N)] into dy; returns the accelerations' sum
    (:func:`rhs_packed` on p[28])."""
    return rhs_packed(p[28], y, dy)


@njit(cache=True, inline="always")
def _jacobian_terms(p, y, lookahead, kk, cc):
    """Add every member's, joint's and obstacle's K and C (3N, 3N each, unscaled by the masses) to
    kk and cc (:func:`jacobian_blocks` without its zeroing and mass scaling)."""
    mi, mj, rest_len, stiff, damp, floor, jb, jm, je = p[:9]
    ob_n, ob_off, ob_k = p[16], p[17], p[18]
    cable = p[20]
    law, area = p[21], p[27]
    n3 = y.shape[0] // 2
    n = n3 // 3
    x = y[:n3].reshape(n, 3)
    v = y[n3:].reshape(n, 3)
    blocks = np.empty((2, 3, 3))
    km, cm = blocks[0], blocks[1]
    for m in range(mi.shape[0]):
        i, j = mi[m], mj[m]
        d0, d1, d2 = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
        v0, v1, v2 = v[j, 0] - v[i, 0], v[j, 1] - v[i, 1], v[j, 2] - v[i, 2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        e = (d0 / length, d1 / length, d2 / length)
        stretch = length - rest_len[m]
        taut = floor[m] < 0.0 or stretch > 0.0  # rods always, strings when stretched
        ds = stiff[m] if taut else 0.0
        ldot = v0 * e[0] + v1 * e[1] + v2 * e[2]
        spring = ds * stretch
        if law[m] > 0.0:  # s = A sigma(eps, history), ds/dL = A sigma' / L0
            sig, dsig = law_stress(p, m, stretch / rest_len[m])
            spring = area[m] * sig
            ds = area[m] * dsig / rest_len[m]
        tension = spring + damp[m] * ldot
        k_len, c_rate = ds, damp[m]  # dT/dL, dT/dLdot
        if cable[m] > 0.0:  # T = s(L) + D(s(L), c Ldot)
            d_cab, dd_ds, dd_dv = cable_damping(spring, damp[m] * ldot)
            tension = spring + d_cab
            k_len = ds * (1.0 + dd_ds)
            c_rate = damp[m] * dd_dv
        # d Ldot / d x_j = dv (I - e e^T) / L; each factor once per member (the same numbers as
        # per entry: the same operations on the same operands)
        dvp = (
            (v0 - ldot * e[0]) / length,
            (v1 - ldot * e[1]) / length,
            (v2 - ldot * e[2]) / length,
        )
        t_len = tension / length
        for a in range(3):
            for b in range(3):
                proj = (1.0 if a == b else 0.0) - e[a] * e[b]
                km[a, b] = e[a] * (k_len * e[b] + c_rate * dvp[b]) + t_len * proj
                cm[a, b] = c_rate * e[a] * e[b]
        for a in range(3):
            for b in range(3):
                kk[3 * i + a, 3 * j + b] += km[a, b]
                kk[3 * i + a, 3 * i + b] -= km[a, b]
                kk[3 * j + a, 3 * i + b] += km[a, b]
                kk[3 * j + a, 3 * j + b] -= km[a, b]
                cc[3 * i + a, 3 * j + b] += cm[a, b]
                cc[3 * i + a, 3 * i + b] -= cm[a, b]
                cc[3 * j + a, 3 * i + b] += cm[a, b]
                cc[3 * j + a, 3 * j + b] -= cm[a, b]
    nj = jb.shape[0]
    if nj:
        xmax = 0.0
        vmax = 0.0
        for a in range(n):
            for k in range(3):
                xmax = max(xmax, abs(x[a, k]))
                vmax = max(vmax, abs(v[a, k]))
        h_x = 1e-7 * max(xmax, 1e-3)
        h_v = 1e-7 * max(vmax, 1.0)
        j_rest, j_alpha, j_beta, j_xi, j_c = p[9], p[10], p[11], p[12], p[13]
        for q in range(nj):  # scalars throughout: no scratch array handed to an inlined kernel
            nb, nm, ne = jb[q], jm[q], je[q]
            u0, u1, u2 = x[nb, 0] - x[nm, 0], x[nb, 1] - x[nm, 1], x[nb, 2] - x[nm, 2]
            w0, w1, w2 = x[ne, 0] - x[nm, 0], x[ne, 1] - x[nm, 1], x[ne, 2] - x[nm, 2]
            du0, du1, du2 = v[nb, 0] - v[nm, 0], v[nb, 1] - v[nm, 1], v[nb, 2] - v[nm, 2]
            dw0, dw1, dw2 = v[ne, 0] - v[nm, 0], v[ne, 1] - v[nm, 1], v[ne, 2] - v[nm, 2]
            c0, c1, c2, c3, c4 = j_rest[q], j_alpha[q], j_beta[q], j_xi[q], j_c[q]
            g = _joint_shape(u0, u1, u2, w0, w1, w2, c0, c1, c2, c3, c4)
            iu0, iw0, n0, n1, n2, ca0, bend0, cr0 = g
            f0 = _joint_rate_force(
                u0, u1, u2, w0, w1, w2, du0, du1, du2, dw0, dw1, dw2, iu0, iw0, n0, n1, n2, ca0,
                bend0, cr0,
            )  # fmt: skip
            for var in range(4):
                h = h_x if var < 2 else h_v
                in_node = nb if var % 2 == 0 else ne  # u: x_b, w: x_e (and rates)
                for axis in range(3):  # the piece ``var`` moved by h along ``axis``
                    a0 = u0 + h if var == 0 and axis == 0 else u0
                    a1 = u1 + h if var == 0 and axis == 1 else u1
                    a2 = u2 + h if var == 0 and axis == 2 else u2
                    b0 = w0 + h if var == 1 and axis == 0 else w0
                    b1 = w1 + h if var == 1 and axis == 1 else w1
                    b2 = w2 + h if var == 1 and axis == 2 else w2
                    if var < 2:
                        g = _joint_shape(a0, a1, a2, b0, b1, b2, c0, c1, c2, c3, c4)
                    else:  # a moved rate leaves the pieces, and so their shape terms, as they are
                        g = (iu0, iw0, n0, n1, n2, ca0, bend0, cr0)
                    f = _joint_rate_force(
                        a0, a1, a2, b0, b1, b2,
                        du0 + h if var == 2 and axis == 0 else du0,
                        du1 + h if var == 2 and axis == 1 else du1,
                        du2 + h if var == 2 and axis == 2 else du2,
                        dw0 + h if var == 3 and axis == 0 else dw0,
                        dw1 + h if var == 3 and axis == 1 else dw1,
                        dw2 + h if var == 3 and axis == 2 else dw2,
                        g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7],
                    )  # fmt: skip
                    # d/dx_b = d/du, d/dx_e = d/dw, d/dx_m = -(d/du + d/dw);
                    # f_m = -(f_b + f_e)
                    col_in = 3 * in_node + axis
                    col_m = 3 * nm + axis
                    for k in range(3):
                        dfb = (f[k] - f0[k]) / h
                        dfe = (f[3 + k] - f0[3 + k]) / h
                        for role in range(3):
                            if role == 0:
                                val, row = dfb, 3 * nb + k
                            elif role == 2:
                                val, row = dfe, 3 * ne + k
                            else:
                                val, row = -(dfb + dfe), 3 * nm + k
                            if var < 2:
                                kk[row, col_in] += val
                                kk[row, col_m] -= val
                            else:
                                cc[row, col_in] += val
                                cc[row, col_m] -= val
    for o in range(ob_off.shape[0]):
        for a in range(n):
            xn = x[a, 0] * ob_n[o, 0] + x[a, 1] * ob_n[o, 1] + x[a, 2] * ob_n[o, 2]
            vn = v[a, 0] * ob_n[o, 0] + v[a, 1] * ob_n[o, 1] + v[a, 2] * ob_n[o, 2]
            depth = ob_off[o] - xn
            ahead = depth - vn * lookahead
            if max(depth, ahead) > 0.0:
                for r in range(3):
                    for s in range(3):
                        kk[3 * a + r, 3 * a + s] -= ob_k[o] * ob_n[o, r] * ob_n[o, s]


@njit(cache=True)
def jacobian_blocks(p, y, lookahead, kk, cc):
    """K / m and C / m (3N, 3N each) of the Jacobian [[0, I], [K, C] / m] into kk and cc.

    As ``NodeModel.jac``: members and obstacles analytic, a node counted in contact when it is or
    will be within ``lookahead`` seconds at its current speed; joints by forward differences of
    :func:`joint_forces` (steps 1e-7 of the largest |x| and |v|, as the numpy path).
    """
    kk[:, :] = 0.0
    cc[:, :] = 0.0
    _jacobian_terms(p, y, lookahead, kk, cc)
    inv_mass = p[14]
    n3 = y.shape[0] // 2
    for r in range(n3):
        im = inv_mass[r // 3]
        for s in range(n3):
            kk[r, s] *= im
            cc[r, s] *= im


@njit(cache=True, inline="always")
def jacobian_pattern(p, y, lookahead, kk, cc, kptr, kcol):
    """:func:`jacobian_blocks` touching only the entries of K's pattern (``kptr``, ``kcol``:
    :func:`elimination_structure`'s CSR rows), with the same numbers: every other entry of kk and
    cc must be zero on entry and stays zero. Zeroing and scaling the whole (3N)^2 blocks costs
    more than the terms themselves at 100 nodes."""
    n3 = y.shape[0] // 2
    for r in range(n3):
        for idx in range(kptr[r], kptr[r + 1]):
            kk[r, kcol[idx]] = 0.0
            cc[r, kcol[idx]] = 0.0
    _jacobian_terms(p, y, lookahead, kk, cc)
    inv_mass = p[14]
    for r in range(n3):
        im = inv_mass[r // 3]
        for idx in range(kptr[r], kptr[r + 1]):
            kk[r, kcol[idx]] *= im
            cc[r, kcol[idx]] *= im


# ------------------------------------------------------------------------------------------------
# Linear algebra of the Newton iteration: the Schur complement of a I - J (as solver._Radau)


@njit(cache=True)
def _schur(kk, cc, shift, lu):
    """S = shift I - C - K / shift into ``lu``, column-major (lu[c, r] is row r, column c), as
    LAPACK reads it."""
    n = kk.shape[0]
    inv = 1.0 / shift
    for r in range(n):
        for c in range(n):
            lu[c, r] = -cc[r, c] - kk[r, c] * inv
        lu[r, r] += shift


@njit(cache=True)
def _factor_real(kk, cc, shift, lu, piv):
    """LU of the real Schur complement by LAPACK dgetrf (SciPy's); returns LAPACK's info."""
    _schur(kk, cc, shift, lu)
    n = kk.shape[0]
    return _GETRF_D(np.int8(_KIND_D), n, n, lu.ctypes, n, piv.ctypes)


@njit(cache=True)
def _factor_complex(kk, cc, shift, lu, piv):
    """LU of the complex Schur complement by LAPACK zgetrf; returns LAPACK's info."""
    _schur(kk, cc, shift, lu)
    n = kk.shape[0]
    return _GETRF_Z(np.int8(_KIND_Z), n, n, lu.ctypes, n, piv.ctypes)


_FAST = False
"""No fast-math anywhere. Reassociation in the linear solves was measured to make the code compiled
in a process and the same code loaded from Numba's on-disk cache round differently (table1
sample 0: 163.42 against 163.40 MPa), so a study's numbers depended on which worker compiled and
which loaded: the same seed must give the same numbers in every process."""


@njit(cache=True, fastmath=_FAST)
def _lu_solve(lu, piv, b):
    """Solve with getrf's factors (row swaps, unit lower, upper), in place on b."""
    n = b.shape[0]
    for i in range(n):
        k = piv[i] - 1
        if k != i:
            tmp = b[i]
            b[i] = b[k]
            b[k] = tmp
    for c in range(n):
        bc = b[c]
        if bc != 0:
            for r in range(c + 1, n):
                b[r] -= bc * lu[c, r]
    for c in range(n - 1, -1, -1):
        b[c] = b[c] / lu[c, c]
        bc = b[c]
        if bc != 0:
            for r in range(c):
                b[r] -= bc * lu[c, r]


@njit(cache=True, fastmath=_FAST)
def _solve(kk, lu, piv, shift, rhs_vec, out):
    """Solve (shift I - J) out = rhs_vec with J = [[0, I], [K, C]]: q = S^-1 (s + K r / shift),
    p = (r + q) / shift (solver._Radau's reduction)."""
    half = kk.shape[0]
    q = out[half:]
    inv = 1.0 / shift
    for a in range(half):
        acc = 0.0 * shift
        for b in range(half):
            acc += kk[a, b] * rhs_vec[b]
        q[a] = rhs_vec[half + a] + acc * inv
    _lu_solve(lu, piv, q)
    for a in range(half):
        out[a] = (rhs_vec[a] + q[a]) * inv


@njit(cache=True)
def _norm(x, scale):
    """SciPy's RMS norm of x / scale."""
    acc = 0.0
    for i in range(x.shape[0]):
        r = x[i] / scale[i]
        acc += r * r
    return math.sqrt(acc) / math.sqrt(x.shape[0])


# ------------------------------------------------------------------------------------------------
# Sparse LU of the Schur complement on the node graph, 3 x 3 blocks (every network)

BLOCK_MIN_NODES = 0
"""Networks of fewer nodes use the dense LAPACK factorisation of the Schur complement instead of
the sparse one (:func:`elimination_structure`). 0: every network is factorised on its node graph,
which was measured faster at every size in use (docs/node_model.md, "Sparse LU on the node
graph"); a large value (a test, ``scripts/bench_wall.py``) brings the dense LU back to compare."""

GROWTH_MAX = 1e6
"""Largest element growth (largest |entry| of the factors over the largest |entry| of S) the
sparse LU accepts. It pivots only inside a node's 3 x 3 diagonal block, which is stable for the
Newton matrices of this model (mass-scaled a M + D + K / a, whose symmetric part is positive
definite away from buckling); where the growth is larger, or a pivot is zero, that factorisation
is redone by the dense LAPACK LU with partial pivoting (``fac[6]`` counts how often)."""


def _minimum_degree(adj: list) -> tuple[list, list]:
    """Node elimination order by minimum degree on the node graph (ties by node number, so the
    order is a function of the network alone) and each node's neighbours still to be eliminated
    when it is (its row of the factors, fill included)."""
    adj = [set(a) for a in adj]
    alive = set(range(len(adj)))
    order, later = [], []
    while alive:
        v = min(alive, key=lambda a: (len(adj[a]), a))
        order.append(v)
        later.append(set(adj[v]))
        for x in adj[v]:
            adj[x] |= adj[v] - {x}
            adj[x].discard(v)
        alive.discard(v)
    return order, later


def elimination_structure(net: Network) -> tuple:
    """The node model's sparsity as index arrays for :func:`_block_factor_real`,
    :func:`_block_factor_complex` and :func:`_block_solve`, or a tuple of empty arrays where the
    dense LU is kept (fewer than :data:`BLOCK_MIN_NODES` nodes).

    The Schur complement S = a I - C - K / a (3N x 3N) couples two nodes only where a member or a
    bending joint joins them, so it is sparse in 3 x 3 node blocks with the pattern of the node
    graph (members and joint triples; 38 edges among the tensegrity's 16 nodes, 218 among 106 at
    N = 16 rod pieces). The nodes are eliminated in minimum-degree order, which keeps the fill
    small (the stored off-diagonal blocks are 1.5x the graph's edges on the paper's layouts and
    at every N: a rod's chain is eaten from its ends inwards), and the factors are stored as
    3 x 3 blocks on the filled pattern: the real LU of the tensegrity takes about 19 kflop
    against the dense 74 kflop, 78 kflop against 21 Mflop at N = 16.

    Returns (perm, rptr, rcol, tptr, tgt, brow, bcol, kptr, kcol, bpos, krptr, krblk), int64
    arrays: ``perm`` the
    nodes in elimination order; ``rptr``/``rcol`` each eliminated node's later neighbours (by
    elimination position, ascending, CSR): its U blocks and, by the pattern's symmetry, its L
    blocks; ``tptr``/``tgt`` the block each pair of those receives in the Schur update; ``brow``,
    ``bcol`` the nodes of every stored block (diagonal blocks first, then U, then L), where it is
    read from K and C, and ``bpos`` the elimination position of its row; ``kptr``/``kcol`` the
    rows' nonzero columns of K (CSR, ascending, original numbering), where the Jacobian is
    assembled; ``krptr``/``krblk`` each elimination row's stored blocks that K can fill (the
    node's own and its graph neighbours', not fill-in; ascending), where a solve forms K r.
    """
    n = net.n_nodes
    if n < BLOCK_MIN_NODES:
        return tuple(np.zeros(0, np.int64) for _ in range(12))
    members = np.asarray(net.members, np.int64).reshape(-1, 2)
    joints = np.asarray(net.joints, np.int64).reshape(-1, 3)
    key = (n, members.tobytes(), joints.tobytes())
    if key not in _STRUCTURES:  # the ordering in Python costs 0.3 ms (16 nodes) to 2.3 ms (106)
        if len(_STRUCTURES) >= 64:
            _STRUCTURES.clear()
        _STRUCTURES[key] = _structure(n, members, joints)
    return _STRUCTURES[key]


_STRUCTURES: dict = {}
"""elimination_structure's results by the node graph (node count, members, joints): a study's
cases share their network's structure. The arrays are read, never written, by the kernels."""


def _structure(n: int, members: np.ndarray, joints: np.ndarray) -> tuple:
    """:func:`elimination_structure` of a node graph."""
    adj = [set() for _ in range(n)]
    for i, j in members:
        adj[i].add(int(j))
        adj[j].add(int(i))
    for triple in joints:
        for a in triple:
            adj[a].update(int(b) for b in triple if b != a)
    order, later = _minimum_degree(adj)
    pos = {a: k for k, a in enumerate(order)}
    rptr, rcol = [0], []
    for k in range(n):
        rcol += sorted(pos[b] for b in later[k])
        rptr.append(len(rcol))
    n_off = len(rcol)
    block = {(k, k): k for k in range(n)}
    for k in range(n):
        for e in range(rptr[k], rptr[k + 1]):
            block[k, rcol[e]] = n + e  # U, row k
            block[rcol[e], k] = n + n_off + e  # L, column k
    tptr, tgt = [0], []
    for k in range(n):
        row = rcol[rptr[k] : rptr[k + 1]]
        tgt += [block[i, j] for i in row for j in row]
        tptr.append(len(tgt))
    brow, bcol, bpos = list(order), list(order), list(range(n))
    for k in range(n):
        for e in range(rptr[k], rptr[k + 1]):
            brow.append(order[k])
            bcol.append(order[rcol[e]])
            bpos.append(k)
    for k in range(n):
        for e in range(rptr[k], rptr[k + 1]):
            brow.append(order[rcol[e]])
            bcol.append(order[k])
            bpos.append(rcol[e])
    kptr, kcol = [0], []
    for a in range(n):
        cols = [3 * b + s for b in sorted(adj[a] | {a}) for s in range(3)]
        for _ in range(3):
            kcol += cols
            kptr.append(len(kcol))
    rows = [[] for _ in range(n)]  # each elimination row's blocks K can fill, in storage order
    for b in range(len(brow)):
        if brow[b] == bcol[b] or bcol[b] in adj[brow[b]]:
            rows[bpos[b]].append(b)
    krptr, krblk = [0], []
    for k in range(n):
        krblk += rows[k]
        krptr.append(len(krblk))
    return tuple(
        np.asarray(v, np.int64)
        for v in (order, rptr, rcol, tptr, tgt, brow, bcol, kptr, kcol, bpos, krptr, krblk)
    )


def block_flops(st: tuple) -> tuple[float, float]:
    """(one real factorisation, one real Newton solve) in flops by :func:`_sparse_factor_real` /
    :func:`_block_solve` for a structure of :func:`elimination_structure` (a complex one is about
    4x): per eliminated node with d later neighbours its 3 x 3 LU (about 30 flops), 2d
    triangular panel solves (about 27 flops each) and d^2 block products (54 flops each); a
    solve's two substitutions (36 flops per pair of off-diagonal blocks, 18 per node) and the K r
    product on K's pattern."""
    rptr, kcol = st[1], st[8]
    n = rptr.shape[0] - 1
    d = np.diff(rptr).astype(float)
    factor = float(np.sum(54.0 * d * d + 2 * 27.0 * d + 30.0))
    solve = float(36.0 * rptr[-1] + 18.0 * n + 2.0 * len(kcol))
    return factor, solve


LANES = 4
"""Lanes of a stored block row: each 3 x 3 block of the sparse LU keeps its rows 4 doubles wide
(the fourth a pad that no result reads), and a complex block its rows as a plane of real parts
and a plane of imaginary parts, so that a row is one 256-bit vector and the Schur update and the
row panel compile to 4-wide vector arithmetic (docs/node_model.md, "The factors' layout")."""


@njit(cache=True, inline="always")
def _mag(x):
    """|re| + |im|: the magnitude LAPACK's pivot search (i*amax) compares, no square root."""
    return abs(x.real) + abs(x.imag)


@njit(cache=True, inline="always")
def _cget(a, b, r, c):
    """Entry (r, c) of complex block b."""
    return complex(a[b, r, 0, c], a[b, r, 1, c])


@njit(cache=True, inline="always")
def _cset(a, b, r, c, z):
    """Entry (r, c) of complex block b := z."""
    a[b, r, 0, c] = z.real
    a[b, r, 1, c] = z.imag


@njit(cache=True, inline="always")
def _swap_real(a, b, r, s):
    """Exchange rows r and s of real block b (every lane)."""
    for q in range(LANES):
        tmp = a[b, r, q]
        a[b, r, q] = a[b, s, q]
        a[b, s, q] = tmp


@njit(cache=True, inline="always")
def _swap_complex(a, b, r, s):
    """Exchange rows r and s of complex block b (every lane of both planes)."""
    for part in range(2):
        for q in range(LANES):
            tmp = a[b, r, part, q]
            a[b, r, part, q] = a[b, s, part, q]
            a[b, s, part, q] = tmp


# ------------------------------------------------------------------------------------------------
# Four-lane block rows in LLVM vector arithmetic
#
# Numba leaves LLVM's SLP vectoriser off (a miscompilation, numba#8705) and the loop vectoriser
# does not take loops of four, so the block rows' arithmetic is written here as LLVM IR on
# <4 x double>: each vector fmul/fadd/fsub rounds every lane as the scalar instruction does (no
# fast-math flags, so nothing is reassociated or fused), and an expression gives each lane the
# bits the same expression gives one entry in scalar code.

_V4 = ir.VectorType(ir.DoubleType(), LANES)


def _lanes(builder, data, off):
    """Pointer to the four doubles at element offset ``off`` of ``data``."""
    return builder.bitcast(builder.gep(data, [off]), _V4.as_pointer())


def _load(builder, data, off):
    return builder.load(_lanes(builder, data, off), align=8)


def _store(builder, value, data, off):
    builder.store(value, _lanes(builder, data, off), align=8)


def _splat(builder, x):
    """x in every lane."""
    v = builder.insert_element(ir.Constant(_V4, ir.Undefined), x, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(ir.IntType(32), LANES), None))


def _at(builder, off, k):
    """off + k (element offsets, int64)."""
    return builder.add(off, ir.Constant(ir.IntType(64), k))


def _data(context, builder, aryty, ary):
    return context.make_array(aryty)(context, builder, ary).data


def _cmul(b, xr, xi, yr, yi):
    """Numba's complex product (a + bi)(c + di) = (ac - bd) + (ad + bc)i, lane by lane."""
    return b.fsub(b.fmul(xr, yr), b.fmul(xi, yi)), b.fadd(b.fmul(xr, yi), b.fmul(xi, yr))


def _fabs(builder, v):
    """|v| lane by lane (llvm.fabs, as Numba's abs of a float)."""
    fabs = builder.module.declare_intrinsic("llvm.fabs.v4f64", (), ir.FunctionType(_V4, [_V4]))
    return builder.call(fabs, [v])


def _vmax(builder, acc, v):
    """Lane by lane max(acc, v) as Numba's max: v where v > acc, else acc (a NaN is skipped)."""
    return builder.select(builder.fcmp_ordered(">", v, acc), v, acc)


def _hmax(builder, acc):
    """max(0.0, lane 0, ..., lane 3) as Numba's max, lane by lane (the order does not matter: a
    maximum does not round, and NaNs are skipped)."""
    out = ir.Constant(ir.DoubleType(), 0.0)
    for q in range(LANES):
        x = builder.extract_element(acc, ir.Constant(ir.IntType(32), q))
        out = builder.select(builder.fcmp_ordered(">", x, out), x, out)
    return out


def _zeros(builder):
    return ir.Constant(_V4, [0.0] * LANES)


def _columns(builder, rows):
    """The columns 0..2 of three rows of four lanes, each as four lanes (rows 0..2, then 0.0)."""
    zero = _zeros(builder)
    i32 = ir.IntType(32)
    out = []
    for c in range(3):
        a = builder.shuffle_vector(
            rows[0], rows[1], ir.Constant(ir.VectorType(i32, 4), [c, 4 + c, c, c])
        )
        z = builder.shuffle_vector(rows[2], zero, ir.Constant(ir.VectorType(i32, 4), [c, 4, c, c]))
        out.append(builder.shuffle_vector(a, z, ir.Constant(ir.VectorType(i32, 4), [0, 1, 4, 5])))
    return out


_ROW_R = 4  # a real block's row stride (elements)
_BLOCK_R = 12
_ROW_C = 8  # a complex block's row stride: the real plane, then the imaginary plane
_BLOCK_C = 24


@intrinsic
def _update_block_real(typingctx, a, tb, ue, l0, l1, l2, l3, l4, l5, l6, l7, l8):
    """Block tb -= L U of the real Schur update, row by row on whole rows: row r of tb minus
    (l_r0 U_0 + l_r1 U_1) + l_r2 U_2 (U_s: row s of block ue; l: the column panel block, row
    major)."""
    sig = types.void(a, tb, ue, *([types.float64] * 9))

    def codegen(context, builder, sig, args):
        data = _data(context, builder, sig.args[0], args[0])
        t0 = builder.mul(args[1], ir.Constant(ir.IntType(64), _BLOCK_R))
        u0 = builder.mul(args[2], ir.Constant(ir.IntType(64), _BLOCK_R))
        u = [_load(builder, data, _at(builder, u0, _ROW_R * s)) for s in range(3)]
        for r in range(3):
            lr = [_splat(builder, x) for x in args[3 + 3 * r : 6 + 3 * r]]
            off = _at(builder, t0, _ROW_R * r)
            acc = builder.fadd(builder.fmul(lr[0], u[0]), builder.fmul(lr[1], u[1]))
            acc = builder.fadd(acc, builder.fmul(lr[2], u[2]))
            _store(builder, builder.fsub(_load(builder, data, off), acc), data, off)
        return context.get_dummy_value()

    return sig, codegen


_V8 = ir.VectorType(ir.DoubleType(), 2 * LANES)


@intrinsic
def _update_blocks_complex(typingctx, a, tgt, t, lo, hi, n, le):
    """The complex Schur update of every target of one column panel block le: for eb in
    [lo, hi), block tgt[t + eb - lo] -= L U (U: block n + eb), a row's two planes in one
    eight-lane register (AVX-512). L's entries are broadcast once, before the loop over the
    targets; each product is Numba's complex product lane by lane: with U's row (ur | ui) and
    the row with its planes swapped (ui | ur), lr (ur | ui) -/+ li (ui | ur) gives
    (lr ur - li ui | lr ui + li ur), the difference taken in the real lanes and the sum in the
    imaginary ones; the sums left to right as :func:`_update_block_real`'s."""
    sig = types.void(a, tgt, t, lo, hi, n, le)

    def codegen(context, builder, sig, args):
        b = builder
        i64, i32 = ir.IntType(64), ir.IntType(32)
        data = _data(context, b, sig.args[0], args[0])
        tgd = _data(context, b, sig.args[1], args[1])
        l0 = b.mul(args[6], ir.Constant(i64, _BLOCK_C))
        zero = ir.Constant(ir.VectorType(i32, 2 * LANES), None)

        def splat8(x):
            v = b.insert_element(ir.Constant(_V8, ir.Undefined), x, ir.Constant(i32, 0))
            return b.shuffle_vector(v, v, zero)

        def ptr8(off):
            return b.bitcast(b.gep(data, [off]), _V8.as_pointer())

        lre = [[splat8(b.load(b.gep(data, [_at(b, l0, _ROW_C * r + s)]))) for s in range(3)]
               for r in range(3)]  # fmt: skip
        lim = [[splat8(b.load(b.gep(data, [_at(b, l0, _ROW_C * r + LANES + s)])))
                for s in range(3)] for r in range(3)]  # fmt: skip
        swap = ir.Constant(ir.VectorType(i32, 2 * LANES), [4, 5, 6, 7, 0, 1, 2, 3])
        real_lanes = ir.Constant(ir.VectorType(ir.IntType(1), 2 * LANES), [1] * 4 + [0] * 4)
        with cgutils.for_range(b, b.sub(args[4], args[3])) as loop:
            eb = b.add(args[3], loop.index)
            tb = b.load(b.gep(tgd, [b.add(args[2], loop.index)]))
            u0 = b.mul(b.add(args[5], eb), ir.Constant(i64, _BLOCK_C))
            t0 = b.mul(tb, ir.Constant(i64, _BLOCK_C))
            us = [b.load(ptr8(_at(b, u0, _ROW_C * s)), align=8) for s in range(3)]
            sw = [b.shuffle_vector(u, u, swap) for u in us]
            for r in range(3):
                prods = []
                for s in range(3):
                    pp, qq = b.fmul(lre[r][s], us[s]), b.fmul(lim[r][s], sw[s])
                    prods.append(b.select(real_lanes, b.fsub(pp, qq), b.fadd(pp, qq)))
                acc = b.fadd(b.fadd(prods[0], prods[1]), prods[2])
                ptr = ptr8(_at(b, t0, _ROW_C * r))
                b.store(b.fsub(b.load(ptr, align=8), acc), ptr, align=8)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _row_panel_real(typingctx, a, ue, d10, d20, d21, t, te):
    """Rows 1 and 2 of block ue := L^-1 of its rows (after the pivots' swaps), on whole rows:
    a1 = b1 - d10 a0, a2 = b2 - (d20 a0 + d21 a1), and the finished block transposed into block
    te of t (for the solves); returns the block's largest magnitude (the pad lane's is 0 or a
    NaN, which the maximum skips)."""
    sig = types.float64(a, ue, d10, d20, d21, t, te)

    def codegen(context, builder, sig, args):
        b = builder
        data = _data(context, b, sig.args[0], args[0])
        u0 = b.mul(args[1], ir.Constant(ir.IntType(64), _BLOCK_R))
        a0, b1, b2 = (_load(b, data, _at(b, u0, _ROW_R * s)) for s in range(3))
        d10, d20, d21 = (_splat(b, x) for x in args[2:5])
        a1 = b.fsub(b1, b.fmul(d10, a0))
        a2 = b.fsub(b2, b.fadd(b.fmul(d20, a0), b.fmul(d21, a1)))
        _store(b, a1, data, _at(b, u0, _ROW_R))
        _store(b, a2, data, _at(b, u0, 2 * _ROW_R))
        td = _data(context, b, sig.args[5], args[5])
        t0 = b.mul(args[6], ir.Constant(ir.IntType(64), _BLOCK_R))
        for c, col in enumerate(_columns(b, (a0, a1, a2))):
            _store(b, col, td, _at(b, t0, _ROW_R * c))
        acc = _zeros(b)
        for v in (a0, a1, a2):
            acc = _vmax(b, acc, _fabs(b, v))
        return _hmax(b, acc)

    return sig, codegen


@intrinsic
def _row_panel_complex(typingctx, a, ue, d10r, d10i, d20r, d20i, d21r, d21i, t, te):
    """:func:`_row_panel_real` on a complex block's planes (:func:`_cmul`); the magnitude is
    |re| + |im| (:func:`_mag`)."""
    sig = types.float64(a, ue, *([types.float64] * 6), t, te)

    def codegen(context, builder, sig, args):
        b = builder
        data = _data(context, b, sig.args[0], args[0])
        u0 = b.mul(args[1], ir.Constant(ir.IntType(64), _BLOCK_C))
        xr = [_load(b, data, _at(b, u0, _ROW_C * s)) for s in range(3)]
        xi = [_load(b, data, _at(b, u0, _ROW_C * s + LANES)) for s in range(3)]
        d = [_splat(b, x) for x in args[2:8]]
        pr, pi = _cmul(b, d[0], d[1], xr[0], xi[0])
        a1r, a1i = b.fsub(xr[1], pr), b.fsub(xi[1], pi)
        qr, qi = _cmul(b, d[2], d[3], xr[0], xi[0])
        sr, si = _cmul(b, d[4], d[5], a1r, a1i)
        a2r, a2i = b.fsub(xr[2], b.fadd(qr, sr)), b.fsub(xi[2], b.fadd(qi, si))
        for s, (vr, vi) in ((1, (a1r, a1i)), (2, (a2r, a2i))):
            _store(b, vr, data, _at(b, u0, _ROW_C * s))
            _store(b, vi, data, _at(b, u0, _ROW_C * s + LANES))
        td = _data(context, b, sig.args[8], args[8])
        t0 = b.mul(args[9], ir.Constant(ir.IntType(64), _BLOCK_C))
        for part, rows in ((0, (xr[0], a1r, a2r)), (LANES, (xi[0], a1i, a2i))):
            for c, col in enumerate(_columns(b, rows)):
                _store(b, col, td, _at(b, t0, _ROW_C * c + part))
        acc = _zeros(b)
        for vr, vi in ((xr[0], xi[0]), (a1r, a1i), (a2r, a2i)):
            acc = _vmax(b, acc, b.fadd(_fabs(b, vr), _fabs(b, vi)))
        return _hmax(b, acc)

    return sig, codegen


@intrinsic
def _assemble_real(typingctx, a, kb, cb, blk, inv, shift, diag):
    """Block blk of S := -C - K inv (+ shift on the diagonal where ``diag``), on whole rows (K's
    and C's pads are 0), as the scalar ``-c - k * inv``; returns the block's largest |entry|."""
    sig = types.float64(a, kb, cb, blk, inv, shift, diag)

    def codegen(context, builder, sig, args):
        b = builder
        data, kd, cd = (_data(context, b, t, x) for t, x in zip(sig.args[:3], args[:3]))
        o = b.mul(args[3], ir.Constant(ir.IntType(64), _BLOCK_R))
        inv, sh = _splat(b, args[4]), _splat(b, args[5])
        neg0 = ir.Constant(_V4, [-0.0] * LANES)
        acc = _zeros(b)
        for r in range(3):
            off = _at(b, o, _ROW_R * r)
            v = b.fsub(b.fsub(neg0, _load(b, cd, off)), b.fmul(_load(b, kd, off), inv))
            on = b.fadd(v, sh)  # the diagonal entry's lane r gets val + shift
            lane = ir.Constant(
                ir.VectorType(ir.IntType(32), LANES),
                [q + (LANES if q == r else 0) for q in range(LANES)],
            )
            v = b.select(args[6], b.shuffle_vector(v, on, lane), v)
            _store(b, v, data, off)
            acc = _vmax(b, acc, _fabs(b, v))
        return _hmax(b, acc)

    return sig, codegen


@intrinsic
def _assemble_complex(typingctx, a, kb, cb, blk, inv_re, inv_im, shift_re, shift_im, diag):
    """:func:`_assemble_real` into a complex block's planes, the real K and C promoted to complex
    as Numba promotes them (imaginary part 0.0): re = -c - (k ir - 0 ii), im = 0 - (k ii + 0 ir);
    the magnitude is |re| + |im|."""
    sig = types.float64(a, kb, cb, blk, inv_re, inv_im, shift_re, shift_im, diag)

    def codegen(context, builder, sig, args):
        b = builder
        data, kd, cd = (_data(context, b, t, x) for t, x in zip(sig.args[:3], args[:3]))
        o = b.mul(args[3], ir.Constant(ir.IntType(64), _BLOCK_C))
        ko = b.mul(args[3], ir.Constant(ir.IntType(64), _BLOCK_R))
        ir_, ii_, sr, si = (_splat(b, x) for x in args[4:8])
        neg0 = ir.Constant(_V4, [-0.0] * LANES)
        zero = _zeros(b)
        acc = _zeros(b)
        for r in range(3):
            kv, cv = _load(b, kd, _at(b, ko, _ROW_R * r)), _load(b, cd, _at(b, ko, _ROW_R * r))
            pr, pi = _cmul(b, kv, zero, ir_, ii_)
            re = b.fsub(b.fsub(neg0, cv), pr)
            im = b.fsub(zero, pi)
            lane = ir.Constant(
                ir.VectorType(ir.IntType(32), LANES),
                [q + (LANES if q == r else 0) for q in range(LANES)],
            )
            re = b.select(args[8], b.shuffle_vector(re, b.fadd(re, sr), lane), re)
            im = b.select(args[8], b.shuffle_vector(im, b.fadd(im, si), lane), im)
            _store(b, re, data, _at(b, o, _ROW_C * r))
            _store(b, im, data, _at(b, o, _ROW_C * r + LANES))
            acc = _vmax(b, acc, b.fadd(_fabs(b, re), _fabs(b, im)))
        return _hmax(b, acc)

    return sig, codegen


@intrinsic
def _combine_real(typingctx, w, i, t, tb, x0, x1, x2):
    """Row i of w (four lanes) -= (T_0 x0 + T_1 x1) + T_2 x2, T_c: row c of real block tb of t
    (a transposed panel, or K's transposed block: its rows are the columns); the dot product
    of the scalar code for each of the three rows at once."""
    sig = types.void(w, i, t, tb, x0, x1, x2)

    def codegen(context, builder, sig, args):
        b = builder
        wd, td = _data(context, b, sig.args[0], args[0]), _data(context, b, sig.args[2], args[2])
        wo = b.mul(args[1], ir.Constant(ir.IntType(64), LANES))
        to = b.mul(args[3], ir.Constant(ir.IntType(64), _BLOCK_R))
        x = [_splat(b, v) for v in args[4:7]]
        tr = [_load(b, td, _at(b, to, _ROW_R * c)) for c in range(3)]
        acc = b.fadd(b.fadd(b.fmul(tr[0], x[0]), b.fmul(tr[1], x[1])), b.fmul(tr[2], x[2]))
        _store(b, b.fsub(_load(b, wd, wo), acc), wd, wo)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _combine_complex(typingctx, w, i, t, tb, x0r, x0i, x1r, x1i, x2r, x2i):
    """:func:`_combine_real` on complex planes (w: (n, 2, 4), t: complex blocks), each product
    by :func:`_cmul`, the sums part by part."""
    sig = types.void(w, i, t, tb, *([types.float64] * 6))

    def codegen(context, builder, sig, args):
        b = builder
        wd, td = _data(context, b, sig.args[0], args[0]), _data(context, b, sig.args[2], args[2])
        wo = b.mul(args[1], ir.Constant(ir.IntType(64), 2 * LANES))
        to = b.mul(args[3], ir.Constant(ir.IntType(64), _BLOCK_C))
        x = [_splat(b, v) for v in args[4:10]]
        p = []
        for c in range(3):
            tr = _load(b, td, _at(b, to, _ROW_C * c))
            ti = _load(b, td, _at(b, to, _ROW_C * c + LANES))
            p.append(_cmul(b, tr, ti, x[2 * c], x[2 * c + 1]))
        sr = b.fadd(b.fadd(p[0][0], p[1][0]), p[2][0])
        si = b.fadd(b.fadd(p[0][1], p[1][1]), p[2][1])
        wi = _at(b, wo, LANES)
        _store(b, b.fsub(_load(b, wd, wo), sr), wd, wo)
        _store(b, b.fsub(_load(b, wd, wi), si), wd, wi)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _k_times_pair(typingctx, wr, wc, kt, krptr, krblk, bcol, f_real, f_cplx):
    """K r of the paired solve's right-hand sides, row of nodes by row of nodes, the three sums
    (K f_real, K Re f_cplx, K Im f_cplx) in vector registers across a row's blocks: node k's
    rows into wr[k] and the planes of wc[k]. Each block adds (K_0 r_0 + K_1 r_1) + K_2 r_2
    (K_c: column c of the block, from K's transposed blocks ``kt``), starting from 0.0, as the
    scalar ``a += k0 r0 + k1 r1 + k2 r2``."""
    sig = types.void(wr, wc, kt, krptr, krblk, bcol, f_real, f_cplx)

    def codegen(context, builder, sig, args):
        b = builder
        i64 = ir.IntType(64)
        wrd, wcd, ktd, kpd, kbd, bcd, frd, fcd = (
            _data(context, b, t, x) for t, x in zip(sig.args, args)
        )
        fcd = b.bitcast(fcd, ir.DoubleType().as_pointer())  # (re, im) pairs
        shape = cgutils.unpack_tuple(b, context.make_array(sig.args[3])(context, b, args[3]).shape)
        rows = b.sub(shape[0], ir.Constant(i64, 1))
        accs = [cgutils.alloca_once(b, _V4) for _ in range(3)]
        with cgutils.for_range(b, rows) as outer:
            k = outer.index
            lo = b.load(b.gep(kpd, [k]))
            hi = b.load(b.gep(kpd, [b.add(k, ir.Constant(i64, 1))]))
            for acc in accs:
                b.store(_zeros(b), acc)
            with cgutils.for_range(b, b.sub(hi, lo)) as inner:
                blk = b.load(b.gep(kbd, [b.add(lo, inner.index)]))
                c3 = b.mul(b.load(b.gep(bcd, [blk])), ir.Constant(i64, 3))
                t0 = b.mul(blk, ir.Constant(i64, _BLOCK_R))
                kc = [_load(b, ktd, _at(b, t0, _ROW_R * c)) for c in range(3)]
                xs = (
                    [b.load(b.gep(frd, [_at(b, c3, c)])) for c in range(3)],
                    [b.load(b.gep(fcd, [b.shl(_at(b, c3, c), ir.Constant(i64, 1))]))
                     for c in range(3)],
                    [b.load(b.gep(fcd, [_at(b, b.shl(_at(b, c3, c), ir.Constant(i64, 1)), 1)]))
                     for c in range(3)],
                )  # fmt: skip
                for acc, x in zip(accs, xs):
                    x = [_splat(b, v) for v in x]
                    dot = b.fadd(b.fadd(b.fmul(kc[0], x[0]), b.fmul(kc[1], x[1])),
                                 b.fmul(kc[2], x[2]))  # fmt: skip
                    b.store(b.fadd(b.load(acc), dot), acc)
            wo = b.mul(k, ir.Constant(i64, LANES))
            _store(b, b.load(accs[0]), wrd, wo)
            wo = b.mul(k, ir.Constant(i64, 2 * LANES))
            _store(b, b.load(accs[1]), wcd, wo)
            _store(b, b.load(accs[2]), wcd, _at(b, wo, LANES))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _column_panel_real(typingctx, a, le, i0, i1, i2, d01, d02, d12, t, te):
    """Block le := S_ik U^-1 (U: the diagonal block's, with inverse pivots i0, i1, i2), on its
    columns, three rows at once: y0 = l0 i0, y1 = (l1 - y0 d01) i1, y2 = (l2 - y0 d02 - y1 d12) i2
    as the scalar code row by row; the block back in rows and its columns into block te of t
    (for the solves); returns the block's largest magnitude."""
    sig = types.float64(a, le, i0, i1, i2, d01, d02, d12, t, te)

    def codegen(context, builder, sig, args):
        b = builder
        data, td = _data(context, b, sig.args[0], args[0]), _data(context, b, sig.args[8], args[8])
        o = b.mul(args[1], ir.Constant(ir.IntType(64), _BLOCK_R))
        l0, l1, l2 = _columns(b, [_load(b, data, _at(b, o, _ROW_R * r)) for r in range(3)])
        i0, i1, i2, d01, d02, d12 = (_splat(b, x) for x in args[2:8])
        y0 = b.fmul(l0, i0)
        y1 = b.fmul(b.fsub(l1, b.fmul(y0, d01)), i1)
        y2 = b.fmul(b.fsub(b.fsub(l2, b.fmul(y0, d02)), b.fmul(y1, d12)), i2)
        t0 = b.mul(args[9], ir.Constant(ir.IntType(64), _BLOCK_R))
        acc = _zeros(b)
        for c, y in enumerate((y0, y1, y2)):
            _store(b, y, td, _at(b, t0, _ROW_R * c))
            acc = _vmax(b, acc, _fabs(b, y))
        for r, row in enumerate(_columns(b, (y0, y1, y2))):
            _store(b, row, data, _at(b, o, _ROW_R * r))
        return _hmax(b, acc)

    return sig, codegen


@intrinsic
def _column_panel_complex(typingctx, a, le, i0r, i0i, i1r, i1i, i2r, i2i, d01r, d01i, d02r, d02i,
                          d12r, d12i, t, te):  # fmt: skip
    """:func:`_column_panel_real` on a complex block's planes, each product by :func:`_cmul`; the
    magnitude is |re| + |im|."""
    sig = types.float64(a, le, *([types.float64] * 12), t, te)

    def codegen(context, builder, sig, args):
        b = builder
        data, td = (
            _data(context, b, sig.args[0], args[0]),
            _data(context, b, sig.args[14], args[14]),
        )
        o = b.mul(args[1], ir.Constant(ir.IntType(64), _BLOCK_C))
        lr = _columns(b, [_load(b, data, _at(b, o, _ROW_C * r)) for r in range(3)])
        li = _columns(b, [_load(b, data, _at(b, o, _ROW_C * r + LANES)) for r in range(3)])
        i0, i1, i2, d01, d02, d12 = (
            (_splat(b, args[2 + 2 * j]), _splat(b, args[3 + 2 * j])) for j in range(6)
        )
        y0 = _cmul(b, lr[0], li[0], *i0)
        p = _cmul(b, *y0, *d01)
        y1 = _cmul(b, b.fsub(lr[1], p[0]), b.fsub(li[1], p[1]), *i1)
        p, q = _cmul(b, *y0, *d02), _cmul(b, *y1, *d12)
        y2r = b.fsub(b.fsub(lr[2], p[0]), q[0])
        y2i = b.fsub(b.fsub(li[2], p[1]), q[1])
        y2 = _cmul(b, y2r, y2i, *i2)
        t0 = b.mul(args[15], ir.Constant(ir.IntType(64), _BLOCK_C))
        acc = _zeros(b)
        for c, (yr, yi) in enumerate((y0, y1, y2)):
            _store(b, yr, td, _at(b, t0, _ROW_C * c))
            _store(b, yi, td, _at(b, t0, _ROW_C * c + LANES))
            acc = _vmax(b, acc, b.fadd(_fabs(b, yr), _fabs(b, yi)))
        for part, ys in ((0, (y0[0], y1[0], y2[0])), (LANES, (y0[1], y1[1], y2[1]))):
            for r, row in enumerate(_columns(b, ys)):
                _store(b, row, data, _at(b, o, _ROW_C * r + part))
        return _hmax(b, acc)

    return sig, codegen


@njit(cache=True, inline="always")
def _sparse_factor_real(shift, st, fac):
    """LU of the real S = shift I - C - K / shift (K, C: the blocks :func:`_gather_blocks` left
    in ``fac``) in 3 x 3 node blocks on :func:`elimination_structure`'s filled pattern, into
    ``fac`` (blocks, pivots, inverse pivots): for each node k in order, its diagonal block P L U
    with partial pivoting inside the block, its row panel L^-1 P^T S_kj, its column panel
    S_ik U^-1 and the Schur update S_ij -= S_ik U^-1 L^-1 P^T S_kj. Returns 0, or 1 where a pivot
    is zero or the growth exceeds :data:`GROWTH_MAX` (the caller then factorises densely).

    The growth's maximum is taken over each block as it is finished (the diagonal block after
    its LU, a panel block after its triangular solve: no later step writes them), not in a pass
    over the factors afterwards; a maximum does not round, so it is the same number (a NaN is
    skipped either way: ``max(m, nan)`` is m). The blocks' rows are :data:`LANES` wide: the row
    panel and the Schur update run on whole rows (the pad lane too, which no result reads), each
    entry by the same operations in the same order as on a 3 x 3 block."""
    perm, rptr, tptr, tgt = st[0], st[1], st[3], st[4]
    blocks, piv, invd, kb, cb, tp = fac[0], fac[1], fac[2], fac[7], fac[8], fac[10]
    n = perm.shape[0]
    n_off = rptr[n]
    inv = 1.0 / shift
    amax = 0.0
    for b in range(blocks.shape[0]):  # a maximum per block, then over the blocks: the same
        amax = max(amax, _assemble_real(blocks, kb, cb, b, inv, shift, b < n))  # as one running
    gmax = 0.0
    for k in range(n):
        for c in range(3):
            p = c
            big = abs(blocks[k, c, c])
            for r in range(c + 1, 3):
                if abs(blocks[k, r, c]) > big:
                    big = abs(blocks[k, r, c])
                    p = r
            piv[k, c] = p
            if big == 0:
                return 1
            if p != c:
                _swap_real(blocks, k, c, p)
            rinv = 1.0 / blocks[k, c, c]
            invd[k, c] = rinv
            for r in range(c + 1, 3):
                lr = blocks[k, r, c] * rinv
                blocks[k, r, c] = lr
                for q in range(c + 1, 3):
                    blocks[k, r, q] -= lr * blocks[k, c, q]
        bmax = 0.0
        for r in range(3):
            for c in range(3):
                bmax = max(bmax, abs(blocks[k, r, c]))
        gmax = max(gmax, bmax)
        d01, d02, d12 = blocks[k, 0, 1], blocks[k, 0, 2], blocks[k, 1, 2]
        d10, d20, d21 = blocks[k, 1, 0], blocks[k, 2, 0], blocks[k, 2, 1]
        i0, i1, i2 = invd[k, 0], invd[k, 1], invd[k, 2]
        p0, p1 = piv[k, 0], piv[k, 1]  # piv[k, 2] is 2
        for e in range(rptr[k], rptr[k + 1]):
            ue = n + e  # row panel: L^-1 P^T S_kj, on whole rows
            if p0 != 0:
                _swap_real(blocks, ue, 0, p0)
            if p1 != 1:
                _swap_real(blocks, ue, 1, p1)
            bmax = _row_panel_real(blocks, ue, d10, d20, d21, tp, e)
            le = n + n_off + e  # column panel: S_ik U^-1
            cmax = _column_panel_real(blocks, le, i0, i1, i2, d01, d02, d12, tp, n_off + e)
            gmax = max(gmax, max(bmax, cmax))
        t = tptr[k]
        for ea in range(rptr[k], rptr[k + 1]):
            le = n + n_off + ea
            l00, l01, l02 = blocks[le, 0, 0], blocks[le, 0, 1], blocks[le, 0, 2]
            l10, l11, l12 = blocks[le, 1, 0], blocks[le, 1, 1], blocks[le, 1, 2]
            l20, l21, l22 = blocks[le, 2, 0], blocks[le, 2, 1], blocks[le, 2, 2]
            for eb in range(rptr[k], rptr[k + 1]):
                ue = n + eb
                tb = tgt[t]
                t += 1
                _update_block_real(blocks, tb, ue, l00, l01, l02, l10, l11, l12, l20, l21, l22)
    if not gmax <= GROWTH_MAX * amax:
        return 1
    return 0


@njit(cache=True, inline="always")
def _sparse_factor_complex(shift, st, fac):
    """:func:`_sparse_factor_real` in complex arithmetic, on the blocks' planes: the diagonal
    block, its pivots (three complex divisions) and the column panel by complex numbers read
    from and written to the planes, the row panel and the Schur update four lanes at a time in
    real arithmetic that spells out Numba's complex product, (a + bi)(c + di) = (ac - bd) +
    (ad + bc)i with no fused multiply-add (no fast-math), and complex sums part by part: each
    entry gets the bits the complex expression gives it. The assembly of S spells out the
    promotion of K's and C's real entries to complex (imaginary part 0.0) the same way."""
    perm, rptr, tptr, tgt = st[0], st[1], st[3], st[4]
    blocks, piv, invd, kb, cb, tp = fac[0], fac[1], fac[2], fac[7], fac[8], fac[10]
    n = perm.shape[0]
    n_off = rptr[n]
    inv = 1.0 / shift
    inv_r, inv_i, sr, si = inv.real, inv.imag, shift.real, shift.imag
    amax = 0.0
    for b in range(blocks.shape[0]):
        amax = max(amax, _assemble_complex(blocks, kb, cb, b, inv_r, inv_i, sr, si, b < n))
    gmax = 0.0
    for k in range(n):
        for c in range(3):
            p = c
            big = _mag(_cget(blocks, k, c, c))
            for r in range(c + 1, 3):
                if _mag(_cget(blocks, k, r, c)) > big:
                    big = _mag(_cget(blocks, k, r, c))
                    p = r
            piv[k, c] = p
            if big == 0:
                return 1
            if p != c:
                _swap_complex(blocks, k, c, p)
            rinv = 1.0 / _cget(blocks, k, c, c)
            invd[k, c] = rinv
            for r in range(c + 1, 3):
                lr = _cget(blocks, k, r, c) * rinv
                _cset(blocks, k, r, c, lr)
                for q in range(c + 1, 3):
                    _cset(blocks, k, r, q, _cget(blocks, k, r, q) - lr * _cget(blocks, k, c, q))
        bmax = 0.0
        for r in range(3):
            for c in range(3):
                bmax = max(bmax, _mag(_cget(blocks, k, r, c)))
        gmax = max(gmax, bmax)
        d01, d02, d12 = _cget(blocks, k, 0, 1), _cget(blocks, k, 0, 2), _cget(blocks, k, 1, 2)
        d10, d20, d21 = _cget(blocks, k, 1, 0), _cget(blocks, k, 2, 0), _cget(blocks, k, 2, 1)
        i0, i1, i2 = invd[k, 0], invd[k, 1], invd[k, 2]
        p0, p1 = piv[k, 0], piv[k, 1]  # piv[k, 2] is 2
        for e in range(rptr[k], rptr[k + 1]):
            ue = n + e  # row panel: L^-1 P^T S_kj, on whole rows
            if p0 != 0:
                _swap_complex(blocks, ue, 0, p0)
            if p1 != 1:
                _swap_complex(blocks, ue, 1, p1)
            bmax = _row_panel_complex(
                blocks, ue, d10.real, d10.imag, d20.real, d20.imag, d21.real, d21.imag, tp, e
            )
            le = n + n_off + e  # column panel: S_ik U^-1
            cmax = _column_panel_complex(
                blocks, le, i0.real, i0.imag, i1.real, i1.imag, i2.real, i2.imag,
                d01.real, d01.imag, d02.real, d02.imag, d12.real, d12.imag, tp, n_off + e,
            )  # fmt: skip
            gmax = max(gmax, max(bmax, cmax))
        t = tptr[k]
        d = rptr[k + 1] - rptr[k]
        for ea in range(rptr[k], rptr[k + 1]):
            _update_blocks_complex(blocks, tgt, t, rptr[k], rptr[k + 1], n, n + n_off + ea)
            t += d
    if not gmax <= GROWTH_MAX * amax:
        return 1
    return 0


@njit(cache=True, inline="always")
def _substitute_real(st, fac, w):
    """:func:`_sparse_substitute` with :func:`_sparse_factor_real`'s factors: w is (nodes, 4),
    a node's three entries and a pad; the panels' products with a node's three entries by
    :func:`_combine_real` on the transposed panels, the diagonal blocks' by scalars."""
    rptr, rcol = st[1], st[2]
    blocks, piv, invd, tp = fac[0], fac[1], fac[2], fac[10]
    n = rptr.shape[0] - 1
    n_off = rptr[n]
    for k in range(n):  # forward: the block row's P L, then its column panel
        for c in range(3):
            p = piv[k, c]
            if p != c:
                tmp = w[k, c]
                w[k, c] = w[k, p]
                w[k, p] = tmp
        w[k, 1] -= blocks[k, 1, 0] * w[k, 0]
        w[k, 2] -= blocks[k, 2, 0] * w[k, 0] + blocks[k, 2, 1] * w[k, 1]
        w0, w1, w2 = w[k, 0], w[k, 1], w[k, 2]
        for e in range(rptr[k], rptr[k + 1]):
            _combine_real(w, rcol[e], tp, n_off + e, w0, w1, w2)
    for k in range(n - 1, -1, -1):  # backward: the row panel, then the block's U
        for e in range(rptr[k], rptr[k + 1]):
            j = rcol[e]
            _combine_real(w, k, tp, e, w[j, 0], w[j, 1], w[j, 2])
        a0, a1, a2 = w[k, 0], w[k, 1], w[k, 2]
        x2 = a2 * invd[k, 2]
        x1 = (a1 - blocks[k, 1, 2] * x2) * invd[k, 1]
        x0 = (a0 - blocks[k, 0, 1] * x1 - blocks[k, 0, 2] * x2) * invd[k, 0]
        w[k, 0], w[k, 1], w[k, 2] = x0, x1, x2


@njit(cache=True, inline="always")
def _wget(w, k, c):
    """Entry c of node k of a complex solve vector (nodes, 2, 4)."""
    return complex(w[k, 0, c], w[k, 1, c])


@njit(cache=True, inline="always")
def _wset(w, k, c, z):
    w[k, 0, c] = z.real
    w[k, 1, c] = z.imag


@njit(cache=True, inline="always")
def _substitute_complex(st, fac, w):
    """:func:`_substitute_real` with :func:`_sparse_factor_complex`'s factors, w as planes
    (nodes, 2, 4): the panels by :func:`_combine_complex`, the diagonal blocks in complex
    arithmetic."""
    rptr, rcol = st[1], st[2]
    blocks, piv, invd, tp = fac[0], fac[1], fac[2], fac[10]
    n = rptr.shape[0] - 1
    n_off = rptr[n]
    for k in range(n):
        for c in range(3):
            p = piv[k, c]
            if p != c:
                for part in range(2):
                    tmp = w[k, part, c]
                    w[k, part, c] = w[k, part, p]
                    w[k, part, p] = tmp
        w0 = _wget(w, k, 0)
        w1 = _wget(w, k, 1) - _cget(blocks, k, 1, 0) * w0
        w2 = _wget(w, k, 2) - (_cget(blocks, k, 2, 0) * w0 + _cget(blocks, k, 2, 1) * w1)
        _wset(w, k, 1, w1)
        _wset(w, k, 2, w2)
        for e in range(rptr[k], rptr[k + 1]):
            _combine_complex(
                w, rcol[e], tp, n_off + e, w0.real, w0.imag, w1.real, w1.imag, w2.real, w2.imag
            )
    for k in range(n - 1, -1, -1):
        for e in range(rptr[k], rptr[k + 1]):
            j = rcol[e]
            _combine_complex(
                w, k, tp, e, w[j, 0, 0], w[j, 1, 0], w[j, 0, 1], w[j, 1, 1], w[j, 0, 2], w[j, 1, 2]
            )
        a0, a1, a2 = _wget(w, k, 0), _wget(w, k, 1), _wget(w, k, 2)
        x2 = a2 * invd[k, 2]
        x1 = (a1 - _cget(blocks, k, 1, 2) * x2) * invd[k, 1]
        x0 = (a0 - _cget(blocks, k, 0, 1) * x1 - _cget(blocks, k, 0, 2) * x2) * invd[k, 0]
        _wset(w, k, 0, x0)
        _wset(w, k, 1, x1)
        _wset(w, k, 2, x2)


def _sparse_substitute(st, fac, w):
    """Solve with :func:`_block_factor_real`'s or :func:`_block_factor_complex`'s sparse
    factors, in place on w (elimination order, a row of :data:`LANES` per node: its three
    entries and a pad; complex as planes). Compiled code gets the real or the complex
    substitution by w's rank when it compiles (:func:`_sparse_substitute_kind`)."""
    (_substitute_complex if w.ndim == 3 else _substitute_real)(st, fac, w)


@overload(_sparse_substitute, inline="always")
def _sparse_substitute_kind(st, fac, w):
    """:func:`_sparse_substitute` in compiled code: the real or complex substitution by w's
    rank (real: (nodes, 4); complex: (nodes, 2, 4)), inlined into the caller."""
    return (_substitute_complex if w.ndim == 3 else _substitute_real).py_func


@njit(cache=True)
def _block_factor_real(kk, cc, shift, st, fac):
    """:func:`_sparse_factor_real`, or LAPACK dgetrf of the whole Schur complement where it
    declines; returns 0 or a positive number if a pivot is zero."""
    flag = fac[6]
    if _sparse_factor_real(shift, st, fac) == 0:
        flag[0] = 0
        return 0
    flag[0] = 1
    flag[1] += 1
    return _factor_real(kk, cc, shift, fac[4], fac[5])


@njit(cache=True)
def _block_factor_complex(kk, cc, shift, st, fac):
    """As :func:`_block_factor_real`, complex (zgetrf where the sparse LU declines)."""
    flag = fac[6]
    if _sparse_factor_complex(shift, st, fac) == 0:
        flag[0] = 0
        return 0
    flag[0] = 1
    flag[1] += 1
    return _factor_complex(kk, cc, shift, fac[4], fac[5])


def _wput(w, k, c, z):
    """Entry c of node k of a solve vector := z (real: (nodes, 4); complex: planes (nodes, 2,
    4)); compiled by w's rank (:func:`_wput_kind`)."""
    if w.ndim == 3:
        w[k, 0, c], w[k, 1, c] = z.real, z.imag
    else:
        w[k, c] = z


def _wtake(w, k, c):
    """Entry c of node k of a solve vector (as :func:`_wput`)."""
    return complex(w[k, 0, c], w[k, 1, c]) if w.ndim == 3 else w[k, c]


def _wput_c(w, k, c, z):
    w[k, 0, c] = z.real
    w[k, 1, c] = z.imag


def _wput_r(w, k, c, z):
    w[k, c] = z


@overload(_wput, inline="always")
def _wput_kind(w, k, c, z):
    """:func:`_wput` in compiled code."""
    return _wput_c if w.ndim == 3 else _wput_r


def _wtake_c(w, k, c):
    return complex(w[k, 0, c], w[k, 1, c])


def _wtake_r(w, k, c):
    return w[k, c]


@overload(_wtake, inline="always")
def _wtake_kind(w, k, c):
    """:func:`_wtake` in compiled code."""
    return _wtake_c if w.ndim == 3 else _wtake_r


@njit(cache=True, inline="always")
def _block_solve(kk, st, fac, shift, rhs_vec, out):
    """As :func:`_solve` with :func:`_block_factor_real`'s or :func:`_block_factor_complex`'s
    factors, and K r from K's sparsity."""
    if fac[6][0] != 0:
        _solve(kk, fac[4], fac[5], shift, rhs_vec, out)
        return
    perm, bcol, krptr, krblk = st[0], st[6], st[10], st[11]
    w, kb = fac[3], fac[7]
    half = 3 * w.shape[0]
    inv = 1.0 / shift
    zero = rhs_vec[0] * 0.0
    for k in range(perm.shape[0]):  # K r row by row (elimination order), in three registers
        a0, a1, a2 = zero, zero, zero
        for idx in range(krptr[k], krptr[k + 1]):
            b = krblk[idx]
            c3 = 3 * bcol[b]
            r0, r1, r2 = rhs_vec[c3], rhs_vec[c3 + 1], rhs_vec[c3 + 2]
            a0 += kb[b, 0, 0] * r0 + kb[b, 0, 1] * r1 + kb[b, 0, 2] * r2
            a1 += kb[b, 1, 0] * r0 + kb[b, 1, 1] * r1 + kb[b, 1, 2] * r2
            a2 += kb[b, 2, 0] * r0 + kb[b, 2, 1] * r1 + kb[b, 2, 2] * r2
        g3 = half + 3 * perm[k]
        _wput(w, k, 0, rhs_vec[g3] + a0 * inv)
        _wput(w, k, 1, rhs_vec[g3 + 1] + a1 * inv)
        _wput(w, k, 2, rhs_vec[g3 + 2] + a2 * inv)
    _sparse_substitute(st, fac, w)
    for k in range(perm.shape[0]):
        for c in range(3):
            out[half + 3 * perm[k] + c] = _wtake(w, k, c)
    for a in range(half):
        out[a] = (rhs_vec[a] + out[half + a]) * inv


@njit(cache=True, inline="always")
def _block_solve_pair(kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx):
    """:func:`_block_solve` of a Newton iteration's real and complex systems at once: K r of both
    from one pass over K's blocks, in real arithmetic (K is real: the real and imaginary parts
    of K f_cplx are K times each, the same numbers as the complex products), three rows at a
    time from K's transposed blocks (:func:`_k_times_pair`), then the two substitutions. The
    same numbers as the two calls."""
    if fac_r[6][0] != 0 or fac_c[6][0] != 0:
        _block_solve(kk, st, fac_r, m_real, f_real, dw_real)
        _block_solve(kk, st, fac_c, m_cplx, f_cplx, dw_cplx)
        return
    perm, bcol, krptr, krblk = st[0], st[6], st[10], st[11]
    wr, wc, kt = fac_r[3], fac_c[3], fac_r[9]
    half = 3 * wr.shape[0]
    inv_r = 1.0 / m_real
    inv_c = 1.0 / m_cplx
    _k_times_pair(wr, wc, kt, krptr, krblk, bcol, f_real, f_cplx)
    for k in range(perm.shape[0]):
        g3 = half + 3 * perm[k]
        for c in range(3):
            wr[k, c] = f_real[g3 + c] + wr[k, c] * inv_r
            z = f_cplx[g3 + c] + complex(wc[k, 0, c], wc[k, 1, c]) * inv_c
            wc[k, 0, c] = z.real
            wc[k, 1, c] = z.imag
    _substitute_real(st, fac_r, wr)
    _substitute_complex(st, fac_c, wc)
    for k in range(perm.shape[0]):
        for c in range(3):
            dw_real[half + 3 * perm[k] + c] = wr[k, c]
            dw_cplx[half + 3 * perm[k] + c] = complex(wc[k, 0, c], wc[k, 1, c])
    for a in range(half):
        dw_real[a] = (f_real[a] + dw_real[half + a]) * inv_r
        dw_cplx[a] = (f_cplx[a] + dw_cplx[half + a]) * inv_c


@njit(cache=True)
def _gather_blocks(kk, cc, st, fac):
    """Copy K's and C's 3 x 3 node blocks on the factors' pattern into ``fac`` (one contiguous
    array each), where :func:`_sparse_factor_real` and :func:`_block_solve` read them: gathered once
    per Jacobian instead of read from the (3N)^2 blocks at every factorisation and solve."""
    brow, bcol = st[5], st[6]
    kb, cb, kt = fac[7], fac[8], fac[9]
    for b in range(kb.shape[0]):
        r0, c0 = 3 * brow[b], 3 * bcol[b]
        for r in range(3):
            for c in range(3):
                kb[b, r, c] = kk[r0 + r, c0 + c]
                cb[b, r, c] = cc[r0 + r, c0 + c]
                kt[b, c, r] = kk[r0 + r, c0 + c]


@njit(cache=True)
def _jacobian(p, y, lookahead, kk, cc, st, fac_r, fac_c):
    """The Jacobian's blocks: on K's pattern (and gathered into the sparse factors' storage)
    when ``st`` holds a structure, else whole."""
    if st[0].shape[0] > 0:
        jacobian_pattern(p, y, lookahead, kk, cc, st[7], st[8])
        _gather_blocks(kk, cc, st, fac_r)
        if fac_c[7].ctypes.data != fac_r[7].ctypes.data:  # not shared (:func:`factor_storage`)
            _gather_blocks(kk, cc, st, fac_c)
    else:
        jacobian_blocks(p, y, lookahead, kk, cc)


@njit(cache=True)
def _newton_solve(kk, lu, piv, st, fac, shift, rhs_vec, out):
    """(shift I - J) out = rhs_vec with the factors of :func:`_block_factor_real` (or complex)
    if ``st`` holds a structure, else of the dense LU (:func:`_factor_real`,
    :func:`_factor_complex`)."""
    if st[0].shape[0] > 0:
        _block_solve(kk, st, fac, shift, rhs_vec, out)
    else:
        _solve(kk, lu, piv, shift, rhs_vec, out)


def _block_storage(st: tuple, dtype, kc: tuple | None = None) -> tuple:
    """Work arrays of :func:`_block_factor_real` / :func:`_block_factor_complex` for a structure
    (blocks, pivots, inverse pivots, a solve's vector, the dense fallback's LU and pivots,
    [dense fallback in use, fallbacks so far], K's and C's blocks, K's blocks transposed, the
    panels transposed); size 0 for the dense path. Blocks and the solve's vector have rows of
    :data:`LANES` doubles, complex ones as a real and an imaginary plane. ``kc``: K's and C's
    blocks to share (another storage's [7:10]) instead of new ones."""
    n = st[0].shape[0]
    n_off = int(st[1][-1]) if n else 0
    n_blocks = n + 2 * n_off
    m = 3 * n
    if kc is None:  # pads stay 0
        kc = tuple(np.zeros((n_blocks, 3, LANES)) for _ in range(3))
    planes = (2,) if np.dtype(dtype).kind == "c" else ()
    return (
        np.zeros((n_blocks, 3, *planes, LANES)),
        np.zeros((n, 3), np.int64),
        np.zeros((n, 3), dtype),
        np.zeros((n, *planes, LANES)),
        np.empty((m, m), dtype),
        np.empty(m, np.int32),
        np.zeros(2, np.int64),
        *kc,
        np.zeros((2 * n_off, 3, *planes, LANES)),
    )


def factor_storage(st: tuple) -> tuple:
    """The real and the complex factorisation's work arrays (:func:`_block_storage`) for a
    structure, sharing one copy of K's and C's blocks: :func:`_jacobian` gathers them once, and
    the loop's working set is smaller by that copy (19 kB on the paper's tensegrity)."""
    fac_r = _block_storage(st, np.float64)
    return fac_r, _block_storage(st, np.complex128, fac_r[7:10])


# ------------------------------------------------------------------------------------------------
# The three Radau stages' right-hand sides on four lanes (:func:`rhs_stages`)
#
# A stage state is a lane: unknown k's row of ``ys`` is [stage 0, 1, 2, stage 2 again] (the fourth
# lane repeats the third, so it holds numbers, which no result reads). Every operation below is
# the scalar code's operation on each lane, in the scalar code's order: Numba's float arithmetic
# (fadd, fsub, fmul, fdiv; a negation as -0.0 - x), ``max`` as a select on ``>``, ``math.sqrt``
# (correctly rounded, as llvm.sqrt) and ``math.atan2`` (libm's atan2, called per lane).
# Division by zero gives inf or NaN here where the scalar code would raise: the stage's sum is
# then not finite, which the loop reports as an unstable step.


def _const(x):
    return ir.Constant(_V4, [x] * LANES)


def _row(builder, base, k):
    """Element offset of row base + k of a (n, 4) array."""
    return builder.mul(_at(builder, base, k), ir.Constant(ir.IntType(64), LANES))


def _sqrt(builder, v):
    fn = builder.module.declare_intrinsic("llvm.sqrt.v4f64", (), ir.FunctionType(_V4, [_V4]))
    return builder.call(fn, [v])


def _dot3(b, x, y):
    """(x0 y0 + x1 y1) + x2 y2, as the scalar x0 * y0 + x1 * y1 + x2 * y2."""
    return b.fadd(b.fadd(b.fmul(x[0], y[0]), b.fmul(x[1], y[1])), b.fmul(x[2], y[2]))


def _cross(b, x, y):
    """x X y, each component as the scalar x1 * y2 - x2 * y1 (and its cyclic shifts)."""
    return [b.fsub(b.fmul(x[(k + 1) % 3], y[(k + 2) % 3]), b.fmul(x[(k + 2) % 3], y[(k + 1) % 3]))
            for k in range(3)]  # fmt: skip


def _add_rows(b, data, base, values, sign):
    """Rows base..base + 2 of a (n, 4) array += values (sign 1) or -= them (sign -1)."""
    for k in range(3):
        off = _row(b, base, k)
        old = _load(b, data, off)
        _store(b, b.fadd(old, values[k]) if sign > 0 else b.fsub(old, values[k]), data, off)


def _cable_lanes(b, spring, viscous):
    """:func:`cable_damping`'s D lane by lane: cap 1 where viscous < 0, else 2; f = cap spring,
    r2 = f^2 + viscous^2; 0 where r2 <= 0, else viscous f / sqrt(r2) (as viscous f (1 / sqrt))."""
    cap = b.select(b.fcmp_ordered("<", viscous, _const(0.0)), _const(1.0), _const(2.0))
    f = b.fmul(cap, spring)
    r2 = b.fadd(b.fmul(f, f), b.fmul(viscous, viscous))
    inv = b.fdiv(_const(1.0), _sqrt(b, r2))
    return b.select(
        b.fcmp_ordered("<=", r2, _const(0.0)), _const(0.0), b.fmul(b.fmul(viscous, f), inv)
    )


def _contiguous(*arrays):
    """The lanes' intrinsics address rows by flat offsets: their arrays must be C-contiguous
    float64 (a typing error otherwise, not wrong numbers)."""
    for a in arrays:
        if not (isinstance(a, types.Array) and a.layout == "C" and a.dtype == types.float64):
            raise TypingError(f"a C-contiguous float64 array is needed, got {a}")


def _member_geometry(b, y, i3, j3, n3):
    """A member's end-to-end vector d, its rate e and its length on the lanes (rows of ``y``),
    and the velocity rows of its ends."""
    vi3, vj3 = b.add(n3, i3), b.add(n3, j3)
    d = [b.fsub(_load(b, y, _row(b, j3, k)), _load(b, y, _row(b, i3, k))) for k in range(3)]
    e = [b.fsub(_load(b, y, _row(b, vj3, k)), _load(b, y, _row(b, vi3, k))) for k in range(3)]
    return d, e, _sqrt(b, _dot3(b, d, d)), vi3, vj3


def _member_forces(b, f, d, e, length, elastic, c_m, cable, vi3, vj3):
    """:func:`_member_scale` on the lanes (the cable law's damping where ``cable`` > 0) and the
    member's end forces added to the rows of ``f``."""
    damping = b.fmul(c_m, b.fdiv(_dot3(b, e, d), length))
    slot = cgutils.alloca_once_value(b, damping)
    with b.if_then(b.fcmp_ordered(">", cable, ir.Constant(ir.DoubleType(), 0.0))):
        b.store(_cable_lanes(b, elastic, damping), slot)
    damping = b.load(slot)
    s = b.fdiv(b.fsub(_const(-0.0), b.fadd(elastic, damping)), length)
    sd = [b.fmul(s, d[k]) for k in range(3)]
    _add_rows(b, f, vj3, sd, 1)
    _add_rows(b, f, vi3, sd, -1)


@intrinsic
def _member_lanes(typingctx, ys, fs, i3, j3, n3, rest_len, stiff, damp, floor, cable):
    """A member without a string law on the three stages: the forces of :func:`rhs_packed`'s
    member loop (:func:`_member_scale`, and :func:`cable_damping` where ``cable`` > 0, its two
    branches per stage as selects) added to ``fs``."""
    _contiguous(ys, fs)
    sig = types.void(ys, fs, types.int64, types.int64, types.int64, *([types.float64] * 5))

    def codegen(context, b, sig, args):
        y, f = (_data(context, b, sig.args[q], args[q]) for q in range(2))
        rest, k_m, c_m, fl = (_splat(b, a) for a in args[5:9])
        d, e, length, vi3, vj3 = _member_geometry(b, y, *args[2:5])
        stretch = b.fsub(length, rest)
        elastic = b.fmul(k_m, b.select(b.fcmp_ordered(">", fl, stretch), fl, stretch))
        _member_forces(b, f, d, e, length, elastic, c_m, args[9], vi3, vj3)
        return context.get_dummy_value()

    return sig, codegen


def _backbone_lanes(context, b, curve_ty, curve, eps):
    """:func:`_backbone`'s sigma lane by lane: each lane's segment k by the scalar search (k
    grows while k < K - 2 and the next strain is <= eps), then s_k + slope (eps - e_k)."""
    i64 = ir.IntType(64)
    arr = context.make_array(curve_ty)(context, b, curve)
    data, n_pts = arr.data, cgutils.unpack_tuple(b, arr.shape)[1]
    v4i = ir.VectorType(i64, LANES)
    k_slot = cgutils.alloca_once_value(b, ir.Constant(v4i, [0] * LANES))
    all_on = ir.Constant(ir.VectorType(ir.IntType(1), LANES), [1] * LANES)
    on_slot = cgutils.alloca_once_value(b, all_on)
    with cgutils.for_range(b, b.sub(n_pts, ir.Constant(i64, 2))) as loop:
        nxt = _splat(b, b.load(b.gep(data, [b.add(loop.index, ir.Constant(i64, 1))])))
        on = b.and_(b.load(on_slot), b.fcmp_ordered("<=", nxt, eps))
        b.store(on, on_slot)
        b.store(b.add(b.load(k_slot), b.zext(on, v4i)), k_slot)
    ks = b.load(k_slot)
    pts = [ir.Constant(_V4, ir.Undefined) for _ in range(4)]  # e_k, e_k+1, s_k, s_k+1
    for q in range(LANES):
        lane = ir.Constant(ir.IntType(32), q)
        k = b.extract_element(ks, lane)
        for w, off in enumerate((k, b.add(k, ir.Constant(i64, 1)))):
            pts[w] = b.insert_element(pts[w], b.load(b.gep(data, [off])), lane)
            stress = b.load(b.gep(data, [b.add(off, n_pts)]))  # row 1: the stresses
            pts[2 + w] = b.insert_element(pts[2 + w], stress, lane)
    e0, e1, s0, s1 = pts
    slope = b.fdiv(b.fsub(s1, s0), b.fsub(e1, e0))
    return b.fadd(s0, b.fmul(slope, b.fsub(eps, e0)))


@intrinsic
def _law_member_lanes(
    typingctx, ys, fs, i3, j3, n3, rest_len, area, damp, cable, curve, law_scalars
):
    """A member on a string law on the three stages: :func:`_law_stress` lane by lane (its
    branches as selects), times the area, then as :func:`_member_lanes`. ``law_scalars``: the
    member's (broken 1/0, break strain, linear_set 1/0, eps_max, eps_set, the unloading line's
    slope), the parts of :func:`_law_stress` that are one number for all three stages."""
    _contiguous(ys, fs, curve)
    sig = types.void(ys, fs, *([types.int64] * 3), *([types.float64] * 4), curve, law_scalars)

    def codegen(context, b, sig, args):
        y, f = (_data(context, b, sig.args[q], args[q]) for q in range(2))
        rest, area, c_m = _splat(b, args[5]), _splat(b, args[6]), _splat(b, args[7])
        broken, brk, lin, eps_max, eps_set, slope_u = (
            _splat(b, b.extract_value(args[10], q)) for q in range(6)
        )
        d, e, length, vi3, vj3 = _member_geometry(b, y, *args[2:5])
        eps = b.fdiv(b.fsub(length, rest), rest)
        zero = _const(0.0)
        loading = _backbone_lanes(context, b, sig.args[9], args[9], eps)
        unloading = b.select(
            b.or_(b.fcmp_ordered("<=", eps, eps_set), b.fcmp_ordered("<=", eps_max, eps_set)),
            zero,
            b.fmul(slope_u, b.fsub(eps, eps_set)),
        )
        back = b.and_(b.fcmp_ordered(">", lin, zero), b.fcmp_ordered("<", eps, eps_max))
        sigma = b.select(back, unloading, loading)
        none = b.or_(
            b.fcmp_ordered(">", broken, zero),
            b.or_(b.fcmp_ordered("<=", eps, zero), b.fcmp_ordered(">=", eps, brk)),
        )
        elastic = b.fmul(area, b.select(none, zero, sigma))
        _member_forces(b, f, d, e, length, elastic, c_m, args[8], vi3, vj3)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _joint_lanes(typingctx, ys, fs, b3, m3, e3, n3, rest, alpha, beta, xi, c):
    """A bending joint on the three stages: :func:`_joint_force` (:func:`_joint_shape`, then
    :func:`_joint_rate_force`) and its forces on the end nodes and the middle node added to
    ``fs`` as :func:`rhs_packed`'s joint loop adds them."""
    _contiguous(ys, fs)
    sig = types.void(ys, fs, *([types.int64] * 4), *([types.float64] * 5))

    def codegen(context, b, sig, args):
        y, f = (_data(context, b, sig.args[q], args[q]) for q in range(2))
        b3, m3, e3, n3 = args[2:6]
        rest, alpha, beta, xi, c = (_splat(b, a) for a in args[6:11])
        vb3, vm3, ve3 = b.add(n3, b3), b.add(n3, m3), b.add(n3, e3)

        def piece(end, mid):
            return [b.fsub(_load(b, y, _row(b, end, k)), _load(b, y, _row(b, mid, k)))
                    for k in range(3)]  # fmt: skip

        u, w, du, dw = piece(b3, m3), piece(e3, m3), piece(vb3, vm3), piece(ve3, vm3)
        one = _const(1.0)
        cx = _cross(b, u, w)
        inv_u = b.fdiv(one, _dot3(b, u, u))
        inv_w = b.fdiv(one, _dot3(b, w, w))
        uw = _dot3(b, u, w)
        sin_lulw = _sqrt(b, _dot3(b, cx, cx))
        dbl = ir.DoubleType()
        atan2 = cgutils.insert_pure_function(b.module, ir.FunctionType(dbl, (dbl, dbl)), "atan2")
        phi = ir.Constant(_V4, ir.Undefined)
        for q in range(3):
            idx = ir.Constant(ir.IntType(32), q)
            val = b.call(atan2, [b.extract_element(sin_lulw, idx), b.extract_element(uw, idx)])
            phi = b.insert_element(phi, val, idx)
            if q == 2:  # the fourth lane repeats the third
                phi = b.insert_element(phi, val, ir.Constant(ir.IntType(32), 3))
        den = b.fadd(sin_lulw, _const(1e-300))
        dev = b.fsub(_const(math.pi), phi)
        theta2 = b.fmul(alpha, b.fmul(dev, dev))
        c_axis = b.fdiv(b.fmul(c, theta2), b.fadd(theta2, beta))
        nrm = [b.fdiv(cx[k], den) for k in range(3)]
        bend = b.fmul(xi, b.fsub(phi, rest))
        cr = b.fsub(c, c_axis)
        wd, ud = _cross(b, w, dw), _cross(b, u, du)
        r = [b.fsub(b.fmul(wd[k], inv_w), b.fmul(ud[k], inv_u)) for k in range(3)]
        along = _dot3(b, r, nrm)
        s = b.fadd(bend, b.fmul(c_axis, along))
        mom = [b.fadd(b.fmul(s, nrm[k]), b.fmul(cr, r[k])) for k in range(3)]
        fb = [b.fmul(v, inv_u) for v in _cross(b, mom, u)]  # f_b = M x u / |u|^2
        fe = [b.fmul(v, inv_w) for v in _cross(b, w, mom)]  # f_e = w x M / |w|^2
        _add_rows(b, f, vb3, fb, 1)
        _add_rows(b, f, ve3, fe, 1)
        _add_rows(b, f, vm3, [b.fadd(fb[k], fe[k]) for k in range(3)], -1)
        return context.get_dummy_value()

    return sig, codegen


# ------------------------------------------------------------------------------------------------
# The Radau loop: SciPy's step (``Radau._step_impl``) as named stages
#
# Numba counts a reference for every array a compiled function binds (an argument, each array of
# a tuple), 12 % of the loop's time (docs/node_model.md, "The loop as named stages"): so the stages
# of one step attempt are two (:func:`_newton`, :func:`_error_estimate`), each handed the arrays it
# reads, and they solve with :func:`_solve` or :func:`_block_solve` directly, not through
# :func:`_newton_solve`, whose block-elimination tuples the dense path would count for nothing.

CONTINUE = -1
"""A stage's code for "go on" (the exit codes above stop the loop)."""

_Newton = namedtuple("_Newton", "z z0 wt dw fst ystage f_real f_cplx dw_real dw_cplx scale ystages")
"""Work arrays of the Newton iteration: the collocation stages Z (3, n) and their first guess Z0,
the transformed W = TI Z and its update, the stage right-hand sides, a state, the real and
complex Newton systems and solutions, the error scale atol + |y| rtol and the stage states and
forces on four lanes (:func:`stage_scratch`)."""

_Estimate = namedtuple("_Estimate", "ze err err_in y_new f_new")
"""Work arrays of the error estimate and the new state with its right-hand side."""

_Matrix = namedtuple("_Matrix", "kk cc lu_r lu_c piv_r piv_c st fac_r fac_c")
"""The Jacobian's blocks K, C and the factors of the real and complex iteration matrices: dense
LAPACK LU (``lu_*``, ``piv_*``; size 0 on the block path) or block elimination (``st``,
``fac_*``)."""

_Settings = namedtuple("_Settings", "atol rtol newton_tol max_rhs ti_real ti_cplx")
"""The run's tolerances, Newton tolerance, work limit and SciPy's TI rows (the real one, and the
complex pair)."""


@njit(cache=True)
def _predict_factor(h_abs, h_abs_old, error_norm, error_norm_old):
    """SciPy's ``predict_factor`` (h_abs_old, error_norm_old < 0 stand for None)."""
    if error_norm_old < 0 or h_abs_old < 0 or error_norm == 0:
        multiplier = 1.0
    else:
        multiplier = h_abs / h_abs_old * (error_norm_old / error_norm) ** 0.25
    if error_norm == 0:
        return math.inf
    return min(1.0, multiplier) * error_norm**-0.25


@njit(cache=True)
def _events(y, w_ev, normal, speed, g):
    """The two terminal events of ``solver.simulate``: rebound, separation."""
    n3 = y.shape[0] // 2
    vn = 0.0
    for i in range(n3):
        vn += y[n3 + i] * w_ev[i]
    g[0] = vn - speed
    if vn <= 0.0:
        g[1] = 1.0
    else:
        lo = math.inf
        for a in range(n3 // 3):
            xn = y[3 * a] * normal[0] + y[3 * a + 1] * normal[1] + y[3 * a + 2] * normal[2]
            lo = min(lo, xn)
        g[1] = -lo


@njit(cache=True, inline="always")
def _crossed(rebound, separation, rebound_new, separation_new):
    """A terminal event changed sign over the step: rebound rises through zero, separation falls
    through it (solve_ivp's rule)."""
    return (rebound <= 0 and rebound_new >= 0) or (separation >= 0 and separation_new <= 0)


@njit(cache=True)
def _stopped(code, ts, ys, qs, counters, work, count, t):
    """What :func:`radau_loop` returns when it stops: the status code, the accepted steps so far
    (times, states, dense-output coefficients of the steps between them), the work counters and
    the time it stopped at."""
    return code, ts[:count], ys[:count], qs[: count - 1], counters, work[:count], t


@njit(cache=True, inline="always")
def _records(y0, cap):
    """Step records (times, states, dense-output matrices, counters) for ``cap`` steps, holding the
    start."""
    n = y0.shape[0]
    ts = np.empty(cap)
    ys = np.empty((cap, n))
    qs = np.empty((cap, n, 3))
    work = np.zeros((cap, 3), np.int64)  # counters after each step
    ts[0] = 0.0
    ys[0] = y0
    return ts, ys, qs, work


@njit(cache=True, inline="always")
def _record_step(ts, ys, qs, work, count, t, y, q, counters):
    """Append accepted step ``count`` (doubling the records when full); returns the records."""
    cap = ts.shape[0]
    if count == cap:
        cap *= 2
        ts2 = np.empty(cap)
        ys2 = np.empty((cap, y.shape[0]))
        qs2 = np.empty((cap, y.shape[0], 3))
        work2 = np.zeros((cap, 3), np.int64)
        work2[:count] = work[:count]
        work = work2
        ts2[:count] = ts[:count]
        ys2[:count] = ys[:count]
        qs2[: count - 1] = qs[: count - 1]
        ts, ys, qs = ts2, ys2, qs2
    ts[count] = t
    ys[count] = y
    qs[count - 1] = q
    work[count] = counters
    return ts, ys, qs, work


@njit(cache=True, inline="always")
def _work_arrays(n):
    """The Newton iteration's and the error estimate's work arrays for n unknowns."""
    stages = _Newton(
        np.zeros((3, n)),
        np.zeros((3, n)),
        np.zeros((3, n)),
        np.zeros((3, n)),
        np.zeros((3, n)),
        np.empty(n),
        np.empty(n),
        np.empty(n, np.complex128),
        np.empty(n),
        np.empty(n, np.complex128),
        np.empty(n),
        np.empty((2, n, LANES)),  # :func:`stage_scratch`
    )
    return stages, _Estimate(np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n))


@njit(cache=True, inline="always")
def _iteration_matrix(half, st, fac_r, fac_c):
    """Storage of the Jacobian's blocks and of the factors (the dense LU's of size 0 where ``st``
    holds a structure for the block elimination)."""
    dense = 0 if st[0].shape[0] > 0 else half
    return _Matrix(
        np.zeros((half, half)),
        np.zeros((half, half)),
        np.empty((dense, dense)),
        np.empty((dense, dense), np.complex128),
        np.empty(dense, np.int32),
        np.empty(dense, np.int32),
        st,
        fac_r,
        fac_c,
    )


@njit(cache=True)
def _initial_step(p, y, f, scale, atol, rtol, t_bound, first_step, counters):
    """The first step: ``first_step`` if positive, else SciPy's ``select_initial_step`` (order
    3). Returns (code, h): NOT_FINITE with the probe step if its right-hand side is not finite."""
    if first_step > 0:
        return CONTINUE, first_step
    n = y.shape[0]
    for i in range(n):
        scale[i] = atol[i] + abs(y[i]) * rtol
    d0 = _norm(y, scale)
    d1 = _norm(f, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_bound)
    y1 = y + h0 * f
    f1 = np.empty(n)
    counters[0] += 1
    if not math.isfinite(rhs(p, y1, f1)):
        return NOT_FINITE, h0
    d2 = _norm(f1 - f, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.25
    return CONTINUE, min(100 * h0, h1, t_bound)


@njit(cache=True, inline="always")
def _predict_stages(z0, have_sol, t, h, t_old, q_old, y_old, y):
    """The Newton iteration's first guess of the stages: the last step's dense output extrapolated
    to the collocation points (SciPy's), zero before the first accepted step."""
    if not have_sol:
        z0[:, :] = 0.0
        return
    n = y.shape[0]
    hs = t - t_old
    for i in range(3):
        xx = (t + h * _C[i] - t_old) / hs
        p1, p2 = xx, xx * xx
        p3 = p2 * xx
        for k in range(n):
            z0[i, k] = q_old[k, 0] * p1 + q_old[k, 1] * p2 + q_old[k, 2] * p3
            z0[i, k] = z0[i, k] + y_old[k] - y[k]


@njit(cache=True, inline="always")
def _newton(p, y, t, h, lookahead, have_lu, current_jac, c, s, m, counters):
    """The stages of step h: SciPy's ``solve_collocation_system`` (the simplified Newton iteration
    in the transformed variables W = TI Z from the guess ``s.z0``, on the factorised iteration
    matrices), once more with a fresh Jacobian if it does not converge on an old one. The stages
    are left in ``s.z``.

    Returns (code, t_stop, converged, n_iter, rate, have_lu, current_jac): SINGULAR, NOT_FINITE
    (at the stage whose right-hand side is not finite) or TOO_MANY_EVALS stop the run."""
    z, z0, wt, dw, fst, ystage, f_real, f_cplx, dw_real, dw_cplx, scale, ystages = s
    kk, cc, lu_r, lu_c, piv_r, piv_c, st, fac_r, fac_c = m
    atol, rtol, newton_tol, max_rhs, ti_real, ti_cplx = c
    dense = lu_r.shape[0] > 0  # else block elimination (``_newton_solve``'s test, once here)
    n = y.shape[0]
    for i in range(n):
        scale[i] = atol[i] + abs(y[i]) * rtol
    m_real = _MU_REAL / h
    m_cplx = _MU_COMPLEX / h
    while True:
        if not have_lu:
            if dense:
                info = _factor_real(kk, cc, m_real, lu_r, piv_r)
                info2 = _factor_complex(kk, cc, m_cplx, lu_c, piv_c)
            else:
                info = _block_factor_real(kk, cc, m_real, st, fac_r)
                info2 = _block_factor_complex(kk, cc, m_cplx, st, fac_c)
            counters[2] += 2
            if info != 0 or info2 != 0:
                return SINGULAR, t, False, 0, -1.0, have_lu, current_jac
            have_lu = True
        for i in range(3):
            for k in range(n):
                wt[i, k] = _TI[i, 0] * z0[0, k] + _TI[i, 1] * z0[1, k] + _TI[i, 2] * z0[2, k]
        z[:, :] = z0
        last_norm = -1.0
        rate = -1.0
        n_iter = 0
        converged = False
        for it in range(_NEWTON_MAXITER):
            n_iter = it + 1
            counters[0] += 3
            if counters[0] > max_rhs:
                return TOO_MANY_EVALS, t, False, n_iter, rate, have_lu, current_jac
            totals = rhs_stages(p[28], y, z, ystages, fst)
            for i in range(3):
                if not math.isfinite(totals[i]):
                    return NOT_FINITE, t + h * _C[i], False, n_iter, rate, have_lu, current_jac
            for k in range(n):
                f_real[k] = (
                    fst[0, k] * ti_real[0] + fst[1, k] * ti_real[1] + fst[2, k] * ti_real[2]
                ) - m_real * wt[0, k]
                f_cplx[k] = (
                    fst[0, k] * ti_cplx[0] + fst[1, k] * ti_cplx[1] + fst[2, k] * ti_cplx[2]
                ) - m_cplx * (wt[1, k] + 1j * wt[2, k])
            if dense:
                _solve(kk, lu_r, piv_r, m_real, f_real, dw_real)
                _solve(kk, lu_c, piv_c, m_cplx, f_cplx, dw_cplx)
            else:
                _block_solve_pair(
                    kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx
                )
            # The update W += dW, Z = T W in the same pass as dW's norm, before the tests on the
            # norm: the norm's sum is a chain of dependent additions, and the update's
            # independent work runs in its shadow. Where a test below gives up (no
            # convergence), W and Z are not read again: the next try starts from Z0.
            acc = 0.0
            for k in range(n):
                d0 = dw_real[k]
                d1 = dw_cplx[k].real
                d2 = dw_cplx[k].imag
                sk = scale[k]
                r = d0 / sk
                acc += r * r
                r = d1 / sk
                acc += r * r
                r = d2 / sk
                acc += r * r
                w0 = wt[0, k] + d0
                w1 = wt[1, k] + d1
                w2 = wt[2, k] + d2
                wt[0, k], wt[1, k], wt[2, k] = w0, w1, w2
                for i in range(3):
                    z[i, k] = _T[i, 0] * w0 + _T[i, 1] * w1 + _T[i, 2] * w2
            dw_norm = math.sqrt(acc) / math.sqrt(3.0 * n)
            if last_norm >= 0:
                rate = dw_norm / last_norm
                if rate >= 1 or rate ** (_NEWTON_MAXITER - it) / (1 - rate) * dw_norm > newton_tol:
                    break
            if dw_norm == 0 or (rate >= 0 and rate / (1 - rate) * dw_norm < newton_tol):
                converged = True
                break
            last_norm = dw_norm
        if converged or current_jac:
            return CONTINUE, t, converged, n_iter, rate, have_lu, current_jac
        _jacobian(p, y, lookahead, kk, cc, st, fac_r, fac_c)
        counters[1] += 1
        current_jac = True
        have_lu = False


@njit(cache=True, inline="always")
def _error_estimate(y, f, h, atol, rtol, z, scale, e, kk, lu_r, piv_r, st, fac_r):
    """The new state ``e.y_new`` and SciPy's embedded error estimate of the step, filtered by the
    real iteration matrix; returns its norm (the scale is now atol + max(|y|, |y_new|) rtol)."""
    ze, err, err_in, y_new = e.ze, e.err, e.err_in, e.y_new
    n = y.shape[0]
    for k in range(n):
        y_new[k] = y[k] + z[2, k]
        ze[k] = (z[0, k] * _E[0] + z[1, k] * _E[1] + z[2, k] * _E[2]) / h
        err_in[k] = f[k] + ze[k]
    if lu_r.shape[0]:
        _solve(kk, lu_r, piv_r, _MU_REAL / h, err_in, err)
    else:
        _block_solve(kk, st, fac_r, _MU_REAL / h, err_in, err)
    acc = 0.0  # _norm(err, scale) with the scale set in the same pass
    for k in range(n):
        sk = atol[k] + max(abs(y[k]), abs(y_new[k])) * rtol
        scale[k] = sk
        r = err[k] / sk
        acc += r * r
    return math.sqrt(acc) / math.sqrt(n)


@njit(cache=True)
def _error_after_rejection(p, y, h, scale, ystage, e, m, counters, max_rhs):
    """SciPy's second error estimate after a rejected step: the error filtered once more through
    the right-hand side. Returns (code, error_norm): TOO_MANY_EVALS or NOT_FINITE stop the run."""
    ze, err, err_in = e.ze, e.err, e.err_in
    counters[0] += 1
    if counters[0] > max_rhs:
        return TOO_MANY_EVALS, 0.0
    n = y.shape[0]
    for k in range(n):
        ystage[k] = y[k] + err[k]
    if not math.isfinite(rhs(p, ystage, err_in)):
        return NOT_FINITE, 0.0
    for k in range(n):
        err_in[k] += ze[k]
    _newton_solve(m.kk, m.lu_r, m.piv_r, m.st, m.fac_r, _MU_REAL / h, err_in, err)
    return CONTINUE, _norm(err, scale)


@njit(cache=True)
def _clamp_step(h_abs, min_step, h_abs_old, error_norm_old):
    """SciPy's floor on the step: below 10 ulp of t the step is raised to it and the step-size
    history forgotten (h_abs_old, error_norm_old < 0 stand for None)."""
    if h_abs < min_step:
        return min_step, -1.0, -1.0
    return h_abs, h_abs_old, error_norm_old


@njit(cache=True)
def _next_factor(h_abs, h_abs_old, error_norm, error_norm_old, safety, recompute_jac):
    """SciPy's factor of the next step after an accepted one, and whether the LU factors stay: the
    predicted factor, capped; 1 with the factors kept when below 1.2 and the Jacobian is kept."""
    factor = _predict_factor(h_abs, h_abs_old, error_norm, error_norm_old)
    factor = min(_MAX_FACTOR, safety * factor)
    if not recompute_jac and factor < 1.2:
        return 1.0, True
    return factor, False


@njit(cache=True, inline="always")
def _advance(y_old, y, f, y_new, f_new, z, q):
    """Move the state on to the accepted step's and set its dense-output matrix Q = Z^T P into
    ``q`` (n, 3)."""
    y_old[:] = y
    y[:] = y_new
    f[:] = f_new
    for k in range(z.shape[1]):
        for c in range(3):
            q[k, c] = z[0, k] * _P[0, c] + z[1, k] * _P[1, c] + z[2, k] * _P[2, c]


@njit(cache=True)
def radau_loop(
    p, y0, t_bound, rtol, atol, first_step, max_rhs, w_ev, normal, speed, st, fac_r, fac_c
):
    """SciPy Radau (with ``solver._Radau``'s Schur reduction and contact look-ahead) from t = 0.

    Returns (code, ts (k+1,), ys (k+1, n), qs (k, n, 3), counters [nfev, njev, nlu], work
    (k+1, 3): the counters after each step, t_stop):
    the accepted steps and each step's dense-output matrix Q = Z^T P; ``code`` is one of the
    module's exit codes (EVENT: the last step's events changed sign, the root is left to the
    caller; t_stop: where an error happened).
    """
    n = y0.shape[0]
    counters = np.zeros(3, np.int64)  # nfev, njev, nlu
    ts, ys, qs, work = _records(y0, 256)
    y = y0.copy()
    f = np.empty(n)
    s, e = _work_arrays(n)
    update_history(p, y)  # a string law's history starts at the initial strain
    counters[0] += 1
    if not math.isfinite(rhs(p, y, f)):
        return _stopped(NOT_FINITE, ts, ys, qs, counters, work, 1, 0.0)
    code, h_abs = _initial_step(p, y, f, s.scale, atol, rtol, t_bound, first_step, counters)
    if code != CONTINUE:
        return _stopped(code, ts, ys, qs, counters, work, 1, h_abs)
    newton_tol = max(10 * _EPS / rtol, min(0.03, rtol**0.5))
    c = _Settings(atol, rtol, newton_tol, max_rhs, _TI[0], _TI[1] + 1j * _TI[2])
    m = _iteration_matrix(n // 2, st, fac_r, fac_c)
    z, z0, scale, ystage, y_new, f_new = s.z, s.z0, s.scale, s.ystage, e.y_new, e.f_new
    kk, cc, lu_r, piv_r = m.kk, m.cc, m.lu_r, m.piv_r
    _jacobian(p, y, 0.0, kk, cc, st, fac_r, fac_c)
    counters[1] += 1
    current_jac, have_lu, have_sol = True, False, False
    h_abs_old_s = error_norm_old_s = -1.0
    t, t_old, count = 0.0, 0.0, 1
    y_old = y0.copy()
    q_old = np.zeros((n, 3))
    g, g_new = np.empty(2), np.empty(2)
    _events(y, w_ev, normal, speed, g)
    while True:
        if t == t_bound:
            return _stopped(FINISHED, ts, ys, qs, counters, work, count, t)
        lookahead = h_abs  # solver._Radau's step hook: the step size about to be tried
        h_abs_start = h_abs  # SciPy's self.h_abs, before the clamp
        min_step = 10 * abs(np.nextafter(t, math.inf) - t)
        h_abs, h_abs_old, error_norm_old = _clamp_step(
            h_abs, min_step, h_abs_old_s, error_norm_old_s
        )
        rejected = False
        while True:  # attempts: halve h where Newton fails, shrink it where the error is large
            if h_abs < min_step:
                return _stopped(TOO_SMALL_STEP, ts, ys, qs, counters, work, count, t)
            t_new = t + h_abs
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            _predict_stages(z0, have_sol, t, h, t_old, q_old, y_old, y)
            code, t_stop, converged, n_iter, rate, have_lu, current_jac = _newton(
                p, y, t, h, lookahead, have_lu, current_jac, c, s, m, counters
            )
            if code != CONTINUE:
                return _stopped(code, ts, ys, qs, counters, work, count, t_stop)
            if not converged:
                h_abs *= 0.5
                have_lu = False
                continue
            error_norm = _error_estimate(
                y, f, h, atol, rtol, z, scale, e, kk, lu_r, piv_r, st, fac_r
            )
            if rejected and error_norm > 1:
                code, error_norm = _error_after_rejection(
                    p, y, h, scale, ystage, e, m, counters, max_rhs
                )
                if code != CONTINUE:
                    return _stopped(code, ts, ys, qs, counters, work, count, t)
            safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
            if not error_norm > 1:  # accepted (as SciPy: a NaN norm is not "> 1")
                break
            h_abs *= max(
                _MIN_FACTOR, safety * _predict_factor(h_abs, h_abs_old, error_norm, error_norm_old)
            )
            have_lu = False
            rejected = True
        recompute_jac = n_iter > 2 and rate > 1e-3
        factor, keep_lu = _next_factor(
            h_abs, h_abs_old, error_norm, error_norm_old, safety, recompute_jac
        )
        have_lu = have_lu and keep_lu
        counters[0] += 1
        if counters[0] > max_rhs:
            return _stopped(TOO_MANY_EVALS, ts, ys, qs, counters, work, count, t_new)
        if not math.isfinite(rhs(p, y_new, f_new)):
            return _stopped(NOT_FINITE, ts, ys, qs, counters, work, count, t_new)
        if recompute_jac:
            _jacobian(p, y_new, lookahead, kk, cc, st, fac_r, fac_c)
            counters[1] += 1
        current_jac = recompute_jac
        h_abs_old_s, error_norm_old_s = h_abs_start, error_norm
        h_abs = h_abs * factor
        t_old, t = t, t_new
        _advance(y_old, y, f, y_new, f_new, z, q_old)
        have_sol = True
        ts, ys, qs, work = _record_step(ts, ys, qs, work, count, t, y, q_old, counters)
        update_history(p, y)
        count += 1
        _events(y, w_ev, normal, speed, g_new)
        crossed = _crossed(g[0], g[1], g_new[0], g_new[1])
        g[:] = g_new
        if crossed:
            return _stopped(EVENT, ts, ys, qs, counters, work, count, t)


class RadauSolution:
    """The dense output of a compiled run: SciPy's ``OdeSolution`` of ``RadauDenseOutput``
    pieces (the same segment rule: ``searchsorted(ts, t, "left") - 1``, clipped; the same cubic
    y_old + Q [x, x^2, x^3], x = (t - t_old) / h per step), evaluated for all points in one
    vectorized call instead of one Python call per step.

    Args:
        ts: (k+1,) accepted step times (the last step's full end, before any event root).
        ys: (k+1, n) states there.
        qs: (k, n, 3) each step's Q = Z^T P.
    """

    def __init__(self, ts: np.ndarray, ys: np.ndarray, qs: np.ndarray):
        self.t_old, self.h = ts[:-1], np.diff(ts)
        self.y_old, self.q = ys[:-1], qs
        self.ts = np.array(ts)

    def ending_at(self, t_end: float) -> RadauSolution:
        """The same pieces with the segment table's last time at ``t_end`` (the event root, as
        ``solve_ivp`` records it; the last piece keeps its full step)."""
        out = object.__new__(RadauSolution)
        out.t_old, out.h, out.y_old, out.q = self.t_old, self.h, self.y_old, self.q
        out.ts = self.ts.copy()
        out.ts[-1] = t_end
        return out

    def __call__(self, t):
        t = np.asarray(t, float)
        tt = np.atleast_1d(t)
        seg = np.clip(np.searchsorted(self.ts, tt, side="left") - 1, 0, len(self.h) - 1)
        x = (tt - self.t_old[seg]) / self.h[seg]
        p = np.stack([x, x * x, x * x * x], axis=-1)  # (m, 3)
        y = np.einsum("mnk,mk->nm", self.q[seg], p) + self.y_old[seg].T
        return y[:, 0] if t.ndim == 0 else y


def _last_step(t_old: float, t: float, y_old: np.ndarray, q: np.ndarray):
    """The last step's dense output at a scalar time, as SciPy's ``RadauDenseOutput(t_old, t,
    y_old, q)`` evaluates it, the same operations (x = (t - t_old) / h; [x, x^2, x^3] as its
    ``cumprod``, (x x) x; ``np.dot(q, p)``; ``+= y_old``) without its ``asarray``, ``tile`` and
    ``cumprod`` calls: the event root's ``brentq`` evaluates it about 7 times a root."""
    h = t - t_old

    def at(tt):
        x = (tt - t_old) / h
        xx = x * x
        y = np.dot(q, np.array((x, xx, xx * x)))
        y += y_old
        return y

    return at


LOGGER = logging.getLogger("tensegrity_mj.kernels")
_NOTICE_GIVEN = False


def compile_notice() -> str | None:
    """A one-line warning before the first compile of the kernels on this install (about 20 s), so
    a first run does not look hung; None when Numba's on-disk cache already holds them, when this
    process has them, or when the cache cannot be inspected. Logged at WARNING, which Python shows
    on stderr unless the application configures logging (the CLI does not)."""
    global _NOTICE_GIVEN
    if _NOTICE_GIVEN or radau_loop.signatures:
        return None
    _NOTICE_GIVEN = True
    try:  # numba's cache index of the loop (a private attribute: no notice if it moves)
        cached = Path(radau_loop._cache._cache_file._index_path).exists()
    except Exception:
        return None
    if cached:
        return None
    message = (
        "compiling the node model's kernels (once per install, about 20 s; later runs load them "
        "from Numba's cache)"
    )
    LOGGER.warning(message)
    return message


def _load_kernels(args: tuple, st: tuple) -> float:
    """Compile :func:`radau_loop` in this process (or load it from Numba's cache) with a run that
    stops after its first right-hand-side evaluation; returns the seconds it took (0 when this
    process has it already). The solve is timed after it, so a first run's ``solve_time_s`` is
    the simulation alone and ``compile_time_s`` says what the compile cost."""
    global _LOADED
    if _LOADED:  # a flag: the dispatcher's ``signatures`` costs 0.08 ms a call (type hashing)
        return 0.0
    if radau_loop.signatures:
        _LOADED = True
        return 0.0
    t0 = time.perf_counter()
    stop_at_once = args[:6] + (1,) + args[7:11]
    radau_loop(*stop_at_once, *factor_storage(st))
    _LOADED = True
    return time.perf_counter() - t0


_LOADED = False
"""Whether this process has :func:`radau_loop` compiled or loaded (set by :func:`_load_kernels`)."""


def solve(
    net: Network,
    obstacles: tuple,
    gravity: bool,
    y0: np.ndarray,
    t_bound: float,
    rtol: float,
    atol: np.ndarray,
    first_step: float | None,
    max_rhs_evals: int,
    events: tuple,
    event_args: tuple,
) -> SimpleNamespace:
    """Run :func:`radau_loop` and finish as ``solve_ivp(..., dense_output=True, events=...)``:
    the terminal event's root by ``brentq`` on the last step's dense output (:func:`_last_step`,
    SciPy's ``RadauDenseOutput`` operations), the solution's dense output a :class:`RadauSolution`;
    the parameters from :func:`solve_params`' cache. Returns an object with solve_ivp's fields
    (t, y, sol, status, message, t_events, nfev, njev, nlu)."""
    if first_step is not None and not (0 < first_step <= t_bound):
        raise ValueError("`first_step` must be positive and within the integration interval.")
    w_ev, normal, speed = event_args
    compile_notice()
    st = elimination_structure(net)
    args = (
        solve_params(net, obstacles, gravity),
        np.ascontiguousarray(y0, float),
        float(t_bound),
        float(rtol),
        np.ascontiguousarray(atol, float),
        -1.0 if first_step is None else float(first_step),
        int(max_rhs_evals),
        np.ascontiguousarray(w_ev, float),
        np.asarray(normal, float),
        float(speed),
        st,
    )
    compile_time_s = _load_kernels(args, st)
    code, ts, ys, qs, counters, work, t_stop = radau_loop(*args, *factor_storage(st))
    if code == NOT_FINITE:
        raise FloatingPointError(f"node model accelerations are not finite at t = {t_stop:.6g} s")
    if code == TOO_MANY_EVALS:
        raise FloatingPointError(
            f"more than {max_rhs_evals} right-hand-side evaluations by t = {t_stop:.4g} s "
            "(the problem is far stiffer than a collision of this design should be)"
        )
    # The event root replaces the last row of the loop's records in place: the dense output's
    # views of them (t_old, y_old) end a row before, and it holds its own copy of ts and h.
    dense = RadauSolution(ts, ys, qs) if len(qs) else None
    t_events = [[] for _ in events]
    status, message = 0, "The solver successfully reached the end of the integration interval."
    if code in (TOO_SMALL_STEP, SINGULAR):
        status = -1
        message = (
            "Required step size is less than spacing between numbers."
            if code == TOO_SMALL_STEP
            else "singular Newton iteration matrix"
        )
    elif code == EVENT:
        sol = _last_step(ts[-2], ts[-1], ys[-2], qs[-1])
        t_old, t = ts[-2], ts[-1]
        ends = [(ev(t_old, ys[-2]), ev(t, ys[-1])) for ev in events]
        active = [
            e
            for e, ev in enumerate(events)
            if (ev.direction > 0 and ends[e][0] <= 0 <= ends[e][1])
            or (ev.direction < 0 and ends[e][0] >= 0 >= ends[e][1])
        ]
        if not active:  # the compiled sum saw a sign change that numpy's rounding does not
            active = [e for e, (a, b) in enumerate(ends) if a * b <= 0] or [0]
        roots = [
            brentq(lambda tt, ev=events[e]: ev(tt, sol(tt)), t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)
            for e in active
        ]
        first = int(np.argsort(roots)[0])
        t_events[active[first]].append(roots[first])
        status, message = 1, "A termination event occurred."
        ts[-1] = roots[first]
        ys[-1] = sol(roots[first])
        if dense is not None:  # the segment table ends at the root (RadauSolution.ending_at)
            dense.ts[-1] = ts[-1]
    return SimpleNamespace(
        t=ts,
        y=ys.T,
        sol=dense,
        status=status,
        message=message,
        t_events=[np.asarray(te) for te in t_events],
        nfev=int(counters[0]),
        njev=int(counters[1]),
        nlu=int(counters[2]),
        work=work,
        # reported where rods are beams, as before the sparse LU served every network, so a
        # paper layout's report keeps its fields
        block_elimination=bool(st[0].shape[0]) and net.rod_segments is not None,
        compile_time_s=compile_time_s,
    )
