"""Member and joint forces of a node network (paper Sec. II-A), vectorized over members and time.

One implementation, used by the analytic node model's right-hand side, by the stress analysis of
any trajectory (analytic or MuJoCo) and by the tests' loop oracle. Positions and velocities have
shape (..., N, 3): a leading batch axis (time samples) is allowed everywhere.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .network import Network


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


def _member_kernel(net: Network, d: np.ndarray, dv: np.ndarray):
    length = np.sqrt((d * d).sum(axis=-1))
    e = d / length[..., None]
    stretch = length - net.rest_length
    elastic = net.stiffness * np.where(net.is_string, np.maximum(stretch, 0.0), stretch)
    rate = (dv * e).sum(axis=-1)
    return elastic, net.damping * rate, e


def member_forces(net: Network, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elastic and damping axial forces of every member.

    Returns:
        (elastic, damping, e): ``elastic`` (..., M) N, tension positive: for strings
        T = K^s (L - L^s) when taut, else 0 (Eq. tensile force); for rods -C = K^r (L - L^r)
        (Eq. compression force). ``damping`` (..., M) N: D = c (v_j - v_i) . e (Eq. D_ij), acting for
        strings and rods, slack or not. ``e`` (..., M, 3) unit vectors from node i to node j.
    """
    g = gather_matrix(net)[:net.n_members]
    return _member_kernel(net, g @ x, g @ v)


def _joint_geometry(net: Network, x: np.ndarray, v: np.ndarray):
    nm, nj = net.n_members, len(net.joints)
    g = gather_matrix(net)[nm:]
    dx, dvel = g @ x, g @ v
    return dx[..., :nj, :], dx[..., nj:, :], dvel[..., :nj, :], dvel[..., nj:, :]


def joint_moments(net: Network, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        (moment, f_b, f_e): moment magnitudes (..., J) N m, and forces (..., J, 3) on the joint's end
        nodes b and e; the joint node m carries -(f_b + f_e).
    """
    u, w, du, dw = _joint_geometry(net, x, v)
    return _joint_kernel(net, u, w, du, dw)


def _joint_kernel(net: Network, u, w, du, dw, need_moment: bool = True):
    """Moment and end-node forces of every joint from its pieces u = x_b - x_m, w = x_e - x_m and
    their rates (all (..., J, 3)).

    One form for straight and angled joints: with n = unit(u x w) and phi the angle between u and
    w, the moment vector is M = xi (phi - phi0) n + c rate. For a straight joint (phi0 = pi) this
    is Eq. bendingMoment's xi theta about the bending axis unit((-u) x w) = -n; for an angled one
    it is the scalar law M = xi (phi - phi0) + c phi_dot along n. ``rate`` is the relative
    angular velocity of the pieces omega_rel = w x dw / |w|^2 - u x du / |u|^2 projected on n
    (phi_dot = omega_rel . n), blended for straight joints into the whole omega_rel below
    BENDING_AXIS_BLEND_RAD (or everywhere with the "relative_rotation" law). The forces
    f_b = M x u / |u|^2 and f_e = w x M / |w|^2 are perpendicular to the pieces with magnitude
    |M| / L (Eq. bending_force_j) and equal the gradient form -m dphi/du, -m dphi/dw.
    """
    nj = u.shape[-2]
    rest, alpha, beta = _joint_constants(net)
    uw = np.concatenate([u, w, du, dw], axis=-2)                    # (..., 4J, 3)
    sq = (uw[..., :2 * nj, :] * uw[..., :2 * nj, :]).sum(axis=-1)
    lu2, lw2 = sq[..., :nj], sq[..., nj:]
    c3 = _cross(uw.take(_idx(nj, "a"), axis=-2), uw.take(_idx(nj, "b"), axis=-2))   # u x w, w x dw, u x du
    cross = c3[..., :nj, :]
    sin_lulw = np.sqrt((cross * cross).sum(axis=-1))
    phi = np.arctan2(sin_lulw, (u * w).sum(axis=-1))
    n_axis = cross / np.where(sin_lulw > 1e-300, sin_lulw, 1.0)[..., None]   # zero for an exactly straight rod
    rel = c3[..., nj:2 * nj, :] / lw2[..., None] - c3[..., 2 * nj:, :] / lu2[..., None]
    # Weight of the bending-axis projection: 1 for angled joints, theta^2 / (theta^2 + blend^2) for
    # straight ones (the axis is set by roundoff near theta = 0, the straight rod the shell starts
    # as), 0 for straight ones under the relative-rotation law.
    theta2 = alpha * (np.pi - phi) ** 2
    w_axis = (theta2 / (theta2 + beta))[..., None]
    along = (rel * n_axis).sum(axis=-1)[..., None] * n_axis
    m_vec = (net.joint_stiffness * (phi - rest))[..., None] * n_axis + net.joint_damping[:, None] * (rel - w_axis * (rel - along))
    f2 = _cross(np.concatenate([m_vec, w], axis=-2), np.concatenate([u, m_vec], axis=-2)) / sq[..., :, None]
    mag = np.sqrt((m_vec * m_vec).sum(axis=-1)) if need_moment else None
    return mag, f2[..., :nj, :], f2[..., nj:, :]


def node_forces(net: Network, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Net internal force on every node (..., N, 3): members (the sum in Eq. ODE) plus joint
    bending forces f_bi (Eq. bending_force_j). One gather and one scatter matrix product."""
    g = gather_matrix(net)
    nm, nj = net.n_members, len(net.joints)
    dx, dvel = g @ x, g @ v
    elastic, damping, e = _member_kernel(net, dx[..., :nm, :], dvel[..., :nm, :])
    parts = [-(elastic + damping)[..., None] * e]
    if nj:
        _, f_b, f_e = _joint_kernel(net, dx[..., nm:nm + nj, :], dx[..., nm + nj:, :],
                                    dvel[..., nm:nm + nj, :], dvel[..., nm + nj:, :], need_moment=False)
        parts += [f_b, f_e]
    return g.T @ np.concatenate(parts, axis=-2)


def joint_angles(net: Network, x: np.ndarray) -> np.ndarray:
    """Deviation of each joint's interior angle from its rest angle (rad), (..., J)."""
    u, w, _, _ = _joint_geometry(net, x, np.zeros_like(x))
    phi = np.arctan2(np.linalg.norm(np.cross(u, w), axis=-1), np.einsum("...k,...k->...", u, w))
    return phi - net.joint_rest_angle




internal_forces = node_forces


@lru_cache(maxsize=128)
def _joint_constants(net: Network) -> tuple:
    """(rest angle, alpha, beta) per joint for the kernel's blend weight alpha theta^2 /
    (alpha theta^2 + beta): angled joints (rest angle != pi) always project the damping rate on
    the bending axis (beta = 1e-300 only keeps 0/0 out); straight ones blend (paper law) or
    never project (relative rotation)."""
    rest = np.asarray(net.joint_rest_angle, float)
    straight = np.abs(rest - np.pi) < 1e-9
    if net.joint_damping_law == "relative_rotation":
        alpha, beta = np.where(straight, 0.0, 1.0), np.where(straight, 1.0, 1e-300)
    else:
        alpha, beta = np.ones(len(rest)), np.where(straight, BENDING_AXIS_BLEND_RAD ** 2, 1e-300)
    return rest, alpha, beta


@lru_cache(maxsize=64)
def _idx(nj: int, which: str) -> np.ndarray:
    """Row indices into [u, w, du, dw] (4J rows) for the cross products u x w, w x dw, u x du."""
    r = np.arange(nj)
    if which == "a":
        return np.concatenate([r, nj + r, r])
    return np.concatenate([nj + r, 3 * nj + r, 2 * nj + r])


_P = np.array([1, 2, 0])
_Q = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (np.cross is slow for small arrays)."""
    return a.take(_P, axis=-1) * b.take(_Q, axis=-1) - a.take(_Q, axis=-1) * b.take(_P, axis=-1)
