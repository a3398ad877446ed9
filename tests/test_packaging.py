"""The package installs from a wheel and runs from anywhere (issue 11, item 5).

The wheel is built from this checkout without network access (setuptools from the test extras),
must hold every module of the source tree and the built-in data (specs, material catalog,
generated MJCF, read through ``importlib.resources``), and, unpacked into a folder of its own and
run from another working directory, must find its data there and run a wall collision.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import tensegrity_mj
from tensegrity_mj.cli import main

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(out), str(REPO)],
        capture_output=True, text=True, timeout=300, cwd=out,
    )  # fmt: skip
    assert build.returncode == 0, build.stderr[-2000:]
    (found,) = out.glob("tensegrity_mj-*.whl")
    return found


def test_the_wheel_holds_every_module_and_the_builtin_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(REPO).as_posix() for p in (REPO / "tensegrity_mj").rglob("*.py")}
    assert modules <= names, f"missing from the wheel: {sorted(modules - names)}"
    data = {
        f"tensegrity_mj/models/{p.name}"
        for p in (REPO / "models").iterdir()
        if p.suffix in (".toml", ".xml")
    }
    assert {
        "tensegrity_mj/models/reference_wall.toml",
        "tensegrity_mj/models/materials.toml",
    } <= data
    assert data <= names, f"built-in data missing from the wheel: {sorted(data - names)}"
    assert "tensegrity_mj/py.typed" in names
    assert wheel.name.startswith(f"tensegrity_mj-{tensegrity_mj.__version__}-")


def test_the_installed_wheel_finds_its_data_and_runs_from_another_folder(wheel, tmp_path):
    target = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
         str(wheel)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert install.returncode == 0, install.stderr[-2000:]
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target)}
    probe = subprocess.run(
        [sys.executable, "-c", "import tensegrity_mj, tensegrity_mj.resources as r; "
         "print(tensegrity_mj.__file__); print(r.models_dir()); "
         "print(','.join(r.builtin_specs()))"],
        capture_output=True, text=True, cwd=work, env=env, timeout=120,
    )  # fmt: skip
    assert probe.returncode == 0, probe.stderr[-2000:]
    package_file, models, specs = probe.stdout.split()
    assert Path(package_file).is_relative_to(target) and Path(models).is_relative_to(target)
    assert {"reference_wall", "table1", "experimental_vehicle"} <= set(specs.split(","))
    run = subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", "wall", "--speed", "2", "--out", "run"],
        capture_output=True, text=True, cwd=work, env=env, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads((work / "run" / "report.json").read_text())
    assert report["spec"]["name"] == "reference_wall" and report["peaks"]["string_force_N"] > 0


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"tensegrity-mj {tensegrity_mj.__version__}"
