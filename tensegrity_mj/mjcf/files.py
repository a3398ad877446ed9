"""Write a generated model and a Menagerie-style scene that includes it.

``NAME.xml`` holds the vehicle (compiler, option, defaults, bodies, tendons, actuators, sensors);
``NAME_scene.xml`` includes it and adds the scene (assets, light, obstacle geoms and, for the
flexible model, the node-obstacle contact pairs with their k_o-derived stiffness).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

from ..network import Network
from .generator import generate

SCENE_SECTIONS = ("asset", "worldbody", "contact")


def write_model(
    net: Network, path: str | Path, variant: str = "flexible", scene: str = "ground", **generate_kw
) -> tuple[Path, Path]:
    """Write ``path`` (the vehicle) and ``<stem>_scene.xml`` beside it (scene including it).

    Args:
        net: the design.
        path: output file of the vehicle model (``models/NAME.xml``).
        variant: "flexible" or "rigid".
        scene: "ground", "wall" or "tree".
        **generate_kw: passed to :func:`~tensegrity_mj.mjcf.generate`.

    Returns:
        (model path, scene path). Both are checked to load, and the scene to compile to the same
        sizes as the generated model.
    """
    path = Path(path)
    if path.suffix != ".xml":
        raise ValueError(f"output {str(path)!r} must end in .xml")
    if scene is None:
        raise ValueError(
            "scene must be one of ground, wall, tree (the vehicle file is always written)"
        )
    name = path.stem
    vehicle = generate(net, variant, None, name=name, **generate_kw)
    full = generate(net, variant, scene, name=name, **generate_kw)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(vehicle.xml())
    scene_path = path.with_name(f"{name}_scene.xml")
    scene_path.write_text(_scene_xml(full.xml(), path.name, f"{name} {scene} scene"))
    loaded = mujoco.MjModel.from_xml_path(str(scene_path))
    ref = full.model
    for attr in ("nbody", "njnt", "ngeom", "nsite", "ntendon", "nu", "nsensor", "npair"):
        if getattr(loaded, attr) != getattr(ref, attr):
            raise RuntimeError(
                f"written scene {scene_path} compiles to {attr} = {getattr(loaded, attr)}, "
                f"the generated model has {getattr(ref, attr)}"
            )
    return path, scene_path


def _scene_xml(full_xml: str, include: str, model_name: str) -> str:
    root = ET.fromstring(full_xml)
    out = ET.Element("mujoco", {"model": model_name})
    ET.SubElement(out, "include", {"file": include})
    for section in SCENE_SECTIONS:
        el = root.find(section)
        if el is None:
            continue
        keep = ET.SubElement(out, section)
        for child in el:
            if section == "worldbody" and child.tag == "body":
                continue  # the vehicle lives in the included file
            keep.append(child)
        if len(keep) == 0:
            out.remove(keep)
    ET.indent(out, space="  ")
    return ET.tostring(out, encoding="unicode") + "\n"
