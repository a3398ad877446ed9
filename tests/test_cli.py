"""The command line: the wall command writes the promised report, and bad input exits cleanly."""
import json

import numpy as np
import pytest

from tensegrity_mj.cli import main


def test_wall_command_writes_report_trajectory_and_plot(tmp_path, capsys):
    out = tmp_path / "wall"
    code = main(["wall", "--spec", "models/reference_wall.toml", "--speed", "5", "--attitude", "yaw=-90,roll=45",
                 "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "critical:" in text and "string tension" in text
    rep = json.loads((out / "report.json").read_text())
    for key in ("string_force_N", "string_stress_Pa", "rod_force_N", "rod_stress_Pa", "bending_stress_Pa",
                "node_stress_Pa", "min_prop_clearance_m"):
        assert key in rep["peaks"]
    assert {"checks", "critical_member", "solve_time_s"} <= set(rep)
    assert all({"passed", "margin"} <= set(c) for c in rep["checks"].values())
    with np.load(out / "trajectory.npz") as npz:
        assert npz["x"].shape[1:] == (16, 3) and npz["t"][-1] > 0.005
    png = (out / "stress.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000


@pytest.mark.parametrize("argv, words", [
    (["wall", "--spec", "no_such"], "does not exist"),
    (["wall", "--speed", "-2"], "speed_mps"),
    (["wall", "--attitude", "yaw=x"], "not a number"),
    (["wall", "--attitude", "spin=3"], "unknown"),
    (["wall", "--bending-stiffness-factor", "nan"], "bending_stiffness_factor"),
])
def test_bad_input_gives_a_message_not_a_traceback(argv, words, capsys):
    assert main(argv) == 2
    assert words in capsys.readouterr().err


def test_demo_runs_both_backends_and_they_agree(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--no-video"]) == 0
    a = json.loads((tmp_path / "analytic" / "report.json").read_text())
    m = json.loads((tmp_path / "mujoco" / "report.json").read_text())
    assert a["backend"] == "analytic" and m["backend"] == "mujoco"
    for key in ("string_stress_Pa", "rod_stress_Pa", "bending_stress_Pa", "node_stress_Pa"):
        assert m["peaks"][key] == pytest.approx(a["peaks"][key], rel=0.05)
