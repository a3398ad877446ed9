"""Member and joint forces of a node network (paper Sec. II-A), vectorized over members and time.

One implementation, used by the analytic node model's right-hand side, by the stress analysis of
any trajectory (analytic or MuJoCo) and by the tests' loop oracle. Positions and velocities have
shape (..., N, 3): a leading batch axis (time samples) is allowed everywhere.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .network import Network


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

    Straight joints (rest angle pi, the rods split by quadcopter nodes): the moment is
    M = xi theta n + c omega_rel, with theta the deflection angle, n the unit bending axis and
    omega_rel the relative angular velocity of the two short rods (perpendicular to the rod). Its
    spring part is exactly Eq. bendingMoment with the force pattern of Eq. bending_force_j
    (f_i = M / L_ij e_perp, f_k likewise, f_j balancing); the damping part is the 3-D form of
    c theta_dot, identical for motion in the bending plane and, unlike the scalar theta_dot, defined
    at theta = 0 where the shell starts.

    Angled joints (rest angle phi0 != pi, the prop guard's centre cross): the scalar form of
    Eq. bendingMoment, M = xi (phi - phi0) + c phi_dot, with the angle's gradient as force pattern.

    Returns:
        (moment, f_b, f_e): moment magnitudes (..., J) N m, and forces (..., J, 3) on the joint's end
        nodes b and e; the joint node m carries -(f_b + f_e).
    """
    u, w, du, dw = _joint_geometry(net, x, v)
    return _joint_kernel(net, u, w, du, dw)


def _joint_kernel(net: Network, u, w, du, dw):
    lu2 = (u * u).sum(axis=-1)
    lw2 = (w * w).sum(axis=-1)
    c3 = _cross(np.stack([u, w, u]), np.stack([w, dw, du]))     # u x w, w x dw, u x du
    cross = c3[0]
    sin_lulw = np.sqrt((cross * cross).sum(axis=-1))
    phi = np.arctan2(sin_lulw, (u * w).sum(axis=-1))
    xi, c = net.joint_stiffness, net.joint_damping
    straight = np.abs(net.joint_rest_angle - np.pi) < 1e-9
    all_straight, none_straight = bool(straight.all()), not bool(straight.any())

    if not none_straight:
        # Bending-axis vector theta * n, n = unit((-u) x w) = -cross / |cross|, theta = pi - phi.
        theta = np.pi - phi
        sin_theta = np.sin(theta)
        safe = sin_theta > 1e-12
        ratio = np.where(safe, theta / np.where(safe, sin_theta, 1.0), 1.0)
        theta_n = (-(ratio / np.sqrt(lu2 * lw2)))[..., None] * cross
        rel = c3[1] / lw2[..., None] - c3[2] / lu2[..., None]
        m_vec = xi[:, None] * theta_n + c[:, None] * rel
        f2 = _cross(np.stack([m_vec, w]), np.stack([u, m_vec]))
        f_b_s = f2[0] / lu2[..., None]
        f_e_s = f2[1] / lw2[..., None]
        mag_s = np.sqrt((m_vec * m_vec).sum(axis=-1))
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
        return np.abs(m_a), f_b_a, f_e_a
    sel = straight[:, None]
    return (np.where(straight, mag_s, np.abs(m_a)), np.where(sel, f_b_s, f_b_a), np.where(sel, f_e_s, f_e_a))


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
                                    dvel[..., nm:nm + nj, :], dvel[..., nm + nj:, :])
        parts += [f_b, f_e]
    return g.T @ np.concatenate(parts, axis=-2)


def joint_angles(net: Network, x: np.ndarray) -> np.ndarray:
    """Deviation of each joint's interior angle from its rest angle (rad), (..., J)."""
    u, w, _, _ = _joint_geometry(net, x, np.zeros_like(x))
    phi = np.arctan2(np.linalg.norm(np.cross(u, w), axis=-1), np.einsum("...k,...k->...", u, w))
    return phi - net.joint_rest_angle




internal_forces = node_forces


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (np.cross is slow for small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
