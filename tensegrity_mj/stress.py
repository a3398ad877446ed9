"""Stress analysis of any trajectory (paper Sec. II-A, Eqs. StringStress to NodeStress), for
either backend: stress histories, true peaks and the report, which judges them with every design
check of :data:`tensegrity_mj.checks.CHECKS` (Eqs. StringStressLimit to RodJointStressLimit).

Stress measure (docs/stress.md). ``"elastic"`` (the default): every stress comes from elastic
deformation: strings and rods from K (L - L0) (Eq. StringStress), bending from the rod's curvature
with the material's own E I, sigma_b = xi theta r / I = E r theta / L_ik (Eqs. bendingStiffness,
BendingStress), whatever stiffness ``bending_stiffness_factor`` gave the simulated joint. This is
what the paper's released code computes and its figures show. ``"total"``: Eq. BendingStress read
literally, with the whole simulated moment xi theta + c theta_dot (Eq. bendingMoment), and the
member dampers D_ij added to the axial forces. Reports carry the bending and node peaks of both.

Peaks are true peaks: every stored sample is searched (the analytic backend stores every accepted
Radau step, MuJoCo every physics step) and, where the trajectory has dense output, every local
maximum of the samples near the largest one is refined on nested grids between its neighbouring
samples, to the dense output's maximum (:func:`_refined_peak`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit

from . import geometry, jitcache  # noqa: F401 (jitcache: the kernels' cache stamp)
from .checks import TIE_RTOL as CHECKS_TIE_RTOL
from .checks import CheckInputs, report_number, run_checks, string_design_material
from .forces import (
    _angle_kernel,
    _cable_damper,
    _joint_constants,
    _law_kernel,
    _member_constants,
    joint_angles,
    joint_moment_kernel,
    joint_moments,
    law_history,
    member_forces,
    string_strain,
    strings_broken,
)
from .network import Network
from .trajectory import Trajectory, _dense_kernel, dense_pieces

MAX_MODEL_STRAIN = 0.10
"""Member strain |L - L0| / L0 beyond which a run has left the model's linear-spring,
small-deformation assumptions (every catalog material has failed long before: CFRP at about 2 %,
braided nylon at about 10-20 %); the report then warns that its numbers are not predictions."""

STRESS_MEASURES = ("elastic", "total")
DEFAULT_STRESS_MEASURE = "elastic"


def check_measure(measure: str) -> str:
    """Validate a stress measure name ("elastic" or "total")."""
    if measure not in STRESS_MEASURES:
        raise ValueError(
            f"stress measure {measure!r} is unknown; allowed: {', '.join(STRESS_MEASURES)}"
        )
    return measure


def elastic_moments(net: Network, x: np.ndarray) -> np.ndarray:
    """Elastic bending moment |xi theta| at every joint (..., J), N m, with the joint's own
    xi = E I / L_ik (``net.joint_material_stiffness``) and theta from the node positions."""
    if not len(net.joints):
        return np.zeros(np.shape(x)[:-2] + (0,))
    return np.abs(joint_angles(net, x)) * net.joint_material_stiffness


def measured_loads(
    net: Network,
    measure: str,
    x: np.ndarray,
    tension: np.ndarray,
    damping: np.ndarray,
    moment: np.ndarray | None,
    rows: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Axial forces (..., M) and joint moments (..., J) that a stress measure reads.

    Args:
        net: the design.
        measure: "elastic" (Hooke forces, elastic curvature) or "total" (plus the member dampers,
            and the simulated joint moment xi theta + c theta_dot).
        x: node positions (..., N, 3), for the elastic joint angles.
        tension, damping: elastic and damper axial forces (..., M), N.
        moment: simulated joint moment magnitudes (..., J), N m (the total measure's; the
            elastic one does not read it).
        rows: a boolean mask over the samples (T,) where the elastic joint angles are evaluated,
            zero elsewhere (None: every sample): a refinement stage asks only for the points of
            the peaks that read moments.
    """
    if check_measure(measure) == "total":
        return tension + damping, moment
    if rows is None:
        return tension, elastic_moments(net, x)
    elastic = np.zeros(np.shape(tension)[:-1] + (len(net.joints),))
    if rows.any():
        elastic[rows] = elastic_moments(net, x[rows])
    return tension, elastic


@dataclass
class StressHistory:
    """Stress histories (Pa) of one trajectory, time along axis 0.

    Attributes:
        string: (T, S) sigma^s = T / A^s (Eq. StringStress), strings in ``net.strings`` order.
        rod: (T, R) sigma^r = C / A^r, compression positive, rod pieces in ``net.rods`` order.
        bending: (T, J) sigma^b = M r / I (Eq. BendingStress).
        joint_node: (T, J) sigma^b + max |sigma^r| of the rod pieces at the joint node
            (Eq. NodeStress).
        node: (T, N) per node: largest |rod axial stress| at the node + largest bending stress there
            (the Monte Carlo measure).
        clearance: (T, P) smallest propeller-disc clearance from any face plane (m); None without a
            shell.
    """

    t: np.ndarray
    string: np.ndarray
    rod: np.ndarray
    bending: np.ndarray
    joint_node: np.ndarray
    node: np.ndarray
    clearance: np.ndarray | None


@lru_cache(maxsize=128)
def _node_maps(net: Network) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Padded index tables for the node and joint-node stresses.

    Returns:
        (rods_at, joints_at, rods_at_joint): (N, K) rod-piece columns touching each node, (N, L)
        joints at each node, (J, 2) the rod-piece columns of each joint's two pieces. Missing
        entries point at a padding column of zeros appended to the stress arrays.
    """
    rods = net.rods
    n, nr, nj = net.n_nodes, len(rods), len(net.joints)
    at_node = [[] for _ in range(n)]  # rod-piece columns (into rods) touching each node
    for col, k in enumerate(rods):
        for node in net.members[k]:
            at_node[node].append(col)
    joints_at = [[] for _ in range(n)]
    for q, (_, m, _) in enumerate(net.joints):
        joints_at[m].append(q)
    col_of = {k: c for c, k in enumerate(rods)}
    pieces = [
        [
            col_of[k]
            for k in rods
            if m in net.members[k] and (b in net.members[k] or e in net.members[k])
        ]
        for b, m, e in net.joints
    ]

    def padded(lists, pad):
        width = max([len(x) for x in lists] + [1])
        return np.array([x + [pad] * (width - len(x)) for x in lists], dtype=int).reshape(
            len(lists), width
        )

    return padded(at_node, nr), padded(joints_at, nj), padded(pieces, nr)


@njit(cache=True, inline="always")
def _largest_at(values, idx, i):  # pragma: no cover - compiled
    """The largest of ``values`` over row ``i`` of a padded index table (:func:`_node_maps`: the
    padding points at a trailing zero), in column order: the node and joint-node stresses'
    maximum, shared by the stress kernels so they take it the same way."""
    top = values[idx[i, 0]]
    for k in range(1, idx.shape[1]):
        top = max(top, values[idx[i, k]])
    return top


@njit(cache=True)
def _stress_kernel(tension, moment, s_idx, r_idx, a_s, a_r, radius, second, rods_at, joints_at,
                   rods_at_joint):  # fmt: skip  # pragma: no cover - compiled
    """:func:`stress_from_loads_numpy` sample by sample, to the bit (the same products and
    quotients in the same order; a maximum is exact): no padded (T, N, K) gathers."""
    n_t, n_s, n_r, n_j, n_n = tension.shape[0], len(s_idx), len(r_idx), len(second), len(rods_at)
    string, rod = np.empty((n_t, n_s)), np.empty((n_t, n_r))
    bending, joint_node, node = np.empty((n_t, n_j)), np.empty((n_t, n_j)), np.empty((n_t, n_n))
    abs_rod = np.zeros(n_r + 1)  # the last entry: the padding column's zero
    bend = np.zeros(n_j + 1)
    for t in range(n_t):
        for c in range(n_s):
            string[t, c] = max(tension[t, s_idx[c]], 0.0) / a_s[c]
        for c in range(n_r):
            rod[t, c] = -tension[t, r_idx[c]] / a_r[c]
            abs_rod[c] = abs(rod[t, c])
        for q in range(n_j):
            bending[t, q] = moment[t, q] * radius[q] / second[q]
            bend[q] = bending[t, q]
        for i in range(n_n):
            top_r = _largest_at(abs_rod, rods_at, i)
            top_b = _largest_at(bend, joints_at, i)
            node[t, i] = top_r + top_b
        for q in range(n_j):
            top_r = _largest_at(abs_rod, rods_at_joint, q)
            joint_node[t, q] = bending[t, q] + top_r
    return string, rod, bending, joint_node, node


def stress_from_loads(net: Network, tension: np.ndarray, moment: np.ndarray) -> tuple:
    """String, rod, bending, joint-node and per-node stress from member tensions and joint moments.

    Node stress (Eq. NodeStress): the largest rod axial stress at the node plus the largest
    bending stress of a joint there; joint-node stress: a joint's bending plus the larger axial
    stress of its two pieces. Compiled (:func:`_stress_kernel`), the numbers of
    :func:`stress_from_loads_numpy` to the bit."""
    tension = np.asarray(tension, float)
    lead = tension.shape[:-1]
    nj = len(net.joints)
    s_idx, r_idx = net.strings, net.rods
    flat = np.ascontiguousarray(tension.reshape(-1, net.n_members))
    out = _stress_kernel(
        flat,
        np.ascontiguousarray(np.asarray(moment, float).reshape(len(flat), nj)),
        s_idx,
        r_idx,
        np.asarray(net.area[s_idx], float),
        np.asarray(net.area[r_idx], float),
        np.asarray(net.joint_radius, float).reshape(nj) if nj else np.zeros(0),
        np.asarray(net.joint_second_moment, float).reshape(nj) if nj else np.zeros(0),
        *_node_maps(net),
    )
    widths = (len(s_idx), len(r_idx), nj, nj, net.n_nodes)
    return tuple(a.reshape(lead + (w,)) for a, w in zip(out, widths))


def stress_from_loads_numpy(net: Network, tension: np.ndarray, moment: np.ndarray) -> tuple:
    """:func:`stress_from_loads` vectorized in numpy (padded gathers): the reference."""
    s_idx, r_idx = net.strings, net.rods
    string = np.maximum(tension[..., s_idx], 0.0) / net.area[s_idx]
    rod = -tension[..., r_idx] / net.area[r_idx]
    bending = moment * net.joint_radius / net.joint_second_moment if len(net.joints) else moment
    rods_at, joints_at, rods_at_joint = _node_maps(net)
    pad = np.zeros(tension.shape[:-1] + (1,))
    abs_rod = np.concatenate([np.abs(rod), pad], axis=-1)
    bend = np.concatenate([bending, pad], axis=-1)
    node = abs_rod[..., rods_at].max(axis=-1) + bend[..., joints_at].max(axis=-1)
    joint_node = bending + abs_rod[..., rods_at_joint].max(axis=-1)
    return string, rod, bending, joint_node, node


@njit(cache=True)
def _clearance_kernel(x, faces, props, flip, radius, n_shell):  # pragma: no cover - compiled
    """:func:`prop_clearance_numpy` sample by sample: each face's outward unit normal n (the
    vertices' cross product, turned away from the shell's centroid), the plane's distance from
    each disc centre minus the disc's reach radius |n - (n.a) a|, the smallest over the faces.
    Scalar arithmetic, no (T, P, 20) temporaries: equal to round-off."""
    n_t, n_p = x.shape[0], props.shape[0]
    out = np.empty((n_t, n_p))
    for t in range(n_t):
        p0, p1, p2 = props[0], props[1], props[2]
        e0 = x[t, p1, 0] - x[t, p0, 0], x[t, p1, 1] - x[t, p0, 1], x[t, p1, 2] - x[t, p0, 2]
        e1 = x[t, p2, 0] - x[t, p0, 0], x[t, p2, 1] - x[t, p0, 1], x[t, p2, 2] - x[t, p0, 2]
        a0 = e0[1] * e1[2] - e0[2] * e1[1]
        a1 = e0[2] * e1[0] - e0[0] * e1[2]
        a2 = e0[0] * e1[1] - e0[1] * e1[0]
        if flip:
            a0, a1, a2 = -a0, -a1, -a2
        la = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        a0, a1, a2 = a0 / la, a1 / la, a2 / la
        c0 = c1 = c2 = 0.0
        for i in range(n_shell):
            c0 += x[t, i, 0]
            c1 += x[t, i, 1]
            c2 += x[t, i, 2]
        c0, c1, c2 = c0 / n_shell, c1 / n_shell, c2 / n_shell
        for k in range(n_p):
            out[t, k] = np.inf
        for f in range(faces.shape[0]):
            i, j, m = faces[f, 0], faces[f, 1], faces[f, 2]
            u0, u1, u2 = x[t, j, 0] - x[t, i, 0], x[t, j, 1] - x[t, i, 1], x[t, j, 2] - x[t, i, 2]
            w0, w1, w2 = x[t, m, 0] - x[t, i, 0], x[t, m, 1] - x[t, i, 1], x[t, m, 2] - x[t, i, 2]
            n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
            g0 = (x[t, i, 0] + x[t, j, 0] + x[t, m, 0]) / 3.0 - c0
            g1 = (x[t, i, 1] + x[t, j, 1] + x[t, m, 1]) / 3.0 - c1
            g2 = (x[t, i, 2] + x[t, j, 2] + x[t, m, 2]) / 3.0 - c2
            if n0 * g0 + n1 * g1 + n2 * g2 < 0.0:
                n0, n1, n2 = -n0, -n1, -n2
            ln = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            n0, n1, n2 = n0 / ln, n1 / ln, n2 / ln
            plane = n0 * x[t, i, 0] + n1 * x[t, i, 1] + n2 * x[t, i, 2]
            na = a0 * n0 + a1 * n1 + a2 * n2
            reach = radius * math.sqrt(max(1.0 - na * na, 0.0))
            for k in range(n_p):
                q = props[k]
                d = plane - (x[t, q, 0] * n0 + x[t, q, 1] * n1 + x[t, q, 2] * n2)
                out[t, k] = min(out[t, k], d - reach)
    return out


def prop_clearance(net: Network, x: np.ndarray) -> np.ndarray | None:
    """Smallest clearance of each propeller disc from the shell's face planes (..., P), m.

    The disc sits at its quadcopter node with the axis normal to the plane of the four quadcopter
    nodes (body z at rest) and the propeller radius; negative means it crosses a face plane.
    Compiled (:func:`_clearance_kernel`); :func:`prop_clearance_numpy` is the vectorized form.
    """
    if net.face_nodes is None:
        return None
    x = np.asarray(x, float)
    consts = _clearance_constants(net)
    out = _clearance_kernel(np.ascontiguousarray(x.reshape(-1, net.n_nodes, 3)), *consts)
    return out.reshape(x.shape[:-2] + (len(consts[1]),))


@lru_cache(maxsize=128)
def _clearance_constants(net: Network) -> tuple | None:
    """(faces, propeller nodes, flip, propeller radius, shell nodes) as :func:`_clearance_kernel`
    takes them, once per design (None: no shell). ``flip``: the first three propeller nodes' cross
    product points down at rest, so the kernel negates it to keep the disc axis along body z."""
    if net.face_nodes is None:
        return None
    p = np.ascontiguousarray(net.prop_nodes, np.int64)
    axis0 = np.cross(net.x0_body[p[1]] - net.x0_body[p[0]], net.x0_body[p[2]] - net.x0_body[p[0]])
    faces = np.ascontiguousarray(geometry.faces(), np.int64)
    return faces, p, bool(axis0[2] < 0), float(net.prop_radius_m), geometry.N_SHELL_NODES


def prop_clearance_numpy(net: Network, x: np.ndarray) -> np.ndarray | None:
    """:func:`prop_clearance` vectorized over samples, faces and discs (numpy)."""
    if net.face_nodes is None:
        return None
    x = np.asarray(x)
    flat = x.reshape(-1, net.n_nodes, 3)
    p = net.prop_nodes
    axis = geometry.cross3(flat[:, p[1]] - flat[:, p[0]], flat[:, p[2]] - flat[:, p[0]])
    axis0 = np.cross(net.x0_body[p[1]] - net.x0_body[p[0]], net.x0_body[p[2]] - net.x0_body[p[0]])
    if axis0[2] < 0:
        axis = -axis
    axis /= geometry.norm3(axis, keepdims=True)
    centres = flat[:, p]  # (T, P, 3)
    axes = np.broadcast_to(axis[:, None, :], centres.shape)
    out = geometry.disc_face_clearance(
        centres, axes, net.prop_radius_m, flat[:, : geometry.N_SHELL_NODES]
    ).min(axis=-1)
    return out.reshape(x.shape[:-2] + (len(p),))


def trajectory_loads(
    traj: Trajectory, measure: str = DEFAULT_STRESS_MEASURE
) -> tuple[np.ndarray, np.ndarray]:
    """(axial forces (T, M), joint moments (T, J)) of a trajectory's samples in a stress measure
    (:func:`measured_loads`; the elastic moments from the trajectory's joint angles, kept from its
    joint kernel where it has them)."""
    net = traj.network
    if check_measure(measure) == "elastic" and len(net.joints):
        return traj.member_tension, np.abs(traj.joint_angles) * net.joint_material_stiffness
    return measured_loads(
        net, measure, traj.x, traj.member_tension, traj.member_damping, traj.joint_moment
    )


def stress_history(
    traj: Trajectory, measure: str = DEFAULT_STRESS_MEASURE, clearance: bool = True
) -> StressHistory:
    """All stress histories of a trajectory at its stored samples, in a stress measure
    (``clearance=False``: skip the propeller clearance, which does not depend on the measure)."""
    net = traj.network
    string, rod, bending, joint_node, node = stress_from_loads(
        net, *trajectory_loads(traj, measure)
    )
    return StressHistory(
        traj.t,
        string,
        rod,
        bending,
        joint_node,
        node,
        prop_clearance(net, traj.x) if clearance else None,
    )


def _law_state_at(traj: Trajectory, t: np.ndarray):
    """A string law's history (eps_max, broken) at dense-output times: a time in the step
    (t_{k-1}, t_k] sees the history the solver used for that step, sample k's (None: no law)."""
    net = traj.network
    if net.string_law is None:
        return None
    eps_max, broken = _law_history_of(traj)
    k = np.clip(np.searchsorted(traj.t, np.asarray(t, float), side="left"), 0, len(traj.t) - 1)
    return eps_max[k], broken[k]


def _law_history_of(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """The samples' string-law history (:func:`law_history`), computed once per trajectory (every
    refinement stage reads it)."""
    net = traj.network
    return traj.derived(
        "law_history", lambda: law_history(net, string_strain(net, traj.member_lengths))
    )


def _loads_at(traj: Trajectory, t: np.ndarray, measure: str):
    """(x, axial forces, joint moments) at dense-output times ``t`` in one stress measure."""
    x, loads = _loads_in(traj, t, (measure,))
    return (x,) + loads[measure]


def _loads_in(
    traj: Trajectory, t: np.ndarray, measures, moment_rows: dict | None = None
) -> tuple[np.ndarray, dict]:
    """Node positions at dense-output times ``t`` and the loads ``{measure: (axial forces,
    joint moments)}`` of each of ``measures``, from one dense-output and member-force evaluation
    (each value is a sample's own: the same numbers as one measure alone).

    ``moment_rows`` (``{measure: boolean mask over t}``; None: every time) says where each
    measure's joint moments are read; elsewhere they are left zero. The joint kernels (the
    simulated moments of the total measure, the joint angles of the elastic one) are the costliest
    part of a refinement stage on a beam model, and a refinement point belongs to one peak, which
    reads the moments of one measure or none (a string or rod peak), so the refinement asks for
    those points alone."""
    net = traj.network
    x, v = traj.dense(t)
    tension, damping, _ = member_forces(net, x, v, _law_state_at(traj, t))
    out = {}
    for m in measures:
        rows = None if moment_rows is None else moment_rows[m]
        moment = None
        if m == "total":  # the simulated moments, where they are read
            moment = np.zeros((len(t), len(net.joints)))
            if len(net.joints) and rows is None:
                moment = joint_moments(net, x, v)[0]
            elif len(net.joints) and rows.any():
                moment[rows] = joint_moments(net, x[rows], v[rows])[0]
        out[m] = measured_loads(net, m, x, tension, damping, moment, rows)
    return x, out


REFINE_POINTS = 21
"""Grid points of each refinement stage over its bracket."""

REFINE_REACH = 2
"""Accepted steps on each side of a candidate sample k that its window spans: [t_{k-2}, t_{k+2}].
One step on each side misses a peak that sits in the step after a sampled decline when Radau
lengthens that step (prop guard, Table I sample 25 at rtol 1e-4: samples 377 > 378 > 379, the step
378-379 three times its neighbours, the dense output's maximum inside it 1.2e-4 above what the
window [t_376, t_378] held); two steps hold every peak of 100 Table I cases
(tests/test_stress.py, the 100-case test)."""

REFINE_STAGES = 4
"""Refinement stages: the first grids a candidate's window [t_{k-2}, t_{k+2}], each later one
the two grid spacings around the previous stage's best point, so the last stage's spacing is the
window's / 20 000 and the value's error of order (spacing x omega)^2 / 8 relative is below 1e-9
(a peak sits on the dense output's maximum to 1e-8 on 100 Table I cases: tests/test_stress.py).
The peak's time is known only to the square root of that: what is read at the time (a study
record's parts of the max) agrees between two solutions less closely than the peak."""

REFINE_KEEP = 1e-3
"""Windows whose best grid point is this far (relative) below the best one leave the refinement
after a stage: the first stage's grid already holds every window's peak far closer than this."""

PEAK_MARGIN = 0.01
"""Every local maximum of the samples within this fraction of the largest sample is refined. On
100 Table I collisions at the default tolerance (1 700 refined extremes: every peak of the report
in both measures and the propeller clearance), refining every local maximum found 1 699 of them
around the largest sample and one around a local maximum 1e-3 below it (docs/stress.md, "True
peaks"); the margin is 10x that."""


TIE_RTOL = CHECKS_TIE_RTOL
"""Members whose stresses at the peak are this close (relative) are tied, and the peak names the
first of them (the lowest column). A symmetric attitude loads mirror-image members equally (the
two propellers of a props-up drop): their values then differ by round-off alone, 1e-15 to 1e-12
within a run, so without the rule which one a record names would be decided by round-off and
differ between kernels; distinct members differ by far more (docs/stress.md, "True peaks")."""


def _tie_column(row: np.ndarray, value: float) -> int:
    """The first column of ``row`` (the values at the peak) within :data:`TIE_RTOL` of the
    peak's ``value``."""
    return int(np.flatnonzero(row >= value - TIE_RTOL * abs(value))[0])


def _candidate_samples(flat: np.ndarray, margin: float) -> np.ndarray:
    """Sample indices where some column has a local maximum (at least its left neighbour, above
    its right one: a plateau counts once) within ``margin`` of the largest sample, ascending."""
    top = float(flat.max())
    return _candidate_kernel(np.ascontiguousarray(flat, float), top - margin * abs(top))


@njit(cache=True)
def _candidate_kernel(flat, threshold):  # pragma: no cover - compiled
    """:func:`_candidate_samples` on the rows (T, C) of ``flat``: a row is a candidate when a
    column's value is at least ``threshold``, at least the row before's and above the row after's
    (the first and last rows have no neighbour there). NaN compares false everywhere, as numpy's
    comparisons do."""
    n_t, n_c = flat.shape
    mark = np.zeros(n_t, np.bool_)
    for k in range(n_t):
        for c in range(n_c):
            v = flat[k, c]
            if v >= threshold and (k == 0 or v >= flat[k - 1, c]):
                if k == n_t - 1 or v > flat[k + 1, c]:
                    mark[k] = True
                    break
    return np.flatnonzero(mark)


def _candidate_samples_numpy(flat: np.ndarray, margin: float) -> np.ndarray:
    """:func:`_candidate_samples` vectorized in numpy: the reference the compiled one is tested
    against."""
    top = float(flat.max())
    pad = np.full((1, flat.shape[1]), -np.inf)
    left = np.concatenate([pad, flat[:-1]])
    right = np.concatenate([flat[1:], pad])
    peak = (flat >= left) & (flat > right) & (flat >= top - margin * abs(top))
    return np.unique(np.nonzero(peak)[0])


def _refined_peak(
    traj: Trajectory,
    series: np.ndarray,
    pick,
    sign: float = 1.0,
    measure: str = DEFAULT_STRESS_MEASURE,
    margin: float | None = None,
):
    """Peak of ``sign * pick(stresses)`` over the samples, refined with dense output if present.

    Every local maximum of a column within ``margin`` (default :data:`PEAK_MARGIN`) of the
    largest sample is refined over its window [t_{k-2}, t_{k+2}] (:data:`REFINE_REACH`) in
    :data:`REFINE_STAGES` nested grids, and the largest value found wins (:func:`_refined_peaks`
    with one peak).

    Returns (value, time, column)."""
    return _refined_peaks(traj, [(series, pick, sign)], measure, margin)[0]


@njit(cache=True)
def _stage_best(values, sign, tt, lo, hi, keep_rtol):  # pragma: no cover - compiled
    """One refinement stage of one peak over its windows' grids ``tt`` (W, P), ``values``
    (W P, C) the series there: the best point (the largest ``sign`` x value over the columns;
    the first of equal ones, as ``np.argmax``) of every window and of all, and the next stage's
    windows, two grid spacings around each window's best point, for the windows within
    ``keep_rtol`` of the best (a later stage raises a window by far less). Returns (value,
    window, point, next lo, next hi): numpy's maxima, comparisons and bounds, to the bit."""
    n_w, n_p = tt.shape
    best = np.empty(n_w)
    at = np.empty(n_w, np.int64)
    for w in range(n_w):
        for p in range(n_p):
            r = w * n_p + p
            m = sign * values[r, 0]
            for c in range(1, values.shape[1]):
                m = max(m, sign * values[r, c])
            if p == 0 or m > best[w]:
                best[w], at[w] = m, p
    top = 0
    for w in range(1, n_w):
        if best[w] > best[top]:
            top = w
    value = best[top]
    keep = best >= value - keep_rtol * abs(value)
    n_keep = int(keep.sum())
    new_lo, new_hi = np.empty(n_keep), np.empty(n_keep)
    k = 0
    for w in range(n_w):
        if keep[w]:
            step = (hi[w] - lo[w]) / (n_p - 1)
            centre = tt[w, at[w]]
            new_lo[k], new_hi[k] = max(centre - step, lo[w]), min(centre + step, hi[w])
            k += 1
    return value, top, at[top], new_lo, new_hi


_AXIAL_ONLY = (0, 1)
"""The series of :func:`stress_from_loads` that read the axial forces alone (string, rod): the
joint moments at a refinement point of such a job are never read."""

CLEARANCE = 5
"""The ``pick`` of a refinement job on the propeller clearance (:func:`prop_clearance`), next to
the five series of :func:`stress_from_loads` (0 to 4): it reads the node positions alone."""


def _refined_peaks(
    traj: Trajectory, jobs: list, measure: str = DEFAULT_STRESS_MEASURE, margin: float | None = None
) -> list[tuple[float, float, int]]:
    """:func:`_refined_peak` of several peaks ``jobs`` = [(series, pick, sign), ...] or
    [(series, pick, sign, measure), ...] (a job's own measure; default ``measure``), each refined
    as if alone. ``pick`` is ``pick(x, tension, moment)``, or an int ``which`` for the series
    ``which`` of :func:`stress_from_loads` (0 string, 1 rod, 2 bending, 3 joint node, 4 node), or
    :data:`CLEARANCE`. Everything is evaluated sample by sample, so every peak gets the values, and
    the result, it gets alone.

    Where every pick is such an int, a stage of all the peaks is one dense-output call and one
    compiled call (:func:`_refine_stage`: member forces, the string law, joint moments, stresses,
    best points and the next windows); :func:`_refined_peaks_reference` is the same refinement in
    Python over the shared force kernels, the reference it is tested against, to the bit."""
    if not all(isinstance(job[1], int) for job in jobs):
        return _refined_peaks_reference(traj, jobs, measure, margin)
    t = np.ascontiguousarray(traj.t, float)
    margin = PEAK_MARGIN if margin is None else margin
    out, state = [], []
    for series, pick, sign, *own in jobs:
        series = np.ascontiguousarray(series, float)
        found = _sample_peak(series, float(sign), margin, REFINE_REACH, t) if series.size else None
        if found is None or found[0] != found[0]:  # empty or NaN: numpy's own rules
            return _refined_peaks_reference(traj, jobs, measure, margin)
        value, k, row, lo, hi = found
        out.append([value, float(t[k]), row])
        if traj.dense is not None and len(t) >= 2:
            state.append((len(out) - 1, pick, sign, own[0] if own else measure, lo, hi))
    if state:
        _refine_compiled(traj, out, state)
    return [(job[2] * v, tb, _tie_column(row, v)) for (v, tb, row), job in zip(out, jobs)]


@njit(cache=True)
def _sample_peak(series, sign, margin, reach, t):  # pragma: no cover - compiled
    """The largest sample of ``sign`` x ``series`` (T, C) and its refinement windows: (value,
    sample, the row there, lo, hi), lo and hi the times ``reach`` samples either side of every
    candidate (:func:`_candidate_kernel`'s rule on the signed series): ``np.argmax``'s first
    maximum, the products and the threshold top - margin |top| of the numpy steps, to the bit.
    The value is NaN where a sample is (the caller then takes numpy's path)."""
    n_t, n_c = series.shape
    top, at = sign * series[0, 0], 0
    row_top = np.empty(n_t)  # each sample's largest value: rows below the threshold are skipped
    for k in range(n_t):
        best = sign * series[k, 0]
        for c in range(n_c):
            v = sign * series[k, c]
            if v != v:
                return math.nan, 0, np.empty(0), np.empty(0), np.empty(0)
            if v > top:
                top, at = v, k * n_c + c
            best = max(best, v)
        row_top[k] = best
    k_top = at // n_c
    row = np.empty(n_c)
    for c in range(n_c):
        row[c] = sign * series[k_top, c]
    threshold = top - margin * abs(top)
    mark = np.zeros(n_t, np.bool_)
    for k in range(n_t):
        if not row_top[k] >= threshold:  # no value of this sample reaches it
            continue
        for c in range(n_c):
            v = sign * series[k, c]
            if v >= threshold and (k == 0 or v >= sign * series[k - 1, c]):
                if k == n_t - 1 or v > sign * series[k + 1, c]:
                    mark[k] = True
                    break
    ks = np.flatnonzero(mark)
    lo, hi = np.empty(len(ks)), np.empty(len(ks))
    for i in range(len(ks)):
        lo[i] = t[max(ks[i] - reach, 0)]
        hi[i] = t[min(ks[i] + reach, n_t - 1)]
    return top, k_top, row, lo, hi


def _refine_compiled(traj: Trajectory, out: list, state: list) -> None:
    """The :data:`REFINE_STAGES` stages of the peaks ``state`` [(index into ``out``, pick, sign,
    measure, lo, hi)], ``out[index]`` = [value, time, row] raised where a stage finds more: one
    dense-output call (``Trajectory.states_at``, the velocities only at the points of the peaks
    that read them) and one :func:`_refine_stage` call a stage."""
    net = traj.network
    lo = np.concatenate([job[4] for job in state])
    hi = np.concatenate([job[5] for job in state])
    woff = np.cumsum([0] + [len(job[4]) for job in state]).astype(np.int64)
    rows = [out[job[0]][2] for job in state]
    coff = np.cumsum([0] + [len(r) for r in rows]).astype(np.int64)
    best = np.array([out[job[0]][0] for job in state])
    best_t = np.array([out[job[0]][1] for job in state])
    best_row = np.concatenate(rows).astype(float)
    kind = np.array([job[1] for job in state], np.int64)
    sign = np.array([job[2] for job in state], float)
    total = np.array([job[3] == "total" for job in state])
    u = np.linspace(0.0, 1.0, REFINE_POINTS)
    consts = _refine_constants(net)
    law = _refine_law(traj)
    need_v = total & (kind != CLEARANCE)  # the peaks that read velocities: dampers, moments
    pieces = dense_pieces(traj)
    if pieces is not None:  # every stage, its dense output too, in one compiled call
        _refine_all(
            *pieces, lo, hi, woff, u, kind, sign, total, need_v, best, best_t, best_row, coff,
            REFINE_KEEP, REFINE_STAGES, law, *consts,
        )  # fmt: skip
    times = (lo[:, None] + (hi - lo)[:, None] * u).ravel()
    for _ in range(REFINE_STAGES if pieces is None else 0):
        x, v = traj.states_at(times, np.repeat(need_v, np.diff(woff) * REFINE_POINTS))
        lo, hi, woff, times = _refine_stage(
            np.ascontiguousarray(x), np.ascontiguousarray(v), times, lo, hi, woff, u, kind, sign,
            total, best, best_t, best_row, coff, REFINE_KEEP, law, *consts,
        )  # fmt: skip
    for j, job in enumerate(state):
        if best[j] > out[job[0]][0]:
            out[job[0]] = [float(best[j]), float(best_t[j]), best_row[coff[j] : coff[j + 1]]]


@njit(cache=True)
def _refine_all(ts, t_old, h, y_old, q, n_nodes, lo, hi, woff, u, kind, sign, total, need_v, best,
                best_t, best_row, coff, keep, stages, law, members, joint, stresses,
                clearance):  # fmt: skip  # pragma: no cover - compiled
    """:func:`_refine_compiled`'s stages in one call over a compiled run's dense-output pieces
    (``trajectory.dense_pieces``): each stage's grid (the numpy form's lo + (hi - lo) u), its
    dense states (``Trajectory.states_at``'s piece search and :func:`_dense_kernel`, the
    velocities at the points of the peaks ``need_v``) and :func:`_refine_stage`; ``best``,
    ``best_t`` and ``best_row`` raised in place. The same numbers as the stage-by-stage loop."""
    n_p = len(u)
    times = np.empty(len(lo) * n_p)
    for w in range(len(lo)):
        span = hi[w] - lo[w]
        for p in range(n_p):
            times[w * n_p + p] = lo[w] + span * u[p]
    for _ in range(stages):
        need = np.empty(len(times), np.bool_)
        for j in range(len(kind)):
            need[woff[j] * n_p : woff[j + 1] * n_p] = need_v[j]
        seg = np.searchsorted(ts, times) - 1
        for i in range(len(seg)):
            seg[i] = min(max(seg[i], 0), len(h) - 1)
        x, v = _dense_kernel(seg, times, t_old, h, y_old, q, n_nodes, need)
        lo, hi, woff, times = _refine_stage(x, v, times, lo, hi, woff, u, kind, sign, total, best,
                                            best_t, best_row, coff, keep, law, members, joint,
                                            stresses, clearance)  # fmt: skip


@lru_cache(maxsize=128)
def _refine_constants(net: Network) -> tuple:
    """What :func:`_refine_stage` reads of a design: (members, joints, stresses, clearance), each a
    tuple of the shared kernels' arguments, as their wrappers pass them."""
    nj = len(net.joints)
    joints = np.asarray(net.joints, np.int64).reshape(nj, 3)

    def floats(a, n):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), (n,)))

    members = (
        *_member_constants(net),
        net.string_damping_law == "cable",
        np.ascontiguousarray(net.is_string, np.bool_),
        np.ascontiguousarray(net.rods, np.int64),
    )
    joint = (
        joints,
        *(np.ascontiguousarray(c, float) for c in _joint_constants(net)),
        floats(net.joint_rest_angle, nj),
        floats(net.joint_material_stiffness, nj) if nj else np.zeros(0),
    )
    s_idx, r_idx = net.strings, net.rods
    stresses = (
        np.ascontiguousarray(s_idx, np.int64),
        np.ascontiguousarray(r_idx, np.int64),
        np.asarray(net.area[s_idx], float),
        np.asarray(net.area[r_idx], float),
        np.asarray(net.joint_radius, float).reshape(nj) if nj else np.zeros(0),
        np.asarray(net.joint_second_moment, float).reshape(nj) if nj else np.zeros(0),
        *(np.ascontiguousarray(m, np.int64) for m in _node_maps(net)),
    )
    clearance = _clearance_constants(net) or (
        np.zeros((0, 3), np.int64),
        np.zeros(4, np.int64),
        False,
        0.0,
        0,
    )
    return members, joint, stresses, clearance


def _refine_law(traj: Trajectory) -> tuple:
    """A string law's arguments of :func:`_refine_stage`: (on, sample times, the samples'
    (eps_max, broken) history, the strings, their rest lengths and areas, the law's table and
    unloading), as :func:`_loads_in` reads them (empty arrays without a law)."""
    net = traj.network
    law = net.string_law
    s = np.ascontiguousarray(net.strings, np.int64)
    if law is None:
        empty, zeros = np.zeros((0, len(s))), np.zeros(len(s))
        t = np.ascontiguousarray(traj.t, float)
        return (False, t, empty, empty.astype(np.bool_), s, zeros, zeros, np.zeros(2),
                np.zeros(2), False, 0.0, 0.0)  # fmt: skip
    eps_max, broken = _law_history_of(traj)
    return (
        True,
        np.ascontiguousarray(traj.t, float),
        np.ascontiguousarray(eps_max, float),
        np.ascontiguousarray(broken, np.bool_),
        s,
        np.asarray(net.rest_length[s], float),
        np.asarray(net.area[s], float),
        np.asarray(law.strain, float),
        np.asarray(law.stress_Pa, float),
        law.unloading == "linear_set",
        float(law.set_fraction),
        float(law.break_strain),
    )


@njit(cache=True)
def _axial_at(kind, total, x, v, t, law, members):  # pragma: no cover - compiled
    """The axial forces (m, M) that the series ``kind`` of one peak reads at dense-output points
    (m, N, 3) at times ``t``, in its measure (``total``: with the dampers), the other members'
    left zero: the strings for a string peak (with the string law's history there,
    :func:`_law_state_at`), the rods for a rod, node or joint-node peak, none for a bending peak.
    Each force is :func:`member_forces`' arithmetic in its order (the member kernel's length,
    Hooke force and damper rate; the law's strain (L - L0) / L0 and force A sigma; then the cable
    damping (c Ldot F) / sqrt(F^2 + (c Ldot)^2), F the capped spring force), the same bits."""
    ends, stiffness, rest, floor, damping, cable, is_string, _ = members
    on, t_s, eps_hist, broken_hist, s_idx, rest_s, area_s, e, s, linear_set, set_f, brk = law
    m = x.shape[0]
    out = np.zeros((m, ends.shape[0]))
    if kind == 0:
        cols = s_idx
    elif kind == 1 or kind == 3 or kind == 4:
        cols = members[7]
    else:
        return out
    n_c = len(cols)
    length = np.empty((m, n_c))
    damper = np.empty((m, n_c))
    for i in range(m):
        for c in range(n_c):
            mm = cols[c]
            p, q = ends[mm, 0], ends[mm, 1]
            d0, d1, d2 = x[i, q, 0] - x[i, p, 0], x[i, q, 1] - x[i, p, 1], x[i, q, 2] - x[i, p, 2]
            ell = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            length[i, c] = ell
            out[i, mm] = stiffness[mm] * max(ell - rest[mm], floor[mm])
            if total:
                w0, w1, w2 = (
                    v[i, q, 0] - v[i, p, 0],
                    v[i, q, 1] - v[i, p, 1],
                    v[i, q, 2] - v[i, p, 2],
                )
                damper[i, c] = damping[mm] * ((w0 * d0 + w1 * d1 + w2 * d2) / ell)
    if kind == 0 and on:
        k = np.searchsorted(t_s, t)  # side "left", as _law_state_at
        eps = np.empty(m * n_c)
        eps_max = np.empty(m * n_c)
        broken = np.empty(m * n_c, np.bool_)
        for i in range(m):
            ki = min(max(k[i], 0), len(t_s) - 1)
            for c in range(n_c):
                eps[i * n_c + c] = (length[i, c] - rest_s[c]) / rest_s[c]
                eps_max[i * n_c + c] = eps_hist[ki, c]
                broken[i * n_c + c] = broken_hist[ki, c]
        sig = _law_kernel(eps, eps_max, broken, e, s, linear_set, set_f, brk)
        for i in range(m):
            for c in range(n_c):
                out[i, cols[c]] = area_s[c] * sig[i * n_c + c]
    if total:
        for i in range(m):
            for c in range(n_c):
                mm = cols[c]
                visc = damper[i, c]
                if cable and is_string[mm]:
                    visc = _cable_damper(out[i, mm], visc)
                out[i, mm] = out[i, mm] + visc
    return out


@njit(cache=True)
def _job_values(kind, total, x, v, t, law, members, joint, stresses, clearance):  # pragma: no cover
    """The series ``kind`` (0-4: :func:`stress_from_loads`'s; 5: :data:`CLEARANCE`) of one
    peak's points in its measure (``total``: dampers and simulated moments; else Hooke forces and
    the elastic moments |theta| xi_mat), (m, C): only what the series reads is evaluated (the
    axial forces of :func:`_axial_at`; the joint kernels for the series that read moments, as
    :func:`_loads_in` asks for them); the rest is left zero and never read."""
    if kind == 5:
        faces, props, flip, radius, n_shell = clearance
        return _clearance_kernel(x, faces, props, flip, radius, n_shell)
    m, n_j = x.shape[0], joint[0].shape[0]
    tension = _axial_at(kind, total, x, v, t, law, members)
    moment = np.zeros((m, n_j))
    if kind >= 2 and n_j > 0:
        moment = _job_moments(total, x, v, joint)
    return _series_kernel(kind, tension, moment, *stresses)


@njit(cache=True)
def _job_moments(total, x, v, joint):  # pragma: no cover - compiled
    """The joint moments a peak's points read in its measure (:func:`_job_values`' arithmetic):
    the simulated moments (``total``) or the elastic |theta| xi_mat."""
    joints, j_rest, alpha, beta, xi, c, angle_rest, xi_mat = joint
    if total:
        return joint_moment_kernel(x, v, joints, j_rest, alpha, beta, xi, c)[0]
    return np.abs(_angle_kernel(x, joints, angle_rest)) * xi_mat


@njit(cache=True, inline="always")
def _same_points(times, a, b, at):  # pragma: no cover - compiled
    """Whether ``times[a:b]`` are the points ``times[at[0]:at[1]]`` (the same values)."""
    if at[0] < 0 or at[1] - at[0] != b - a:
        return False
    for i in range(b - a):
        if times[a + i] != times[at[0] + i]:
            return False
    return True


@njit(cache=True)
def _series_kernel(kind, tension, moment, s_idx, r_idx, a_s, a_r, radius, second, rods_at,
                   joints_at, rods_at_joint):  # fmt: skip  # pragma: no cover - compiled
    """The series ``kind`` of :func:`_stress_kernel` alone (0 string, 1 rod, 2 bending, 3 joint
    node, 4 node), its expressions: the same bits."""
    n_t, n_r, n_j = tension.shape[0], len(r_idx), len(second)
    width = (len(s_idx), n_r, n_j, n_j, len(rods_at))[kind]
    out = np.empty((n_t, width))
    abs_rod = np.zeros(n_r + 1)  # the last entry: the padding column's zero
    bend = np.zeros(n_j + 1)
    for t in range(n_t):
        if kind == 0:
            for c in range(width):
                out[t, c] = max(tension[t, s_idx[c]], 0.0) / a_s[c]
            continue
        for c in range(n_r):
            abs_rod[c] = abs(-tension[t, r_idx[c]] / a_r[c])
            if kind == 1:
                out[t, c] = -tension[t, r_idx[c]] / a_r[c]
        if kind == 1:
            continue
        for q in range(n_j):
            bend[q] = moment[t, q] * radius[q] / second[q]
            if kind == 2:
                out[t, q] = bend[q]
        if kind == 4:
            for i in range(width):
                top_r = _largest_at(abs_rod, rods_at, i)
                top_b = _largest_at(bend, joints_at, i)
                out[t, i] = top_r + top_b
        elif kind == 3:
            for q in range(n_j):
                top_r = _largest_at(abs_rod, rods_at_joint, q)
                out[t, q] = bend[q] + top_r
    return out


@njit(cache=True)
def _refine_stage(x, v, times, lo, hi, woff, u, kind, sign, total, best, best_t, best_row, coff,
                  keep, law, members, joint, stresses, clearance):  # fmt: skip # pragma: no cover
    """One refinement stage of every peak: the points ``times`` (each peak's windows ``lo``/``hi``
    from ``woff``, :data:`REFINE_POINTS` each) and the dense output there (x, v); per peak its
    series there (:func:`_job_values`), the best point and the next
    windows (:func:`_stage_best`), and its ``best``/``best_t``/``best_row`` raised where the stage
    found more (in place). Returns the next stage's (lo, hi, woff, times)."""
    n_job, n_p = len(kind), len(u)
    new_lo, new_hi = np.empty(len(lo)), np.empty(len(lo))
    new_off = np.zeros(n_job + 1, np.int64)
    n_m, n_j = members[0].shape[0], joint[0].shape[0]
    # per measure (0 elastic, 1 total): the last job's rod forces and joint moments and its points
    # (a bending, node and joint-node peak often refine the same points: computed once)
    rods_of = [np.zeros((0, n_m)), np.zeros((0, n_m))]
    moments_of = [np.zeros((0, n_j)), np.zeros((0, n_j))]
    rods_at, moments_at = np.full((2, 2), -1, np.int64), np.full((2, 2), -1, np.int64)
    for j in range(n_job):
        w0, w1 = woff[j], woff[j + 1]
        a, b = w0 * n_p, w1 * n_p
        kj, tj = kind[j], 1 if total[j] else 0
        if kj == CLEARANCE:
            values = _job_values(kj, total[j], x[a:b], v[a:b], times[a:b], law, members, joint,
                                 stresses, clearance)  # fmt: skip
        else:
            rods = kj == 1 or kj == 3 or kj == 4  # the series that read the rods' forces
            if rods and _same_points(times, a, b, rods_at[tj]):
                tension = rods_of[tj]
            else:
                tension = _axial_at(kj, total[j], x[a:b], v[a:b], times[a:b], law, members)
                if rods:
                    rods_of[tj], rods_at[tj, 0], rods_at[tj, 1] = tension, a, b
            moment = np.zeros((b - a, n_j))
            if kj >= 2 and n_j > 0:
                if _same_points(times, a, b, moments_at[tj]):
                    moment = moments_of[tj]
                else:
                    moment = _job_moments(total[j], x[a:b], v[a:b], joint)
                    moments_of[tj], moments_at[tj, 0], moments_at[tj, 1] = moment, a, b
            values = _series_kernel(kj, tension, moment, *stresses)
        tt = np.ascontiguousarray(times[a:b]).reshape(w1 - w0, n_p)
        value, w, p, nlo, nhi = _stage_best(values, sign[j], tt, lo[w0:w1], hi[w0:w1], keep)
        if value > best[j]:
            best[j], best_t[j] = value, tt[w, p]
            r = w * n_p + p
            for col in range(coff[j + 1] - coff[j]):
                best_row[coff[j] + col] = sign[j] * values[r, col]
        k = new_off[j]
        new_lo[k : k + len(nlo)] = nlo
        new_hi[k : k + len(nhi)] = nhi
        new_off[j + 1] = k + len(nlo)
    n_w = new_off[n_job]
    nxt = np.empty(n_w * n_p)
    for w in range(n_w):
        span = new_hi[w] - new_lo[w]
        for p in range(n_p):
            nxt[w * n_p + p] = new_lo[w] + span * u[p]
    return new_lo[:n_w], new_hi[:n_w], new_off, nxt


def _refined_peaks_reference(
    traj: Trajectory, jobs: list, measure: str = DEFAULT_STRESS_MEASURE, margin: float | None = None
) -> list[tuple[float, float, int]]:
    """:func:`_refined_peaks` in Python: a stage's grids of every peak, in both measures, go
    through one dense-output and member-force evaluation (:func:`_loads_in`), the stresses once
    per stage and measure, one compiled best-point call per peak (:func:`_stage_best`); any
    ``pick`` (a callable too). The reference of the compiled refinement."""
    t = traj.t
    out, state = [], []
    for series, pick, sign, *own in jobs:
        flat = sign * series
        k, col = np.unravel_index(int(np.argmax(flat)), flat.shape)
        out.append([float(flat[k, col]), float(t[k]), flat[k]])  # the row at the peak
        if traj.dense is None or len(t) < 2:
            continue
        ks = _candidate_samples(flat, PEAK_MARGIN if margin is None else margin)
        lo = t[np.maximum(ks - REFINE_REACH, 0)]
        hi = t[np.minimum(ks + REFINE_REACH, len(t) - 1)]
        state.append((len(out) - 1, pick, sign, own[0] if own else measure, lo, hi))
    u = np.linspace(0.0, 1.0, REFINE_POINTS)
    for _ in range(REFINE_STAGES if state else 0):
        grids = [lo[:, None] + (hi - lo)[:, None] * u for *_, lo, hi in state]
        measures = tuple(sorted({job[3] for job in state}))
        bounds = np.cumsum([0] + [g.size for g in grids])
        rows = {m: np.zeros(bounds[-1], bool) for m in measures}  # where a job reads moments
        span = {}  # per measure, the points of its jobs: [first, last)
        for (_, pick, _, meas, *_), a, b in zip(state, bounds[:-1], bounds[1:]):
            rows[meas][a:b] = pick not in _AXIAL_ONLY and pick != CLEARANCE
            span[meas] = (min(span.get(meas, (a, b))[0], a), b)
        x, loads = _loads_in(traj, np.concatenate([g.ravel() for g in grids]), measures, rows)
        stresses = {}  # stress_from_loads over a measure's points, once per stage and measure
        following = []
        for (i, pick, sign, meas, lo, hi), tt, a, b in zip(state, grids, bounds[:-1], bounds[1:]):
            tension, moment = loads[meas]
            if pick == CLEARANCE:
                values = prop_clearance(traj.network, x[a:b])
            elif isinstance(pick, int):
                first, last = span[meas]
                if meas not in stresses:
                    stresses[meas] = stress_from_loads(
                        traj.network, tension[first:last], moment[first:last]
                    )
                values = stresses[meas][pick][a - first : b - first]
            else:
                values = pick(x[a:b], tension[a:b], moment[a:b])
            value, w, j, lo, hi = _stage_best(
                np.ascontiguousarray(np.asarray(values, float).reshape(tt.size, -1)),
                float(sign),
                tt,
                lo,
                hi,
                REFINE_KEEP,
            )
            if value > out[i][0]:
                out[i] = [value, float(tt[w, j]), sign * values[w * REFINE_POINTS + j]]
            following.append((i, pick, sign, meas, lo, hi))
        state = following
    return [(job[2] * v, tb, _tie_column(row, v)) for (v, tb, row), job in zip(out, jobs)]


@dataclass
class StressReport:
    """Peaks, design checks and the critical member of one trajectory."""

    peaks: dict
    peak_times_s: dict
    peak_members: dict
    checks: dict
    critical_member: dict
    max_stress_Pa: float
    max_stress_member: str
    max_stress_node: int
    solve_time_s: float
    info: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks.values())

    def to_dict(self) -> dict:
        return {
            "passed": self.passed,
            "peaks": {k: report_number(v) for k, v in self.peaks.items()},
            "peak_times_s": self.peak_times_s,
            "peak_members": self.peak_members,
            "checks": {k: c.to_dict() for k, c in self.checks.items()},
            "critical_member": self.critical_member,
            "max_stress_Pa": report_number(self.max_stress_Pa),
            "max_stress_member": self.max_stress_member,
            "max_stress_node": self.max_stress_node,
            "solve_time_s": self.solve_time_s,
            **self.info,
        }

    def text(self) -> str:
        p = self.peaks
        measure = self.info.get("stress_measure", DEFAULT_STRESS_MEASURE)
        both = (
            f"; bending {p['bending_stress_elastic_Pa'] / 1e6:.2f} MPa elastic, "
            f"{p['bending_stress_total_Pa'] / 1e6:.2f} MPa total with the dampers; node "
            f"{p['node_stress_elastic_Pa'] / 1e6:.2f} / {p['node_stress_total_Pa'] / 1e6:.2f} MPa"
            if "bending_stress_total_Pa" in p
            else ""
        )
        lines = [
            f"{self.info.get('vehicle', '')} {self.info.get('scenario', '')}".strip(),
            f"  backend {self.info.get('backend', '?')}, {self.info.get('samples', 0)} samples to "
            f"t = {self.info.get('end_time_s', 0) * 1e3:.2f} ms ({self.info.get('status', '')}), "
            f"solve {self.solve_time_s:.3f} s"
            + (
                f" (+ {self.info['compile_time_s']:.1f} s compiling or loading the node model's "
                "kernels, once per process)"
                if self.info.get("compile_time_s")
                else ""
            ),
            *(
                [
                    f"  properties {self.info['properties']}: the catalog's best estimates, "
                    "safety factors 1, dynamic buckling (docs/validation.md)"
                ]
                if "properties" in self.info
                else []
            ),
            f"  peaks ({measure} stress{both}):",
            f"    string tension   {p['string_force_N']:9.2f} N    stress "
            f"{p['string_stress_Pa'] / 1e6:8.2f} MPa   ({self.peak_members['string']})",
            f"    rod compression  {p['rod_force_N']:9.2f} N    stress "
            f"{p['rod_stress_Pa'] / 1e6:8.2f} MPa   ({self.peak_members['rod']})",
            f"    bending stress                 {p['bending_stress_Pa'] / 1e6:8.2f} MPa   "
            f"({self.peak_members['bending']})",
            f"    node stress                    {p['node_stress_Pa'] / 1e6:8.2f} MPa   "
            f"({self.peak_members['node']})",
            f"    joint node stress              {p['joint_node_stress_Pa'] / 1e6:8.2f} MPa   "
            f"({self.peak_members['joint_node']})",
        ]
        if p.get("min_prop_clearance_m") is not None:
            lines.append(f"    min prop clearance {p['min_prop_clearance_m'] * 1e3:8.2f} mm")
        if "string_law" in self.info:
            broken = self.info["strings_broken"]
            lines.append(
                f"  string law: {self.info['string_law']}; strings broken: "
                + (
                    ", ".join(f"{b['string']} at {b['t_s'] * 1e3:.3f} ms" for b in broken)
                    if broken
                    else "none"
                )
            )
        lines.append("  checks:")
        for name, c in self.checks.items():
            lines.append(
                f"    {'PASS' if c.passed else 'FAIL'}  {name:<18} margin {c.margin * 100:+8.1f} "
                f"%   ({c.member}; {c.equation})"
            )
        cm = self.critical_member
        lines.append(
            f"  critical: {cm['member']} in check '{cm['check']}', margin "
            f"{cm['margin'] * 100:+.1f} %"
        )
        lines.append(f"  overall: {'PASS' if self.passed else 'FAIL'}")
        lines += [f"  WARNING: {w}" for w in self.info.get("warnings", [])]
        return "\n".join(lines)


def resample(traj: Trajectory, interval_s: float) -> Trajectory:
    """The trajectory seen only at output points every ``interval_s`` (no dense output), as the
    paper's released code reads its peaks; for reporting how much that misses."""
    if not (math.isfinite(interval_s) and interval_s > 0):
        raise ValueError(f"output interval = {interval_s!r} s is out of range; allowed (0, inf) s")
    ts = np.arange(0.0, traj.t[-1] + 1e-15, interval_s)
    if traj.dense is not None:
        x, v = traj.dense(ts)
    else:
        k = np.clip(np.searchsorted(traj.t, ts), 0, len(traj.t) - 1)
        x, v, ts = traj.x[k], traj.v[k], traj.t[k]
    contact = np.zeros_like(x)
    out = Trajectory.from_states(
        traj.network,
        ts,
        x,
        v,
        contact,
        scenario=traj.scenario,
        backend=traj.backend,
        solve_time_s=traj.solve_time_s,
        status=traj.status,
        extras=dict(traj.extras),
    )
    return out


def analyze(
    traj: Trajectory, output_interval_s: float | None = None, measure: str = DEFAULT_STRESS_MEASURE
) -> StressReport:
    """Stress peaks, design checks (every check of :data:`tensegrity_mj.checks.CHECKS`: Eqs.
    StringStressLimit, RodStressLimit with Euler buckling RodBucklingLimit, RodJointStressLimit,
    exposure) and the critical member of a trajectory.

    Args:
        traj: a trajectory from either backend.
        output_interval_s: None (default) for true peaks; a time step to read peaks only at output
            points spaced that far apart, as the paper's released code does.
        measure: the stress measure the peaks and checks use, "elastic" (default) or "total" (see
            the module docstring). ``peaks`` also carries ``bending_stress_{elastic,total}_Pa`` and
            ``node_stress_{elastic,total}_Pa`` whichever is chosen; ``info["stress_measure"]``
            names the one the checks judged with.
    """
    check_measure(measure)
    if output_interval_s is not None:
        traj = resample(traj, output_interval_s)
    hist = stress_history(traj, measure)
    peaks, times, where, max_node = _stress_peaks(traj, hist, measure)
    checks = run_checks(CheckInputs(traj, hist.string, hist.rod, hist.joint_node, peaks, where))
    for check in checks.values():
        peaks.update(check.report_peaks)
    crit = min(checks.values(), key=lambda c: c.margin)
    return StressReport(
        peaks=peaks,
        peak_times_s=times,
        peak_members=where,
        checks=checks,
        critical_member={
            "check": crit.name,
            "member": crit.member,
            "margin": report_number(crit.margin),
        },
        max_stress_Pa=peaks["node_stress_Pa"],
        max_stress_member=_max_stress_member(traj, hist, max_node, times["node"]),
        max_stress_node=max_node,
        solve_time_s=float(traj.solve_time_s),
        info=_report_info(traj, measure, times["node"]),
    )


def _peak_jobs(series: dict, measure: str, extra: dict | None = None) -> tuple[list, list]:
    """(keys, jobs) of :func:`_refined_peaks` for stress histories ``{key: (history, which)}``
    and ``extra`` jobs ``{key: (series, pick, sign)}`` in one measure; histories without columns
    are left out (:func:`_found` gives them (0, 0, None))."""
    keys = [k for k, (h, _) in series.items() if h.shape[-1]]
    jobs = [(series[k][0], series[k][1], 1.0, measure) for k in keys]  # an int: stress_from_loads
    extra = extra or {}
    return keys + list(extra), jobs + [(*job, measure) for job in extra.values()]


def _found(series: dict, extra: dict, keys: list, results: list) -> dict:
    """``{key: (value, time, column)}`` of every key of ``series`` and ``extra``."""
    found = dict(zip(keys, results))
    return {k: found.get(k, (0.0, 0.0, None)) for k in list(series) + list(extra or {})}


def _stress_peaks(traj: Trajectory, hist: StressHistory, measure: str) -> tuple:
    """The report's peaks (``peaks``: Pa, N, m), their times (s) and members, and the node of the
    largest node stress, in the order the report lists them; both measures' peaks are refined
    together (:func:`_refined_peaks`)."""
    net = traj.network
    names = net.member_names
    peaks, times, where = {}, {}, {}
    columns = {
        "string": ([names[k] for k in net.strings], net.area[net.strings]),
        "rod": ([names[k] for k in net.rods], net.area[net.rods]),
        "bending": (net.joint_names, None),
        "node": ([f"node_{c}" for c in range(net.n_nodes)], None),
        "joint_node": (net.joint_names, None),
    }
    series = {
        "string": (hist.string, 0),
        "rod": (hist.rod, 1),
        "bending": (hist.bending, 2),
        "node": (hist.node, 4),
        "joint_node": (hist.joint_node, 3),
    }
    extra = {}
    if hist.clearance is not None:  # a smallest value: the peak of its negative, refined alike
        extra["clearance"] = (hist.clearance, CLEARANCE, -1.0)
    other = STRESS_MEASURES[1 - STRESS_MEASURES.index(measure)]
    other_hist = stress_history(traj, other, clearance=False)
    other_series = {"bending": (other_hist.bending, 2), "node": (other_hist.node, 4)}
    if measure != "total":
        other_series.update(string=(other_hist.string, 0), rod=(other_hist.rod, 1))
    keys, jobs = _peak_jobs(series, measure, extra)
    other_keys, other_jobs = _peak_jobs(other_series, other)
    results = _refined_peaks(traj, jobs + other_jobs, measure)
    found = _found(series, extra, keys, results[: len(jobs)])
    other_found = _found(other_series, {}, other_keys, results[len(jobs) :])
    max_node = 0
    for key in ("string", "rod", "bending", "node"):
        v, t, c = found[key]
        cols, area = columns[key]
        peaks[f"{key}_stress_Pa"], times[key] = v, t
        where[key] = "none" if c is None else cols[c]
        if area is not None:
            peaks[f"{key}_force_N"] = 0.0 if c is None else v * area[c]
        if key == "node":
            max_node = int(c)
    peaks.update(_both_measures_peaks(traj, peaks, measure, other_found))
    peaks.update(_spring_share(traj))
    if "clearance" in found:
        v, t, c = found["clearance"]
        peaks["min_prop_clearance_m"] = v
        times["clearance"], where["clearance"] = t, f"prop_{c}"
    else:
        peaks["min_prop_clearance_m"] = None
    v, t, c = found["joint_node"]
    peaks["joint_node_stress_Pa"], times["joint_node"] = v, t
    where["joint_node"] = "none" if c is None else net.joint_names[c]
    return peaks, times, where, max_node


def _both_measures_peaks(traj: Trajectory, peaks: dict, measure: str, found: dict) -> dict:
    """Both measures' bending and node peaks, whichever judged (docs/stress.md), and the member
    force peaks with their dampers (the total measure's string and rod peaks, refined alike):
    ``found`` holds the other measure's refined peaks."""
    net = traj.network
    other = STRESS_MEASURES[1 - STRESS_MEASURES.index(measure)]
    out = {
        f"bending_stress_{measure}_Pa": peaks["bending_stress_Pa"],
        f"node_stress_{measure}_Pa": peaks["node_stress_Pa"],
        f"bending_stress_{other}_Pa": found["bending"][0],
        f"node_stress_{other}_Pa": found["node"][0],
    }
    if measure == "total":
        out["string_force_with_damper_N"] = peaks["string_force_N"]
        out["rod_force_with_damper_N"] = peaks["rod_force_N"]
        return out
    for key, idx in (("string", net.strings), ("rod", net.rods)):
        v, _, c = found[key]
        out[f"{key}_force_with_damper_N"] = 0.0 if c is None else v * net.area[idx[c]]
    return out


def _spring_share(traj: Trajectory) -> dict:
    """Share of the simulated joint spring in the simulated moment at the largest moment: how much
    of the "total" bending is the dashpot's (nothing without joints)."""
    net = traj.network
    if not len(net.joints):
        return {}
    k_b, q_b = np.unravel_index(int(np.argmax(traj.joint_moment)), traj.joint_moment.shape)
    spring = abs(net.joint_stiffness[q_b] * traj.joint_angles[k_b, q_b])  # joint_angles' bits
    return {"bending_spring_share": float(spring / max(traj.joint_moment[k_b, q_b], 1e-30))}


def _max_stress_member(traj: Trajectory, hist: StressHistory, node: int, t_peak: float) -> str:
    """Which member carries the largest node stress: the bending joint there if its bending is
    more than half the node's stress at the peak, else the rod piece of the largest axial stress
    there."""
    net = traj.network
    joints_here, rods_here, cols = _members_at_node(net)[node]
    k_t = int(np.argmin(np.abs(traj.t - t_peak)))
    if joints_here and hist.bending[k_t, joints_here].max() > 0.5 * hist.node[k_t, node]:
        return net.joint_names[joints_here[int(np.argmax(hist.bending[k_t, joints_here]))]]
    if not cols:
        return "none"
    return net.member_names[rods_here[int(np.argmax(np.abs(hist.rod[k_t, cols])))]]


@lru_cache(maxsize=128)
def _members_at_node(net: Network) -> list[tuple[list, list, list]]:
    """Per node, what :func:`_max_stress_member` looks at: (its joints, the rod pieces touching
    it, their columns in ``net.rods``), once per design."""
    r_idx = list(net.rods)
    out = []
    for node in range(net.n_nodes):
        joints_here = [q for q, j in enumerate(net.joints) if j[1] == node]
        rods_here = [k for k in r_idx if node in net.members[k]]
        out.append((joints_here, rods_here, [r_idx.index(k) for k in rods_here]))
    return out


def _strain_warnings(traj: Trajectory) -> tuple[float, list[str]]:
    """The largest member strain of the run and, beyond :data:`MAX_MODEL_STRAIN`, the warning that
    the run has left the model's assumptions."""
    net = traj.network
    largest, m_s, worst = _strain_kernel(
        np.ascontiguousarray(traj.member_lengths, float),
        np.ascontiguousarray(np.broadcast_to(np.asarray(net.rest_length, float), net.n_members)),
        np.ascontiguousarray(net.is_string, np.bool_),
        np.zeros(net.n_members, np.bool_)
        if net.is_mount is None
        else np.ascontiguousarray(net.is_mount, np.bool_),
        net.string_law is not None,
    )
    warnings = []
    if worst > MAX_MODEL_STRAIN:
        warnings.append(
            f"member {net.member_names[m_s]} reaches {worst * 100:.0f} % strain (model "
            f"limit {MAX_MODEL_STRAIN * 100:.0f} %): the run has left the linear-spring model's "
            "assumptions and every member material has failed long before; these numbers are not "
            "predictions (lower the impact speed)"
        )
    return largest, warnings


@njit(cache=True)
def _strain_kernel(length, rest, is_string, is_mount, law):  # pragma: no cover - compiled
    """:func:`_strain_warnings`' strains (T, M) in one pass: the stretch (L - L0) / L0, a string's
    max(stretch, 0) (slack is unstrained), a rod's |stretch|, 0 for a mount; their largest
    value; and, with the strings left out under a string law (which holds to its break), the
    member of the largest and that value (numpy's first maximum in row-major order, a NaN
    winning as in ``np.argmax``, NaN propagating as in ``max``). Returns (largest, member,
    value)."""
    n_t, n_m = length.shape
    largest, worst, at = -math.inf, -math.inf, 0
    largest_nan = worst_nan = False
    row = np.empty(n_m)
    for k in range(n_t):
        for m in range(n_m):  # branch-free, so that it runs in SIMD lanes
            stretch = (length[k, m] - rest[m]) / rest[m]
            slack = stretch if (stretch > 0.0 or stretch != stretch) else 0.0
            strain = slack if is_string[m] else abs(stretch)
            row[m] = 0.0 if is_mount[m] else strain
        for m in range(n_m):
            strain = row[m]
            if strain != strain:
                largest_nan = True
            elif strain > largest:
                largest = strain
            if law and is_string[m]:
                strain = 0.0
            if worst_nan:
                continue
            if strain != strain:
                worst_nan, worst, at = True, strain, m
            elif strain > worst or (k == 0 and m == 0):
                worst, at = strain, m
    return (math.nan if largest_nan else largest), at, worst


def _report_info(traj: Trajectory, measure: str, max_stress_time_s: float) -> dict:
    """The report's description of the run: vehicle, backend, scenario, measure, allowables."""
    net = traj.network
    scen = traj.scenario
    max_strain, warnings = _strain_warnings(traj)
    info = {
        "max_member_strain": max_strain,
        "warnings": warnings,
        "vehicle": net.name,
        "network_kind": net.kind,
        "backend": traj.backend,
        "status": traj.status,
        "samples": int(len(traj.t)),
        "end_time_s": float(traj.t[-1]),
        "scenario": (f"{scen.kind} at {scen.speed_mps:g} m/s" if scen is not None else ""),
        "stress_measure": measure,
        "bending_stiffness_factor": net.bending_stiffness_factor,
        "bending_factors": net.bending_factors,
        "buckling_stress_Pa": report_number(_rod_buckling_stress(net).min()),
        "allowable_Pa": {
            "string": (
                report_number(string_design_material(net).yield_strength_Pa)
                if len(net.strings)
                else None
            ),
            "rod": report_number(net.rod_material.yield_strength_Pa),
        },
        "max_stress_time_s": max_stress_time_s,
    }
    if net.string_law is not None:  # the tabulated law, and which strings it broke and when
        info["string_law"] = f"{net.string_law.material} (catalog, {net.string_law.unloading})"
        info["strings_broken"] = traj.derived(
            "strings_broken", lambda: strings_broken(net, traj.t, traj.member_lengths)
        )
    if traj.extras.get("compile_time_s"):  # the node model's first run: not part of solve_time_s
        info["compile_time_s"] = float(traj.extras["compile_time_s"])
    if net.spec is not None and net.spec.properties != "allowable":  # --properties best-estimate
        info["properties"] = net.spec.properties
    return info


@lru_cache(maxsize=128)
def _rod_buckling_stress(net: Network) -> np.ndarray:
    """``net.buckling_stress`` of the rod pieces (``net.rods`` order), once per design: a limit
    search reads it at every drop's touchdown and every report."""
    out = net.buckling_stress[net.rods]
    out.flags.writeable = False
    return out


def utilisation_history(
    traj: Trajectory, measure: str = DEFAULT_STRESS_MEASURE, samples: slice | None = None
) -> dict:
    """Safety-factored stress over allowable, per member and joint over time (for colouring), in a
    stress measure; ``samples``: only these samples (every value is sample by sample, so a slice
    gets the same numbers as the whole history's rows).

    Returns:
        {"member": (T, M) ratio (strings: eta_s sigma_s / sigma_sy; rods: eta_r |sigma_r| /
        min(sigma_ry, sigma_rb) in compression, / sigma_ry in tension), "joint": (T, J) ratio
        eta_r sigma_j / sigma_ry}. 1 means the check is exactly at its limit.
    """
    net = traj.network
    rows = slice(None) if samples is None else samples
    string, rod, bending, joint_node, _ = stress_from_loads(
        net,
        *measured_loads(
            net,
            measure,
            traj.x[rows],
            traj.member_tension[rows],
            traj.member_damping[rows],
            traj.joint_moment[rows],
        ),
    )
    sf = net.safety
    member = np.zeros(traj.member_tension[rows].shape)
    if len(net.strings):
        member[:, net.strings] = (
            sf.string_factor * string / string_design_material(net).yield_strength_Pa
        )
    r_y = net.rod_material.yield_strength_Pa
    allow_c = np.minimum(r_y, _rod_buckling_stress(net))
    member[:, net.rods] = sf.rod_factor * np.where(rod > 0, rod / allow_c, -rod / r_y)
    joint = sf.rod_factor * joint_node / r_y if len(net.joints) else np.zeros((len(rod), 0))
    return {"member": member, "joint": joint}
