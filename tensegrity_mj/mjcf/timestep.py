"""The MuJoCo backend's physics step, chosen by measurement (docs/mujoco_backend.md, "Timestep").

The flexible model is integrated with semi-implicit Euler (joint damping implicit, the rest
explicit), which is stable and accurate only while the step resolves the fastest oscillation of
the design against its obstacle. The rule: take the stiffest node oscillator,
omega_max = max_i sqrt((k_o + 2 sum of incident member stiffness) / m_i) (a Gershgorin bound on
the network's highest frequency), and set ``omega_max * step <= 0.5``, rounded down to 0.5 us.
At that ratio the peaks agree with the step's own fine-step limit and the undamped energy stays
bounded; about three times it the explicit step goes unstable. For the reference wall case the
rule gives 4 us (the wall contact on a 4.2 g rod-end node dominates). ``implicitfast`` was
measured to be less accurate at the same step and not faster, so it is not the default. The
measured table (peaks and energy against the step) is in docs/mujoco_backend.md, "Timestep";
``scripts/bench_mujoco.py`` reprints it.
"""

from __future__ import annotations

import math

import numpy as np

from ..network import Network

DEFAULT_TIMESTEP_S = 4e-6
"""The rule's value for the reference wall case (k_o = 4.67e7 N/m, 4.17 g rod-end nodes)."""

OMEGA_STEP = 0.5
"""omega_max * timestep of the default step (measured accurate and stable: docs/mujoco_backend.md,
"Timestep")."""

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
