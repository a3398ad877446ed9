"""Member and joint forces of a node network (paper Sec. II-A), vectorized over members and time.

One implementation, used by the analytic node model's right-hand side, by the stress analysis of
any trajectory (analytic or MuJoCo) and by the tests' loop oracle. Positions and velocities have
shape (..., N, 3): a leading batch axis (time samples) is allowed everywhere.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from . import geometry, jitcache  # noqa: F401 (jitcache: the kernels' cache stamp)
from .network import Network
from .scenario import GRAVITY_MPS2, HalfSpace

BENDING_AXIS_BLEND_RAD = 1e-4
"""Deflection below which the bending-axis damping law blends into the relative-rotation law."""


@lru_cache(maxsize=128)
def gather_matrix(net: Network) -> np.ndarray:
    """(M + 2J, N) difference matrix: rows x_j - x_i per member, then x_b - x_m and x_e - x_m per
    joint. Its transpose scatters member and joint forces back onto the nodes."""
    nm, nj = net.n_members, len(net.joints)
    g = np.zeros((nm + 2 * nj, net.n_nodes))
    g[np.arange(nm), net.members[:, 1]] += 1.0
    g[np.arange(nm), net.members[:, 0]] -= 1.0
    if nj:
        rows = nm + np.arange(nj)
        g[rows, net.joints[:, 0]] += 1.0
        g[rows, net.joints[:, 1]] -= 1.0
        g[rows + nj, net.joints[:, 2]] += 1.0
        g[rows + nj, net.joints[:, 1]] -= 1.0
    return g


def gathered(net: Network, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 2, M + 2J, 3) member and joint-piece vectors of positions (index 0)
    and velocities (1): the rows of :func:`gather_matrix` applied to ``x`` and ``v``."""
    return _differences(net, np.stack([x, v], axis=-3))


def _differences(net: Network, y: np.ndarray, members: bool = True) -> np.ndarray:
    """``gather_matrix(net) @ y`` (rows of members, if ``members``, then of the joints' pieces)
    for node arrays y (..., N, 3), as indexed differences: the same numbers to the bit (a row has
    one +1 and one -1, so the product's sum is the one rounded difference), without a matrix
    product per time sample: 3x faster on a MuJoCo trajectory's thousands of samples, as fast on
    a few (``np.take``; ``y[..., idx, :]`` would be 6x slower than the product there)."""
    m = net.members
    parts = [np.take(y, m[:, 1], axis=-2) - np.take(y, m[:, 0], axis=-2)] if members else []
    if len(net.joints):
        j = net.joints
        mid = np.take(y, j[:, 1], axis=-2)
        parts += [np.take(y, j[:, 0], axis=-2) - mid, np.take(y, j[:, 2], axis=-2) - mid]
    return np.concatenate(parts, axis=-2)


# The kernels below work on the flattened gather D.reshape(..., 6R) (R = M + 2J rows) and pick
# their operands with precomputed flat indices: for arrays of a few dozen rows numpy's cost is
# per call, not per element, so one fancy index replaces a slice, a concatenate and a take.


def _member_terms(net: Network, d2: np.ndarray, law_state=None):
    """Members of a gather (..., 2, R, 3): (elastic, damping, length, d) with d (..., M, 3).

    ``law_state``: with a string law (``net.string_law``), the history (eps_max, broken) every
    string's force depends on (:func:`law_history`); None: from the samples themselves when the
    gather has a leading time axis, else a virgin line (on its loading curve)."""
    nm = net.n_members
    d = d2[..., 0, :nm, :]
    dd = d2[..., :, :nm, :] * d[..., None, :, :]
    prod = dd[..., 0] + dd[..., 1] + dd[..., 2]  # (..., 2, M): d.d, dv.d (add.reduce's order)
    length = np.sqrt(prod[..., 0, :])
    elastic = net.stiffness * np.maximum(length - net.rest_length, _slack_floor(net))
    if net.string_law is not None:
        elastic = _law_elastic(net, length, elastic, law_state)
    damping = net.damping * (prod[..., 1, :] / length)
    if net.string_damping_law == "cable":
        damping = np.where(net.is_string, cable_damping(elastic, damping)[0], damping)
    return elastic, damping, length, d


# ------------------------------------------------------------------------------------------------
# Tabulated string laws (``spec.StringLaw``): loading curve, unloading rule, break


def law_backbone(law, eps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, d sigma / d eps) of a law's loading curve at strains ``eps`` (any shape): piecewise
    linear through the tabulated points from (0, 0), the last slope past the end, 0 for eps <= 0
    (a slack line)."""
    e = np.asarray(law.strain, float)
    s = np.asarray(law.stress_Pa, float)
    k = np.clip(np.searchsorted(e, eps, side="right") - 1, 0, len(e) - 2)
    slope = (s[k + 1] - s[k]) / (e[k + 1] - e[k])
    taut = eps > 0.0
    return np.where(taut, s[k] + slope * (eps - e[k]), 0.0), np.where(taut, slope, 0.0)


def law_stress(law, eps, eps_max, broken) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, d sigma / d eps) of a law with history: the loading curve at or above the largest
    strain reached ``eps_max``; below it, with the "linear_set" rule, the straight line from
    (eps_max, sigma(eps_max)) to the permanent set (set_fraction eps_max, 0) and slack below the
    set ("elastic": the loading curve both ways); 0 at and past the break strain, and for good
    once ``broken``.

    The line through the curve's point makes the force continuous in eps at eps_max, so within
    one solver step (history frozen) the right-hand side is continuous except at the break
    strain, where the force drops to 0 at once: Radau's error control then shrinks the step onto
    the break, so the string breaks at its break strain, not at the end of whatever step crossed
    it, and ``broken`` (set between steps) keeps it broken if it shortens again."""
    sig, dsig = law_backbone(law, eps)
    if law.unloading == "linear_set":
        top = law_backbone(law, eps_max)[0]
        eps_set = law.set_fraction * eps_max
        span = eps_max - eps_set
        below = (eps < eps_max) & (span > 0.0)
        slope = np.divide(top, span, out=np.zeros_like(top * span), where=span > 0.0)
        line = eps > eps_set
        sig = np.where(below, np.where(line, slope * (eps - eps_set), 0.0), sig)
        dsig = np.where(below, np.where(line, slope, 0.0), dsig)
    gone = broken | (eps >= law.break_strain)
    return np.where(gone, 0.0, sig), np.where(gone, 0.0, dsig)


class LawTension:
    """:func:`law_stress`'s value (no derivative) for one law, as a few ``np.interp`` calls: what
    a per-step loop evaluates (MuJoCo's actuator forces), about 6x cheaper than the general
    function on a few dozen strings. The curve's last slope is kept by one extra knot far past
    any strain a line reaches."""

    FAR_STRAIN = 10.0

    def __init__(self, law):
        e = np.asarray(law.strain, float)
        s = np.asarray(law.stress_Pa, float)
        slope = (s[-1] - s[-2]) / (e[-1] - e[-2])
        self.e = np.r_[e, self.FAR_STRAIN]
        self.s = np.r_[s, s[-1] + slope * (self.FAR_STRAIN - e[-1])]
        self.set_fraction = law.set_fraction if law.unloading == "linear_set" else 0.0
        self.linear_set = law.unloading == "linear_set"
        self.break_strain = law.break_strain

    def __call__(self, eps, eps_max, broken) -> np.ndarray:
        sig = np.interp(eps, self.e, self.s)  # 0 at and below eps = 0 (the first knot)
        if self.linear_set:
            top = np.interp(eps_max, self.e, self.s)
            eps_set = self.set_fraction * eps_max
            span = np.maximum(eps_max - eps_set, 1e-300)
            line = top * np.maximum(eps - eps_set, 0.0) / span
            sig = np.where(eps < eps_max, line, sig)
        return np.where(broken | (eps >= self.break_strain), 0.0, sig)


def string_strain(net: Network, length: np.ndarray) -> np.ndarray:
    """Engineering strain (L - L0) / L0 of the strings (..., S) from member lengths (..., M)."""
    s = net.strings
    return (length[..., s] - net.rest_length[s]) / net.rest_length[s]


def law_history(net: Network, eps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(eps_max, broken) of the strings at every sample of a strain history (T, S), as both
    backends carry it: a run's history starts at the first sample's strain and takes in each
    sample's strain once the step ending there is done, so sample k sees the largest strain of
    samples 0..k-1 (of sample 0 at k = 0), and a string is broken from the sample after the one
    that reached the law's break strain."""
    running = np.maximum.accumulate(eps, axis=0)
    eps_max = np.concatenate([eps[:1], running[:-1]], axis=0)
    return eps_max, eps_max >= net.string_law.break_strain


@njit(cache=True)
def _backbone_value(e, s, eps):  # pragma: no cover - compiled
    """:func:`law_backbone`'s stress at one strain, its arithmetic in its order."""
    if not eps > 0.0:
        return 0.0
    k = np.searchsorted(e, eps, side="right") - 1
    k = min(max(k, 0), len(e) - 2)
    slope = (s[k + 1] - s[k]) / (e[k + 1] - e[k])
    return s[k] + slope * (eps - e[k])


@njit(cache=True)
def _law_kernel(
    eps, eps_max, broken, e, s, linear_set, set_fraction, break_strain
):  # pragma: no cover - compiled
    """:func:`law_stress`'s stress (no derivative) elementwise over flat arrays, to the bit: the
    loading curve, the linear-set unloading line below the largest strain, 0 once broken."""
    out = np.empty(eps.shape[0])
    for i in range(eps.shape[0]):
        x = eps[i]
        sig = _backbone_value(e, s, x)
        if linear_set:
            top = _backbone_value(e, s, eps_max[i])
            eps_set = set_fraction * eps_max[i]
            span = eps_max[i] - eps_set
            if x < eps_max[i] and span > 0.0:
                sig = (top / span) * (x - eps_set) if x > eps_set else 0.0
        out[i] = 0.0 if (broken[i] or x >= break_strain) else sig
    return out


def law_stress_value(law, eps, eps_max, broken) -> np.ndarray:
    """``law_stress(law, eps, eps_max, broken)[0]`` (any common shape) by a compiled loop, to the
    bit: what the member forces of a trajectory read (the solver's right-hand side keeps the
    numpy form, which also gives the derivative)."""
    eps = np.asarray(eps, float)
    shape = eps.shape
    out = _law_kernel(
        np.ascontiguousarray(eps.ravel()),
        np.ascontiguousarray(np.broadcast_to(np.asarray(eps_max, float), shape).ravel()),
        np.ascontiguousarray(np.broadcast_to(np.asarray(broken, bool), shape).ravel()),
        np.asarray(law.strain, float),
        np.asarray(law.stress_Pa, float),
        law.unloading == "linear_set",
        float(law.set_fraction),
        float(law.break_strain),
    )
    return out.reshape(shape)


def _law_elastic(net: Network, length, elastic, law_state):
    """``elastic`` with the strings' entries replaced by A sigma(eps, history)."""
    eps = string_strain(net, length)
    if law_state is None:
        if eps.ndim == 2:  # (T, S): a history along the samples
            law_state = law_history(net, eps)
        else:
            law_state = (eps, np.zeros(eps.shape, bool))
    sig = law_stress_value(net.string_law, eps, *law_state)
    out = np.array(elastic, float, copy=True)
    out[..., net.strings] = net.area[net.strings] * sig
    return out


def broken_strings(net: Network, t: np.ndarray, x: np.ndarray) -> list[dict]:
    """The strings a run broke, in order: name, the time of the sample where the string reached
    the law's break strain (it carries no force from the next sample on) and that strain
    (:func:`strings_broken` on the samples' member lengths)."""
    if net.string_law is None or len(t) == 0:
        return []
    return strings_broken(net, t, member_lengths(net, x))


def strings_broken(net: Network, t: np.ndarray, length: np.ndarray) -> list[dict]:
    """:func:`broken_strings` from the samples' member lengths (T, M), which a trajectory keeps
    (:func:`member_loads`), so the analysis does not compute them again."""
    if net.string_law is None or len(t) == 0:
        return []
    return strings_broken_at(net, t, string_strain(net, length))


def strings_broken_at(net: Network, t: np.ndarray, eps: np.ndarray) -> list[dict]:
    """:func:`strings_broken` from the strings' strains (T, S) (:func:`string_strain`), which
    :func:`member_loads_and_law` gives on the way."""
    if net.string_law is None or len(t) == 0:
        return []
    hit = eps >= net.string_law.break_strain
    out = []
    for col in np.flatnonzero(hit.any(axis=0)):
        k = int(np.argmax(hit[:, col]))
        m = int(net.strings[col])
        out.append(
            {"string": net.member_names[m], "t_s": float(t[k]), "strain": float(eps[k, col])}
        )
    return sorted(out, key=lambda r: r["t_s"])


def cable_damping(spring: np.ndarray, viscous: np.ndarray):
    """The "cable" string damping law (``spec.STRING_DAMPING_LAWS``) and its derivatives.

    D = c Ldot F / sqrt(F^2 + (c Ldot)^2) with F = k (L - L0) while the string shortens
    (c Ldot < 0) and 2 k (L - L0) while it lengthens: D is c Ldot for small rates and saturates at
    -F (the tension never goes below 0) and +2F; a slack string (F = 0) does not damp. This is
    MuJoCo's law (4.1.0 on) for a tendon whose spring dead band starts at length 0, so the node
    model can run what the MuJoCo model runs (docs/damping.md).

    Args:
        spring: the string's elastic tension k max(L - L0, 0) (..., M), N.
        viscous: the linear damper force c Ldot (..., M), N.

    Returns:
        (D, dD/dspring, dD/dviscous), each shaped like the inputs. At F = 0 the derivative by the
        spring force is sign(c Ldot) times the cap factor (its one-sided limit), 0 at rest.
    """
    cap = np.where(viscous < 0.0, 1.0, 2.0)
    f = cap * spring
    r2 = f * f + viscous * viscous
    pos = r2 > 0.0
    inv = np.divide(1.0, np.sqrt(r2), out=np.zeros_like(r2), where=pos)
    inv3 = inv * inv * inv
    d = viscous * f * inv
    return d, cap * viscous**3 * inv3, f**3 * inv3


@njit(cache=True, inline="always")
def _cable_damper(spring, viscous):  # pragma: no cover - compiled
    """One member's D of :func:`cable_damping` (no derivatives), numpy's arithmetic in its
    order: the analysis kernels' cable law."""
    f = (1.0 if viscous < 0.0 else 2.0) * spring
    r2 = f * f + viscous * viscous
    inv = 1.0 / math.sqrt(r2) if r2 > 0.0 else 0.0
    return viscous * f * inv


@njit(cache=True, inline="always")
def _member_at(x, v, t, i, j, stiffness, rest, floor, damping):  # pragma: no cover - compiled
    """One member's elastic force, damper force, length and end-to-end vector d at sample ``t``
    (:func:`_member_terms`' arithmetic in its order: d.d and dv.d summed x, y, z; the damper's
    rate dv.d / L), inlined into every kernel that needs it so that they all agree to the bit."""
    d0, d1, d2 = x[t, j, 0] - x[t, i, 0], x[t, j, 1] - x[t, i, 1], x[t, j, 2] - x[t, i, 2]
    w0, w1, w2 = v[t, j, 0] - v[t, i, 0], v[t, j, 1] - v[t, i, 1], v[t, j, 2] - v[t, i, 2]
    length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    elastic = stiffness * max(length - rest, floor)
    damper = damping * ((w0 * d0 + w1 * d1 + w2 * d2) / length)
    return elastic, damper, length, d0, d1, d2


@njit(cache=True)
def _member_kernel(x, v, ends, stiffness, rest, floor, damping):  # pragma: no cover - compiled
    """Linear elastic force, damper force, unit vector and length of every member at every sample
    (T, N, 3):
    :func:`_member_terms`'s arithmetic in its order (d.d and dv.d summed x, y, z; the damper's
    rate dv.d / L), one pass over the samples without temporaries."""
    n_t, n_m = x.shape[0], ends.shape[0]
    lengths = np.empty((n_t, n_m))
    elastic = np.empty((n_t, n_m))
    damper = np.empty((n_t, n_m))
    unit = np.empty((n_t, n_m, 3))
    for t in range(n_t):
        for m in range(n_m):
            elastic[t, m], damper[t, m], length, d0, d1, d2 = _member_at(
                x, v, t, ends[m, 0], ends[m, 1], stiffness[m], rest[m], floor[m], damping[m]
            )
            lengths[t, m] = length
            unit[t, m, 0], unit[t, m, 1], unit[t, m, 2] = d0 / length, d1 / length, d2 / length
    return elastic, damper, unit, lengths


def member_forces(
    net: Network, x: np.ndarray, v: np.ndarray, law_state=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elastic and damping axial forces of every member.

    Returns:
        (elastic, damping, e): ``elastic`` (..., M) N, tension positive: for strings
        T = K^s (L - L^s) when taut, else 0 (Eq. tensile force); for rods -C = K^r (L - L^r)
        (Eq. compression force). ``damping`` (..., M) N: D = c (v_j - v_i) . e (Eq. D_ij), acting
        for strings and rods, slack or not. ``e`` (..., M, 3) unit vectors from node i to node j.
        With a string law the strings' elastic force is A sigma(eps, history) instead
        (``law_state``: see :func:`_member_terms`).
    """
    x, v = np.asarray(x, float), np.asarray(v, float)
    lead = x.shape[:-2]
    flat = (-1, net.n_nodes, 3)
    elastic, damping, unit, length = _member_kernel(
        np.ascontiguousarray(x.reshape(flat)),
        np.ascontiguousarray(np.broadcast_to(v, x.shape).reshape(flat)),
        *_member_constants(net),
    )
    nm = net.n_members
    elastic, damping = elastic.reshape(lead + (nm,)), damping.reshape(lead + (nm,))
    elastic, damping = _string_laws(net, elastic, damping, length.reshape(lead + (nm,)), law_state)
    return elastic, damping, unit.reshape(lead + (nm, 3))


def _string_laws(net: Network, elastic, damping, length, law_state) -> tuple:
    """The linear kernels' (elastic, damping) forces with the design's string laws applied, in
    :func:`_member_terms`' order: the stress-strain law on the strings' elastic force (over
    ``law_state``'s history, or the samples' own when None), then the cable damping law."""
    if net.string_law is not None:
        elastic = _law_elastic(net, length, elastic, law_state)
    if net.string_damping_law == "cable":
        damping = np.where(net.is_string, cable_damping(elastic, damping)[0], damping)
    return elastic, damping


@njit(cache=True)
def _elastic_kernel(x, ends, stiffness, rest, floor):  # pragma: no cover - compiled
    """:func:`_member_kernel`'s elastic force alone, (T, K) for the members ``ends`` (K, 2)."""
    out = _length_kernel(x, ends)
    for t in range(out.shape[0]):
        for m in range(out.shape[1]):
            out[t, m] = stiffness[m] * max(out[t, m] - rest[m], floor[m])
    return out


@njit(cache=True)
def _length_kernel(x, ends):  # pragma: no cover - compiled
    """|x_j - x_i| (T, M) of the members ``ends`` (M, 2): ``geometry.norm3``'s order, the same
    bits."""
    n_t, n_m = x.shape[0], ends.shape[0]
    out = np.empty((n_t, n_m))
    for t in range(n_t):
        for m in range(n_m):
            i, j = ends[m, 0], ends[m, 1]
            d0, d1, d2 = x[t, j, 0] - x[t, i, 0], x[t, j, 1] - x[t, i, 1], x[t, j, 2] - x[t, i, 2]
            out[t, m] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return out


def member_lengths(net: Network, x: np.ndarray) -> np.ndarray:
    """``net.member_lengths(x)`` (..., M), to the bit, by a compiled loop: no (T, M, 3)
    differences (the energy check and the strain warning read every MuJoCo step's lengths)."""
    x = np.asarray(x, float)
    out = _length_kernel(np.ascontiguousarray(x.reshape(-1, net.n_nodes, 3)), net.members)
    return out.reshape(x.shape[:-2] + (net.n_members,))


def rod_forces(net: Network, x: np.ndarray) -> np.ndarray:
    """Elastic axial force (T, R) of the rod pieces (``net.rods`` order, tension positive) at node
    positions (T, N, 3): :func:`member_forces`' numbers for the rods, to the bit, without the
    strings, the dampers and the velocities."""
    return _elastic_kernel(
        np.ascontiguousarray(np.asarray(x, float).reshape(-1, net.n_nodes, 3)),
        *_rod_constants(net),
    )


@lru_cache(maxsize=128)
def _rod_constants(net: Network) -> tuple:
    """(ends, stiffness, rest length, slack floor) of the rod pieces, contiguous, as
    :func:`rod_forces`' kernel (and ``trajectory._rod_forces_kernel``) take them: once per
    design."""
    r = net.rods
    return (
        np.ascontiguousarray(net.members[r]),
        np.ascontiguousarray(np.broadcast_to(np.asarray(net.stiffness, float), net.n_members)[r]),
        np.ascontiguousarray(np.asarray(net.rest_length, float)[r]),
        np.ascontiguousarray(_slack_floor(net)[r]),
    )


@njit(cache=True)
def _angle_kernel(x, joints, rest):  # pragma: no cover - compiled
    """:func:`joint_angles` sample by sample (scalar arithmetic: equal to round-off)."""
    n_t, n_j = x.shape[0], joints.shape[0]
    out = np.empty((n_t, n_j))
    for t in range(n_t):
        for q in range(n_j):
            b, m, e = joints[q, 0], joints[q, 1], joints[q, 2]
            u0, u1, u2 = x[t, b, 0] - x[t, m, 0], x[t, b, 1] - x[t, m, 1], x[t, b, 2] - x[t, m, 2]
            w0, w1, w2 = x[t, e, 0] - x[t, m, 0], x[t, e, 1] - x[t, m, 1], x[t, e, 2] - x[t, m, 2]
            c0, c1, c2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
            sin_ = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            out[t, q] = math.atan2(sin_, u0 * w0 + u1 * w1 + u2 * w2) - rest[q]
    return out


@njit(cache=True, inline="always")
def _joint_moment_at(x, v, t, b, m, e, rest, alpha, beta, xi, c):  # pragma: no cover - compiled
    """One joint's moment vector at sample ``t`` (:func:`_joint_terms`' formulas in scalars: the
    same operations as on 3-vectors, no scratch arrays), inlined into every kernel that needs it
    so that they all do the same arithmetic in the same order (the trajectory's moment history
    reads its magnitude and angle, :func:`_joint_kernel` its end forces too). Returns the moment
    (mv0, mv1, mv2), the angle phi, the arms u and w from the middle node (6 scalars) and their
    inverse squared lengths."""
    u0, u1, u2 = x[t, b, 0] - x[t, m, 0], x[t, b, 1] - x[t, m, 1], x[t, b, 2] - x[t, m, 2]
    w0, w1, w2 = x[t, e, 0] - x[t, m, 0], x[t, e, 1] - x[t, m, 1], x[t, e, 2] - x[t, m, 2]
    du0, du1, du2 = v[t, b, 0] - v[t, m, 0], v[t, b, 1] - v[t, m, 1], v[t, b, 2] - v[t, m, 2]
    dw0, dw1, dw2 = v[t, e, 0] - v[t, m, 0], v[t, e, 1] - v[t, m, 1], v[t, e, 2] - v[t, m, 2]
    uu = u0 * u0 + u1 * u1 + u2 * u2
    ww = w0 * w0 + w1 * w1 + w2 * w2
    uw = u0 * w0 + u1 * w1 + u2 * w2
    inv_u, inv_w = 1.0 / uu, 1.0 / ww
    cr0, cr1, cr2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
    rel0 = (w1 * dw2 - w2 * dw1) * inv_w - (u1 * du2 - u2 * du1) * inv_u
    rel1 = (w2 * dw0 - w0 * dw2) * inv_w - (u2 * du0 - u0 * du2) * inv_u
    rel2 = (w0 * dw1 - w1 * dw0) * inv_w - (u0 * du1 - u1 * du0) * inv_u
    sin_lulw = math.sqrt(cr0 * cr0 + cr1 * cr1 + cr2 * cr2)
    phi = math.atan2(sin_lulw, uw)
    den = sin_lulw + 1e-300
    n0, n1, n2 = cr0 / den, cr1 / den, cr2 / den
    theta2 = alpha * (math.pi - phi) ** 2
    c_axis = c * theta2 / (theta2 + beta)
    along = rel0 * n0 + rel1 * n1 + rel2 * n2
    lead = xi * (phi - rest) + c_axis * along
    mv0 = lead * n0 + (c - c_axis) * rel0
    mv1 = lead * n1 + (c - c_axis) * rel1
    mv2 = lead * n2 + (c - c_axis) * rel2
    return mv0, mv1, mv2, phi, u0, u1, u2, w0, w1, w2, inv_u, inv_w


@njit(cache=True)
def _joint_kernel(x, v, joints, rest, alpha, beta, xi, c):  # pragma: no cover - compiled
    """:func:`_joint_terms` sample by sample and joint by joint (:func:`_joint_moment_at`: equal
    to round-off, not to the bit). Returns (moment (T, J), f_b, f_e (T, J, 3))."""
    n_t, n_j = x.shape[0], joints.shape[0]
    mag = np.empty((n_t, n_j))
    f_b = np.empty((n_t, n_j, 3))
    f_e = np.empty((n_t, n_j, 3))
    for t in range(n_t):
        for q in range(n_j):
            mv0, mv1, mv2, _, u0, u1, u2, w0, w1, w2, inv_u, inv_w = _joint_moment_at(
                x, v, t, joints[q, 0], joints[q, 1], joints[q, 2],
                rest[q], alpha[q], beta[q], xi[q], c[q],
            )  # fmt: skip
            mag[t, q] = math.sqrt(mv0 * mv0 + mv1 * mv1 + mv2 * mv2)
            f_b[t, q, 0] = (mv1 * u2 - mv2 * u1) * inv_u
            f_b[t, q, 1] = (mv2 * u0 - mv0 * u2) * inv_u
            f_b[t, q, 2] = (mv0 * u1 - mv1 * u0) * inv_u
            f_e[t, q, 0] = (w1 * mv2 - w2 * mv1) * inv_w
            f_e[t, q, 1] = (w2 * mv0 - w0 * mv2) * inv_w
            f_e[t, q, 2] = (w0 * mv1 - w1 * mv0) * inv_w
    return mag, f_b, f_e


def joint_moments(
    net: Network, x: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bending moment at the joints and the nodal forces it implies.

    Straight joints (rest angle pi, the rods split by quadcopter nodes): Eq. bendingMoment,
    M = xi theta + c theta_dot, with theta the deflection angle between the short rods and
    theta_dot = omega_rel . n the relative angular velocity of the two short rods about the unit
    bending axis n; forces as Eq. bending_force_j (f_i = M / L_ij e_perp, f_k likewise, f_j
    balancing), computed from the moment vector M n so that theta = 0 (the straight rod the shell
    starts as) needs no special case.

    Angled joints (rest angle phi0 != pi, the prop guard's centre cross): the scalar form of
    Eq. bendingMoment, M = xi (phi - phi0) + c phi_dot, with the angle's gradient as force pattern.

    Returns:
        (moment, f_b, f_e): moment magnitudes (..., J) N m, and forces (..., J, 3) on the joint's
        end nodes b and e; the joint node m carries -(f_b + f_e).
    """
    nj = len(net.joints)
    x, v = np.asarray(x, float), np.asarray(v, float)
    lead = x.shape[:-2]
    flat = (-1, net.n_nodes, 3)
    mag, f_b, f_e = _joint_kernel(
        np.ascontiguousarray(x.reshape(flat)),
        np.ascontiguousarray(np.broadcast_to(v, x.shape).reshape(flat)),
        np.asarray(net.joints),
        *_joint_constants(net),
    )
    return mag.reshape(lead + (nj,)), f_b.reshape(lead + (nj, 3)), f_e.reshape(lead + (nj, 3))


def joint_moments_numpy(net: Network, x: np.ndarray, v: np.ndarray) -> tuple:
    """:func:`joint_moments` by the vectorized numpy kernel (:func:`_joint_terms`, the node
    model's right-hand side): the reference the compiled one is tested against."""
    nj = len(net.joints)
    mag, f2 = _joint_terms(net, gathered(net, x, v), net.n_members, True)
    return mag, f2[..., :nj, :], f2[..., nj:, :]


def _joint_terms(net: Network, d2: np.ndarray, nm: int, need_moment: bool):
    """Joint moments and end-node forces from a gather (..., 2, R, 3) whose joint rows start at nm.

    One form for straight and angled joints: with n = unit(u x w) and phi the angle between u and
    w, the moment vector is M = xi (phi - phi0) n + c rate. For a straight joint (phi0 = pi) this
    is Eq. bendingMoment's xi theta about the bending axis unit((-u) x w) = -n; for an angled one
    it is the scalar law M = xi (phi - phi0) + c phi_dot along n. ``rate`` is the relative
    angular velocity of the pieces omega_rel = w x dw / |w|^2 - u x du / |u|^2 projected on n
    (phi_dot = omega_rel . n), blended for straight joints into the whole omega_rel below
    BENDING_AXIS_BLEND_RAD (or everywhere with the "relative_rotation" law). The forces
    f_b = M x u / |u|^2 and f_e = w x M / |w|^2 are perpendicular to the pieces with magnitude
    |M| / L (Eq. bending_force_j) and equal the gradient form -m dphi/du, -m dphi/dw.

    Returns:
        (moment magnitudes (..., J) or None, forces (..., 2J, 3): f_b of every joint, then f_e).
    """
    nj = len(net.joints)
    rows = d2.shape[-2]
    lead = d2.shape[:-3]
    ix = _joint_index(nm, nj, rows)
    flat = d2.reshape(*lead, 6 * rows)
    c3 = (
        flat.take(ix.cross[0], axis=-1) * flat.take(ix.cross[1], axis=-1)
        - flat.take(ix.cross[2], axis=-1) * flat.take(ix.cross[3], axis=-1)
    ).reshape(*lead, 3 * nj, 3)
    dots = np.add.reduce(
        (flat.take(ix.dot[0], axis=-1) * flat.take(ix.dot[1], axis=-1)).reshape(*lead, 3 * nj, 3),
        axis=-1,
    )  # |u|^2, |w|^2, u.w
    inv = 1.0 / dots[..., : 2 * nj]  # 1/|u|^2, 1/|w|^2
    cross = c3[..., :nj, :]  # u x w
    sin_lulw = np.sqrt(np.add.reduce(cross * cross, axis=-1))
    phi = np.arctan2(sin_lulw, dots[..., 2 * nj :])
    n_axis = cross / (sin_lulw + 1e-300)[..., None]  # zero for an exactly straight rod
    rel = c3[..., nj : 2 * nj, :] * inv[..., nj:, None] - c3[..., 2 * nj :, :] * inv[..., :nj, None]
    rest, alpha, beta, xi, c = _joint_constants(net)
    # Weight of the bending-axis projection: 1 for angled joints, theta^2 / (theta^2 + blend^2) for
    # straight ones (the axis is set by roundoff near theta = 0, the straight rod the shell starts
    # as), 0 for straight ones under the relative-rotation law. With it the damping rate is
    # (1 - w) omega_rel + w (omega_rel . n) n, so
    # M = (xi (phi - phi0) + c w omega_rel . n) n + c (1 - w) omega_rel.
    theta2 = alpha * (np.pi - phi) ** 2
    c_axis = c * theta2 / (theta2 + beta)
    along = np.add.reduce(rel * n_axis, axis=-1)
    m_vec = (xi * (phi - rest) + c_axis * along)[..., None] * n_axis + (c - c_axis)[..., None] * rel
    # f_b = M x u / |u|^2, f_e = w x M / |w|^2 from the rows [M, u, w]
    mu = np.concatenate([m_vec.reshape(*lead, 3 * nj), flat.take(ix.pieces, axis=-1)], axis=-1)
    f2 = (
        mu.take(ix.force[0], axis=-1) * mu.take(ix.force[1], axis=-1)
        - mu.take(ix.force[2], axis=-1) * mu.take(ix.force[3], axis=-1)
    ).reshape(*lead, 2 * nj, 3) * inv[..., None]
    mag = np.sqrt(np.add.reduce(m_vec * m_vec, axis=-1)) if need_moment else None
    return mag, f2


def node_forces(net: Network, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Net internal force on every node (..., N, 3): members (the sum in Eq. ODE) plus joint
    bending forces f_bi (Eq. bending_force_j). One gather and one scatter matrix product."""
    return node_forces_gathered(net, gathered(net, x, v))


def node_forces_gathered(net: Network, d2: np.ndarray, law_state=None) -> np.ndarray:
    """:func:`node_forces` from the gather (..., 2, R, 3) of positions and velocities."""
    elastic, damping, length, d = _member_terms(net, d2, law_state)
    f_members = (-(elastic + damping) / length)[..., None] * d
    if len(net.joints):
        _, f2 = _joint_terms(net, d2, net.n_members, False)
        f_members = np.concatenate([f_members, f2], axis=-2)
    return gather_matrix(net).T @ f_members


def joint_angles(net: Network, x: np.ndarray) -> np.ndarray:
    """Deviation of each joint's interior angle from its rest angle (rad), (..., J)."""
    x = np.asarray(x, float)
    out = _angle_kernel(
        np.ascontiguousarray(x.reshape(-1, net.n_nodes, 3)),
        np.asarray(net.joints),
        np.broadcast_to(np.asarray(net.joint_rest_angle, float), (len(net.joints),)),
    )
    return out.reshape(x.shape[:-2] + (len(net.joints),))


def joint_angles_numpy(net: Network, x: np.ndarray) -> np.ndarray:
    """:func:`joint_angles` vectorized in numpy: the reference the compiled one is tested with."""
    nj = len(net.joints)
    dx = _differences(net, np.asarray(x, float), members=False)
    u, w = dx[..., :nj, :], dx[..., nj:, :]
    phi = np.arctan2(geometry.norm3(geometry.cross3(u, w)), np.einsum("...k,...k->...", u, w))
    return phi - net.joint_rest_angle


@lru_cache(maxsize=128)
def _joint_constants(net: Network) -> tuple:
    """(rest angle, alpha, beta, xi, c) per joint: alpha and beta set the kernel's blend weight
    alpha theta^2 / (alpha theta^2 + beta): angled joints (rest angle != pi) always project the
    damping rate on the bending axis (beta = 1e-300 only keeps 0/0 out); straight ones blend (paper
    law) or never project (relative rotation)."""
    rest = np.asarray(net.joint_rest_angle, float)
    straight = np.abs(rest - np.pi) < 1e-9
    if net.joint_damping_law == "relative_rotation":
        alpha, beta = np.where(straight, 0.0, 1.0), np.where(straight, 1.0, 1e-300)
    else:
        alpha, beta = np.ones(len(rest)), np.where(straight, BENDING_AXIS_BLEND_RAD**2, 1e-300)
    return (
        rest,
        alpha,
        beta,
        np.asarray(net.joint_stiffness, float),
        np.asarray(net.joint_damping, float),
    )


@lru_cache(maxsize=128)
def _member_constants(net: Network) -> tuple:
    """(ends, stiffness, rest length, slack floor, damping) per member, contiguous, as the member
    kernels (:func:`_member_kernel`, :func:`_member_loads_kernel`, the stress refinement's)
    take them: once per design."""
    nm = net.n_members

    def floats(a):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), (nm,)))

    return (
        np.ascontiguousarray(net.members, np.int64),
        floats(net.stiffness),
        floats(net.rest_length),
        floats(_slack_floor(net)),
        floats(net.damping),
    )


@lru_cache(maxsize=128)
def _slack_floor(net: Network) -> np.ndarray:
    """Lower bound of each member's stretch in its elastic force: 0 for strings (no compression),
    -inf for rods (two-sided)."""
    return np.where(net.is_string, 0.0, -np.inf)


class _JointIndex:
    """Flat operand indices of the joint kernel into a gather flattened to (..., 6R).

    Element (s, r, k) of the gather (s: 0 positions, 1 velocities; r: row; k: component) sits at
    s 3R + 3r + k. Joint q's pieces are rows nm + q (u) and nm + J + q (w).
    """

    def __init__(self, nm: int, nj: int, rows: int):
        q = np.arange(nj)
        k = np.arange(3)

        def at(s, r, comp):
            return (s * 3 * rows + 3 * r[:, None] + comp[None, :]).ravel()

        u, w = nm + q, nm + nj + q
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        # cross products u x w, w x dw, u x du: (a x b)_k = a_{k+1} b_{k+2} - a_{k+2} b_{k+1}
        a_rows, b_rows = ((0, u), (0, w), (0, u)), ((0, w), (1, w), (1, u))

        def operands(rows, comp):
            return np.concatenate([at(s, r, comp) for s, r in rows])

        self.cross = (
            operands(a_rows, k1),
            operands(b_rows, k2),
            operands(a_rows, k2),
            operands(b_rows, k1),
        )
        # dot products |u|^2, |w|^2, u . w
        self.dot = (
            np.concatenate([at(0, u, k), at(0, w, k), at(0, u, k)]),
            np.concatenate([at(0, u, k), at(0, w, k), at(0, w, k)]),
        )
        self.pieces = np.concatenate([at(0, u, k), at(0, w, k)])
        # rows of [M, u, w] (3J x 3, flattened): M x u and w x M
        rm, ru, rw = q, nj + q, 2 * nj + q

        def flat(r, comp):
            return (3 * r[:, None] + comp[None, :]).ravel()

        self.force = (
            np.concatenate([flat(rm, k1), flat(rw, k1)]),
            np.concatenate([flat(ru, k2), flat(rm, k2)]),
            np.concatenate([flat(rm, k2), flat(rw, k2)]),
            np.concatenate([flat(ru, k1), flat(rm, k1)]),
        )


@lru_cache(maxsize=128)
def _joint_index(nm: int, nj: int, rows: int) -> _JointIndex:
    return _JointIndex(nm, nj, rows)


def potential_energy(
    net: Network,
    x: np.ndarray,
    obstacles: tuple[HalfSpace, ...] = (),
    gravity: bool = False,
    reference_height: np.ndarray | None = None,
) -> np.ndarray:
    """Potential energy (J) of node states x (..., N, 3): members (a slack string stores none),
    bending joints (xi theta^2 / 2), penalty obstacles (k_o p^2 / 2) and, with ``gravity``, the
    gravity potential of the heights above ``reference_height`` (N,) (None: above z = 0).

    The one energy both backends check their runs with: with damping off the total (this plus
    the kinetic energy) is conserved, so a rise means the integrator went unstable.
    """
    length = member_lengths(net, x)
    stretch = length - net.rest_length
    stretch = np.where(net.is_string, np.maximum(stretch, 0.0), stretch)
    if net.string_law is None:
        pe = 0.5 * (net.stiffness * stretch**2).sum(axis=-1)
    else:
        pe = 0.5 * (net.stiffness * stretch**2)[..., net.rods].sum(axis=-1)
        pe = pe + law_energy(net, string_strain(net, length)).sum(axis=-1)
    if len(net.joints):
        pe = pe + 0.5 * (net.joint_stiffness * joint_angles(net, x) ** 2).sum(axis=-1)
    for o in obstacles:
        pe = pe + 0.5 * o.stiffness * (o.penetration(x) ** 2).sum(axis=-1)
    if gravity:
        z = x[..., 2] if reference_height is None else x[..., 2] - reference_height
        pe = pe + GRAVITY_MPS2 * np.einsum("n,...n->...", net.mass, z)
    return pe


def law_energy(net: Network, eps: np.ndarray) -> np.ndarray:
    """Recoverable elastic energy (J) of the strings under their law at strains (..., S), with the
    history of :func:`law_history` along a leading time axis (a single state: a virgin line).

    "elastic": the area under the loading curve up to eps. "linear_set": the energy the string
    would give back unloading from where it is, the triangle under its unloading line
    (sigma (eps - eps_set) / 2 with eps_set the set of max(eps, eps_max)); the rest of the work
    done on it is dissipated, so with every damper off the total energy falls by the loop's
    area. A broken string stores none."""
    law = net.string_law
    eps_max, broken = law_history(net, eps) if eps.ndim == 2 else (eps, np.zeros(eps.shape, bool))
    volume = net.area[net.strings] * net.rest_length[net.strings]
    if law.unloading == "elastic":
        e = np.asarray(law.strain, float)
        s = np.asarray(law.stress_Pa, float)
        knots = np.r_[0.0, np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(e))]
        k = np.clip(np.searchsorted(e, eps, side="right") - 1, 0, len(e) - 2)
        sig = law_backbone(law, eps)[0]
        w = np.where(eps > 0.0, knots[k] + 0.5 * (s[k] + sig) * (eps - e[k]), 0.0)
    else:
        sig = law_stress(law, eps, eps_max, broken)[0]
        eps_set = law.set_fraction * np.maximum(eps, eps_max)
        w = 0.5 * sig * np.maximum(eps - eps_set, 0.0)
    return np.where(broken | (eps >= law.break_strain), 0.0, w) * volume


def joint_moment_magnitudes(net: Network, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`joint_moments` ``(net, x, v)[0]``, the moment magnitudes (..., J) N m, to the bit,
    without the end forces (two (..., J, 3) arrays a trajectory never reads; on the N = 16 beam
    layout they are most of the joint kernel's time): :func:`joint_moment_kernel`."""
    return joint_moments_and_angles(net, x, v)[0]


def joint_moments_and_angles(net: Network, x: np.ndarray, v: np.ndarray) -> tuple:
    """(moment magnitudes, angles from rest) (..., J): :func:`joint_moment_kernel`, what
    ``Trajectory.from_states`` keeps of the joints."""
    nj = len(net.joints)
    x, v = np.asarray(x, float), np.asarray(v, float)
    lead = x.shape[:-2]
    flat = (-1, net.n_nodes, 3)
    mag, angle = joint_moment_kernel(
        np.ascontiguousarray(x.reshape(flat)),
        np.ascontiguousarray(np.broadcast_to(v, x.shape).reshape(flat)),
        np.asarray(net.joints),
        *_joint_constants(net),
    )
    return mag.reshape(lead + (nj,)), angle.reshape(lead + (nj,))


@njit(cache=True)
def joint_moment_kernel(x, v, joints, rest, alpha, beta, xi, c):  # pragma: no cover - compiled
    """The moment magnitudes (T, J) of :func:`_joint_kernel` without the end forces (the same
    inlined :func:`_joint_moment_at`, so the same bits), and the angle phi - rest it computes
    on the way, which is :func:`_angle_kernel`'s (the same cross product, norm, dot product
    and atan2). Returns (moment, angle); tests/test_analysis_kernels.py holds both to the bit."""
    n_t, n_j = x.shape[0], joints.shape[0]
    mag = np.empty((n_t, n_j))
    angle = np.empty((n_t, n_j))
    for t in range(n_t):
        for q in range(n_j):
            m0, m1, m2, phi = _joint_moment_at(
                x, v, t, joints[q, 0], joints[q, 1], joints[q, 2],
                rest[q], alpha[q], beta[q], xi[q], c[q],
            )[:4]  # fmt: skip
            angle[t, q] = phi - rest[q]
            mag[t, q] = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    return mag, angle


def member_loads(net: Network, x: np.ndarray, v: np.ndarray) -> tuple:
    """(elastic, damping, length) (T, M) at the samples (T, N, 3): :func:`member_forces`'
    elastic and damper forces to the bit (the string law over the samples' own history, then the
    cable damping law), and the lengths it computes on the way, without its unit vectors (which
    a trajectory does not keep): :func:`member_loads_and_law`'s first three."""
    return member_loads_and_law(net, x, v)[:3]


def member_loads_and_law(net: Network, x: np.ndarray, v: np.ndarray) -> tuple:
    """(elastic, damping, length, law) at the samples: :func:`member_loads`, and with a string law
    ``law`` = (eps, eps_max, broken) (T, S), the strings' strain (:func:`string_strain`) and the
    history (:func:`law_history`) the forces were computed over, which a trajectory keeps for the
    analysis and its broken strings (None without a law). One compiled pass
    (:func:`_member_loads_kernel`): the member kernel's forces, then the law's and the cable
    damping's arithmetic of :func:`_string_laws` in its order, the same bits."""
    elastic, damping, length, eps, eps_max, broken = _member_loads_kernel(
        np.ascontiguousarray(x, float),
        np.ascontiguousarray(v, float),
        *_member_constants(net),
        *_law_constants(net),
    )
    law = None if net.string_law is None else (eps, eps_max, broken)
    return elastic, damping, length, law


@lru_cache(maxsize=128)
def _law_constants(net: Network) -> tuple:
    """What :func:`_member_loads_kernel` reads of a design's string laws: (law on, the strings,
    their rest lengths and areas, the law's strain and stress table, linear-set unloading, set
    fraction, break strain, cable damping, which members are strings), once per design (empty
    tables without a law)."""
    law = net.string_law
    s = np.ascontiguousarray(net.strings, np.int64)
    table = (np.zeros(2), np.zeros(2), False, 0.0, 0.0) if law is None else (
        np.asarray(law.strain, float),
        np.asarray(law.stress_Pa, float),
        law.unloading == "linear_set",
        float(law.set_fraction),
        float(law.break_strain),
    )  # fmt: skip
    return (
        law is not None,
        s,
        np.asarray(net.rest_length[s], float),
        np.asarray(net.area[s], float),
        *table,
        net.string_damping_law == "cable",
        np.ascontiguousarray(net.is_string, np.bool_),
    )


@njit(cache=True)
def _member_loads_kernel(x, v, ends, stiffness, rest, floor, damping, law_on, s_idx, rest_s,
                         area_s, e, s, linear_set, set_fraction, break_strain, cable,
                         is_string):  # fmt: skip  # pragma: no cover - compiled
    """:func:`_member_kernel`'s elastic force, damper force and length (the same inlined
    :func:`_member_at`), without the unit vectors; then, as :func:`_string_laws`: with a law
    (``law_on``) the strings' strain (L - L0) / L0, its history (eps_max: sample 0's strain at
    sample 0, the running maximum of the samples before after it, NaN propagating as
    ``np.maximum``'s; broken: eps_max at or past the break strain), their force A sigma
    (:func:`_law_kernel`), and with ``cable`` the cable damping law on the strings
    (:func:`cable_damping`'s D). Returns (elastic, damper, lengths, eps, eps_max, broken), the
    last three (T, S) (empty without a law)."""
    n_t, n_m = x.shape[0], ends.shape[0]
    lengths = np.empty((n_t, n_m))
    elastic = np.empty((n_t, n_m))
    damper = np.empty((n_t, n_m))
    for t in range(n_t):
        for m in range(n_m):
            elastic[t, m], damper[t, m], lengths[t, m] = _member_at(
                x, v, t, ends[m, 0], ends[m, 1], stiffness[m], rest[m], floor[m], damping[m]
            )[:3]
    n_s = len(s_idx) if law_on else 0
    eps = np.empty((n_t if law_on else 0, n_s))
    eps_max = np.empty((n_t if law_on else 0, n_s))
    broken = np.empty((n_t if law_on else 0, n_s), np.bool_)
    if law_on and n_t > 0:
        for t in range(n_t):
            for c in range(n_s):
                eps[t, c] = (lengths[t, s_idx[c]] - rest_s[c]) / rest_s[c]
        for c in range(n_s):
            eps_max[0, c] = eps[0, c]
            running = eps[0, c]
            for t in range(1, n_t):
                eps_max[t, c] = running
                y = eps[t, c]
                running = running if running != running or running >= y else y
        for t in range(n_t):
            for c in range(n_s):
                broken[t, c] = eps_max[t, c] >= break_strain
        sig = _law_kernel(eps.ravel(), eps_max.ravel(), broken.ravel(), e, s, linear_set,
                          set_fraction, break_strain)  # fmt: skip
        for t in range(n_t):
            for c in range(n_s):
                elastic[t, s_idx[c]] = area_s[c] * sig[t * n_s + c]
    if cable:
        for t in range(n_t):
            for m in range(n_m):
                if is_string[m]:
                    damper[t, m] = _cable_damper(elastic[t, m], damper[t, m])
    return elastic, damper, lengths, eps, eps_max, broken
