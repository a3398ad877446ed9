"""Tracking controller for a face rotation (paper Sec. III-E).

Desired angular acceleration, a second-order error response:

    Theta_ddot_d = Theta_ddot_ref + 2 zeta_r omega_r (Theta_dot_ref - omega_hat)
                   + omega_r^2 delta_r,
    delta_r = f_vR(R^-1 R_ref)                       (attitude error, body-frame rotation vector)

and the torque command about the rotation point:

    tau_d = J_r Theta_ddot_d + omega_hat x J_r omega_hat - tau_g,

with tau_g the weight's torque about the rotation point at the current attitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frames import cross3, matrix_to_rotvec
from .reference import ReferenceRotation
from .rotation import FaceRotation
from .vehicle import ReorientVehicle


@dataclass(frozen=True)
class TrackingGains:
    """zeta_r (damping ratio) and omega_r (natural frequency, rad/s)."""

    zeta: float
    omega_radps: float

    def __post_init__(self):
        if not (np.isfinite(self.zeta) and self.zeta > 0):
            raise ValueError(f"zeta_r = {self.zeta!r} is out of range; allowed (0, inf)")
        if not (np.isfinite(self.omega_radps) and self.omega_radps > 0):
            raise ValueError(
                f"omega_r = {self.omega_radps!r} rad/s is out of range; allowed (0, inf) rad/s"
            )


def desired_acceleration(
    reference: ReferenceRotation,
    gains: TrackingGains,
    t: float,
    attitude: np.ndarray,
    rate_body: np.ndarray,
) -> np.ndarray:
    """Theta_ddot_d (rad/s^2, body frame) at time t for attitude R (body -> world) and gyro rate."""
    r_ref, _, thd_ref, thdd_ref = reference(t)
    delta = matrix_to_rotvec(attitude.T @ r_ref)
    z, w = gains.zeta, gains.omega_radps
    return thdd_ref + 2.0 * z * w * (thd_ref - rate_body) + w * w * delta


def torque_command(
    vehicle: ReorientVehicle,
    rot: FaceRotation,
    accel_body: np.ndarray,
    attitude: np.ndarray,
    rate_body: np.ndarray,
) -> np.ndarray:
    """tau_d = J_r a + omega x J_r omega - tau_g (N m, body frame, about the rotation point)."""
    j_r = rot.inertia_point
    g_body = -vehicle.gravity_mps2 * attitude[2]  # R^T (0, 0, -g)
    tau_g = cross3(-rot.point_body, vehicle.mass_kg * g_body)  # (o - n_r) x m g
    return j_r @ accel_body + cross3(rate_body, j_r @ rate_body) - tau_g
