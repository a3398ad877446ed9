"""The MuJoCo backend's default physics step, chosen by measurement (see docs/README_mujoco.md)."""

DEFAULT_TIMESTEP_S = 2e-6
"""Provisional; replaced by the measured choice (energy drift with damping off, peak agreement)."""
