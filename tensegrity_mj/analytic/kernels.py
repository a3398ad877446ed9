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
  matrix reduced to its Schur complement as ``solver._Radau`` does and LU factorisations by the
  same LAPACK ``getrf`` SciPy calls. It stops at the end time or at the first step over which a
  terminal event changes sign; the event root itself is found in Python with SciPy's ``brentq`` on
  SciPy's own dense-output objects (:func:`solve`), exactly as ``solve_ivp`` does.

The compiled path follows the numpy path's steps; the two round differently (summation order in
the scatter, the norms, the triangular solves), and Radau's step-size control amplifies a last-bit
difference into a drifting step sequence, so their peaks agree to between 1e-11 and a few 1e-3
relative, the spread the numpy path shows itself when its input moves by one ulp
(docs/node_model.md, "Compiled kernels").
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from numba import njit, types
from numba.np.linalg import _LAPACK
from scipy.integrate._ivp import radau as _scipy_radau
from scipy.optimize import brentq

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
    return (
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
    )


# ------------------------------------------------------------------------------------------------
# Forces


@njit(cache=True)
def joint_forces(u, w, du, dw, rest, alpha, beta, xi, c, fb, fe):
    """One joint of ``forces._joint_terms``: end-node forces f_b, f_e (written to fb, fe) from the
    pieces u = x_b - x_m, w = x_e - x_m and their rates (Eq. bendingMoment, bending_force_j)."""
    cx0 = u[1] * w[2] - u[2] * w[1]  # u x w
    cx1 = u[2] * w[0] - u[0] * w[2]
    cx2 = u[0] * w[1] - u[1] * w[0]
    wd0 = w[1] * dw[2] - w[2] * dw[1]  # w x dw
    wd1 = w[2] * dw[0] - w[0] * dw[2]
    wd2 = w[0] * dw[1] - w[1] * dw[0]
    ud0 = u[1] * du[2] - u[2] * du[1]  # u x du
    ud1 = u[2] * du[0] - u[0] * du[2]
    ud2 = u[0] * du[1] - u[1] * du[0]
    inv_u = 1.0 / (u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    inv_w = 1.0 / (w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    uw = u[0] * w[0] + u[1] * w[1] + u[2] * w[2]
    sin_lulw = math.sqrt(cx0 * cx0 + cx1 * cx1 + cx2 * cx2)
    phi = math.atan2(sin_lulw, uw)
    den = sin_lulw + 1e-300
    n0, n1, n2 = cx0 / den, cx1 / den, cx2 / den
    r0 = wd0 * inv_w - ud0 * inv_u
    r1 = wd1 * inv_w - ud1 * inv_u
    r2 = wd2 * inv_w - ud2 * inv_u
    dev = math.pi - phi
    theta2 = alpha * (dev * dev)
    c_axis = c * theta2 / (theta2 + beta)
    along = r0 * n0 + r1 * n1 + r2 * n2
    s = xi * (phi - rest) + c_axis * along
    cr = c - c_axis
    m0, m1, m2 = s * n0 + cr * r0, s * n1 + cr * r1, s * n2 + cr * r2
    fb[0] = (m1 * u[2] - m2 * u[1]) * inv_u  # M x u / |u|^2
    fb[1] = (m2 * u[0] - m0 * u[2]) * inv_u
    fb[2] = (m0 * u[1] - m1 * u[0]) * inv_u
    fe[0] = (w[1] * m2 - w[2] * m1) * inv_w  # w x M / |w|^2
    fe[1] = (w[2] * m0 - w[0] * m2) * inv_w
    fe[2] = (w[0] * m1 - w[1] * m0) * inv_w


@njit(cache=True)
def accelerations(p, x, v, out):
    """Node accelerations (N, 3) of Eq. ODE into ``out``; returns their sum (non-finite if any
    acceleration is NaN or inf)."""
    mi, mj, rest_len, stiff, damp, floor, jb, jm, je = p[:9]
    j_rest, j_alpha, j_beta, j_xi, j_c, inv_mass, g, ob_n, ob_off, ob_k = p[9:19]
    n = x.shape[0]
    out[:] = 0.0
    for m in range(mi.shape[0]):
        i, j = mi[m], mj[m]
        d0, d1, d2 = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
        e0, e1, e2 = v[j, 0] - v[i, 0], v[j, 1] - v[i, 1], v[j, 2] - v[i, 2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        elastic = stiff[m] * max(length - rest_len[m], floor[m])
        damping = damp[m] * ((e0 * d0 + e1 * d1 + e2 * d2) / length)
        s = -(elastic + damping) / length
        out[j, 0] += s * d0
        out[j, 1] += s * d1
        out[j, 2] += s * d2
        out[i, 0] -= s * d0
        out[i, 1] -= s * d1
        out[i, 2] -= s * d2
    scratch = np.empty((6, 3))  # one allocation: u, w, du, dw, f_b, f_e
    u, w, du, dw, fb, fe = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5]
    for q in range(jb.shape[0]):
        b, mid, e = jb[q], jm[q], je[q]
        for k in range(3):
            u[k] = x[b, k] - x[mid, k]
            w[k] = x[e, k] - x[mid, k]
            du[k] = v[b, k] - v[mid, k]
            dw[k] = v[e, k] - v[mid, k]
        joint_forces(u, w, du, dw, j_rest[q], j_alpha[q], j_beta[q], j_xi[q], j_c[q], fb, fe)
        for k in range(3):
            out[b, k] += fb[k]
            out[e, k] += fe[k]
            out[mid, k] -= fb[k] + fe[k]
    for o in range(ob_off.shape[0]):
        for a in range(n):
            depth = ob_off[o] - (x[a, 0] * ob_n[o, 0] + x[a, 1] * ob_n[o, 1] + x[a, 2] * ob_n[o, 2])
            if depth > 0.0:
                fk = depth * ob_k[o]
                for k in range(3):
                    out[a, k] += fk * ob_n[o, k]
    total = 0.0
    for a in range(n):
        for k in range(3):
            out[a, k] = out[a, k] * inv_mass[a] + g[k]
            total += out[a, k]
    return total


@njit(cache=True)
def rhs(p, y, dy):
    """dy/dt of the state y = [x (3N), v (3N)] into dy; returns the accelerations' sum."""
    n3 = y.shape[0] // 2
    n = n3 // 3
    dy[:n3] = y[n3:]
    return accelerations(p, y[:n3].reshape(n, 3), y[n3:].reshape(n, 3), dy[n3:].reshape(n, 3))


@njit(cache=True)
def _joint_piece_forces(x, v, p, q, h, var, axis, pieces, fb, fe):
    """Joint q's forces with its piece ``var`` (0 u, 1 w, 2 du, 3 dw) moved by h along ``axis``
    (``pieces``: (4, 3) scratch for u, w, du, dw)."""
    jb, jm, je = p[6], p[7], p[8]
    b, mid, e = jb[q], jm[q], je[q]
    u, w, du, dw = pieces[0], pieces[1], pieces[2], pieces[3]
    for k in range(3):
        u[k] = x[b, k] - x[mid, k]
        w[k] = x[e, k] - x[mid, k]
        du[k] = v[b, k] - v[mid, k]
        dw[k] = v[e, k] - v[mid, k]
    if var == 0:
        u[axis] += h
    elif var == 1:
        w[axis] += h
    elif var == 2:
        du[axis] += h
    elif var == 3:
        dw[axis] += h
    joint_forces(u, w, du, dw, p[9][q], p[10][q], p[11][q], p[12][q], p[13][q], fb, fe)


@njit(cache=True)
def jacobian_blocks(p, y, lookahead, kk, cc):
    """K / m and C / m (3N, 3N each) of the Jacobian [[0, I], [K, C] / m] into kk and cc.

    As ``NodeModel.jac``: members and obstacles analytic, a node counted in contact when it is or
    will be within ``lookahead`` seconds at its current speed; joints by forward differences of
    :func:`joint_forces` (steps 1e-7 of the largest |x| and |v|, as the numpy path).
    """
    mi, mj, rest_len, stiff, damp, floor, jb, jm, je = p[:9]
    inv_mass, ob_n, ob_off, ob_k = p[14], p[16], p[17], p[18]
    n3 = y.shape[0] // 2
    n = n3 // 3
    x = y[:n3].reshape(n, 3)
    v = y[n3:].reshape(n, 3)
    kk[:, :] = 0.0
    cc[:, :] = 0.0
    vec = np.empty((3, 3))  # d, dv, e
    d, dv, e = vec[0], vec[1], vec[2]
    blocks = np.empty((2, 3, 3))
    km, cm = blocks[0], blocks[1]
    for m in range(mi.shape[0]):
        i, j = mi[m], mj[m]
        for k in range(3):
            d[k] = x[j, k] - x[i, k]
            dv[k] = v[j, k] - v[i, k]
        length = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        for k in range(3):
            e[k] = d[k] / length
        stretch = length - rest_len[m]
        taut = floor[m] < 0.0 or stretch > 0.0  # rods always, strings when stretched
        ds = stiff[m] if taut else 0.0
        ldot = dv[0] * e[0] + dv[1] * e[1] + dv[2] * e[2]
        tension = ds * stretch + damp[m] * ldot
        for a in range(3):
            # d Ldot / d x_j = dv (I - e e^T) / L
            for b in range(3):
                proj = (1.0 if a == b else 0.0) - e[a] * e[b]
                dvp_b = (dv[b] - ldot * e[b]) / length
                km[a, b] = e[a] * (ds * e[b] + damp[m] * dvp_b) + tension / length * proj
                cm[a, b] = damp[m] * e[a] * e[b]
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
        work = np.empty((10, 3))  # one allocation: pieces, base and moved forces, differences
        pieces = work[:4]
        fb0, fe0, fb, fe, dfb, dfe = work[4], work[5], work[6], work[7], work[8], work[9]
        for q in range(nj):
            nodes = (jb[q], jm[q], je[q])
            _joint_piece_forces(x, v, p, q, 0.0, -1, 0, pieces, fb0, fe0)
            for var in range(4):
                h = h_x if var < 2 else h_v
                target = kk if var < 2 else cc
                in_node = nodes[0] if var % 2 == 0 else nodes[2]  # u: x_b, w: x_e (and rates)
                for axis in range(3):
                    _joint_piece_forces(x, v, p, q, h, var, axis, pieces, fb, fe)
                    for k in range(3):
                        dfb[k] = (fb[k] - fb0[k]) / h
                        dfe[k] = (fe[k] - fe0[k]) / h
                    # d/dx_b = d/du, d/dx_e = d/dw, d/dx_m = -(d/du + d/dw);
                    # f_m = -(f_b + f_e)
                    col_in = 3 * in_node + axis
                    col_m = 3 * nodes[1] + axis
                    for k in range(3):
                        for role in range(3):
                            if role == 0:
                                val = dfb[k]
                            elif role == 2:
                                val = dfe[k]
                            else:
                                val = -(dfb[k] + dfe[k])
                            row = 3 * nodes[role] + k
                            target[row, col_in] += val
                            target[row, col_m] -= val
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
    for r in range(n3):
        im = inv_mass[r // 3]
        for s in range(n3):
            kk[r, s] *= im
            cc[r, s] *= im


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
# The Radau loop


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


@njit(cache=True)
def _stopped(code, ts, ys, qs, counters, work, count, t):
    """What :func:`radau_loop` returns when it stops: the status code, the accepted steps so far
    (times, states, dense-output coefficients of the steps between them), the work counters and
    the time it stopped at."""
    return code, ts[:count], ys[:count], qs[: count - 1], counters, work[:count], t


@njit(cache=True)
def radau_loop(p, y0, t_bound, rtol, atol, first_step, max_rhs, w_ev, normal, speed):
    """SciPy Radau (with ``solver._Radau``'s Schur reduction and contact look-ahead) from t = 0.

    Returns (code, ts (k+1,), ys (k+1, n), qs (k, n, 3), counters [nfev, njev, nlu], work
    (k+1, 3): the counters after each step, t_stop):
    the accepted steps and each step's dense-output matrix Q = Z^T P; ``code`` is one of the
    module's exit codes (EVENT: the last step's events changed sign, the root is left to the
    caller; t_stop: where an error happened).
    """
    n = y0.shape[0]
    half = n // 2
    counters = np.zeros(3, np.int64)  # nfev, njev, nlu
    cap = 256
    ts = np.empty(cap)
    ys = np.empty((cap, n))
    qs = np.empty((cap, n, 3))
    work = np.zeros((cap, 3), np.int64)  # counters after each step
    ts[0] = 0.0
    ys[0] = y0
    count = 1
    t = 0.0
    y = y0.copy()
    f = np.empty(n)
    counters[0] += 1
    if not math.isfinite(rhs(p, y, f)):
        return NOT_FINITE, ts[:1], ys[:1], qs[:0], counters, work[:1], t
    scale = np.empty(n)
    for i in range(n):
        scale[i] = atol[i] + abs(y[i]) * rtol
    if first_step > 0:
        h_abs = first_step
    else:  # SciPy's select_initial_step (order 3)
        d0 = _norm(y, scale)
        d1 = _norm(f, scale)
        h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
        h0 = min(h0, t_bound)
        y1 = y + h0 * f
        f1 = np.empty(n)
        counters[0] += 1
        if not math.isfinite(rhs(p, y1, f1)):
            return NOT_FINITE, ts[:1], ys[:1], qs[:0], counters, work[:1], h0
        d2 = _norm(f1 - f, scale) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** 0.25
        h_abs = min(100 * h0, h1, t_bound)
    h_abs_old_s = -1.0
    error_norm_old_s = -1.0
    newton_tol = max(10 * _EPS / rtol, min(0.03, rtol**0.5))
    kk = np.empty((half, half))
    cc = np.empty((half, half))
    lookahead = 0.0
    jacobian_blocks(p, y, lookahead, kk, cc)
    counters[1] += 1
    current_jac = True
    have_lu = False
    lu_r = np.empty((half, half))
    lu_c = np.empty((half, half), np.complex128)
    piv_r = np.empty(half, np.int32)
    piv_c = np.empty(half, np.int32)
    have_sol = False
    t_old = 0.0
    y_old = y0.copy()
    q_old = np.zeros((n, 3))
    z = np.zeros((3, n))
    z0 = np.zeros((3, n))
    wt = np.zeros((3, n))
    dw = np.zeros((3, n))
    fst = np.zeros((3, n))
    ystage = np.empty(n)
    f_real = np.empty(n)
    f_cplx = np.empty(n, np.complex128)
    dw_real = np.empty(n)
    dw_cplx = np.empty(n, np.complex128)
    ze = np.empty(n)
    err = np.empty(n)
    err_in = np.empty(n)
    y_new = np.empty(n)
    f_new = np.empty(n)
    g = np.empty(2)
    g_new = np.empty(2)
    _events(y, w_ev, normal, speed, g)
    ti_real = _TI[0]
    ti_cplx = _TI[1] + 1j * _TI[2]
    while True:
        if t == t_bound:
            return _stopped(FINISHED, ts, ys, qs, counters, work, count, t)
        lookahead = h_abs  # solver._Radau's step hook: the step size about to be tried
        h_abs_start = h_abs  # SciPy's self.h_abs, before the clamp
        min_step = 10 * abs(np.nextafter(t, math.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
            h_abs_old = -1.0
            error_norm_old = -1.0
        else:
            h_abs_old = h_abs_old_s
            error_norm_old = error_norm_old_s
        rejected = False
        accepted = False
        n_iter = 0
        rate = -1.0
        error_norm = 0.0
        safety = 0.0
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                return _stopped(TOO_SMALL_STEP, ts, ys, qs, counters, work, count, t)
            h = h_abs
            t_new = t + h
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            if have_sol:
                hs = t - t_old
                for i in range(3):
                    xx = (t + h * _C[i] - t_old) / hs
                    p1, p2 = xx, xx * xx
                    p3 = p2 * xx
                    for k in range(n):
                        z0[i, k] = q_old[k, 0] * p1 + q_old[k, 1] * p2 + q_old[k, 2] * p3
                        z0[i, k] = z0[i, k] + y_old[k] - y[k]
            else:
                z0[:, :] = 0.0
            for i in range(n):
                scale[i] = atol[i] + abs(y[i]) * rtol
            converged = False
            while not converged:
                if not have_lu:
                    info = _factor_real(kk, cc, _MU_REAL / h, lu_r, piv_r)
                    info2 = _factor_complex(kk, cc, _MU_COMPLEX / h, lu_c, piv_c)
                    counters[2] += 2
                    if info != 0 or info2 != 0:
                        return _stopped(SINGULAR, ts, ys, qs, counters, work, count, t)
                    have_lu = True
                # SciPy's solve_collocation_system
                m_real = _MU_REAL / h
                m_cplx = _MU_COMPLEX / h
                for i in range(3):
                    for k in range(n):
                        wt[i, k] = (
                            _TI[i, 0] * z0[0, k] + _TI[i, 1] * z0[1, k] + _TI[i, 2] * z0[2, k]
                        )
                z[:, :] = z0
                last_norm = -1.0
                rate = -1.0
                converged = False
                for it in range(_NEWTON_MAXITER):
                    n_iter = it + 1
                    counters[0] += 3
                    if counters[0] > max_rhs:
                        return _stopped(TOO_MANY_EVALS, ts, ys, qs, counters, work, count, t)
                    for i in range(3):
                        for k in range(n):
                            ystage[k] = y[k] + z[i, k]
                        if not math.isfinite(rhs(p, ystage, fst[i])):
                            return _stopped(
                                NOT_FINITE, ts, ys, qs, counters, work, count, t + h * _C[i]
                            )
                    for k in range(n):
                        f_real[k] = (
                            fst[0, k] * ti_real[0] + fst[1, k] * ti_real[1] + fst[2, k] * ti_real[2]
                        ) - m_real * wt[0, k]
                        f_cplx[k] = (
                            fst[0, k] * ti_cplx[0] + fst[1, k] * ti_cplx[1] + fst[2, k] * ti_cplx[2]
                        ) - m_cplx * (wt[1, k] + 1j * wt[2, k])
                    _solve(kk, lu_r, piv_r, m_real, f_real, dw_real)
                    _solve(kk, lu_c, piv_c, m_cplx, f_cplx, dw_cplx)
                    acc = 0.0
                    for k in range(n):
                        dw[0, k] = dw_real[k]
                        dw[1, k] = dw_cplx[k].real
                        dw[2, k] = dw_cplx[k].imag
                        for i in range(3):
                            r = dw[i, k] / scale[k]
                            acc += r * r
                    dw_norm = math.sqrt(acc) / math.sqrt(3.0 * n)
                    if last_norm >= 0:
                        rate = dw_norm / last_norm
                        if rate >= 1 or rate ** (_NEWTON_MAXITER - it) / (1 - rate) * dw_norm > (
                            newton_tol
                        ):
                            break
                    for i in range(3):
                        for k in range(n):
                            wt[i, k] += dw[i, k]
                    for i in range(3):
                        for k in range(n):
                            z[i, k] = (
                                _T[i, 0] * wt[0, k] + _T[i, 1] * wt[1, k] + _T[i, 2] * wt[2, k]
                            )
                    if dw_norm == 0 or (rate >= 0 and rate / (1 - rate) * dw_norm < newton_tol):
                        converged = True
                        break
                    last_norm = dw_norm
                if not converged:
                    if current_jac:
                        break
                    jacobian_blocks(p, y, lookahead, kk, cc)
                    counters[1] += 1
                    current_jac = True
                    have_lu = False
            if not converged:
                h_abs *= 0.5
                have_lu = False
                continue
            for k in range(n):
                y_new[k] = y[k] + z[2, k]
                ze[k] = (z[0, k] * _E[0] + z[1, k] * _E[1] + z[2, k] * _E[2]) / h
                err_in[k] = f[k] + ze[k]
            _solve(kk, lu_r, piv_r, _MU_REAL / h, err_in, err)
            for k in range(n):
                scale[k] = atol[k] + max(abs(y[k]), abs(y_new[k])) * rtol
            error_norm = _norm(err, scale)
            safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
            if rejected and error_norm > 1:
                counters[0] += 1
                if counters[0] > max_rhs:
                    return _stopped(TOO_MANY_EVALS, ts, ys, qs, counters, work, count, t)
                for k in range(n):
                    ystage[k] = y[k] + err[k]
                if not math.isfinite(rhs(p, ystage, err_in)):
                    return _stopped(NOT_FINITE, ts, ys, qs, counters, work, count, t)
                for k in range(n):
                    err_in[k] += ze[k]
                _solve(kk, lu_r, piv_r, _MU_REAL / h, err_in, err)
                error_norm = _norm(err, scale)
            if error_norm > 1:
                factor = _predict_factor(h_abs, h_abs_old, error_norm, error_norm_old)
                h_abs *= max(_MIN_FACTOR, safety * factor)
                have_lu = False
                rejected = True
            else:
                accepted = True
        recompute_jac = n_iter > 2 and rate > 1e-3
        factor = _predict_factor(h_abs, h_abs_old, error_norm, error_norm_old)
        factor = min(_MAX_FACTOR, safety * factor)
        if not recompute_jac and factor < 1.2:
            factor = 1.0
        else:
            have_lu = False
        counters[0] += 1
        if counters[0] > max_rhs:
            return _stopped(TOO_MANY_EVALS, ts, ys, qs, counters, work, count, t_new)
        if not math.isfinite(rhs(p, y_new, f_new)):
            return _stopped(NOT_FINITE, ts, ys, qs, counters, work, count, t_new)
        if recompute_jac:
            jacobian_blocks(p, y_new, lookahead, kk, cc)
            counters[1] += 1
            current_jac = True
        else:
            current_jac = False
        h_abs_old_s = h_abs_start
        error_norm_old_s = error_norm
        h_abs = h_abs * factor
        y_old[:] = y
        t_old = t
        t = t_new
        y[:] = y_new
        f[:] = f_new
        for k in range(n):
            for c in range(3):
                q_old[k, c] = z[0, k] * _P[0, c] + z[1, k] * _P[1, c] + z[2, k] * _P[2, c]
        have_sol = True
        if count == cap:
            cap *= 2
            ts2 = np.empty(cap)
            ys2 = np.empty((cap, n))
            qs2 = np.empty((cap, n, 3))
            work2 = np.zeros((cap, 3), np.int64)
            work2[:count] = work[:count]
            work = work2
            ts2[:count] = ts[:count]
            ys2[:count] = ys[:count]
            qs2[: count - 1] = qs[: count - 1]
            ts, ys, qs = ts2, ys2, qs2
        ts[count] = t
        ys[count] = y
        qs[count - 1] = q_old
        work[count] = counters
        count += 1
        _events(y, w_ev, normal, speed, g_new)
        active = False
        for e in range(2):
            # rebound rises through zero, separation falls through it (solve_ivp's rule)
            if e == 0 and g[e] <= 0 and g_new[e] >= 0:
                active = True
            if e == 1 and g[e] >= 0 and g_new[e] <= 0:
                active = True
        g[:] = g_new
        if active:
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
    the terminal event's root by ``brentq`` on the last step's SciPy ``RadauDenseOutput``, the
    solution's dense output a :class:`RadauSolution`. Returns an object with solve_ivp's fields
    (t, y, sol, status, message, t_events, nfev, njev, nlu)."""
    if first_step is not None and not (0 < first_step <= t_bound):
        raise ValueError("`first_step` must be positive and within the integration interval.")
    w_ev, normal, speed = event_args
    compile_notice()
    code, ts, ys, qs, counters, work, t_stop = radau_loop(
        kernel_params(net, obstacles, gravity),
        np.ascontiguousarray(y0, float),
        float(t_bound),
        float(rtol),
        np.ascontiguousarray(atol, float),
        -1.0 if first_step is None else float(first_step),
        int(max_rhs_evals),
        np.ascontiguousarray(w_ev, float),
        np.asarray(normal, float),
        float(speed),
    )
    if code == NOT_FINITE:
        raise FloatingPointError(f"node model accelerations are not finite at t = {t_stop:.6g} s")
    if code == TOO_MANY_EVALS:
        raise FloatingPointError(
            f"more than {max_rhs_evals} right-hand-side evaluations by t = {t_stop:.4g} s "
            "(the problem is far stiffer than a collision of this design should be)"
        )
    dense = RadauSolution(ts, ys, qs) if len(qs) else None
    ts, ys = list(ts), list(ys)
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
        sol = _scipy_radau.RadauDenseOutput(ts[-2], ts[-1], ys[-2], qs[-1])
        t_old, t = ts[-2], ts[-1]
        y_prev, y_last = ys[-2], ys[-1]
        active = [
            e
            for e, ev in enumerate(events)
            if (ev.direction > 0 and ev(t_old, y_prev) <= 0 <= ev(t, y_last))
            or (ev.direction < 0 and ev(t_old, y_prev) >= 0 >= ev(t, y_last))
        ]
        if not active:  # the compiled sum saw a sign change that numpy's rounding does not
            active = [
                e for e, ev in enumerate(events) if ev(t_old, y_prev) * ev(t, y_last) <= 0
            ] or [0]
        roots = [
            brentq(lambda tt, ev=events[e]: ev(tt, sol(tt)), t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)
            for e in active
        ]
        order = np.argsort(roots)
        first = int(order[0])
        t_events[active[first]].append(roots[first])
        status, message = 1, "A termination event occurred."
        ts[-1] = roots[first]
        ys[-1] = sol(roots[first])
    t_arr = np.array(ts)
    return SimpleNamespace(
        t=t_arr,
        y=np.vstack(ys).T,
        sol=None if dense is None else dense.ending_at(t_arr[-1]),
        status=status,
        message=message,
        t_events=[np.asarray(te) for te in t_events],
        nfev=int(counters[0]),
        njev=int(counters[1]),
        nlu=int(counters[2]),
        work=work,
    )
