"""Corrupt and foreign files get a one-line error that names the file (exit code 2), never a
traceback from numpy, zipfile or json (issue 12, item 5)."""

from __future__ import annotations

import numpy as np
import pytest

from tensegrity_mj.cli import main


@pytest.fixture(scope="module")
def wall_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("wall")
    assert main(["wall", "--out", str(out)]) == 0
    return out


def _refused(argv, capsys, *fragments) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "Traceback" not in err and len(err.splitlines()) == 1, err
    for f in fragments:
        assert f in err, err
    return err


def test_truncated_text_and_foreign_npz_files(wall_run, tmp_path, capsys):
    good = (wall_run / "trajectory.npz").read_bytes()
    cases = {"truncated.npz": good[: len(good) // 2], "text.npz": b"hello, not an npz\n"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    np.savez(tmp_path / "foreign.npz", a=np.zeros(3))
    for name, what in (
        ("truncated.npz", "is not a trajectory"),
        ("text.npz", "is not a trajectory"),
        ("foreign.npz", "not a tensegrity-mj trajectory: it has no t, x"),
    ):
        err = _refused(
            [
                "render",
                "--trajectory",
                str(tmp_path / name),
                "--spec",
                "reference_wall",
                "-o",
                str(tmp_path / "x.png"),
            ],
            capsys,
            name,
            what,
        )
        assert "allow_pickle" not in err


def test_corrupt_report_beside_a_trajectory(wall_run, tmp_path, capsys):
    (tmp_path / "trajectory.npz").write_bytes((wall_run / "trajectory.npz").read_bytes())
    (tmp_path / "report.json").write_text('{"spec": ')
    _refused(
        ["render", "--trajectory", str(tmp_path / "trajectory.npz"), "-o", str(tmp_path / "x.png")],
        capsys,
        "report.json is not a tensegrity-mj report",
    )


def test_foreign_results_lines_and_empty_sweep_config(tmp_path, capsys):
    for name, line in (("list", "[1, 2, 3]"), ("noindex", '{"vehicle": "tensegrity"}')):
        d = tmp_path / name
        d.mkdir()
        (d / "results.jsonl").write_text(line + "\n")
        _refused(
            ["study", "compare", str(d), str(d)],
            capsys,
            "results.jsonl: line 1 is not a results record",
        )
    d = tmp_path / "empty_config"
    d.mkdir()
    (d / "sweep.json").write_text("")
    _refused(
        ["study", "montecarlo", "--samples", "1", "--out", str(d), "--no-progress"],
        capsys,
        "sweep.json is not a sweep configuration",
    )


def test_binary_and_utf16_specs_and_direction_files(tmp_path, capsys):
    (tmp_path / "bin.toml").write_bytes(bytes(range(256)))
    (tmp_path / "u16.toml").write_text('name = "x"\n', encoding="utf-16")
    for name in ("bin.toml", "u16.toml"):
        _refused(
            ["wall", "--spec", str(tmp_path / name), "--out", str(tmp_path / "o")],
            capsys,
            name,
            "not a UTF-8 text file",
        )
    (tmp_path / "d.csv").write_text("-0.5,0.5,0.7\n", encoding="utf-16")
    _refused(
        [
            "study",
            "montecarlo",
            "--directions",
            str(tmp_path / "d.csv"),
            "--out",
            str(tmp_path / "mc"),
            "--no-progress",
        ],
        capsys,
        "d.csv: not a UTF-8 text file",
    )


def test_render_refuses_a_trajectory_of_another_design_or_a_diverged_one(
    wall_run, tmp_path, capsys
):
    """A trajectory rendered against the wrong spec would colour the wrong vehicle's utilisation,
    and one with NaN positions would render black frames: both are refused (issue 12, item 7)."""
    traj = str(wall_run / "trajectory.npz")
    _refused(
        ["render", "--trajectory", traj, "--spec", "table1", "-o", str(tmp_path / "x.png")],
        capsys,
        "does not fit vehicle table1",
    )
    data = dict(np.load(traj, allow_pickle=False))
    data["x"] = data["x"].copy()
    data["x"][5:] = np.nan
    np.savez(tmp_path / "trajectory.npz", **data)
    (tmp_path / "report.json").write_text((wall_run / "report.json").read_text())
    _refused(
        ["render", "--trajectory", str(tmp_path / "trajectory.npz"), "-o", str(tmp_path / "y.png")],
        capsys,
        "node positions are not finite from t =",
    )
