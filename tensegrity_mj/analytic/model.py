"""The paper's node model (Sec. II-A, Eq. ODE) as a first-order ODE with an analytic Jacobian.

State y = [x (N*3), v (N*3)] in the world frame. Forces: members (strings tension-only, rods
two-sided, damping both ways), bending joints, frictionless penalty half-spaces
(||u_i|| = k_o p_i) and optional gravity. The right-hand side is vectorized over members, joints
and nodes (index arrays and a gather matrix, no Python loop over nodes or members).

The Jacobian is analytic for members and obstacles; the joint blocks (three nodes each) come from
forward differences of the joint force kernel, vectorized over all joints at once.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jitcache  # noqa: F401 (the kernels' cache stamp, before any cached kernel)
from ..forces import (
    _joint_terms,
    cable_damping,
    gather_matrix,
    law_stress,
    node_forces_gathered,
    potential_energy,
    string_strain,
)
from ..network import Network
from ..scenario import GRAVITY_MPS2


class NodeModel:
    """Right-hand side and Jacobian of Eq. ODE for one network and a set of obstacles.

    Args:
        net: the network (design).
        obstacles: penalty half-spaces.
        gravity: include gravity (-z, ``scenario.GRAVITY_MPS2``).
    """

    def __init__(
        self,
        net: Network,
        obstacles: tuple = (),
        gravity: bool = False,
        max_rhs_evals: int | None = None,
    ):
        self.net = net
        self.max_rhs_evals = max_rhs_evals
        self.obstacles = tuple(obstacles)
        self.gravity = bool(gravity)
        n = net.n_nodes
        self.n = n
        self.inv_mass = 1.0 / net.mass
        self.inv_mass_col = self.inv_mass[:, None]
        self.g_vec = np.array([0.0, 0.0, -GRAVITY_MPS2]) if self.gravity else np.zeros(3)
        if self.obstacles:
            self.ob_normal = np.array([o.normal for o in self.obstacles], float)
            self.ob_offset = np.array([o.offset for o in self.obstacles], float)
            self.ob_k = np.array([o.stiffness for o in self.obstacles], float)
            self.ob_normal_t = self.ob_normal.T.copy()
        self.gather = gather_matrix(net)
        self.n_rhs = 0
        self.n_jac = 0
        self._jac_index = None
        self.contact_lookahead_s = 0.0
        self._jj_pattern = None
        self.inv_mass_rows = np.repeat(self.inv_mass, 3)[:, None]
        self.law_state = None
        """With a string law: (eps_max, broken) of the strings, the history the forces read
        (:meth:`start_history`, :meth:`update_history`); None: no law."""

    # ---------------------------------------------------------------------------------------
    def start_history(self, y0: np.ndarray) -> None:
        """Start the strings' law history at the initial state (eps_max = its strain)."""
        if self.net.string_law is not None:
            eps = self._strain(y0)
            self.law_state = (eps, eps >= self.net.string_law.break_strain)

    def update_history(self, y: np.ndarray) -> None:
        """Take an accepted step's state into the history: eps_max = max(eps_max, eps), broken
        once eps_max reaches the break strain. Called between steps only (the solver's accept
        hook), so every stage of a step sees one history and the right-hand side stays smooth
        within it (forces.law_stress)."""
        if self.law_state is not None:
            eps_max = np.maximum(self.law_state[0], self._strain(y))
            self.law_state = (eps_max, eps_max >= self.net.string_law.break_strain)

    def _strain(self, y: np.ndarray) -> np.ndarray:
        x = y[: 3 * self.n].reshape(self.n, 3)
        return string_strain(self.net, self.net.member_lengths(x))

    # ---------------------------------------------------------------------------------------
    def contact_forces(self, x: np.ndarray) -> np.ndarray:
        """Obstacle force on each node (..., N, 3): k max(offset - x . n, 0) n summed over the
        obstacles in order, the depth's dot product by numpy (``HalfSpace.penetration``'s) and the
        rest by :func:`_add_contact` (the numpy form is :meth:`contact_forces_numpy`)."""
        if any(o.offset == 0.0 and math.copysign(1.0, o.offset) < 0.0 for o in self.obstacles):
            return self.contact_forces_numpy(x)  # offset -0.0: numpy's max(-0.0, 0.0) decides
        out = np.zeros(x.shape)
        flat = out.reshape(-1, 3)
        for o in self.obstacles:
            nrm = np.asarray(o.normal, float)
            depth = np.ascontiguousarray(x @ nrm, float).ravel()
            _add_contact(flat, depth, float(o.offset), float(o.stiffness), nrm)
        return out

    def contact_forces_numpy(self, x: np.ndarray) -> np.ndarray:
        """:meth:`contact_forces` in numpy, the reference."""
        out = np.zeros(x.shape)
        for o in self.obstacles:
            nrm = np.asarray(o.normal, float)
            out += (o.stiffness * o.penetration(x))[..., None] * nrm
        return out

    def accelerations(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Node accelerations (N, 3) from Eq. ODE."""
        return self._accelerations(np.stack([x, v]))

    def _accelerations(self, xv: np.ndarray) -> np.ndarray:
        f = node_forces_gathered(self.net, self.gather @ xv, self.law_state)
        if self.obstacles:
            depth = np.maximum(
                self.ob_offset - xv[..., 0, :, :] @ self.ob_normal_t, 0.0
            )  # (..., N, O)
            f += (depth * self.ob_k) @ self.ob_normal
        f *= self.inv_mass_col
        if self.gravity:
            f += self.g_vec
        return f

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt for solve_ivp."""
        self._count_evaluations(1, f"{t:.4g}")
        n3 = 3 * self.n
        a = self._accelerations(y.reshape(2, self.n, 3)).ravel()
        if not math.isfinite(np.add.reduce(a)):  # any NaN or inf makes the sum non-finite
            raise FloatingPointError(f"node model accelerations are not finite at t = {t:.6g} s")
        return np.concatenate((y[n3:], a))

    def rhs_stages(self, times: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """dy/dt at several states (k, 6N) in one vectorized call (Radau's three stages)."""
        k = len(ys)
        self._count_evaluations(k, f"{float(times[0]):.4g}-{float(times[-1]):.4g}")
        n3 = 3 * self.n
        a = self._accelerations(ys.reshape(k, 2, self.n, 3)).reshape(k, n3)
        bad = ~np.isfinite(
            np.add.reduce(a, axis=1)
        )  # a NaN or inf anywhere makes its row's sum non-finite
        if bad.any():
            raise FloatingPointError(
                f"node model accelerations are not finite at t = "
                f"{float(times[int(np.argmax(bad))]):.6g} s"
            )
        return np.concatenate((ys[:, n3:], a), axis=1)

    def _count_evaluations(self, k: int, when: str) -> None:
        """Count k right-hand-side evaluations; past ``max_rhs_evals`` stop
        (at time ``when``, s)."""
        self.n_rhs += k
        if self.max_rhs_evals is not None and self.n_rhs > self.max_rhs_evals:
            raise FloatingPointError(
                f"more than {self.max_rhs_evals} right-hand-side evaluations by t = {when} s "
                "(the problem is far stiffer than a collision of this design should be)"
            )

    def set_contact_lookahead(self, step_s: float) -> None:
        """Tell the Jacobian the solver's next step size (s): see :meth:`jac`."""
        self.contact_lookahead_s = float(step_s)

    # ---------------------------------------------------------------------------------------
    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        """Jacobian d(rhs)/dy, dense (6N, 6N): [[0, I], [K, C] / m].

        Members and obstacles are analytic; the joint blocks are forward differences of the joint
        kernel. Every block is assembled by one ``np.bincount`` over precomputed flat indices.
        """
        self.n_jac += 1
        net, n = self.net, self.n
        n3 = 3 * n
        x = y[:n3].reshape(n, 3)
        v = y[n3:].reshape(n, 3)
        if self._jac_index is None:
            self._jac_index = self._jacobian_index()
        member_idx, joint_idx = self._jac_index

        # Members: f_i = T e, f_j = -T e, T = s(L) + c Ldot.
        i, j = net.members[:, 0], net.members[:, 1]
        d = x[j] - x[i]
        length = np.sqrt(np.add.reduce(d * d, axis=1))
        e = d / length[:, None]
        dv = v[j] - v[i]
        stretch = length - net.rest_length
        taut = ~net.is_string | (stretch > 0)
        ds = net.stiffness * taut
        ldot = np.add.reduce(dv * e, axis=1)
        tension = ds * stretch + net.damping * ldot
        k_len, c_rate = ds, net.damping  # dT/dL, dT/dLdot
        spring, k_spring = ds * stretch, ds  # s(L), ds/dL
        if net.string_law is not None:  # strings: s = A sigma(eps, history), ds/dL = A sigma' / L0
            sig, dsig = law_stress(net.string_law, string_strain(net, length), *self.law_state)
            strings = net.strings
            spring, k_spring = spring.copy(), np.array(ds, float)
            spring[strings] = net.area[strings] * sig
            k_spring[strings] = net.area[strings] * dsig / net.rest_length[strings]
            tension = spring + net.damping * ldot
            k_len = k_spring
        if net.string_damping_law == "cable":  # T = s(L) + D(s(L), c Ldot) on strings
            d_cab, dd_ds, dd_dv = cable_damping(spring, net.damping * ldot)
            tension = np.where(net.is_string, spring + d_cab, tension)
            k_len = np.where(net.is_string, k_spring * (1.0 + dd_ds), k_spring)
            c_rate = np.where(net.is_string, net.damping * dd_dv, net.damping)
        ee = e[:, :, None] * e[:, None, :]
        proj = np.eye(3) - ee  # (M, 3, 3)
        dv_proj = (dv[:, None, :] @ proj)[:, 0, :] / length[:, None]  # d Ldot / d x_j
        k_m = (
            e[:, :, None] * (k_len[:, None] * e + c_rate[:, None] * dv_proj)[:, None, :]
            + (tension / length)[:, None, None] * proj
        )  # d f_i / d x_j
        c_m = c_rate[:, None, None] * ee  # d f_i / d v_j
        values = [np.stack([k_m, -k_m, k_m, -k_m, c_m, -c_m, c_m, -c_m]).ravel()]
        index = [member_idx]
        if len(net.joints):
            values.append(self._joint_derivatives(x, v))
            index.append(joint_idx)
        lower = np.bincount(
            np.concatenate(index), np.concatenate(values), minlength=n3 * 2 * n3
        ).reshape(n3, 2 * n3)

        # Obstacles: f = k_o (offset - n.x) n when penetrating. For the Newton iteration matrix a
        # node that reaches the obstacle within the solver's next step at its current speed counts
        # as in contact already (``contact_lookahead_s``): the penalty spring's kink then no longer
        # makes Newton fail at every contact onset. The right-hand side, and so the solution, is
        # unchanged.
        if self.obstacles:
            depth = self.ob_offset[None, :] - x @ self.ob_normal_t  # (N, O)
            ahead = (
                depth - (v @ self.ob_normal_t) * self.contact_lookahead_s
            )  # depth one step ahead
            blocks = lower.reshape(n, 3, 2 * n, 3)
            for o in range(len(self.obstacles)):
                hit = np.flatnonzero(np.maximum(depth[:, o], ahead[:, o]) > 0)
                if len(hit):
                    blocks[hit, :, hit, :] -= self.ob_k[o] * np.outer(
                        self.ob_normal[o], self.ob_normal[o]
                    )

        jac = np.zeros((2 * n3, 2 * n3))
        jac[:n3, n3:] = np.eye(n3)
        jac[n3:] = lower * self.inv_mass_rows
        return jac

    def _jacobian_index(self) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices into the (3N, 6N) lower half [K | C] of the Jacobian for the member blocks
        (as stacked in :meth:`jac`) and the joint blocks (as :meth:`_joint_derivatives` orders
        them)."""
        net, n3 = self.net, 3 * self.n
        width = 2 * n3
        comp = np.arange(3)
        i, j = net.members[:, 0], net.members[:, 1]
        blocks = []
        for col_offset in (0, n3):  # K, then C
            for a, b in ((i, j), (i, i), (j, i), (j, j)):
                rows = 3 * a[:, None, None] + comp[None, :, None]
                cols = col_offset + 3 * b[:, None, None] + comp[None, None, :]
                blocks.append(rows * width + cols)  # (M, 3, 3)
        member_idx = np.stack(blocks).ravel()
        jn = net.joints
        # joint values: (target x/v, in-role b/m/e, axis, out-role b/m/e, joint, component)
        target = np.arange(2)[:, None, None, None, None, None]
        in_role = np.arange(3)[None, :, None, None, None, None]
        axis = comp[None, None, :, None, None, None]
        out_role = np.arange(3)[None, None, None, :, None, None]
        q = np.arange(len(jn))[None, None, None, None, :, None]
        c = comp[None, None, None, None, None, :]
        rows = 3 * jn[q, out_role] + c
        cols = target * n3 + 3 * jn[q, in_role] + axis
        joint_idx = np.broadcast_to(rows * width + cols, (2, 3, 3, 3, len(jn), 3)).ravel()
        return member_idx, joint_idx

    def _joint_derivatives(self, x, v) -> np.ndarray:
        """Joint blocks of the Jacobian by forward differences of the joint kernel,
        all joints at once.

        A joint's forces depend on its pieces u = x_b - x_m, w = x_e - x_m and their rates only, so
        the unperturbed pieces and 12 perturbations (u, w, du, dw x axis) of every joint are one
        (13, J) batch of the kernel, and d/dx_m = -(d/du + d/dw), f_m = -(f_b + f_e) (translation
        invariance). Forward differences (relative error ~1e-7) are plenty for Newton's matrix.

        Returns:
            Values in the order of :meth:`_jacobian_index`'s joint indices.
        """
        net = self.net
        jn = net.joints
        nj = len(jn)
        if self._jj_pattern is None:
            pattern = np.zeros((13, 2, 2 * nj, 3))  # (base + (var, axis), x/v, row, comp)
            for var in range(4):
                rows = slice((var % 2) * nj, (var % 2 + 1) * nj)
                for ax in range(3):
                    pattern[1 + 3 * var + ax, var // 2, rows, ax] = 1.0
            self._jj_pattern = pattern
        h_x = 1e-7 * max(float(np.abs(x).max()), 1e-3)
        h_v = 1e-7 * max(float(np.abs(v).max()), 1.0)
        steps = np.r_[0.0, np.repeat([h_x, h_x, h_v, h_v], 3)][:, None, None, None]
        base = self.gather[self.net.n_members :] @ np.stack([x, v])  # (2, 2J, 3): [u, w], [du, dw]
        _, f2 = _joint_terms(
            net, base + steps * self._jj_pattern, 0, False
        )  # (13, 2J, 3): f_b, f_e
        deriv = (f2[1:] - f2[0]) / steps[1:, 0]  # (12, 2J, 3) = (var, axis)
        deriv = deriv.reshape(2, 2, 3, 2, nj, 3)  # (x/v, u/w, axis, out b/e, J, comp)
        by_node = np.stack(
            [deriv[:, 0], -(deriv[:, 0] + deriv[:, 1]), deriv[:, 1]], axis=1
        )  # in-role b, m, e
        out = np.stack(
            [
                by_node[:, :, :, 0],
                -(by_node[:, :, :, 0] + by_node[:, :, :, 1]),
                by_node[:, :, :, 1],
            ],
            axis=3,
        )  # out-role b, m, e
        return out.ravel()

    # ---------------------------------------------------------------------------------------
    def energy(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Total mechanical energy (J) for states (..., N, 3): kinetic + member + joint + obstacle
        + gravity potential. Conserved when damping is off."""
        ke = 0.5 * np.einsum("n,...nk,...nk->...", self.net.mass, v, v)
        return ke + potential_energy(self.net, x, self.obstacles, self.gravity)


@njit(cache=True)
def _add_contact(out, depth, offset, stiffness, nrm):  # pragma: no cover - compiled
    """``out`` (n, 3) += (k p) n with p = max(offset - d, 0) at each row's dot product d: the
    numpy form's products and sums in its order (``np.maximum``'s NaN propagation; the one case
    where its zero's sign is not defined, offset -0.0, stays with numpy)."""
    for i in range(out.shape[0]):
        p = offset - depth[i]
        if not (p >= 0.0 or p != p):
            p = 0.0
        f = stiffness * p
        for j in range(3):
            out[i, j] = out[i, j] + f * nrm[j]
