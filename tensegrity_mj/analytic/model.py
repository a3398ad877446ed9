"""The paper's node model (Sec. II-A, Eq. ODE) as a first-order ODE with an analytic Jacobian.

State y = [x (N*3), v (N*3)] in the world frame. Forces: members (strings tension-only, rods
two-sided, damping both ways), bending joints, frictionless penalty half-spaces
(||u_i|| = k_o p_i) and optional gravity. The right-hand side is vectorized over members, joints
and nodes (index arrays and an incidence matrix, no Python loop over nodes or members).

The Jacobian is analytic for members and obstacles; the joint blocks (three nodes each) come from
central differences of the joint force kernel, vectorized over all joints at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..forces import _joint_kernel, gather_matrix, node_forces_gathered
from ..network import Network

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class HalfSpace:
    """A frictionless penalty obstacle occupying {x : normal . x < offset} (Eq. ||u_i|| = k_o p_i).

    Args:
        normal: unit outward normal (pointing into free space), world frame.
        offset: plane position along the normal (m).
        stiffness: k_o, N/m per penetrating node.
        name: "wall", "ground", ...
    """

    normal: tuple
    offset: float
    stiffness: float
    name: str = "obstacle"

    def penetration(self, x: np.ndarray) -> np.ndarray:
        """Penetration depth p_i >= 0 of each node (..., N)."""
        return np.maximum(self.offset - x @ np.asarray(self.normal, float), 0.0)


def wall(stiffness: float) -> HalfSpace:
    """The wall of a wall test: the plane x = 0, normal +x (the vehicle comes from x > 0)."""
    return HalfSpace((1.0, 0.0, 0.0), 0.0, stiffness, "wall")


def ground(stiffness: float) -> HalfSpace:
    """The ground plane z = 0, normal +z."""
    return HalfSpace((0.0, 0.0, 1.0), 0.0, stiffness, "ground")


class NodeModel:
    """Right-hand side and Jacobian of Eq. ODE for one network and a set of obstacles.

    Args:
        net: the network (design).
        obstacles: penalty half-spaces.
        gravity: include gravity (-z, 9.81 m/s^2).
    """

    def __init__(self, net: Network, obstacles: tuple = (), gravity: bool = False, max_rhs_evals: int | None = None):
        self.net = net
        self.max_rhs_evals = max_rhs_evals
        self.obstacles = tuple(obstacles)
        self.gravity = bool(gravity)
        n = net.n_nodes
        self.n = n
        self.inv_mass = 1.0 / net.mass
        self.inv_mass_col = self.inv_mass[:, None]
        inc = np.zeros((n, net.n_members))
        inc[net.members[:, 0], np.arange(net.n_members)] = 1.0
        inc[net.members[:, 1], np.arange(net.n_members)] = -1.0
        self.incidence = inc                      # force on node = inc @ (T e)
        nj = len(net.joints)
        jinc = np.zeros((3, n, nj))               # joint force scatter for b, m, e roles
        for role in range(3):
            jinc[role, net.joints[:, role], np.arange(nj)] = 1.0
        self.joint_incidence = jinc
        self.g_vec = np.array([0.0, 0.0, -GRAVITY_MPS2]) if self.gravity else np.zeros(3)
        if self.obstacles:
            self.ob_normal = np.array([o.normal for o in self.obstacles], float)
            self.ob_offset = np.array([o.offset for o in self.obstacles], float)
            self.ob_k = np.array([o.stiffness for o in self.obstacles], float)
            self.ob_normal_t = self.ob_normal.T.copy()
        self.gather = gather_matrix(net)
        self.n_rhs = 0
        self.n_jac = 0
        self._jj_index = None

    # ---------------------------------------------------------------------------------------
    def contact_forces(self, x: np.ndarray) -> np.ndarray:
        """Obstacle force on each node (..., N, 3)."""
        out = np.zeros(x.shape)
        for o in self.obstacles:
            nrm = np.asarray(o.normal, float)
            out += (o.stiffness * o.penetration(x))[..., None] * nrm
        return out

    def accelerations(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Node accelerations (N, 3) from Eq. ODE."""
        return self._accelerations(np.stack([x, v]))

    def _accelerations(self, xv: np.ndarray) -> np.ndarray:
        f = node_forces_gathered(self.net, self.gather @ xv)
        if self.obstacles:
            depth = np.maximum(self.ob_offset - xv[0] @ self.ob_normal_t, 0.0)   # (N, O)
            f += (depth * self.ob_k) @ self.ob_normal
        f *= self.inv_mass_col
        if self.gravity:
            f += self.g_vec
        return f

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt for solve_ivp."""
        self.n_rhs += 1
        if self.max_rhs_evals is not None and self.n_rhs > self.max_rhs_evals:
            raise FloatingPointError(f"more than {self.max_rhs_evals} right-hand-side evaluations by t = {t:.4g} s "
                                     "(the problem is far stiffer than a collision of this design should be)")
        n3 = 3 * self.n
        a = self._accelerations(y.reshape(2, self.n, 3)).ravel()
        if not math.isfinite(a.sum()):          # any NaN or inf makes the sum non-finite
            raise FloatingPointError(f"node model accelerations are not finite at t = {t:.6g} s")
        return np.concatenate((y[n3:], a))

    # ---------------------------------------------------------------------------------------
    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        """Analytic Jacobian d(rhs)/dy, dense (6N, 6N)."""
        self.n_jac += 1
        net, n = self.net, self.n
        n3 = 3 * n
        x = y[:n3].reshape(n, 3)
        v = y[n3:].reshape(n, 3)
        kx = np.zeros((n, 3, n, 3))     # d force_a / d x_b
        kv = np.zeros((n, 3, n, 3))     # d force_a / d v_b

        # Members: f_i = T e, f_j = -T e, T = s(L) + c Ldot.
        i, j = net.members[:, 0], net.members[:, 1]
        d = x[j] - x[i]
        length = np.linalg.norm(d, axis=1)
        e = d / length[:, None]
        dv = v[j] - v[i]
        stretch = length - net.rest_length
        taut = ~net.is_string | (stretch > 0)
        s = net.stiffness * np.where(taut, stretch, 0.0)
        ds = net.stiffness * taut
        ldot = np.einsum("mk,mk->m", dv, e)
        tension = s + net.damping * ldot
        eye = np.eye(3)
        proj = eye[None] - e[:, :, None] * e[:, None, :]                    # (M, 3, 3)
        dv_proj = np.einsum("mk,mkl->ml", dv, proj) / length[:, None]       # d Ldot / d x_j
        k_m = (e[:, :, None] * (ds[:, None] * e + net.damping[:, None] * dv_proj)[:, None, :]
               + tension[:, None, None] * proj / length[:, None, None])    # d f_i / d x_j
        c_m = net.damping[:, None, None] * e[:, :, None] * e[:, None, :]    # d f_i / d v_j
        for a, b, sign in ((i, j, 1.0), (i, i, -1.0), (j, i, 1.0), (j, j, -1.0)):
            np.add.at(kx, (a, slice(None), b), sign * k_m.transpose(0, 1, 2))
            np.add.at(kv, (a, slice(None), b), sign * c_m)

        # Joints: central differences of the joint kernel over the 3 nodes' positions and velocities.
        if len(net.joints):
            self._joint_jacobian(x, v, kx, kv)

        # Obstacles: f = k_o (offset - n.x) n when penetrating.
        if self.obstacles:
            depth = self.ob_offset[None, :] - x @ self.ob_normal.T           # (N, O)
            for o in range(len(self.obstacles)):
                hit = np.flatnonzero(depth[:, o] > 0)
                nn = np.outer(self.ob_normal[o], self.ob_normal[o])
                kx[hit, :, hit, :] -= self.ob_k[o] * nn

        jac = np.zeros((2 * n3, 2 * n3))
        jac[:n3, n3:] = np.eye(n3)
        scale = np.repeat(self.inv_mass, 3)[:, None]
        jac[n3:, :n3] = kx.reshape(n3, n3) * scale
        jac[n3:, n3:] = kv.reshape(n3, n3) * scale
        return jac

    def _joint_jacobian(self, x, v, kx, kv) -> None:
        """Joint blocks of the Jacobian by central differences of the joint kernel, all joints at once.

        A joint's forces depend on its three nodes only, through u = x_b - x_m, w = x_e - x_m and
        their rates, so the 36 perturbations (position or velocity x role b/m/e x axis x sign)
        of every joint are one (36, J) batch of the kernel on perturbed (u, w, du, dw).
        """
        net = self.net
        jn = net.joints                                     # (J, 3)
        nj = len(jn)
        if self._jj_index is None:
            # perturbation k = (target x/v, role, axis, sign); role b moves u, e moves w, m both
            role = np.tile(np.repeat(np.arange(3), 6), 2)
            axis = np.tile(np.repeat(np.arange(3), 2), 6)
            sign = np.tile([1.0, -1.0], 18)
            on_u = np.where(role == 0, 1.0, np.where(role == 1, -1.0, 0.0)) * sign
            on_w = np.where(role == 2, 1.0, np.where(role == 1, -1.0, 0.0)) * sign
            onehot = np.eye(3)[axis]                                   # (36, 3)
            is_x = (np.arange(36) < 18)[:, None, None]
            du_x = np.where(is_x, on_u[:, None, None] * onehot[:, None, :], 0.0)   # (36, 1, 3)
            dw_x = np.where(is_x, on_w[:, None, None] * onehot[:, None, :], 0.0)
            du_v = np.where(is_x, 0.0, on_u[:, None, None] * onehot[:, None, :])
            dw_v = np.where(is_x, 0.0, on_w[:, None, None] * onehot[:, None, :])
            # scatter of d f[node jn[q, r_out], comp] / d y[node jn[q, role], axis]
            r_out = np.arange(3)[None, None, :, None]
            comp = np.arange(3)[None, None, None, :]
            rl = role[0:18:2][:, None, None, None]
            ax = axis[0:18:2][:, None, None, None]
            qq = np.arange(nj)[None, :, None, None]
            shape = (9, nj, 3, 3)
            self._jj_index = (du_x, dw_x, du_v, dw_v,
                              np.broadcast_to(jn[qq, r_out], shape).ravel(), np.broadcast_to(comp, shape).ravel(),
                              np.broadcast_to(jn[qq, rl], shape).ravel(), np.broadcast_to(ax, shape).ravel())
        du_x, dw_x, du_v, dw_v, row_n, row_c, col_n, col_a = self._jj_index
        h_x = 1e-7 * max(float(np.abs(x).max()), 1e-3)
        h_v = 1e-7 * max(float(np.abs(v).max()), 1.0)
        b, m, e = jn[:, 0], jn[:, 1], jn[:, 2]
        u, w = x[b] - x[m], x[e] - x[m]
        du, dw = v[b] - v[m], v[e] - v[m]
        _, f_b, f_e = _joint_kernel(net, u + h_x * du_x, w + h_x * dw_x, du + h_v * du_v, dw + h_v * dw_v,
                                    need_moment=False)          # (36, J, 3)
        forces = np.stack([f_b, -(f_b + f_e), f_e], axis=2)     # (36, J, role_out, 3)
        diff = forces[0::2] - forces[1::2]                      # (18, J, role_out, 3)
        np.add.at(kx, (row_n, row_c, col_n, col_a), (diff[:9] / (2 * h_x)).ravel())
        np.add.at(kv, (row_n, row_c, col_n, col_a), (diff[9:] / (2 * h_v)).ravel())

    # ---------------------------------------------------------------------------------------
    def energy(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Total mechanical energy (J) for states (..., N, 3): kinetic + member + joint + obstacle
        + gravity potential. Conserved when damping is off."""
        net = self.net
        ke = 0.5 * np.einsum("n,...nk,...nk->...", net.mass, v, v)
        length = net.member_lengths(x)
        stretch = length - net.rest_length
        stretch = np.where(net.is_string, np.maximum(stretch, 0.0), stretch)
        pe = 0.5 * (net.stiffness * stretch ** 2).sum(axis=-1)
        if len(net.joints):
            from ..forces import joint_angles
            pe = pe + 0.5 * (net.joint_stiffness * joint_angles(net, x) ** 2).sum(axis=-1)
        for o in self.obstacles:
            pe = pe + 0.5 * o.stiffness * (o.penetration(x) ** 2).sum(axis=-1)
        if self.gravity:
            pe = pe + GRAVITY_MPS2 * np.einsum("n,...n->...", net.mass, x[..., 2])
        return ke + pe
