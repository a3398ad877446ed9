"""The trajectory type both backends return, so stress analysis, plots and cross-checks are shared."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .forces import joint_moments, member_forces
from .network import Network


@dataclass
class Trajectory:
    """Node states and member loads over time (world frame, SI units).

    Attributes:
        network: the design that was simulated.
        scenario: the scenario (``tensegrity_mj.scenario.Scenario``) or None.
        backend: "analytic" or "mujoco".
        t: (T,) s, every accepted solver step (analytic) or every physics step (MuJoCo).
        x, v: (T, N, 3) node positions (m) and velocities (m/s).
        member_tension: (T, M) elastic axial force, tension positive (N); rods negative in compression.
        member_damping: (T, M) damper force along each member (N).
        joint_moment: (T, J) bending moment magnitude at each joint (N m), spring + damper.
        contact_force: (T, N, 3) obstacle force on each node (N).
        solve_time_s: wall-clock of the simulation alone.
        status: why the run stopped: "rebound", "separation" or "duration".
        dense: optional callable t -> (x, v) between samples (analytic dense output), for true peaks.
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

    @classmethod
    def from_states(cls, net: Network, t, x, v, contact_force, joint_moment=None, **kw) -> "Trajectory":
        """Build a trajectory from node states, computing member and joint loads with the shared
        force code (``tensegrity_mj.forces``); ``joint_moment`` (T, J), if given, is taken as is
        (a backend that knows the moments it applied)."""
        x = np.asarray(x, float)
        v = np.asarray(v, float)
        elastic, damping, _ = member_forces(net, x, v)
        if joint_moment is not None:
            moment = np.asarray(joint_moment, float)
        elif len(net.joints):
            moment, _, _ = joint_moments(net, x, v)
        else:
            moment = np.zeros((len(t), 0))
        return cls(network=net, t=np.asarray(t, float), x=x, v=v, member_tension=elastic, member_damping=damping,
                   joint_moment=moment, contact_force=np.asarray(contact_force, float), **kw)

    @property
    def com_velocity(self) -> np.ndarray:
        """(T, 3) centre-of-mass velocity."""
        m = self.network.mass
        return np.einsum("n,tnk->tk", m, self.v) / m.sum()

    def save(self, path: str | Path) -> None:
        """Write an ``.npz`` with every array, names and the scenario as JSON."""
        scen = self.scenario.describe() if hasattr(self.scenario, "describe") else {}
        np.savez_compressed(
            path, t=self.t, x=self.x, v=self.v, member_tension=self.member_tension,
            member_damping=self.member_damping, joint_moment=self.joint_moment, contact_force=self.contact_force,
            members=self.network.members, joints=self.network.joints,
            member_names=np.array(self.network.member_names), joint_names=np.array(self.network.joint_names),
            node_mass=self.network.mass, backend=self.backend, status=self.status,
            solve_time_s=self.solve_time_s, scenario_json=json.dumps(scen),
            extras_json=json.dumps(self.extras, default=float),
        )


TRAJECTORY_ARRAYS = ("t", "x", "v", "member_tension", "member_damping", "joint_moment", "contact_force",
                     "members", "joints", "member_names", "node_mass", "backend", "status", "solve_time_s",
                     "scenario_json", "extras_json")
"""The arrays :meth:`Trajectory.save` writes and :func:`load_trajectory_arrays` needs."""


def load_trajectory_arrays(path: str | Path) -> dict:
    """Read a saved trajectory ``.npz`` back as a dict of arrays (scenario and extras parsed).

    Raises:
        ValueError: the file is missing, not an npz (truncated, text, pickled objects) or lacks the
            arrays a trajectory has; the message names the file.
    """
    import zipfile
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError("a bare array, not an .npz archive")
            out = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ValueError(f"{path}: no such trajectory file") from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        reason = str(exc).split("\n")[0] if "pickle" not in str(exc) else "it is not an .npz of arrays"
        raise ValueError(f"{path} is not a trajectory written by tensegrity-mj (truncated or another file: "
                         f"{reason})") from None
    missing = [k for k in TRAJECTORY_ARRAYS if k not in out]
    if missing:
        raise ValueError(f"{path} is an .npz but not a tensegrity-mj trajectory: it has no {', '.join(missing)}")
    try:
        out["scenario"] = json.loads(str(out.pop("scenario_json")))
        out["extras"] = json.loads(str(out.pop("extras_json")))
    except json.JSONDecodeError:
        raise ValueError(f"{path}: its scenario or extras record is not JSON; the file is corrupt") from None
    return out
