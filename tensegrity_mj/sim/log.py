"""MuJoCo's warnings go to Python's logging, not to a ``MUJOCO_LOG.TXT`` in the working directory.

MuJoCo's default warning handler prints the message and appends it to ``MUJOCO_LOG.TXT`` wherever
the process happens to run. The sandbox detects every warning itself (``data.warning`` counters,
the energy check) and stops with a message saying what to change, so the file is only litter; the
text stays available on the ``tensegrity_mj.mujoco`` logger (level DEBUG). A handler the user set
is left alone. MuJoCo calls it from its rollout threads too (checked with two threads).
"""

from __future__ import annotations

import logging

LOGGER = logging.getLogger("tensegrity_mj.mujoco")


def route_mujoco_warnings() -> None:
    """Install the handler once per process (idempotent)."""
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda message: LOGGER.debug("MuJoCo warning: %s", message))
