"""Reference rotation trajectory (paper Sec. III-D, Eq. AngAccValue) and rotation-vector helpers.

A two-piece profile about the fixed body axis ``s_r``: constant angular acceleration
``4 Theta_r / T^2`` for the first half of ``T``, the same deceleration for the second half. The
reference attitude is ``R_ref(t) = R_s f_Rv(theta(t) s_r)`` (body-frame rotation vector applied on
the right of the start attitude ``R_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two 3-vectors (np.cross has ~20 us of overhead per call; this is the hot path)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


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
    if np.pi - angle < 1e-4:              # near pi: axis from the symmetric part
        m = 0.5 * (r + np.eye(3))
        axis = m[np.argmax(np.diag(m))]
        axis = axis / np.linalg.norm(axis)
        return angle * (axis if axis @ w >= 0 else -axis)
    return angle / np.sin(angle) * w


@dataclass(frozen=True)
class ReferenceRotation:
    """Two-piece constant-acceleration rotation by ``angle_rad`` about ``axis_body`` in ``duration_s``.

    Attributes:
        start_attitude: R_s (3, 3), body -> world, at t = 0.
        axis_body: unit rotation axis s_r (body frame).
        angle_rad: Theta_r.
        duration_s: T.
    """

    start_attitude: np.ndarray
    axis_body: np.ndarray
    angle_rad: float
    duration_s: float

    def __post_init__(self):
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"trajectory time T = {self.duration_s!r} s is out of range; allowed (0, inf) s")
        k = skew(np.asarray(self.axis_body, float))
        object.__setattr__(self, "_k", k)
        object.__setattr__(self, "_k2", k @ k)

    @property
    def acceleration_radps2(self) -> float:
        """|theta_ddot_ref| = 4 Theta_r / T^2 (Eq. AngAccValue)."""
        return 4.0 * self.angle_rad / self.duration_s ** 2

    def scalar(self, t: float) -> tuple[float, float, float]:
        """(theta, theta_dot, theta_ddot) at time t (s) since the start; held at the end."""
        a, big_t = self.acceleration_radps2, self.duration_s
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t < 0.5 * big_t:
            return 0.5 * a * t * t, a * t, a
        if t < big_t:
            r = big_t - t
            return self.angle_rad - 0.5 * a * r * r, a * r, -a
        return self.angle_rad, 0.0, 0.0

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(R_ref, Theta_ref, Theta_dot_ref, Theta_ddot_ref) at t: attitude and body-frame vectors."""
        th, thd, thdd = self.scalar(t)
        s = self.axis_body
        rot = np.eye(3) + math.sin(th) * self._k + (1.0 - math.cos(th)) * self._k2   # f_Rv(th s), |s| = 1
        return self.start_attitude @ rot, th * s, thd * s, thdd * s
