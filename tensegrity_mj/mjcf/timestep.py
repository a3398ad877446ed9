"""The MuJoCo backend's physics step, chosen by measurement (docs/mujoco_backend.md, "Timestep").

Measured on the reference wall case (5 m/s, yaw -90, roll 45; semi-implicit Euler; peaks of
string tension, rod compression, bending moment and the collision time against the node model at
rtol 1e-7; energy with all damping off), ``scripts/bench_mujoco.py`` reprints it:

==========  ================  =====================================  ===========================
step (us)   omega_max * step  peaks vs node model: string/rod/bend    undamped energy (min/max)
==========  ================  =====================================  ===========================
1           0.12              +0.29 / +0.85 / -0.35 %                 -0.21 / +0.24 %
2           0.25              +0.30 / +0.93 / -0.34 %                 -0.35 / +0.48 %
4           0.50              +0.31 / +1.15 / -0.23 %                 -0.85 / +0.70 %
8           1.0               +0.35 / +1.24 / +0.91 %                 -1.76 / +1.47 %
12          1.5               unstable: energy grows above the 2 % tolerance in the first steps
==========  ================  =====================================  ===========================

The offset that does not shrink with the step (and the +1.9 % in collision time) is the bending
damping law (README_mujoco.md); against its own 1 us run the 4 us step is within 0.3 %.
``implicitfast`` is less accurate at the same step (rod +2.0 % at 4 us) and not faster here, so
the flexible model uses Euler (joint damping implicit, the rest explicit).

So the step is set from the stiffest node oscillator of the design and obstacle,
omega_max = max_i sqrt((k_o + 2 sum of incident member stiffness) / m_i) (a Gershgorin bound on
the network's highest frequency), as ``omega_max * step <= 0.5``, rounded down to 0.5 us. For
the reference wall case that is 4 us (the wall contact on a 4.2 g rod-end node dominates).
"""

from __future__ import annotations

import math

import numpy as np

from ..network import Network

DEFAULT_TIMESTEP_S = 4e-6
"""The rule's value for the reference wall case (k_o = 4.67e7 N/m, 4.17 g rod-end nodes)."""

OMEGA_STEP = 0.5
"""omega_max * timestep of the default step (measured accurate and stable, see the table)."""

STEP_GRID_S = 0.5e-6


def highest_frequency(net: Network, obstacle_stiffness_N_per_m: float) -> float:
    """Gershgorin bound on the highest natural frequency (rad/s) of the network on an obstacle."""
    k_node = np.zeros(net.n_nodes)
    np.add.at(k_node, net.members[:, 0], net.stiffness)
    np.add.at(k_node, net.members[:, 1], net.stiffness)
    # Each member adds k at both ends and couples them: the row sum of |K| is 2 k per member end.
    return float(np.sqrt(((obstacle_stiffness_N_per_m + 2.0 * k_node) / net.mass).max()))


def timestep_for(net: Network, obstacle_stiffness_N_per_m: float) -> float:
    """The default physics step (s) for a design and obstacle stiffness
    (``omega_max * dt = 0.5``)."""
    if not (math.isfinite(obstacle_stiffness_N_per_m) and obstacle_stiffness_N_per_m > 0):
        raise ValueError(
            f"obstacle_stiffness_N_per_m = {obstacle_stiffness_N_per_m!r} is out of range; allowed "
            "(0, inf)"
        )
    dt = OMEGA_STEP / highest_frequency(net, obstacle_stiffness_N_per_m)
    return (
        max(STEP_GRID_S, math.floor(dt / STEP_GRID_S + 1e-9) * STEP_GRID_S)
        if dt >= STEP_GRID_S
        else dt
    )
