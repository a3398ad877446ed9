"""The trajectory type both backends return, so stress analysis, plots and cross-checks are shared.

A saved trajectory (``Trajectory.save``, an ``.npz``) embeds the spec and the design it was run
with, so :func:`load` reopens it on its own; a file written before the embedding falls back to the
``report.json`` beside it.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from numba import njit

from . import jitcache  # noqa: F401 (the kernels' cache stamp, before any cached kernel)
from .forces import (
    _rod_constants,
    joint_angles,
    joint_moments_and_angles,
    member_lengths,
    member_loads_and_law,
    rod_forces,
    strings_broken_at,
)
from .frames import attitude_matrix
from .network import Network, build_network
from .properties import ALLOWABLE, with_properties
from .scenario import Scenario
from .spec import DampingSpec, load_spec, spec_to_dict


@dataclass
class Trajectory:
    """Node states and member loads over time (world frame, SI units).

    Attributes:
        network: the design that was simulated.
        scenario: the scenario (``tensegrity_mj.scenario.Scenario``) or None.
        backend: "analytic" or "mujoco".
        t: (T,) s, every accepted solver step (analytic) or every physics step (MuJoCo).
        x, v: (T, N, 3) node positions (m) and velocities (m/s).
        member_tension: (T, M) elastic axial force, tension positive (N); rods negative in
            compression.
        member_damping: (T, M) damper force along each member (N).
        joint_moment: (T, J) bending moment magnitude at each joint (N m), spring + damper.
        contact_force: (T, N, 3) obstacle force on each node (N).
        solve_time_s: wall-clock of the simulation alone.
        status: why the run stopped: "rebound", "separation" or "duration".
        dense: optional callable t -> (x, v) between samples (analytic dense output), for true
            peaks.
        extras: backend-specific data (step counts, timestep, ...).
    """

    network: Network
    scenario: object
    backend: str
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    member_tension: np.ndarray
    member_damping: np.ndarray
    joint_moment: np.ndarray
    contact_force: np.ndarray
    solve_time_s: float = 0.0
    status: str = "duration"
    dense: Callable | None = field(default=None, repr=False)
    extras: dict = field(default_factory=dict)
    cache: dict = field(default_factory=dict, repr=False, compare=False)
    """Values the analysis derives from the samples once and reads many times (not saved)."""

    @classmethod
    def from_states(
        cls, net: Network, t, x, v, contact_force, joint_moment=None, **kw
    ) -> "Trajectory":
        """Build a trajectory from node states, computing member and joint loads with the shared
        force code (``tensegrity_mj.forces``); ``joint_moment`` (T, J), if given, is taken as is
        (a backend that knows the moments it applied)."""
        x = np.ascontiguousarray(x, float)  # every kernel reads them: one copy, here
        v = np.ascontiguousarray(v, float)
        elastic, damping, length, law = member_loads_and_law(net, x, v)
        if joint_moment is not None:
            moment = np.asarray(joint_moment, float)
        elif len(net.joints):
            moment, angle = joint_moments_and_angles(net, x, v)
            kw["cache"] = {"joint_angles": (x, angle)}
        else:
            moment = np.zeros((len(t), 0))
        t = np.asarray(t, float)
        if net.string_law is not None:  # which strings broke, and when (the report says)
            kw["extras"] = {
                **kw.get("extras", {}),
                "strings_broken": strings_broken_at(net, t, law[0]),
            }
        out = cls(
            network=net,
            t=t,
            x=x,
            v=v,
            member_tension=elastic,
            member_damping=damping,
            joint_moment=moment,
            contact_force=np.asarray(contact_force, float),
            **kw,
        )
        out.cache["member_lengths"] = (x, length)
        if law is not None:  # the history the string law's forces were computed over
            out.cache["law_history"] = (x, law[1:])
            broken = out.extras["strings_broken"]  # the report's copy (stress._report_info)
            out.cache["strings_broken"] = (x, [dict(r) for r in broken])
        return out

    def states_at(self, t: np.ndarray, need_v: np.ndarray | None = None) -> tuple:
        """Dense-output node positions and velocities (m, N, 3) at times ``t`` (m,), the numbers
        of ``self.dense(t)`` to the bit; ``need_v`` (m,) bool: the velocities only where it is
        True (zero elsewhere), and None: everywhere. Over the compiled run's dense-output pieces
        (:func:`dense_pieces`) where the trajectory has them, else ``self.dense``."""
        pieces = dense_pieces(self)
        t = np.atleast_1d(np.asarray(t, float))
        if pieces is None:
            x, v = self.dense(t)
            return x, v if need_v is None else np.where(need_v[:, None, None], v, 0.0)
        ts, t_old, h, y_old, q, n_nodes = pieces
        seg = np.clip(np.searchsorted(ts, t, side="left") - 1, 0, len(h) - 1)
        need = np.ones(len(t), np.bool_) if need_v is None else np.asarray(need_v, np.bool_)
        return _dense_kernel(seg, t, t_old, h, y_old, q, n_nodes, need)

    def rod_forces_at(self, t: np.ndarray) -> np.ndarray:
        """``forces.rod_forces(network, self.positions_at(t))`` (m, R) to the bit: compiled over
        the dense-output pieces where the trajectory has them (:func:`_rod_forces_kernel`, no
        (m, N, 3) positions), else through :meth:`positions_at`."""
        pieces = dense_pieces(self)
        t = np.atleast_1d(np.asarray(t, float))
        if pieces is None:
            return rod_forces(self.network, self.positions_at(t))
        ts, t_old, h, y_old, q, n_nodes = pieces
        seg = np.clip(np.searchsorted(ts, t, side="left") - 1, 0, len(h) - 1)
        rods = _rod_constants(self.network)
        return _rod_forces_kernel(seg, t, t_old, h, y_old, q, n_nodes, *rods)

    def positions_at(self, t: np.ndarray) -> np.ndarray:
        """Dense-output node positions (m, N, 3) at times ``t``: ``self.dense(t)[0]`` to the
        bit, without the velocities (:meth:`states_at`)."""
        return self.states_at(t, np.zeros(len(np.atleast_1d(t)), np.bool_))[0]

    @property
    def joint_angles(self) -> np.ndarray:
        """(T, J) each joint's angle from its rest angle at the samples (rad),
        ``forces.joint_angles`` to the bit, from the joint kernel's run of :meth:`from_states`
        where it made the trajectory."""
        return self.derived("joint_angles", lambda: joint_angles(self.network, self.x))

    def derived(self, key: str, compute: Callable):
        """``compute()``, a value derived from the samples, computed once per trajectory and kept
        in :attr:`cache` under ``key``; recomputed when ``x`` is another array (a trajectory
        copied with ``dataclasses.replace`` shares the cache but not its states)."""
        entry = self.cache.get(key)
        if entry is None or entry[0] is not self.x:
            entry = (self.x, compute())
            self.cache[key] = entry
        return entry[1]

    @property
    def member_lengths(self) -> np.ndarray:
        """(T, M) member lengths at the samples (m), ``forces.member_lengths`` to the bit, from
        the member kernel's run of :meth:`from_states` where it made the trajectory."""
        return self.derived("member_lengths", lambda: member_lengths(self.network, self.x))

    @property
    def com_velocity(self) -> np.ndarray:
        """(T, 3) centre-of-mass velocity."""
        m = self.network.mass
        return np.einsum("n,tnk->tk", m, self.v) / m.sum()

    def save(self, path: str | Path) -> None:
        """Write an ``.npz`` with every array, names, the scenario and the vehicle (spec and
        design, the keys a ``report.json`` has) as JSON."""
        scen = self.scenario.describe() if hasattr(self.scenario, "describe") else {}
        net = self.network
        vehicle = {"design": net.summary(), "bending_factors": net.bending_factors}
        if net.spec is not None:
            vehicle["spec"] = spec_to_dict(net.spec)
        np.savez_compressed(
            path,
            t=self.t,
            x=self.x,
            v=self.v,
            member_tension=self.member_tension,
            member_damping=self.member_damping,
            joint_moment=self.joint_moment,
            contact_force=self.contact_force,
            members=self.network.members,
            joints=self.network.joints,
            member_names=np.array(self.network.member_names),
            joint_names=np.array(self.network.joint_names),
            node_mass=self.network.mass,
            backend=self.backend,
            status=self.status,
            solve_time_s=self.solve_time_s,
            scenario_json=json.dumps(scen),
            extras_json=json.dumps(self.extras, default=float),
            vehicle_json=json.dumps(vehicle, default=json_default),
        )


TRAJECTORY_ARRAYS = (
    "t",
    "x",
    "v",
    "member_tension",
    "member_damping",
    "joint_moment",
    "contact_force",
    "members",
    "joints",
    "member_names",
    "node_mass",
    "backend",
    "status",
    "solve_time_s",
    "scenario_json",
    "extras_json",
)
"""The arrays :meth:`Trajectory.save` writes and :func:`load_trajectory_arrays` needs."""


def load_trajectory_arrays(path: str | Path) -> dict:
    """Read a saved trajectory ``.npz`` back as a dict of arrays (scenario and extras parsed).

    Raises:
        ValueError: the file is missing, not an npz (truncated, text, pickled objects) or lacks the
            arrays a trajectory has; the message names the file.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError("a bare array, not an .npz archive")
            out = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ValueError(f"{path}: no such trajectory file") from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        reason = (
            str(exc).split("\n")[0] if "pickle" not in str(exc) else "it is not an .npz of arrays"
        )
        raise ValueError(
            f"{path} is not a trajectory written by tensegrity-mj (truncated or another file: "
            f"{reason})"
        ) from None
    missing = [k for k in TRAJECTORY_ARRAYS if k not in out]
    if missing:
        raise ValueError(
            f"{path} is an .npz but not a tensegrity-mj trajectory: it has no {', '.join(missing)}"
        )
    try:
        out["scenario"] = json.loads(str(out.pop("scenario_json")))
        out["extras"] = json.loads(str(out.pop("extras_json")))
        out["vehicle"] = json.loads(str(out.pop("vehicle_json"))) if "vehicle_json" in out else None
    except json.JSONDecodeError:
        raise ValueError(
            f"{path}: its scenario or extras record is not JSON; the file is corrupt"
        ) from None
    return out


def json_default(o):
    """``json.dumps`` fallback of reports and saved trajectories: NumPy scalars and arrays as
    plain numbers and lists, anything else as its text (a report must always be written; a study
    record is stricter, :func:`tensegrity_mj.runner.provenance.json_default`)."""
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def read_report(path: Path) -> dict:
    """A ``report.json`` as a dict, or a one-line error naming the file."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError):
        data = None
    if not isinstance(data, dict):
        raise ValueError(
            f"{path} is not a tensegrity-mj report (not a JSON object); pass --spec/--vehicle "
            "instead"
        )
    return data


def _recorded_network(info: dict) -> Network:
    """The network a trajectory's (or its report's) vehicle record names: its spec by source or
    name, with the recorded damping, shell mass, string law, rods as beams and ``[bending]`` knobs
    (factors, prop-guard joint layout, joint damping law)."""
    spec_info = info.get("spec") or {}
    source = spec_info.get("source") or spec_info.get("name")
    spec = load_spec(source if source and Path(source).exists() else spec_info.get("name"))
    if spec_info.get("damping"):  # a run made with --damping
        spec = spec.replace(damping=DampingSpec(**spec_info["damping"]))
    design = info.get("design", {})
    shell = spec_info.get("shell") or {}
    if shell.get("mass_kg") is not None and shell["mass_kg"] != spec.shell.mass_kg:
        spec = spec.with_structure_mass(float(shell["mass_kg"]))
    if shell.get("string_law", "linear") != spec.shell.string_law:  # a run made with --string-law
        spec = spec.with_string_law(shell.get("string_law", "linear"))
    if "rod_segments" in shell:  # a run made with --rod-segments
        spec = spec.with_rod_segments(
            shell["rod_segments"], prop_guard=shell.get("prop_guard_rod_segments")
        )
    factor = float(design.get("bending_stiffness_factor", 1.0))  # the saved vehicle's own factor
    factors = {"tensegrity": factor, "prop_guard": factor, **(info.get("bending_factors") or {})}
    spec = spec.with_bending(
        bending_stiffness_factor=factors["tensegrity"],
        prop_guard_bending_factor=factors["prop_guard"],
        prop_guard_joints=8 if design.get("centre_straight_joints") is False else 10,
        joint_damping_law=design.get("joint_damping_law", "bending_axis"),
    )
    spec = with_properties(spec, spec_info.get("properties", ALLOWABLE))  # --properties
    return build_network(spec, design.get("kind", "tensegrity"))


def load(path: str | Path, net: Network | None = None) -> Trajectory:
    """A :class:`Trajectory` from a saved ``trajectory.npz`` (no dense output).

    The network is ``net`` when given, else the one the file embeds (its spec source or name,
    damping, shell mass, vehicle kind and bending factors), else the one the ``report.json`` next to
    an older file names; the saved member names, node masses and first-frame lengths must fit it.
    """
    path = Path(path)
    data = load_trajectory_arrays(path)
    if net is None:
        info = data.get("vehicle")
        if not info:
            rep = path.with_name("report.json")
            if not rep.exists():
                raise ValueError(
                    f"{path}: it names no vehicle and has no report.json beside it; pass "
                    "--spec/--vehicle"
                )
            info = read_report(rep)
        net = _recorded_network(info)
    names = tuple(str(n) for n in data["member_names"])
    if names != tuple(net.member_names) or len(data["node_mass"]) != net.n_nodes:
        raise ValueError(
            f"{path} was not written for vehicle {net.name} ({net.kind}): its members differ; "
            "pass the --spec/--vehicle it was run with"
        )
    # The same members are not the same design: node masses and the first frame's member lengths
    # (at rest but for the collision's first microseconds) must match, or the colours would be the
    # wrong vehicle's utilisation.
    if not np.allclose(data["node_mass"], net.mass, rtol=1e-9, atol=0.0):
        raise ValueError(
            f"{path} was written for a vehicle of other node masses ({data['node_mass'].sum():.4g} "
            f"kg against {net.total_mass:.4g} kg for {net.name}); pass the "
            "--spec/--vehicle/--structure-mass it was run with"
        )
    x = np.asarray(data["x"], float)
    if not np.all(np.isfinite(x)):
        k = int(np.argmax(~np.all(np.isfinite(x), axis=(1, 2))))
        raise ValueError(
            f"{path}: node positions are not finite from t = {data['t'][k] * 1e3:.3f} ms on (the "
            "run diverged); nothing to render"
        )
    # against the design's pre-tensioned lengths (a tabulated string law pre-strains its strings
    # by a few percent, Table I's by 0.6 per mille)
    strain0 = np.abs(net.member_lengths(x[0]) - net.member_lengths(net.x0_body)) / net.rest_length
    if strain0.max() > 0.02:
        raise ValueError(
            f"{path} does not fit vehicle {net.name}: its first frame stretches "
            f"{net.member_names[int(np.argmax(strain0))]} by {strain0.max() * 100:.0f} % from the "
            "design's pre-tensioned length; pass the --spec/--vehicle it was run with"
        )
    sc = data["scenario"]
    scenario = None
    if sc:
        scenario = Scenario(
            sc["kind"],
            sc["speed_mps"],
            attitude_matrix(*sc["attitude_yaw_pitch_roll_deg"]),
            sc["duration_s"],
            sc["obstacle_stiffness_N_per_m"],
            sc["rebound_speed_mps"],
            sc["gravity"],
            sc["friction"],
        )
    return Trajectory(
        network=net,
        scenario=scenario,
        backend=str(data["backend"]),
        t=data["t"],
        x=data["x"],
        v=data["v"],
        member_tension=data["member_tension"],
        member_damping=data["member_damping"],
        joint_moment=data["joint_moment"],
        contact_force=data["contact_force"],
        solve_time_s=float(data["solve_time_s"]),
        status=str(data["status"]),
        extras=data["extras"],
    )


def dense_pieces(traj: Trajectory) -> tuple | None:
    """(ts, t_old, h, y_old, q, n_nodes) of the compiled node model's dense output
    (``kernels.RadauSolution``: y = y_old + q (s, s^2, s^3), s = (t - t_old) / h in the piece
    ``searchsorted(ts, t) - 1``), which its reader (``analytic.solver._dense_reader``) carries as
    ``pieces``; None for any other ``dense`` (SciPy's, MuJoCo's none), which
    :meth:`Trajectory.states_at` then calls."""
    return getattr(traj.dense, "pieces", None)


@njit(cache=True, inline="always")
def _dense_value(q, y_old, k, j, s, s2, s3):  # pragma: no cover - compiled
    """State component ``j`` of piece ``k`` at s (with s^2, s^3): (q0 s + q2 s^3) + q1 s^2 +
    y_old, einsum's order (:func:`_dense_kernel`, :func:`_rod_forces_kernel`)."""
    y = (q[k, j, 0] * s + q[k, j, 2] * s3) + q[k, j, 1] * s2
    return y + y_old[k, j]


@njit(cache=True)
def _rod_forces_kernel(seg, t, t_old, h, y_old, q, n_nodes, ends, stiffness, rest,
                       floor):  # fmt: skip  # pragma: no cover - compiled
    """``forces.rod_forces`` (m, R) at the dense output's positions at times ``t`` (the pieces
    ``seg``): :func:`_dense_kernel`'s positions, one sample at a time, and the elastic kernel's
    length and force of each rod piece, the same bits, without the (m, N, 3) positions."""
    m, n_r = t.shape[0], ends.shape[0]
    out = np.empty((m, n_r))
    x = np.empty(3 * n_nodes)
    force = np.empty(n_r)
    for i in range(m):
        _sample_rod_forces(i, seg, t, t_old, h, y_old, q, n_nodes, ends, stiffness, rest, floor,
                           x, force)  # fmt: skip
        for c in range(n_r):
            out[i, c] = force[c]
    return out


@njit(cache=True, inline="always")
def _sample_rod_forces(i, seg, t, t_old, h, y_old, q, n_nodes, ends, stiffness, rest, floor, x,
                       force):  # fmt: skip  # pragma: no cover - compiled
    """Sample i's rod piece forces into ``force`` (R,): the dense positions at t[i] (piece
    seg[i]) into ``x`` (3N,) by :func:`_dense_value`, then each piece's elastic force
    (:func:`_rod_force_at`); shared by :func:`_rod_forces_kernel` and the dynamic-buckling scan's
    loads (``checks``)."""
    k = seg[i]
    s = (t[i] - t_old[k]) / h[k]
    s2 = s * s
    s3 = s2 * s
    for j in range(3 * n_nodes):
        x[j] = _dense_value(q, y_old, k, j, s, s2, s3)
    for c in range(ends.shape[0]):
        force[c] = _rod_force_at(x, ends[c, 0], ends[c, 1], stiffness[c], rest[c], floor[c])


@njit(cache=True, inline="always")
def _rod_force_at(x, a, b, stiffness, rest, floor):  # pragma: no cover - compiled
    """The elastic force of the member from node ``a`` to ``b`` at flat positions ``x`` (3N,):
    ``forces._elastic_kernel``'s length (x, y, z summed in order) and k max(L - L0, floor)."""
    a, b = 3 * a, 3 * b
    d0, d1, d2 = x[b] - x[a], x[b + 1] - x[a + 1], x[b + 2] - x[a + 2]
    length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return stiffness * max(length - rest, floor)


@njit(cache=True)
def _dense_kernel(seg, t, t_old, h, y_old, q, n_nodes, need_v):  # pragma: no cover - compiled
    """Positions and velocities (m, N, 3) at times ``t`` in the pieces ``seg`` of a compiled run's
    dense output (:func:`dense_pieces`), in the stress analysis' layout without the (m, n, 3)
    gather of ``q``: (q0 s + q2 s^3) + q1 s^2 + y_old, einsum's order, so the same bits as
    SciPy's evaluation; the velocities only where ``need_v`` (zero elsewhere)."""
    m = t.shape[0]
    n3 = 3 * n_nodes
    x = np.empty((m, n_nodes, 3))
    v = np.zeros((m, n_nodes, 3))
    for i in range(m):
        k = seg[i]
        s = (t[i] - t_old[k]) / h[k]
        s2 = s * s
        s3 = s2 * s
        for a in range(n_nodes):
            for c in range(3):
                x[i, a, c] = _dense_value(q, y_old, k, 3 * a + c, s, s2, s3)
        if need_v[i]:
            for a in range(n_nodes):
                for c in range(3):
                    v[i, a, c] = _dense_value(q, y_old, k, n3 + 3 * a + c, s, s2, s3)
    return x, v
