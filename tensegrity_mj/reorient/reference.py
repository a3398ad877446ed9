"""Reference rotation trajectory (paper Sec. III-D, Eq. AngAccValue).

A two-piece profile about the fixed body axis ``s_r``: constant angular acceleration
``4 Theta_r / T^2`` for the first half of ``T``, the same deceleration for the second half. The
reference attitude is ``R_ref(t) = R_s f_Rv(theta(t) s_r)`` (body-frame rotation vector applied on
the right of the start attitude ``R_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..frames import skew


@dataclass(frozen=True)
class ReferenceRotation:
    """Two-piece constant-acceleration rotation by ``angle_rad`` about ``axis_body`` in
    ``duration_s``.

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
            raise ValueError(
                f"trajectory time T = {self.duration_s!r} s is out of range; allowed (0, inf) s"
            )
        k = skew(np.asarray(self.axis_body, float))
        object.__setattr__(self, "_k", k)
        object.__setattr__(self, "_k2", k @ k)

    @property
    def acceleration_radps2(self) -> float:
        """|theta_ddot_ref| = 4 Theta_r / T^2 (Eq. AngAccValue)."""
        return 4.0 * self.angle_rad / self.duration_s**2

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
        """(R_ref, Theta_ref, Theta_dot_ref, Theta_ddot_ref) at t:
        attitude and body-frame vectors."""
        th, thd, thdd = self.scalar(t)
        s = self.axis_body
        rot = (
            np.eye(3) + math.sin(th) * self._k + (1.0 - math.cos(th)) * self._k2
        )  # f_Rv(th s), |s| = 1
        return self.start_attitude @ rot, th * s, thd * s, thdd * s
