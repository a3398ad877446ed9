"""Closed-loop re-orientation in MuJoCo (paper Sec. III-C to III-E, Sec. IV-B "Videos").

The rigid variant of the MuJoCo model (``tensegrity_mj.mjcf.generate(net, "rigid", "ground")``: one
free body, rod capsules, spec mass and inertia at the CoM, four thrust actuators along body z with
forward drag torque plus a reverse-drag correction actuator each, IMU site) rests on a face on the
ground, friction from the spec's ``reorientation.friction``. A controller runs at
``control_rate_hz`` (default 500 Hz) on the IMU readings (gyro, accelerometer) and the attitude
quaternion, as a small finite-state machine:

``SETTLE`` wait until the body rates are small, then detect the contact face from the accelerometer
(gravity direction in the body frame) -> ``DONE`` on a takeoff face, else plan (route from the
connection graph) -> ``ROTATE`` track the two-piece reference about the shared edge (tracking
controller + QP mixer) until the target face is down (thrust off) or the rotation times out ->
``SETTLE``; landing on an unexpected face simply re-plans from there.

A push (``push_N``) is a horizontal force at the highest shell node for ``push_duration_s`` in the
middle of the first rotation, against (or along) the CoM's horizontal motion, turned by a seeded
random angle within +-30 deg.

Reverse thrust's larger drag torque: the generator's ``prop<k>_reverse_drag`` actuators add
``h (kappa_r - kappa_f) min(f, 0)`` about body z; the controller writes them with the
``GeneratedModel.set_thrust`` convention (through the generator's actuator index maps), so the
plant's drag torque is the same piecewise-linear function of thrust that the mixer models.

Friction: the mixer is given a range for the net thrust (:func:`thrust_sum_range`) so that its
least-norm thrusts do not push the vehicle sideways harder than friction holds (an extension of
the paper's mixer; ``friction_use=None`` turns it off).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import geometry
from ..frames import rotation_onto
from ..mjcf import generate
from ..network import build_tensegrity
from ..sim.log import route_mujoco_warnings
from ..spec import VehicleSpec
from ..viz.plots import save_figure
from ..viz.render import draw_text
from .feasibility import feasibility_map
from .mixer import ThrustMixer
from .reference import ReferenceRotation
from .rotation import all_rotations
from .routes import RoutePlan, plan_routes
from .tracking import TrackingGains, desired_acceleration, torque_command
from .vehicle import ReorientVehicle, reorient_vehicle

SETTLE, ROTATE, DONE, FAILED = "settle", "rotate", "done", "failed"


@dataclass(frozen=True)
class ReorientConfig:
    """Controller and episode settings (SI units).

    Attributes:
        trajectory_time_s: T of each face rotation (Eq. AngAccValue).
        zeta, omega_radps: tracking gains zeta_r, omega_r.
        solver: mixer QP backend.
        control_rate_hz: controller rate (the physics runs at the model's timestep).
        max_time_s: episode limit (simulated).
        settle_rate_radps, settle_time_s: "at rest" = the gyro's moving average (time constant
            ``settle_filter_s``, so sensor noise averages out) below this rate for this long.
        settle_timeout_s: if the vehicle never reads as at rest this long (a noisy or biased gyro),
            the controller goes on with the face the accelerometer sees, and says so in ``message``.
        landed_angle_rad, landed_rate_radps: the rotation is over (thrust off) when the target face's
            normal is this close to -z and the body turns slower than this (passing through the
            target attitude fast keeps the controller braking).
        rotation_timeout_s: a rotation is abandoned this long after its reference ends.
        max_rotation_attempts: a rotation that leaves the vehicle on its start face this many times
            is dropped from the plan (re-planned without it; failure, with the reason, if no route
            is left).
        push_N, push_duration_s, push_seed: the disturbance (0 N: none).
        push_direction: "against" the CoM's horizontal motion (holds the rotation back) or
            "along" it (throws the vehicle over).
        friction_use: keep the net thrust's horizontal push within this fraction of the static
            friction budget mu (m g - vertical thrust) (:func:`thrust_sum_range`); None: the paper's
            mixer without it.
    """

    trajectory_time_s: float = 1.0
    zeta: float = 0.7
    omega_radps: float = 10.0
    solver: str = "daqp"
    control_rate_hz: float = 500.0
    max_time_s: float = 30.0
    settle_rate_radps: float = 0.05
    settle_time_s: float = 0.1
    settle_filter_s: float = 0.05
    settle_timeout_s: float = 5.0
    landed_angle_rad: float = math.radians(3.0)
    landed_rate_radps: float = 1.0
    rotation_timeout_s: float = 1.0
    max_rotation_attempts: int = 3
    push_N: float = 0.0
    push_duration_s: float = 0.1
    push_seed: int = 0
    push_direction: str = "along"
    friction_use: float | None = 0.7

    def __post_init__(self):
        checks = {
            "trajectory_time_s": self.trajectory_time_s,
            "control_rate_hz": self.control_rate_hz,
            "max_time_s": self.max_time_s,
            "push_duration_s": self.push_duration_s,
        }
        for name, value in checks.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} is out of range; allowed (0, inf)")
        if not (isinstance(self.max_rotation_attempts, int) and self.max_rotation_attempts >= 1):
            raise ValueError(
                f"max_rotation_attempts = {self.max_rotation_attempts!r} is out of range; allowed integers >= 1"
            )
        for name in ("settle_time_s", "settle_filter_s", "settle_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} is out of range; allowed (0, inf) s")
        if not (math.isfinite(self.push_N) and self.push_N >= 0):
            raise ValueError(f"push_N = {self.push_N!r} is out of range; allowed [0, inf) N")
        TrackingGains(self.zeta, self.omega_radps)
        if self.push_direction not in ("against", "along"):
            raise ValueError(
                f"push_direction = {self.push_direction!r} is not allowed; allowed: against, along"
            )

    @classmethod
    def from_spec(cls, spec: VehicleSpec, **overrides) -> "ReorientConfig":
        """Settings from the spec's ``[reorientation]`` table, with keyword overrides."""
        r = spec.reorientation
        base = cls(trajectory_time_s=r.trajectory_time_s, zeta=r.zeta, omega_radps=r.omega_radps)
        # None means "the spec's value" for the spec-backed fields (CLI defaults); elsewhere it is a value.
        spec_backed = ("trajectory_time_s", "zeta", "omega_radps")
        return replace(
            base, **{k: v for k, v in overrides.items() if v is not None or k not in spec_backed}
        )


def thrust_sum_range(
    attitude: np.ndarray, weight_N: float, mu: float, use: float
) -> tuple[float, float]:
    """Bounds on the net thrust S = sum f_i that keep the vehicle from sliding (quasi-static).

    Net thrust S along body z has a vertical part S cos(phi) (lifting) and a horizontal part
    |S| sin(phi); not sliding needs |S| sin(phi) <= c mu (W - S cos(phi)) with c = ``use``. This
    extends the paper's mixer, which ignores friction: on faces where body z is almost horizontal
    (faces 0, 1, 5, 6) its least-norm thrusts push the vehicle sideways harder than mu = 0.2 holds.

    Returns:
        (lo, hi) in N (+-inf where unbounded).
    """
    cos_phi = float(attitude[2, 2])
    sin_phi = math.sqrt(max(0.0, 1.0 - cos_phi * cos_phi))
    cm = use * mu
    den_hi = sin_phi + cm * cos_phi
    den_lo = sin_phi - cm * cos_phi
    hi = cm * weight_N / den_hi if den_hi > 1e-9 else math.inf
    lo = -cm * weight_N / den_lo if den_lo > 1e-9 else -math.inf
    return lo, hi


def contact_face_from_up(normals_body: np.ndarray, up_body: np.ndarray) -> int:
    """The face whose outward normal points most nearly down (against ``up_body``)."""
    return int(np.argmin(normals_body @ (up_body / np.linalg.norm(up_body))))


def resting_pose(
    vehicle_nodes_design: np.ndarray, face: int, radius_m: float, yaw_rad: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(position of the design origin (3,), attitude R (3, 3)) with ``face`` flat on z = 0.

    The lowest points are the face's three node ends (capsule radius ``radius_m``).
    """
    geometry.check_face(face)
    n = geometry.face_normals(vehicle_nodes_design)[face]
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    att = yaw @ rotation_onto(n, np.array([0.0, 0.0, -1.0]))
    z = vehicle_nodes_design[: geometry.N_SHELL_NODES] @ att.T
    return np.array([0.0, 0.0, radius_m - z[:, 2].min() + 1e-5]), att


@dataclass
class RotationRecord:
    face_from: int
    face_to: int
    t_start_s: float
    t_end_s: float = float("nan")
    landed_on: int = -1
    peak_thrust_N: float = 0.0
    stage2_steps: int = 0
    steps: int = 0


class ReorientController:
    """The re-orientation FSM. Hooks named for when they run (dm_control style).

    ``initialize_episode()`` before the first step; ``before_step(t, quat, gyro, accel)`` returns the
    four thrust commands (N) to hold until the next control step.
    """

    def __init__(self, vehicle: ReorientVehicle, plan: RoutePlan, config: ReorientConfig):
        self.vehicle, self.plan, self.config = vehicle, plan, config
        self._plan0 = plan  # an episode may drop rotations; the next starts afresh
        self.gains = TrackingGains(config.zeta, config.omega_radps)
        self.rotations = all_rotations(vehicle)
        self.normals = vehicle.face_normals_body
        self._mixers: dict = {}
        self.initialize_episode()

    def mixer(self, pair) -> ThrustMixer:
        if pair not in self._mixers:
            self._mixers[pair] = ThrustMixer.for_rotation(
                self.vehicle, self.rotations[pair], self.config.solver
            )
        return self._mixers[pair]

    def initialize_episode(self) -> None:
        self.state = SETTLE
        self.plan = self._plan0
        self.faces: list[int] = []
        self.records: list[RotationRecord] = []
        self.replans = 0
        self._calm_since: float | None = None
        self._settle_since: float | None = None
        self._failed_attempts: dict[tuple[int, int], int] = {}
        self.dropped_rotations: list[tuple[int, int]] = []
        self._gyro_avg = np.zeros(3)
        self._t_last: float | None = None
        self._expected: int | None = None
        self._ref: ReferenceRotation | None = None
        self._pair = None
        self._t0 = 0.0
        self.mix_times_s: list[float] = []
        self.peak_thrust_N = 0.0
        self.message = ""

    # -- FSM ---------------------------------------------------------------------------------
    def before_step(
        self, t: float, attitude: np.ndarray, gyro: np.ndarray, accel: np.ndarray
    ) -> np.ndarray:
        """Thrust commands (4,) N for the next control period."""
        if self.state in (DONE, FAILED):
            return np.zeros(4)
        if self.state == SETTLE:
            return self._settle(t, gyro, accel)
        return self._rotate(t, attitude, gyro)

    def _settle(self, t, gyro, accel) -> np.ndarray:
        cfg = self.config
        if self._settle_since is None:
            self._settle_since = t
        dt = 0.0 if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        self._gyro_avg += (1.0 - math.exp(-dt / cfg.settle_filter_s)) * (
            np.asarray(gyro, float) - self._gyro_avg
        )
        timed_out = t - self._settle_since > cfg.settle_timeout_s
        if not timed_out:
            if np.linalg.norm(self._gyro_avg) > cfg.settle_rate_radps:
                self._calm_since = None
                return np.zeros(4)
            if self._calm_since is None:
                self._calm_since = t
            if t - self._calm_since < cfg.settle_time_s:
                return np.zeros(4)
        else:
            self.message = (
                f"rest check timed out after {cfg.settle_timeout_s:g} s (averaged gyro "
                f"{np.linalg.norm(self._gyro_avg):.3f} rad/s above {cfg.settle_rate_radps:g}); "
                "went on with the accelerometer's face"
            )
        self._settle_since = None
        face = contact_face_from_up(self.normals, accel)
        if self.records and self.records[-1].landed_on < 0:
            rec = self.records[-1]
            rec.landed_on = face  # where the last rotation really ended
            if face == rec.face_from:  # it did not leave its face: count the failure
                pair = (rec.face_from, rec.face_to)
                self._failed_attempts[pair] = self._failed_attempts.get(pair, 0) + 1
                if self._failed_attempts[pair] >= cfg.max_rotation_attempts:
                    self.plan = self.plan.without(pair)
                    self.dropped_rotations.append(pair)
        if not self.faces or self.faces[-1] != face:
            self.faces.append(face)
        if self._expected is not None and face != self._expected:
            self.replans += 1
        self._calm_since = None
        if face in self.vehicle.takeoff_faces:
            self.state = DONE
            return np.zeros(4)
        nxt = self.plan.next_face(face)
        if nxt is None:
            self.state = FAILED
            dropped = (
                f" after dropping the rotations {', '.join(f'{a}->{b}' for a, b in self.dropped_rotations)}, "
                f"each of which failed {cfg.max_rotation_attempts} times"
                if self.dropped_rotations
                else ""
            )
            self.message = f"face {face} has no route to a takeoff face{dropped}"
            return np.zeros(4)
        self._start_rotation(t, face, nxt)
        return np.zeros(4)

    def _start_rotation(self, t, face, nxt) -> None:
        self._pair = (face, nxt)
        rot = self.rotations[self._pair]
        self._ref = None  # built from the first attitude reading of the rotation
        self._ref_args = (rot.axis_body, rot.angle_rad, self.config.trajectory_time_s)
        self._t0 = t
        self._expected = nxt
        self.state = ROTATE
        self.records.append(RotationRecord(face, nxt, t))

    def _rotate(self, t, attitude, gyro) -> np.ndarray:
        cfg = self.config
        rec = self.records[-1]
        if self._ref is None:
            self._ref = ReferenceRotation(attitude.copy(), *self._ref_args)
        rot = self.rotations[self._pair]
        tau_ref = t - self._t0
        up = attitude.T @ np.array([0.0, 0.0, 1.0])
        down_angle = math.acos(float(np.clip(-self.normals[rot.face_to] @ up, -1, 1)))
        if (
            tau_ref > 0.5 * cfg.trajectory_time_s
            and down_angle < cfg.landed_angle_rad
            and float(np.linalg.norm(gyro)) < cfg.landed_rate_radps
        ):
            return self._end_rotation(t, rec)
        if tau_ref > cfg.trajectory_time_s + cfg.rotation_timeout_s:
            return self._end_rotation(t, rec)
        acc = desired_acceleration(self._ref, self.gains, tau_ref, attitude, gyro)
        tau = torque_command(self.vehicle, rot, acc, attitude, gyro)
        bounds = None
        if cfg.friction_use is not None:
            bounds = thrust_sum_range(
                attitude, self.vehicle.weight_N, self.vehicle.friction, cfg.friction_use
            )
        t_mix = time.perf_counter()
        res = self.mixer(self._pair).mix(tau, bounds)
        self.mix_times_s.append(time.perf_counter() - t_mix)
        f = res.thrust_N
        rec.steps += 1
        rec.stage2_steps += res.stage == 2
        peak = float(np.abs(f).max())
        rec.peak_thrust_N = max(rec.peak_thrust_N, peak)
        self.peak_thrust_N = max(self.peak_thrust_N, peak)
        return f

    def _end_rotation(self, t, rec) -> np.ndarray:
        rec.t_end_s = t
        self.state = SETTLE
        self._calm_since = None
        return np.zeros(4)


@dataclass
class ReorientResult:
    """Outcome of one closed-loop episode."""

    start_face: int
    faces: list
    success: bool
    time_s: float
    rotations: list
    replans: int
    peak_thrust_N: float
    wall_time_s: float
    push_N: float
    push_applied_at_s: float | None
    message: str = ""
    mix_time_median_us: float = float("nan")
    config: dict = field(default_factory=dict)
    dropped_rotations: list = field(default_factory=list)
    """(from, to) rotations dropped from the plan after failing ``max_rotation_attempts`` times."""
    video_error: str | None = None
    """Why the video could not be made (the episode itself ran to the end without it)."""
    render_time_s: float = 0.0
    """Wall-clock spent rendering video frames (not in ``wall_time_s``)."""
    trace: dict | None = None
    """With ``record=True``: per control step ``t_s``, ``thrust_N`` (T, 4), ``lowest_face`` (the face
    pointing most nearly down), ``rate_radps`` |omega|, ``state`` and ``tilt_rad`` (angle of body z
    from world up)."""

    @property
    def realtime_factor(self) -> float:
        return self.time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def text(self) -> str:
        status = (
            "reached takeoff face" if self.success else f"FAILED ({self.message or 'time limit'})"
        )
        push = (
            f", push {self.push_N:g} N at t = {self.push_applied_at_s:.2f} s"
            if self.push_applied_at_s
            else ""
        )
        return (
            f"faces: {' -> '.join(map(str, self.faces))}  [{status} in {self.time_s:.2f} s simulated, "
            f"{len(self.rotations)} rotations, {self.replans} re-plans, peak |thrust| {self.peak_thrust_N:.2f} N"
            f"{push}; {self.wall_time_s:.2f} s wall, {self.realtime_factor:.0f}x real time]"
        )

    def to_dict(self) -> dict:
        return {
            "start_face": self.start_face,
            "faces": [int(f) for f in self.faces],
            "success": bool(self.success),
            "time_s": float(self.time_s),
            "replans": self.replans,
            "peak_thrust_N": self.peak_thrust_N,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
            "push_N": self.push_N,
            "push_applied_at_s": self.push_applied_at_s,
            "message": self.message,
            "mix_time_median_us": self.mix_time_median_us,
            "config": self.config,
            "video_error": self.video_error,
            "render_time_s": self.render_time_s,
            "dropped_rotations": self.dropped_rotations,
            "rotations": [dict(vars(r)) for r in self.rotations],
        }


class ReorientSim:
    """The MuJoCo side: model, initial pose, sensor reading, thrust writing, pushes.

    Args:
        spec: vehicle spec; vehicle: its :class:`ReorientVehicle` (CoM offset / friction override).
    """

    def __init__(self, spec: VehicleSpec, vehicle: ReorientVehicle | None = None):
        import mujoco

        route_mujoco_warnings()  # no MUJOCO_LOG.TXT in the user's folder
        self.mujoco = mujoco
        self.net = build_tensegrity(spec)
        self.vehicle = reorient_vehicle(spec, net=self.net) if vehicle is None else vehicle
        self.gm = generate(
            self.net,
            variant="rigid",
            scene="ground",
            com_offset_m=self.vehicle.com_offset_m,
            friction=self.vehicle.friction,
        )
        self.model = self.gm.model
        self.data = mujoco.MjData(self.model)
        self.body = self.gm.bodies["vehicle"]
        self.free_qpos = int(self.model.jnt_qposadr[self.gm.joints["vehicle_free"]])
        self.radius_m = float(self.net.outer_radius[self.net.rods].max())
        adr = self.gm.sensor_adr
        self._quat, self._gyro, self._acc, self._vel = (
            adr[k] for k in ("imu_quat", "imu_gyro", "imu_accelerometer", "imu_linvel")
        )
        self._act, self._rev = self.gm.prop_actuator, self.gm.prop_reverse_actuator
        self._mat = np.zeros(9)

    def set_thrust(self, thrust_N: np.ndarray) -> None:
        """Same as ``GeneratedModel.set_thrust`` (thrust actuators get f, reverse-drag ones min(f, 0)),
        through the generator's index maps without the per-call allocation."""
        self.data.ctrl[self._act] = thrust_N
        self.data.ctrl[self._rev] = np.minimum(thrust_N, 0.0)

    def reset(self, face: int, yaw_rad: float = 0.0) -> None:
        m, d = self.model, self.data
        self.mujoco.mj_resetData(m, d)
        pos, att = resting_pose(self.net.x0_body, face, self.radius_m, yaw_rad)
        quat = np.zeros(4)
        self.mujoco.mju_mat2Quat(quat, att.ravel())
        a = self.free_qpos
        d.qpos[a : a + 3] = pos
        d.qpos[a + 3 : a + 7] = quat
        self.mujoco.mj_forward(m, d)

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(attitude R body->world from the IMU quaternion, gyro (body, rad/s), accelerometer (body, m/s^2))."""
        sd = self.data.sensordata
        self.mujoco.mju_quat2Mat(self._mat, sd[self._quat])
        return self._mat.reshape(3, 3).copy(), sd[self._gyro].copy(), sd[self._acc].copy()


def overlay_text(
    ctrl: "ReorientController", t: float, attitude: np.ndarray, thrust_N: np.ndarray
) -> str:
    """The video overlay of a re-orientation: time, the face down now and the target, the four
    thrusts and the controller state."""
    face = contact_face_from_up(ctrl.normals, attitude[2])
    rotating = ctrl._pair if ctrl.state == ROTATE and ctrl._pair else None
    route = f"lowest face {face}" + (
        f", rotation {rotating[0]} -> {rotating[1]}" if rotating else ""
    )
    thrusts = " ".join(f"{x:+.2f}" for x in np.asarray(thrust_N, float))
    return f"t = {t:5.2f} s   {ctrl.state}\n{route}\nthrust N: {thrusts}"


def run_reorientation(
    spec: VehicleSpec,
    start_face: int,
    config: ReorientConfig | None = None,
    *,
    vehicle: ReorientVehicle | None = None,
    plan: RoutePlan | None = None,
    sim: ReorientSim | None = None,
    video: str | None = None,
    yaw_rad: float = 0.0,
    record: bool = False,
) -> ReorientResult:
    """Run one closed-loop re-orientation episode from ``start_face``.

    Args:
        spec: vehicle spec.
        start_face: contact face at the start (0..19).
        config: controller settings (default: from the spec).
        vehicle: re-orientation model (default: from the spec); its CoM offset and friction also
            set the MuJoCo model's.
        plan: route plan (default: planned for ``vehicle``).
        sim: a :class:`ReorientSim` to reuse (sweeps).
        video: MP4 path (off-screen rendering, slow).
        yaw_rad: heading of the start pose.
        record: keep a per-step trace (:attr:`ReorientResult.trace`).

    Returns:
        :class:`ReorientResult`.
    """
    geometry.check_face(start_face)
    config = ReorientConfig.from_spec(spec) if config is None else config
    sim = ReorientSim(spec, vehicle) if sim is None else sim
    vehicle = sim.vehicle
    plan = plan_routes(feasibility_map(vehicle)) if plan is None else plan
    ctrl = ReorientController(vehicle, plan, config)
    m, d = sim.model, sim.data
    sim.reset(start_face, yaw_rad)
    n_sub = max(1, int(round(1.0 / (config.control_rate_hz * m.opt.timestep))))
    dt_ctrl = n_sub * m.opt.timestep
    rng = np.random.default_rng(config.push_seed)
    push_at = push_dir = None
    push_applied = None
    frames, renderer, next_frame = [], None, 0.0
    video_error, render_s = None, 0.0
    if video:
        try:
            renderer = sim.mujoco.Renderer(m, 480, 640)
        except Exception as exc:  # no GL here: run the episode, report why there is no video
            video_error = (
                f"{type(exc).__name__}: {exc}; off-screen rendering needs MUJOCO_GL=egl (or osmesa) "
                "set before mujoco is imported"
            )
        cam = sim.mujoco.MjvCamera()
        cam.type = sim.mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = sim.body
        cam.distance, cam.elevation, cam.azimuth = 0.8, -25.0, 135.0
    trace = (
        {
            "t_s": [],
            "thrust_N": [],
            "lowest_face": [],
            "rate_radps": [],
            "state": [],
            "tilt_rad": [],
        }
        if record
        else None
    )
    wall0 = time.perf_counter()
    n_steps = int(math.ceil(config.max_time_s / dt_ctrl))
    for _ in range(n_steps):
        t = d.time
        att, gyro, acc = sim.read()
        f = ctrl.before_step(t, att, gyro, acc)
        sim.set_thrust(f)
        if trace is not None:
            trace["t_s"].append(t)
            trace["thrust_N"].append(np.array(f, float))
            trace["lowest_face"].append(contact_face_from_up(ctrl.normals, att[2]))
            trace["rate_radps"].append(float(np.linalg.norm(gyro)))
            trace["state"].append(ctrl.state)
            trace["tilt_rad"].append(math.acos(float(np.clip(att[2, 2], -1, 1))))
        # Disturbance: halfway through the first rotation, along (default) or against the CoM's
        # horizontal motion (config.push_direction), within +-30 deg of it.
        if config.push_N > 0 and push_at is None and ctrl.records:
            push_at = ctrl.records[0].t_start_s + 0.5 * config.trajectory_time_s
        d.xfrc_applied[sim.body, :] = 0.0
        if push_at is not None and push_at <= t < push_at + config.push_duration_s:
            if push_dir is None:
                v = d.sensordata[sim._vel][:2].copy()
                base = v / np.linalg.norm(v) if np.linalg.norm(v) > 1e-6 else np.array([1.0, 0.0])
                base = -base if config.push_direction == "against" else base
                a = rng.uniform(-math.pi / 6, math.pi / 6)
                push_dir = (
                    np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) @ base
                )
                push_applied = float(t)
            force = np.array([*(config.push_N * push_dir), 0.0])
            # Applied at the highest shell node (like a hand pushing the top): force at the CoM plus
            # its moment (xfrc_applied takes both in the world frame).
            arm = att @ (sim.vehicle.nodes_body[int(np.argmax(sim.vehicle.nodes_body @ att[2]))])
            d.xfrc_applied[sim.body, :3] = force
            d.xfrc_applied[sim.body, 3:] = np.cross(arm, force)
        sim.mujoco.mj_step(m, d, nstep=n_sub)
        if renderer is not None and d.time >= next_frame:
            t_render = time.perf_counter()
            renderer.update_scene(d, cam)
            frames.append(draw_text(renderer.render(), overlay_text(ctrl, d.time, att, f)))
            render_s += time.perf_counter() - t_render
            next_frame += 1.0 / 30.0
        if ctrl.state in (DONE, FAILED):
            break
        if not np.all(np.isfinite(d.qpos)):
            ctrl.state, ctrl.message = (
                FAILED,
                "simulation diverged (non-finite state); try a smaller timestep",
            )
            break
    wall = time.perf_counter() - wall0 - render_s  # the episode alone: rendering is reported apart
    if video and frames:
        try:
            import imageio_ffmpeg
            import mediapy

            mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
            Path(video).parent.mkdir(parents=True, exist_ok=True)
            mediapy.write_video(video, frames, fps=30)
        except Exception as exc:  # the episode's result must survive a failed encode
            video_error = f"writing {video} failed: {type(exc).__name__}: {exc}"
    mix = np.array(ctrl.mix_times_s) * 1e6
    cfg = {k: v for k, v in vars(config).items()}
    return ReorientResult(
        start_face=int(start_face),
        faces=ctrl.faces,
        success=ctrl.state == DONE,
        time_s=float(d.time),
        rotations=ctrl.records,
        replans=ctrl.replans,
        peak_thrust_N=ctrl.peak_thrust_N,
        wall_time_s=wall,
        push_N=config.push_N,
        push_applied_at_s=push_applied,
        message=ctrl.message,
        mix_time_median_us=float(np.median(mix)) if len(mix) else float("nan"),
        config=cfg,
        video_error=video_error,
        render_time_s=render_s,
        dropped_rotations=[list(p) for p in ctrl.dropped_rotations],
        trace=None if trace is None else {k: np.array(v) for k, v in trace.items()},
    )


def plot_episode(result: ReorientResult, path: str | Path, title: str = "") -> None:
    """Thrusts, contact face and body rate of a recorded episode (``run_reorientation(record=True)``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.trace
    if tr is None:
        raise ValueError("the result has no trace; run with record=True")
    t = tr["t_s"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for k in range(4):
        axes[0].plot(t, tr["thrust_N"][:, k], lw=1, label=f"prop {k}")
    axes[0].set_ylabel("thrust (N)")
    axes[0].legend(ncol=4, fontsize=8, loc="upper right")
    axes[1].step(t, tr["lowest_face"], where="post", color="k", lw=1.2)
    axes[1].set_ylabel("lowest face")
    axes[1].set_yticks(sorted(set(tr["lowest_face"].tolist())))
    axes[2].plot(t, tr["rate_radps"], color="tab:purple", lw=1)
    axes[2].set_ylabel("|omega| (rad/s)")
    axes[2].set_xlabel("time (s)")
    for rec in result.rotations:
        for ax in axes:
            ax.axvspan(
                rec.t_start_s,
                rec.t_end_s if np.isfinite(rec.t_end_s) else t[-1],
                color="0.9",
                zorder=0,
            )
        axes[1].annotate(
            f"{rec.face_from}->{rec.face_to}",
            (rec.t_start_s, rec.face_from),
            fontsize=8,
            xytext=(2, 4),
            textcoords="offset points",
        )
    if result.push_applied_at_s is not None:
        for ax in axes:
            ax.axvline(result.push_applied_at_s, color="tab:red", ls="--", lw=1)
        axes[0].annotate(
            f"push {result.push_N:g} N",
            (result.push_applied_at_s, axes[0].get_ylim()[1]),
            color="tab:red",
            fontsize=8,
            xytext=(3, -12),
            textcoords="offset points",
        )
    fig.suptitle(
        title
        or f"start face {result.start_face}: {' -> '.join(map(str, result.faces))} "
        f"({'success' if result.success else 'failed'}, {result.time_s:.2f} s, {result.replans} re-plans; "
        "grey: rotations)"
    )
    save_figure(fig, path, dpi=100)


def run_all_faces(
    spec: VehicleSpec,
    config: ReorientConfig | None = None,
    *,
    vehicle: ReorientVehicle | None = None,
    faces=None,
    progress: bool = False,
) -> list[ReorientResult]:
    """:func:`run_reorientation` from every non-takeoff face (default) with one shared model and plan."""
    sim = ReorientSim(spec, vehicle)
    plan = plan_routes(feasibility_map(sim.vehicle))
    config = ReorientConfig.from_spec(spec) if config is None else config
    faces = (
        [f for f in range(geometry.N_FACES) if f not in sim.vehicle.takeoff_faces]
        if faces is None
        else faces
    )
    out = []
    for f in faces:
        r = run_reorientation(spec, f, config, sim=sim, plan=plan)
        if progress:
            print(f"  start {f:2d}: {r.text()}", flush=True)
        out.append(r)
    return out
