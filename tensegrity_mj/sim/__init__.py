"""MuJoCo scenario runners: wall and drop collisions with the node model's call shape.

``simulate(net, scenario, timestep=None) -> Trajectory`` and ``simulate_batch(net, scenarios,
nthread=...)`` (parallel ``mujoco.rollout``); see :mod:`tensegrity_mj.sim.scenarios`.
"""

from .scenarios import energy, place, model_for, simulate, simulate_batch
from .timestep import DEFAULT_TIMESTEP_S, timestep_for

__all__ = ["simulate", "simulate_batch", "model_for", "place", "energy", "DEFAULT_TIMESTEP_S", "timestep_for"]
