"""The MuJoCo backend's runs: wall and drop collisions of a generated model.

``simulate(net, scenario, timestep=None) -> Trajectory`` and ``simulate_batch(net, scenarios,
nthread=...)`` (parallel ``mujoco.rollout``), the node model's call shape; see
:mod:`tensegrity_mj.sim.scenarios`. The step rule lives with the generator
(:mod:`tensegrity_mj.mjcf.timestep`); the registry entry is :mod:`tensegrity_mj.backends`.
"""

from .scenarios import clear_model_cache, energy, model_for, place, simulate, simulate_batch

__all__ = ["simulate", "simulate_batch", "model_for", "place", "energy", "clear_model_cache"]
