"""A ``dm_env`` environment for the re-orientation task (controller tuning, learning).

Episode: the rigid MuJoCo vehicle (:class:`~tensegrity_mj.reorient.closed_loop.ReorientSim`) starts
at rest on a non-takeoff face; each step holds an action for one control period (default 2 ms,
500 Hz).

Observations (dict, body frame unless named otherwise):
    ``attitude``       (4,) unit quaternion (w, x, y, z) body -> world, from the IMU site
    ``body_rate``      (3,) gyro, rad/s
    ``accelerometer``  (3,) specific force, m/s^2
    ``contact_face``   () int, the face whose normal points most nearly down
    ``next_face``      () int, the planned next face from there (-1 on a takeoff face)
    ``time``           () s since the episode start

Actions:
    ``action="thrust"``: (4,) propeller thrusts in N within [thrust_min_N, thrust_max_N];
    ``action="torque"``: (3,) torque about the rotation point of the planned rotation
    ``contact_face -> next_face``, converted by the QP mixer.

Reward 1 and termination when the vehicle rests (|omega| < settle rate for the settle time) on a
takeoff face; truncation at ``max_time_s``.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_env import specs

from .. import geometry
from ..spec import VehicleSpec
from .closed_loop import (
    ReorientConfig,
    ReorientController,
    ReorientSim,
    contact_face_from_up,
    thrust_sum_range,
)
from .feasibility import feasibility_map
from .mixer import ThrustMixer
from .routes import plan_routes


class ReorientEnv(dm_env.Environment):
    """dm_env re-orientation task.

    Args:
        spec: vehicle spec.
        action: "thrust" (4 thrusts) or "torque" (3-vector about the rotation point, mixed).
        start_faces: faces to start from (drawn uniformly with ``seed``; default: the 18
            non-takeoff faces); or call ``reset(face=...)``.
        config: timing and settle thresholds (:class:`ReorientConfig`).
        seed: RNG seed for start faces (same seed = same sequence).
    """

    def __init__(
        self,
        spec: VehicleSpec,
        action: str = "thrust",
        start_faces=None,
        config: ReorientConfig | None = None,
        seed: int = 0,
    ):
        if action not in ("thrust", "torque"):
            raise ValueError(f"action = {action!r} is not allowed; allowed: thrust, torque")
        self.action_kind = action
        self.sim = ReorientSim(spec)
        self.vehicle = self.sim.vehicle
        self.config = ReorientConfig.from_spec(spec) if config is None else config
        self.plan = plan_routes(feasibility_map(self.vehicle))
        self.normals = self.vehicle.face_normals_body
        faces = (
            [f for f in range(geometry.N_FACES) if f not in self.vehicle.takeoff_faces]
            if start_faces is None
            else [geometry.check_face(f) for f in start_faces]
        )
        self.start_faces = list(faces)
        self._rng = np.random.default_rng(seed)
        m = self.sim.model
        self.n_sub = max(1, int(round(1.0 / (self.config.control_rate_hz * m.opt.timestep))))
        self._mixers: dict = {}
        self._rots = ReorientController(self.vehicle, self.plan, self.config).rotations
        self._reset_next = True
        self._calm = 0.0

    # -- specs -------------------------------------------------------------------------------
    def observation_spec(self):
        return {
            "attitude": specs.Array((4,), np.float64, "attitude"),
            "body_rate": specs.Array((3,), np.float64, "body_rate"),
            "accelerometer": specs.Array((3,), np.float64, "accelerometer"),
            "contact_face": specs.BoundedArray(
                (), np.int64, 0, geometry.N_FACES - 1, "contact_face"
            ),
            "next_face": specs.BoundedArray((), np.int64, -1, geometry.N_FACES - 1, "next_face"),
            "time": specs.Array((), np.float64, "time"),
        }

    def action_spec(self):
        v = self.vehicle
        if self.action_kind == "thrust":
            return specs.BoundedArray((4,), np.float64, v.thrust_min_N, v.thrust_max_N, "thrust_N")
        return specs.Array((3,), np.float64, "torque_Nm")

    # -- episode -----------------------------------------------------------------------------
    def reset(self, face: int | None = None) -> dm_env.TimeStep:
        face = (
            int(self._rng.choice(self.start_faces)) if face is None else geometry.check_face(face)
        )
        self.start_face = face
        self.sim.reset(face)
        self._t0 = self.sim.data.time
        self._calm = 0.0
        self._reset_next = False
        return dm_env.restart(self._observation())

    def _observation(self) -> dict:
        att, gyro, acc = self.sim.read()
        face = contact_face_from_up(self.normals, att.T @ np.array([0.0, 0.0, 1.0]))
        nxt = self.plan.next_face(face)
        quat = self.sim.data.sensordata[self.sim._quat].copy()
        self._last = (att, face, nxt)
        return {
            "attitude": quat,
            "body_rate": gyro,
            "accelerometer": acc,
            "contact_face": np.int64(face),
            "next_face": np.int64(-1 if nxt is None else nxt),
            "time": np.float64(self.sim.data.time - self._t0),
        }

    def thrust_for(self, action: np.ndarray) -> np.ndarray:
        """The thrusts an action means (clipped thrusts, or the QP mixer's for a torque).

        A torque is mixed like the closed loop does it: with ``config.friction_use`` (default 0.7)
        the net thrust is held inside the no-slip range (``thrust_sum_range``), so the task's
        default cannot skid the vehicle across the ground (the paper's mixer, ``friction_use=None``,
        slides it 6.8 m at up to 5.5 m/s from face 1, docs/README_reorient.md)."""
        v = self.vehicle
        a = np.asarray(action, float)
        if self.action_kind == "thrust":
            return np.clip(a, v.thrust_min_N, v.thrust_max_N)
        _, face, nxt = self._last
        if nxt is None:
            return np.zeros(4)
        pair = (face, nxt)
        if pair not in self._mixers:
            self._mixers[pair] = ThrustMixer.for_rotation(v, self._rots[pair], self.config.solver)
        bounds = None
        if self.config.friction_use is not None:
            att = self._last[0]
            bounds = thrust_sum_range(att, v.weight_N, v.friction, self.config.friction_use)
        return self._mixers[pair].mix(a, bounds).thrust_N

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        f = self.thrust_for(action)
        self.sim.set_thrust(f)
        self.sim.mujoco.mj_step(self.sim.model, self.sim.data, nstep=self.n_sub)
        obs = self._observation()
        dt = self.n_sub * self.sim.model.opt.timestep
        self._calm = (
            self._calm + dt
            if np.linalg.norm(obs["body_rate"]) < self.config.settle_rate_radps
            else 0.0
        )
        if (
            int(obs["contact_face"]) in self.vehicle.takeoff_faces
            and self._calm >= self.config.settle_time_s
        ):
            self._reset_next = True
            return dm_env.termination(1.0, obs)
        if float(obs["time"]) >= self.config.max_time_s or not np.all(
            np.isfinite(self.sim.data.qpos)
        ):
            self._reset_next = True
            return dm_env.truncation(0.0, obs)
        return dm_env.transition(0.0, obs)


class ControllerPolicy:
    """The paper's controller (:class:`ReorientController`) as a thrust policy for :class:`ReorientEnv`."""

    def __init__(self, env: ReorientEnv, config: ReorientConfig | None = None):
        self.env = env
        self.controller = ReorientController(env.vehicle, env.plan, config or env.config)

    def initialize_episode(self) -> None:
        self.controller.initialize_episode()

    def __call__(self, timestep: dm_env.TimeStep) -> np.ndarray:
        obs = timestep.observation
        q = obs["attitude"]
        r = np.zeros(9)
        self.env.sim.mujoco.mju_quat2Mat(r, q)
        return self.controller.before_step(
            float(obs["time"]), r.reshape(3, 3), obs["body_rate"], obs["accelerometer"]
        )


def run_episode(env: ReorientEnv, policy: ControllerPolicy, face: int) -> dict:
    """One episode: success, time to the takeoff face, peak |thrust|, and the settled-face sequence."""
    policy.initialize_episode()
    ts = env.reset(face)
    peak, ret = 0.0, 0.0
    while True:
        a = policy(ts)
        peak = max(peak, float(np.abs(env.thrust_for(a)).max()))
        ts = env.step(a)
        ret += ts.reward or 0.0
        if ts.last():
            break
    faces = list(policy.controller.faces) or [face]
    if int(ts.observation["contact_face"]) != faces[-1]:
        faces.append(int(ts.observation["contact_face"]))
    return {
        "start_face": face,
        "success": bool(ts.discount == 0.0 and ret > 0),
        "time_s": float(ts.observation["time"]),
        "peak_thrust_N": peak,
        "faces": faces,
        "return": ret,
    }
