"""Frames and rotations: the attitude convention and the rotation helpers every layer uses.

Attitude convention (docs/conventions.md, "Frames"): an attitude R takes body-frame vectors to the
world frame, R = Rz(yaw) Ry(pitch) Rx(roll) with the angles in degrees on the command line and in
specs; world z is up. Rotation vectors (``rotvec_to_matrix`` / ``matrix_to_rotvec``) are the
paper's f_Rv / f_vR (Sec. III-D).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.spatial.transform import Rotation


def attitude_matrix(
    yaw_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0
) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (body -> world)."""
    for name, value in (("yaw", yaw_deg), ("pitch", pitch_deg), ("roll", roll_deg)):
        if not math.isfinite(value):
            raise ValueError(f"attitude {name} = {value!r} must be a finite angle in degrees")
    return Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()


def parse_attitude(text: str | None) -> np.ndarray:
    """Parse ``"yaw=-90,roll=45"`` (degrees, any subset of yaw/pitch/roll)
    into a rotation matrix."""
    angles = {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}
    seen: set[str] = set()
    if text:
        for part in text.split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                raise ValueError(
                    f"attitude part {part!r} must look like name=degrees; names: yaw, pitch, roll"
                )
            key, value = (s.strip() for s in part.split("=", 1))
            if key not in angles:
                raise ValueError(f"attitude angle {key!r} is unknown; allowed: yaw, pitch, roll")
            if key in seen:
                raise ValueError(
                    f"attitude {text!r} gives {key} twice; give each of yaw, pitch, roll at most "
                    "once"
                )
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


def yaw_pitch_roll_deg(attitude: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (yaw, pitch, roll) in degrees of an attitude (docs' attitude convention).

    At pitch +-90 deg yaw and roll are not unique (gimbal lock); SciPy then warns and picks one
    pair that still reproduces the matrix, which is all a record needs, so the warning is dropped.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        return Rotation.from_matrix(attitude).as_euler("ZYX", degrees=True)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two 3-vectors (np.cross has ~20 us of overhead per call; this is the hot path)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotvec_to_matrix(rv: np.ndarray) -> np.ndarray:
    """f_Rv: rotation vector (rad) -> rotation matrix (Rodrigues)."""
    rv = np.asarray(rv, float)
    angle = float(np.linalg.norm(rv))
    if angle < 1e-12:
        return np.eye(3) + skew(rv)
    k = skew(rv / angle)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def matrix_to_rotvec(r: np.ndarray) -> np.ndarray:
    """f_vR: rotation matrix -> rotation vector (rad), the inverse of :func:`rotvec_to_matrix`."""
    cos = np.clip(0.5 * (np.trace(r) - 1.0), -1.0, 1.0)
    angle = float(np.arccos(cos))
    w = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-6:
        return w
    if np.pi - angle < 1e-4:  # near pi: axis from the symmetric part
        m = 0.5 * (r + np.eye(3))
        axis = m[np.argmax(np.diag(m))]
        axis = axis / np.linalg.norm(axis)
        return angle * (axis if axis @ w >= 0 else -axis)
    return angle / np.sin(angle) * w
