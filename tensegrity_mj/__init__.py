"""tensegrity-mj: a MuJoCo sandbox for collision-resilient tensegrity aerial vehicles."""

__version__ = "0.1.0"

import os as _os

# Off-screen rendering needs MuJoCo's GL backend chosen before ``mujoco`` is first imported. On a
# machine without a display (CI, servers) default to EGL (Mesa's software renderer where there is
# no GPU); a user's own MUJOCO_GL always wins.
if not any(_os.environ.get(v) for v in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")):
    _os.environ["MUJOCO_GL"] = "egl"
