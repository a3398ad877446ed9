"""Scenes around a generated vehicle: ground plane, wall, tree (docs/conventions.md, "Frames").

World z is up. The ground is the plane z = 0. The wall of a wall test is the plane x = 0 with
normal +x (the vehicle comes from x > 0, moving in -x). The tree is a vertical cylinder whose
surface touches x = 0 from x < 0, so a wall scenario's initial state also just touches the tree.

Contact parameters: for the flexible model every node gets an explicit ``<pair>`` with each
obstacle (stiffness from k_o and the node's contact mass, see ``generator.contact_pairs``); the
obstacle geoms themselves carry the rigid model's contact settings (friction from the spec,
MuJoCo's time-constant solref, which is what a millisecond control step can resolve).
"""

from __future__ import annotations

import math

import mujoco

SCENES = (None, "ground", "wall", "tree")

RIGID_CONTACT_TIMECONST_S = 0.005
"""solref time constant of the rigid model's obstacle contacts (>= 2 control steps of 1 ms)."""


def add_scene(
    s: mujoco.MjSpec,
    scene: str | None,
    *,
    variant: str,
    friction: float,
    tree_radius_m: float = 0.05,
) -> list[str]:
    """Add the obstacle geoms, light, floor texture and camera of ``scene`` to spec ``s``.

    Returns:
        The names of the obstacle geoms (contact partners of the vehicle).
    """
    if scene is None:
        return []
    _visual_assets(s)
    if not (math.isfinite(friction) and friction >= 0):
        raise ValueError(f"friction = {friction!r} is out of range; allowed [0, inf)")
    w = s.worldbody
    w.add_light(
        name="sun",
        pos=[0.5, 0.5, 3.0],
        dir=[-0.2, -0.2, -1.0],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
    )
    obstacles = []
    rigid = variant == "rigid"
    kw = dict(
        contype=1 if rigid else 0,
        conaffinity=1 if rigid else 0,
        condim=3 if friction > 0 else 1,
        friction=[friction, 0.005, 0.0001],
        priority=1,
        solref=[RIGID_CONTACT_TIMECONST_S, 1.0],
    )
    if scene == "ground":
        w.add_geom(
            name="ground",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[5.0, 5.0, 0.05],
            material="groundplane",
            **kw,
        )
        obstacles.append("ground")
    elif scene == "wall":
        # Plane normal is its local z: turn z onto +x (90 deg about y).
        c = math.sqrt(0.5)
        kw_wall = dict(kw, condim=1, friction=[0.0, 0.005, 0.0001]) if not rigid else kw
        w.add_geom(
            name="wall",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[1.0, 1.0, 0.05],
            quat=[c, 0.0, c, 0.0],
            material="wall",
            **kw_wall,
        )
        obstacles.append("wall")
    elif scene == "tree":
        if not (math.isfinite(tree_radius_m) and tree_radius_m > 0):
            raise ValueError(
                f"tree_radius_m = {tree_radius_m!r} is out of range; allowed (0, inf) m"
            )
        w.add_geom(
            name="tree",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[tree_radius_m, 2.0, 0],
            pos=[-tree_radius_m, 0.0, 0.0],
            material="bark",
            **kw,
        )
        obstacles.append("tree")
    return obstacles


def _visual_assets(s: mujoco.MjSpec) -> None:
    """Sky, floor checker and obstacle materials (Menagerie-style scene look)."""
    s.add_texture(
        name="skybox",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.3, 0.5, 0.7],
        rgb2=[0.0, 0.0, 0.0],
        width=512,
        height=3072,
    )
    s.add_texture(
        name="groundplane",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        mark=mujoco.mjtMark.mjMARK_EDGE,
        rgb1=[0.2, 0.3, 0.4],
        rgb2=[0.1, 0.2, 0.3],
        markrgb=[0.8, 0.8, 0.8],
        width=300,
        height=300,
    )
    s.add_material(
        name="groundplane",
        textures=["", "groundplane"],
        texuniform=True,
        texrepeat=[5, 5],
        reflectance=0.2,
    )
    s.add_material(name="wall", rgba=[0.6, 0.6, 0.6, 0.5])
    s.add_material(name="bark", rgba=[0.45, 0.3, 0.15, 1.0])
