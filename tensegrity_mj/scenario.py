"""Collision scenarios shared by both backends: attitudes, initial states, obstacles.

Attitude convention (DESIGN.md): R takes body-frame vectors to the world frame,
R = Rz(yaw) Ry(pitch) Rx(roll), degrees on the command line. World z is up. The wall of a wall test
is the plane x = 0 with normal +x; the vehicle comes from x > 0 moving in -x, one node just
touching at t = 0. A drop starts with the lowest node just touching the ground (z = 0) at the
impact speed (free fall before the impact does not deform a free body, so it is not simulated).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .analytic.model import GRAVITY_MPS2, HalfSpace, ground, wall
from .network import Network
from .spec import VehicleSpec


def attitude_matrix(yaw_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (body -> world)."""
    for name, value in (("yaw", yaw_deg), ("pitch", pitch_deg), ("roll", roll_deg)):
        if not math.isfinite(value):
            raise ValueError(f"attitude {name} = {value!r} must be a finite angle in degrees")
    return Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()


def parse_attitude(text: str | None) -> np.ndarray:
    """Parse ``"yaw=-90,roll=45"`` (degrees, any subset of yaw/pitch/roll) into a rotation matrix."""
    angles = {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}
    seen: set[str] = set()
    if text:
        for part in text.split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                raise ValueError(f"attitude part {part!r} must look like name=degrees; names: yaw, pitch, roll")
            key, value = (s.strip() for s in part.split("=", 1))
            if key not in angles:
                raise ValueError(f"attitude angle {key!r} is unknown; allowed: yaw, pitch, roll")
            if key in seen:
                raise ValueError(f"attitude {text!r} gives {key} twice; give each of yaw, pitch, roll at most once")
            seen.add(key)
            try:
                angles[key] = float(value)
            except ValueError:
                raise ValueError(f"attitude {key} = {value!r} is not a number (degrees)") from None
    return attitude_matrix(angles["yaw"], angles["pitch"], angles["roll"])


def rotation_onto(v_from: np.ndarray, v_to: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``v_from`` onto ``v_to`` (3x3)."""
    a = np.asarray(v_from, float) / np.linalg.norm(v_from)
    b = np.asarray(v_to, float) / np.linalg.norm(v_to)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(math.pi * perp / np.linalg.norm(perp)).as_matrix()
    return Rotation.from_rotvec(axis / s * math.atan2(s, c)).as_matrix()


@dataclass(frozen=True)
class Scenario:
    """A collision: which obstacle, how fast, in which attitude, for how long.

    Attributes:
        kind: "wall" or "drop".
        speed_mps: impact speed (m/s), every node moving toward the obstacle.
        attitude: R (3x3), body -> world.
        duration_s: longest simulated time.
        obstacle_stiffness_N_per_m: k_o.
        rebound_speed_mps: stop once the centre of mass moves away from the obstacle this fast.
        gravity: include gravity (drops: yes; the paper's wall study: no).
        friction: ground friction (MuJoCo contact; the node model's obstacles are frictionless).
    """

    kind: str
    speed_mps: float
    attitude: np.ndarray = field(default_factory=lambda: np.eye(3))
    duration_s: float = 0.05
    obstacle_stiffness_N_per_m: float = 4.6667e7
    rebound_speed_mps: float = 0.1
    gravity: bool = False
    friction: float = 0.0

    def __post_init__(self):
        if self.kind not in ("wall", "drop"):
            raise ValueError(f"scenario kind {self.kind!r} is unknown; allowed: wall, drop")
        for name, lo in (("speed_mps", 0.0), ("duration_s", 0.0), ("obstacle_stiffness_N_per_m", 0.0)):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > lo):
                raise ValueError(f"scenario {name} = {value!r} is out of range; allowed (0, inf)")
        r = np.asarray(self.attitude, float)
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ValueError("scenario attitude must be a 3x3 rotation matrix")

    @property
    def normal(self) -> np.ndarray:
        """Outward normal of the obstacle (world)."""
        return np.array([1.0, 0.0, 0.0]) if self.kind == "wall" else np.array([0.0, 0.0, 1.0])

    def obstacles(self) -> tuple[HalfSpace, ...]:
        k = self.obstacle_stiffness_N_per_m
        return (wall(k),) if self.kind == "wall" else (ground(k),)

    def initial_state(self, net: Network) -> tuple[np.ndarray, np.ndarray]:
        """Node positions and velocities (N, 3) at t = 0: one node just touching the obstacle."""
        x = net.x0_body @ np.asarray(self.attitude).T
        n = self.normal
        x = x - x.mean(axis=0)
        x = x - n * (x @ n).min()
        v = np.tile(-self.speed_mps * n, (net.n_nodes, 1))
        return x, v

    def describe(self) -> dict:
        ypr = yaw_pitch_roll_deg(self.attitude)
        return {"kind": self.kind, "speed_mps": self.speed_mps, "attitude_yaw_pitch_roll_deg": [float(a) for a in ypr],
                "duration_s": self.duration_s, "obstacle_stiffness_N_per_m": self.obstacle_stiffness_N_per_m,
                "rebound_speed_mps": self.rebound_speed_mps, "gravity": self.gravity, "friction": self.friction}


def check_impact_speed(net: Network, scenario: Scenario) -> None:
    """Refuse an impact faster than the speed of sound in the rods, sqrt(E / rho): the lumped
    spring-mass model (massless members, a stress that reaches the whole rod at once) cannot
    describe it, so its numbers would be nonsense rather than a prediction."""
    mat = net.rod_material
    c = math.sqrt(mat.youngs_modulus_Pa / mat.density_kg_m3)
    if scenario.speed_mps >= c:
        raise ValueError(f"impact speed {scenario.speed_mps:g} m/s is out of range for this model: at or above the "
                         f"speed of sound in the rods ({c:.0f} m/s, sqrt(E / rho) of {mat.name}) a lumped "
                         f"spring-mass model does not hold; allowed (0, {c:.0f}) m/s")


def yaw_pitch_roll_deg(attitude: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (yaw, pitch, roll) in degrees of an attitude (docs' attitude convention).

    At pitch +-90 deg yaw and roll are not unique (gimbal lock); SciPy then warns and picks one
    pair that still reproduces the matrix, which is all a record needs, so the warning is dropped.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        return Rotation.from_matrix(attitude).as_euler("ZYX", degrees=True)


def wall_scenario(spec: VehicleSpec, speed_mps: float | None = None, attitude: np.ndarray | None = None,
                  duration_s: float | None = None, gravity: bool = False) -> Scenario:
    """A wall collision with the spec's defaults (speed, ``collision.attitude``, duration, k_o) for
    anything not given."""
    c = spec.collision
    return Scenario("wall", c.speed_mps if speed_mps is None else float(speed_mps),
                    parse_attitude(c.attitude) if attitude is None else np.asarray(attitude, float),
                    c.duration_s if duration_s is None else float(duration_s),
                    c.obstacle_stiffness_N_per_m, c.rebound_speed_mps, gravity, c.ground_friction)


def drop_speed(height_m: float) -> float:
    """Impact speed of a free fall from ``height_m`` (no drag), m/s."""
    if not (math.isfinite(height_m) and height_m > 0):
        raise ValueError(f"drop height = {height_m!r} m is out of range; allowed (0, inf) m")
    return math.sqrt(2.0 * GRAVITY_MPS2 * height_m)


def drop_scenario(spec: VehicleSpec, height_m: float | None = None, speed_mps: float | None = None,
                  attitude: np.ndarray | None = None, duration_s: float | None = None) -> Scenario:
    """A drop onto the ground (gravity on), from a height or at an impact speed."""
    if (height_m is None) == (speed_mps is None):
        raise ValueError("a drop needs exactly one of height_m or speed_mps")
    speed = drop_speed(height_m) if height_m is not None else float(speed_mps)
    c = spec.collision
    return Scenario("drop", speed, np.eye(3) if attitude is None else np.asarray(attitude, float),
                    c.duration_s if duration_s is None else float(duration_s),
                    c.obstacle_stiffness_N_per_m, c.rebound_speed_mps, True, c.ground_friction)
