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
    nj = u.shape[-2]
    uw = np.concatenate([u, w, du, dw], axis=-2)                    # (..., 4J, 3)
    sq = (uw[..., :2 * nj, :] * uw[..., :2 * nj, :]).sum(axis=-1)
    lu2, lw2 = sq[..., :nj], sq[..., nj:]
    c3 = _cross(uw.take(_idx(nj, "a"), axis=-2), uw.take(_idx(nj, "b"), axis=-2))   # u x w, w x dw, u x du
    cross = c3[..., :nj, :]
    sin_lulw = np.sqrt((cross * cross).sum(axis=-1))
    phi = np.arctan2(sin_lulw, (u * w).sum(axis=-1))
    xi, c = net.joint_stiffness, net.joint_damping
    straight, all_straight, none_straight = _straight_joints(net)

    if not none_straight:
        # Unit bending axis n = unit((-u) x w) (zero for an exactly straight rod), theta = pi - phi,
        # theta_dot = omega_rel . n; M = (xi theta + c theta_dot) n: a moment along n is carried by
        # the two short rods exactly, so the joint conserves linear and angular momentum.
        theta = np.pi - phi
        n_axis = cross / (-np.where(sin_lulw > 1e-300, sin_lulw, 1.0))[..., None]
        rel = c3[..., nj:2 * nj, :] / lw2[..., None] - c3[..., 2 * nj:, :] / lu2[..., None]
        if net.joint_damping_law == "relative_rotation":
            damp = rel                               # the whole relative rotation rate (a damped ball joint)
        else:
            # The paper's theta_dot about the bending axis; below BENDING_AXIS_BLEND_RAD the axis is
            # set by roundoff (the shell starts straight), and theta_dot -> |omega_rel| along
            # omega_rel there, so blend smoothly into the relative-rotation rate.
            theta2 = theta * theta
            w_axis = (theta2 / (theta2 + BENDING_AXIS_BLEND_RAD ** 2))[..., None]
            along = (rel * n_axis).sum(axis=-1)[..., None] * n_axis
            damp = rel - w_axis * (rel - along)
        m_vec = (xi * theta)[..., None] * n_axis + c[:, None] * damp       # xi theta n + c (rate)
        f2 = _cross(np.concatenate([m_vec, w], axis=-2), np.concatenate([u, m_vec], axis=-2)) / sq[..., :, None]
        f_b_s = f2[..., :nj, :]                      # M x u / |u|^2
        f_e_s = f2[..., nj:, :]                      # w x M / |w|^2
        mag_s = np.sqrt((m_vec * m_vec).sum(axis=-1)) if need_moment else None
        if all_straight:
            return mag_s, f_b_s, f_e_s

    lu, lw = np.sqrt(lu2), np.sqrt(lw2)
    sin_phi = np.maximum(sin_lulw / (lu * lw), 1e-12)
    eu, ew = u / lu[..., None], w / lw[..., None]
    cos_phi = np.cos(phi)
    gu = -(ew - cos_phi[..., None] * eu) / (lu * sin_phi)[..., None]     # dphi/du
    gw = -(eu - cos_phi[..., None] * ew) / (lw * sin_phi)[..., None]     # dphi/dw
    phi_dot = (gu * du).sum(axis=-1) + (gw * dw).sum(axis=-1)
    m_a = xi * (phi - net.joint_rest_angle) + c * phi_dot
    f_b_a = -m_a[..., None] * gu
    f_e_a = -m_a[..., None] * gw
    if none_straight:
        return (np.abs(m_a) if need_moment else None), f_b_a, f_e_a
    sel = straight[:, None]
    moment = np.where(straight, mag_s, np.abs(m_a)) if need_moment else None
    return moment, np.where(sel, f_b_s, f_b_a), np.where(sel, f_e_s, f_e_a)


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
def _straight_joints(net: Network) -> tuple:
    """(mask, all, none) of the joints whose rest angle is pi (a straight rod split by a node)."""
    straight = np.abs(net.joint_rest_angle - np.pi) < 1e-9
    return straight, bool(straight.all()), not bool(straight.any())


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
