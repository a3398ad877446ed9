"""The command line: the wall command writes the promised report, and bad input exits cleanly."""

import json

import mujoco
import numpy as np
import pytest

from tensegrity_mj.cli import main


def test_wall_command_writes_report_trajectory_and_plot(tmp_path, capsys):
    out = tmp_path / "wall"
    code = main(
        [
            "wall",
            "--spec",
            "models/reference_wall.toml",
            "--speed",
            "5",
            "--attitude",
            "yaw=-90,roll=45",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "critical:" in text and "string tension" in text
    rep = json.loads((out / "report.json").read_text())
    for key in (
        "string_force_N",
        "string_stress_Pa",
        "rod_force_N",
        "rod_stress_Pa",
        "bending_stress_Pa",
        "node_stress_Pa",
        "min_prop_clearance_m",
    ):
        assert key in rep["peaks"]
    assert {"checks", "critical_member", "solve_time_s"} <= set(rep)
    assert rep["versions"]["mujoco"] == mujoco.__version__
    assert rep["versions"]["numpy"] == np.__version__
    assert {"tensegrity_mj", "scipy", "numba"} <= set(rep["versions"])
    assert all({"passed", "margin"} <= set(c) for c in rep["checks"].values())
    with np.load(out / "trajectory.npz") as npz:
        assert npz["x"].shape[1:] == (16, 3) and npz["t"][-1] > 0.005
    png = (out / "stress.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000


@pytest.mark.parametrize(
    "argv, words",
    [
        (["wall", "--spec", "no_such"], "does not exist"),
        (["wall", "--speed", "-2"], "speed_mps"),
        (["wall", "--attitude", "yaw=x"], "not a number"),
        (["wall", "--attitude", "spin=3"], "unknown"),
        (["wall", "--bending-stiffness-factor", "nan"], "bending_stiffness_factor"),
        (["wall", "--bending-stiffness-factor", "1e5"], "allowed (0, 1000]"),
        (["wall", "--video", "out.gif"], "must end in .mp4"),
    ],
)
def test_bad_input_gives_a_message_not_a_traceback(argv, words, capsys):
    assert main(argv) == 2
    assert words in capsys.readouterr().err


def test_demo_runs_both_backends_and_they_agree(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--no-video"]) == 0
    a = json.loads((tmp_path / "analytic" / "report.json").read_text())
    m = json.loads((tmp_path / "mujoco" / "report.json").read_text())
    assert a["backend"] == "analytic" and m["backend"] == "mujoco"
    assert a["stress_measure"] == m["stress_measure"] == "elastic"
    for key in (
        "string_stress_Pa",
        "rod_stress_Pa",
        "bending_stress_total_Pa",
        "node_stress_total_Pa",
    ):
        assert m["peaks"][key] == pytest.approx(a["peaks"][key], rel=0.05)
    # Elastic bending: MuJoCo's ball joint damps the whole relative rotation, the paper's joint only
    # the bending rate; that law moves the elastic peak by 7 % (74.7 vs 69.2 MPa; the node model
    # with the ball joint's law gives 69.17, docs/stress.md), inside the cross-check's 10 % target.
    for key in ("bending_stress_Pa", "node_stress_Pa"):
        assert m["peaks"][key] == pytest.approx(a["peaks"][key], rel=0.10)
    agreement = json.loads((tmp_path / "agreement.json").read_text())
    assert agreement["within_targets"]
    assert abs(agreement["peaks"]["string_stress_Pa"]["rel_diff"]) < 0.01


def test_prop_guard_wall_report_has_no_shell_checks(tmp_path):
    assert (
        main(["wall", "--spec", "table1", "--vehicle", "prop_guard", "--out", str(tmp_path)]) == 0
    )
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["peaks"]["min_prop_clearance_m"] is None and "prop_exposure" not in rep["checks"]
    assert rep["network_kind"] == "prop_guard" and rep["peaks"]["bending_stress_Pa"] > 0


def test_unwritable_output_is_a_message(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["wall", "--out", str(blocker)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "is a file" in err  # refused before the run (issue 20, item 6)


def test_a_run_cut_short_fails_the_completeness_check(tmp_path):
    assert main(["wall", "--duration", "1e-5", "--out", str(tmp_path)]) == 0
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["passed"] is False and rep["checks"]["collision_complete"]["passed"] is False


def test_messages_name_what_the_user_can_change(tmp_path, capsys):
    """An impossible scale blames the scale, not a spec field; --timestep exists for the MuJoCo
    backend the instability message points to, and is refused for the node model
    (issue 12, item 8)."""
    assert (
        main(
            [
                "study",
                "scale",
                "--scales",
                "1e6",
                "--samples",
                "1",
                "--out",
                str(tmp_path / "s"),
                "--no-progress",
                "--no-figures",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "scale factor s = 1e+06 gives no valid design" in err and "table1.toml" not in err
    assert main(["wall", "--timestep", "1e-6", "--out", str(tmp_path / "w")]) == 2
    assert "applies to the MuJoCo backend" in capsys.readouterr().err
    assert (
        main(["wall", "--backend", "mujoco", "--timestep", "2e-5", "--out", str(tmp_path / "w")])
        == 3
    )
    err = capsys.readouterr().err  # the step rule's value, which leaving --timestep out uses
    assert "stable value for this design and obstacle, 4 us" in err
    assert "leaving --timestep out uses it" in err
    assert (
        main(["wall", "--backend", "mujoco", "--timestep", "3e-6", "--out", str(tmp_path / "w")])
        == 0
    )
    rep = json.loads((tmp_path / "w" / "report.json").read_text())
    assert rep["solver"]["timestep_s"] == pytest.approx(3e-6)


def test_exit_codes_follow_one_rule_and_every_option_has_help(tmp_path, capsys):
    """A completed run exits 0 whatever its verdict; --strict turns a FAIL into 1
    (issue 12, item 11). The reference case fails rod buckling, so it shows both."""
    from tensegrity_mj.cli import build_parser
    from tensegrity_mj.cli.options import EXIT_CODES

    assert main(["wall", "--out", str(tmp_path / "a")]) == 0
    assert json.loads((tmp_path / "a" / "report.json").read_text())["passed"] is False
    assert main(["wall", "--strict", "--out", str(tmp_path / "b")]) == 1
    assert set(EXIT_CODES) == {0, 1, 2, 3, 130}
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    for name in ("wall", "drop", "render", "demo", "generate", "reorient"):
        for action in sub[name]._actions:
            if action.dest != "help":
                assert action.help, f"{name} {action.option_strings} has no help text"
    assert sub["wall"].description
    specs = {
        a.help
        for n in ("wall", "drop", "render", "generate")
        for a in sub[n]._actions
        if a.dest == "spec"
    }
    assert len(specs) == 1


def test_render_films_a_fresh_drop(tmp_path):
    """``render --scenario drop`` simulates the drop it was asked for (it used to reach the
    renderer without a trajectory and crash with a NameError)."""
    out = tmp_path / "drop.png"
    argv = ["render", "--spec", "experimental_vehicle", "--scenario", "drop", "--height", "0.5"]
    assert main(argv + ["--size", "96x64", "-o", str(out)]) == 0
    assert out.stat().st_size > 1000
    both = ["render", "--scenario", "drop", "--height", "1", "--speed", "2", "-o", str(out)]
    assert main(both) == 2  # exactly one of --height and --speed


def test_generate_writes_a_beam_model(tmp_path):
    out = tmp_path / "beams4.xml"
    assert (
        main(["generate", "--spec", "reference_wall", "--rod-segments", "4", "-o", str(out)]) == 0
    )
    model = mujoco.MjModel.from_xml_path(str(out))
    # rod_segments 4: the paper's 16 nodes plus 18 interior ones, one body per node
    assert model.nbody - 1 == 34


def test_a_knob_flag_edits_the_spec_and_a_spec_file_holds_the_same_knob(tmp_path):
    """The CLI only edits the spec: ``--prop-guard-bending-factor 4`` and a spec file's
    ``[bending] prop_guard_bending_factor = 4`` give the same model; without either, the file's
    default (1)."""
    from tensegrity_mj.resources import MODELS_DIR

    spec = tmp_path / "guard4.toml"
    text = (MODELS_DIR / "table1.toml").read_text()
    spec.write_text(text + "\n[bending]\nprop_guard_bending_factor = 4.0\n")
    runs = {
        "flag": ["--spec", "table1", "--prop-guard-bending-factor", "4"],
        "file": ["--spec", str(spec)],
        "plain": ["--spec", "table1"],
    }
    models = {}
    for name, argv in runs.items():
        out = tmp_path / f"{name}.xml"
        assert main(["generate", *argv, "--vehicle", "prop_guard", "-o", str(out)]) == 0
        models[name] = mujoco.MjModel.from_xml_path(str(out))
    for field in ("jnt_stiffness", "dof_damping"):
        flag, file, plain = (getattr(models[k], field) for k in runs)
        np.testing.assert_array_equal(flag, file)
        assert np.array_equal(flag, plain) is False


def test_full_duration_runs_past_the_rebound(tmp_path):
    """``--full-duration``: the report's run ends at ``--duration`` ("duration"), not at the
    rebound (10.55 ms in this case), on both backends; the node model's record says so."""
    for backend in ("analytic", "mujoco"):
        out = tmp_path / backend
        args = ["wall", "--speed", "5", "--attitude", "yaw=-90,roll=45", "--duration", "0.02"]
        assert main([*args, "--backend", backend, "--full-duration", "--out", str(out)]) == 0
        rep = json.loads((out / "report.json").read_text())
        assert rep["status"] == "duration"
        assert rep["end_time_s"] == pytest.approx(0.02, abs=1e-5)
        if backend == "analytic":
            assert rep["solver"]["terminate"] is False
