"""What a command loads before it runs: the node model's commands start without MuJoCo, the
mission stack or the re-orientation stack (docs/node_model.md, "Start-up")."""

import json
import subprocess
import sys

HEAVY = (
    "mujoco",
    "tensegrity_mj.sim.scenarios",
    "tensegrity_mj.mjcf.generator",
    "tensegrity_mj.mission.run",
    "tensegrity_mj.reorient.closed_loop",
    "tensegrity_mj.rigid.plant",
    "matplotlib",
    "optuna",
)


def _loaded_after(code: str) -> list[str]:
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_the_command_line_loads_no_simulator_or_stack_it_does_not_run():
    loaded = set(_loaded_after("import tensegrity_mj.cli"))
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
    assert "tensegrity_mj.analytic.kernels" in loaded  # the node model is the default backend


def test_the_lazy_names_load_on_first_use():
    """``tensegrity_mj.mjcf`` loads its modules when a name is asked for, and gives the same
    objects as the modules themselves."""
    loaded = _loaded_after(
        "from tensegrity_mj.mjcf import VARIANTS\n"
        "import tensegrity_mj.mjcf as m, tensegrity_mj.mjcf.generator as g\n"
        "assert m.generate is g.generate and m.VARIANTS is g.VARIANTS == VARIANTS\n"
        "assert m.SceneConfig.__module__ == 'tensegrity_mj.mjcf.terrain'"
    )
    assert "mujoco" in loaded


def test_a_name_the_model_package_does_not_have_is_an_attribute_error():
    import pytest

    import tensegrity_mj.mjcf as m

    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        m.nothing  # noqa: B018
