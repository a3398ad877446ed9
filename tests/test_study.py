"""The Monte Carlo comparison and the scale study: directions, frames,
attitudes, scaling, summary."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from tensegrity_mj import geometry
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import wall_scenario
from tensegrity_mj.study.montecarlo import (
    TIMING_FIELDS,
    StudyConfig,
    collision_attitude,
    design_to_study,
    read_directions,
    run_case,
    sample_directions,
    summarize,
)
from tensegrity_mj.study.scale import scaled_spec
from tensegrity_mj.versions import library_versions


def test_directions_uniform_on_the_octant():
    d = sample_directions(11, 3000)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.all(d[:, 0] < 0) and np.all(d[:, 1] > 0) and np.all(d[:, 2] > 0)
    # Uniform on the sphere: z = cos(phi) ~ U[0, 1] and the azimuth ~ U[pi/2, pi] (Archimedes).
    assert stats.kstest(d[:, 2], "uniform").pvalue > 1e-3
    az = np.arctan2(d[:, 1], d[:, 0])
    assert stats.kstest(az, "uniform", args=(0.5 * math.pi, 0.5 * math.pi)).pvalue > 1e-3
    # Sample i does not depend on how many samples are drawn.
    assert np.array_equal(sample_directions(11, 5), d[:5])


def test_study_frames_match_the_paper(table1_spec):
    te = build_network(table1_spec)
    r = design_to_study("tensegrity")
    for a, b in (geometry.RODS[2], geometry.RODS[3]):  # the quadcopter rods lie along e_x
        axis = r @ (te.x0_body[b] - te.x0_body[a])
        assert abs(abs(axis[0]) / np.linalg.norm(axis) - 1.0) < 1e-12
    pg = build_network(table1_spec, "prop_guard")
    arms = (design_to_study("prop_guard") @ pg.x0_body[1:5].T).T  # motor nodes: arms at 45 deg
    cosines = np.abs(arms[:, :2]) / np.linalg.norm(arms, axis=1, keepdims=True)
    assert np.allclose(cosines, math.sqrt(0.5))
    assert np.allclose(r[:, 2], [0, 0, 1])  # thrust stays along e_z


@pytest.mark.parametrize("vehicle", ["tensegrity", "prop_guard"])
def test_attitude_sends_the_sampled_side_into_the_wall(table1_spec, vehicle):
    net = (
        build_network(table1_spec)
        if vehicle == "tensegrity"
        else build_network(table1_spec, "prop_guard")
    )
    for d in sample_directions(4, 20):
        att = collision_attitude(d, vehicle)
        body = design_to_study(vehicle).T @ d  # the direction in the design frame
        assert np.allclose(att @ body, [-1.0, 0.0, 0.0], atol=1e-12)
        x, v = wall_scenario(table1_spec, attitude=att).initial_state(net)
        assert x[:, 0].min() == pytest.approx(0.0, abs=1e-15)  # one node just touching the wall
        assert np.allclose(v, [-table1_spec.collision.speed_mps, 0, 0])
        # The node touching first is the one furthest out along the sampled direction.
        rel = net.x0_body - net.x0_body.mean(axis=0)
        assert np.argmin(x[:, 0]) == np.argmax(rel @ body)


def test_read_directions(tmp_path):
    p = tmp_path / "d.csv"
    p.write_text("x,y,z\n-1,1,1\n# comment\n0,0,2\n")
    d = read_directions(p)
    assert np.allclose(d, [[-1 / math.sqrt(3), 1 / math.sqrt(3), 1 / math.sqrt(3)], [0, 0, 1]])
    p.write_text("-1,1\n")
    with pytest.raises(ValueError, match="line 1"):
        read_directions(p)
    p.write_text("1,1,1\n0,0,0\n")
    with pytest.raises(ValueError, match="line 2.*not all zero"):
        read_directions(p)


def test_scaled_spec_scales_lengths_masses_and_forces(table1_spec):
    s = 3.0
    big = scaled_spec(table1_spec, s)
    a, b = build_network(table1_spec), build_network(big)
    assert b.rod_length_m == pytest.approx(s * a.rod_length_m, rel=1e-9)
    assert np.allclose(b.x0_body, s * a.x0_body)
    assert b.total_mass == pytest.approx(s**3 * a.total_mass)
    assert np.allclose(b.area, s**2 * a.area)  # materials fixed: mass/(rho L)
    assert b.prestress_tension[b.strings].mean() == pytest.approx(s**3 * 20.0)
    assert (
        big.collision.obstacle_stiffness_N_per_m == table1_spec.collision.obstacle_stiffness_N_per_m
    )
    assert big.collision.duration_s == pytest.approx(s * table1_spec.collision.duration_s)
    pa, pb = build_network(table1_spec, "prop_guard"), build_network(big, "prop_guard")
    assert np.allclose(pb.x0_body, s * pa.x0_body) and np.allclose(pb.area, s**2 * pa.area)
    with pytest.raises(ValueError, match="scale factor"):
        scaled_spec(table1_spec, 0.0)


@pytest.mark.parametrize("vehicle", ["tensegrity", "prop_guard"])
def test_similar_scaling_leaves_max_stress_unchanged(table1_spec, vehicle):
    """With pre-stress and contact similar (pre-tension ~ s^2, wall ~ s), x -> s x, t -> s t,
    m -> s^3 m maps the node model onto itself: every stress is the same at any scale."""
    d = np.array([-0.6, 0.5, 0.62])
    d /= np.linalg.norm(d)
    res = []
    for s in (1.0, 2.5):
        spec = scaled_spec(table1_spec, s, pretension_exponent=2.0, wall_exponent=1.0)
        res.append(run_case(StudyConfig(spec), d, vehicle))
    a, b = res
    assert b["end_time_s"] == pytest.approx(2.5 * a["end_time_s"], rel=0.02)
    assert b["max_stress_Pa"] == pytest.approx(a["max_stress_Pa"], rel=0.02)
    assert b["member"] == a["member"] and b["node"] == a["node"]


def test_summary_fractions():
    recs = []
    for i, (te, pg) in enumerate([(1.0, 3.0), (1.0, 1.5), (2.0, 1.0), (1.0, 2.5)]):
        recs += [
            {"index": i, "vehicle": "tensegrity", "max_stress_Pa": te, "member": "m", "node": 1},
            {"index": i, "vehicle": "prop_guard", "max_stress_Pa": pg, "member": "n", "node": 2},
        ]
    recs.append(
        {
            "index": 4,
            "vehicle": "tensegrity",
            "max_stress_Pa": float("nan"),
            "member": None,
            "node": None,
        }
    )
    recs.append(
        {"index": 4, "vehicle": "prop_guard", "max_stress_Pa": 9.0, "member": "n", "node": 2}
    )
    s = summarize(recs)
    assert s["paired_samples"] == 4
    assert s["fraction_tensegrity_below_half_prop_guard"] == pytest.approx(0.5)
    assert s["fraction_prop_guard_better"] == pytest.approx(0.25)
    assert s["vehicles"]["tensegrity"]["mean_max_stress_Pa"] == pytest.approx(1.25)
    assert s["vehicles"]["tensegrity"]["errors"] == 1
    assert s["vehicles"]["prop_guard"]["median_max_stress_Pa"] == pytest.approx(2.5)
    assert s["ratio_prop_guard_over_tensegrity"]["of_means"] == pytest.approx(8.0 / 5.0)


def test_montecarlo_command_end_to_end(tmp_path, table1_spec):
    """Two samples through the CLI with 1 and 2 workers: same numbers, full records, a figure;
    ``--directions`` re-runs a chosen sample to the same numbers."""
    from tensegrity_mj.cli import main

    outs = []
    for w in (1, 2):
        out = tmp_path / f"w{w}"
        assert (
            main(
                [
                    "study",
                    "montecarlo",
                    "--samples",
                    "2",
                    "--seed",
                    "5",
                    "--out",
                    str(out),
                    "--workers",
                    str(w),
                    "--no-progress",
                ]
            )
            == 0
        )
        outs.append(out)
    recs = [
        [json.loads(line) for line in (o / "results.jsonl").read_text().splitlines()] for o in outs
    ]
    strip = [[{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in rr] for rr in recs]
    assert strip[0] == strip[1]
    assert [(r["index"], r["vehicle"]) for r in recs[0]] == [
        (0, "tensegrity"),
        (0, "prop_guard"),
        (1, "tensegrity"),
        (1, "prop_guard"),
    ]
    for r in recs[0]:
        assert r["max_stress_Pa"] > 1e6 and r["member"].startswith(("joint", "rod", "arm"))
        assert r["max_stress_Pa"] == pytest.approx(
            r["axial_stress_at_max_Pa"] + r["bending_stress_at_max_Pa"], rel=1e-6
        )
    summary = json.loads((outs[0] / "summary.json").read_text())
    assert summary["paired_samples"] == 2
    # Provenance: every record and the summary name the versions they ran under.
    versions = library_versions()
    assert all(r["versions"] == versions for r in recs[0])
    assert summary["library_versions"] == {k: {v: 4} for k, v in versions.items()}
    assert (outs[0] / "sphere_maps.png").stat().st_size > 10_000
    csv = tmp_path / "d.csv"
    csv.write_text(
        "\n".join(",".join(repr(c) for c in r["direction"]) for r in recs[0][2:3]) + "\n"
    )
    out = tmp_path / "csv"
    assert (
        main(
            [
                "study",
                "montecarlo",
                "--directions",
                str(csv),
                "--out",
                str(out),
                "--workers",
                "1",
                "--no-progress",
                "--no-figures",
            ]
        )
        == 0
    )
    again = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert again[0]["max_stress_Pa"] == pytest.approx(recs[0][2]["max_stress_Pa"], rel=1e-12)
    assert main(["study", "montecarlo", "--samples", "0", "--out", str(out)]) == 2


def test_a_study_resumes_only_under_the_versions_it_keys_on(tmp_path, monkeypatch, capsys):
    """A MuJoCo-backend study keys on MuJoCo's version: resuming it under another is refused
    (exit code 2, both versions named); a node-model study does not key on it and resumes, and its
    summary warns when another numpy version adds samples to it."""
    import mujoco

    from tensegrity_mj.cli import main

    recorded = mujoco.__version__
    base = ["study", "montecarlo", "--workers", "1", "--no-progress", "--no-figures"]
    mj = base + ["--backend", "mujoco", "--seed", "3", "--out", str(tmp_path / "mj")]
    node = base + ["--vehicles", "prop_guard", "--out", str(tmp_path / "node")]
    assert main(mj + ["--samples", "1"]) == 0
    assert main(node + ["--samples", "1"]) == 0
    capsys.readouterr()
    monkeypatch.setattr(mujoco, "__version__", "99.0.0")
    assert main(mj + ["--samples", "2"]) == 2
    err = capsys.readouterr().err
    assert f"run under mujoco {recorded}; this run has mujoco 99.0.0" in err
    assert "use a new --out folder" in err and f"(mujoco=={recorded})" in err
    assert len((tmp_path / "mj" / "results.jsonl").read_text().splitlines()) == 2
    import numpy

    monkeypatch.setattr(numpy, "__version__", "0.0.1")
    assert main(node + ["--samples", "2"]) == 0
    assert "WARNING: samples come from 2 versions of numpy" in capsys.readouterr().out
    summary = json.loads((tmp_path / "node" / "summary.json").read_text())
    assert summary["library_versions"]["mujoco"] == {recorded: 1, "99.0.0": 1}
    assert sorted(summary["library_versions"]["numpy"].values()) == [1, 1]


def test_compare_results_matches_samples_and_reports_relative_differences():
    from tensegrity_mj.study.montecarlo import compare_results

    d = [-0.6, 0.6, 0.52]
    a = [
        {
            "index": i,
            "vehicle": "tensegrity",
            "direction": d,
            "max_stress_Pa": 100.0,
            "member": "j",
            "node": 12,
        }
        for i in range(4)
    ]
    b = [
        dict(r, max_stress_Pa=v, node=n)
        for r, v, n in zip(a, [101.0, 98.0, 110.0, 100.0], [12, 12, 13, 12])
    ]
    c = compare_results(a, b)["tensegrity"]
    assert c["matched"] == 4
    assert c["median_abs_rel_diff"] == pytest.approx(0.015)
    assert c["worst_abs_rel_diff"] == pytest.approx(0.10) and c["worst_index"] == 2
    assert c["same_node_fraction"] == pytest.approx(0.75)
    with pytest.raises(ValueError, match="different directions"):
        compare_results(a, [dict(b[0], direction=[-1.0, 0.0, 0.0])])


def test_mujoco_backend_refuses_the_eight_joint_prop_guard(table1_spec):
    with pytest.raises(ValueError, match="centre_straight_joints = False"):
        StudyConfig(table1_spec.with_bending(prop_guard_joints=8), backend="mujoco")
    eight = table1_spec.with_bending(prop_guard_joints=8)
    StudyConfig(eight, backend="mujoco", vehicles=("tensegrity",))


def test_scale_study_tolerances_hold_the_small_scale_peaks(table1_spec):
    """At s = 0.1 the fixed wall is stiff against the small vehicle: with rtol 1e-3 (the solver's
    default until 2026-12-24) samples 15, 19, 20 and 21 of seed 0 missed their peaks by 8-28 %
    (measured against rtol 1e-7); the scale study's tolerances (rtol 1e-4, position atol x s) agree
    with a tight run within 1 %."""
    from tensegrity_mj.analytic.solver import simulate
    from tensegrity_mj.cli.study import SCALE_RTOL
    from tensegrity_mj.stress import analyze
    from tensegrity_mj.study.montecarlo import sample_direction

    spec = scaled_spec(table1_spec, 0.1)
    net = build_network(spec)
    for i in (19, 20):
        d = sample_direction(0, i)
        study = run_case(StudyConfig(spec, length_scale=0.1, rtol=SCALE_RTOL), d, "tensegrity")[
            "max_stress_Pa"
        ]
        scen = wall_scenario(spec, attitude=collision_attitude(d, "tensegrity"))
        tight = analyze(simulate(net, scen, rtol=1e-6, atol_m=1e-9, atol_mps=1e-6)).max_stress_Pa
        assert study == pytest.approx(tight, rel=0.01)


def test_scale_study_can_keep_the_prop_guard_at_scale_1(tmp_path, table1_spec):
    """``prop_guard_scaled=False`` (the released Monte Carlo script's prop guard): one scale-1 prop
    guard run paired with every scale's tensegrity; with it scaled,
    the prop guard changes with s."""
    from tensegrity_mj.runner.sweep import SerialExecutor
    from tensegrity_mj.study.scale import run_scale_study

    base = StudyConfig(table1_spec, seed=3)
    kw = dict(executor=SerialExecutor(), progress=False)
    fixed = run_scale_study(base, (0.5, 2.0), 2, tmp_path / "fixed", prop_guard_scaled=False, **kw)
    scaled = run_scale_study(base, (0.5, 2.0), 2, tmp_path / "scaled", **kw)
    pg_fixed = [r["mean_prop_guard_Pa"] for r in fixed["rows"]]
    assert pg_fixed[0] == pg_fixed[1] and fixed["prop_guard_scaled"] is False
    assert (tmp_path / "fixed" / "prop_guard_s_1" / "results.jsonl").exists()
    assert not (tmp_path / "fixed" / "s_0.5" / "results.jsonl").read_text().count('"prop_guard"')
    # the tensegrity is the same in both; the scaled prop guard is not the scale-1 one
    for f, s in zip(fixed["rows"], scaled["rows"]):
        assert f["mean_tensegrity_Pa"] == s["mean_tensegrity_Pa"]
        assert f["ratio_of_means"] == pytest.approx(
            f["mean_prop_guard_Pa"] / f["mean_tensegrity_Pa"]
        )
    assert scaled["rows"][0]["mean_prop_guard_Pa"] != scaled["rows"][1]["mean_prop_guard_Pa"]


def test_sphere_map_surface_only_where_samples_support_it():
    """Study figures (issue 12, item 12): no interpolated surface from a handful of samples, and a
    dense sample set covers the octant but for small gaps."""
    from tensegrity_mj.study.figures import MIN_SURFACE_SAMPLES, _interpolate, _octant_grid

    _, _, gx, gy, gz = _octant_grid()
    few = sample_directions(0, 4)
    assert np.isnan(_interpolate(few, np.ones(4), gx, gy, gz, log=True)).all()
    many = sample_directions(0, 2000)
    vals = _interpolate(many, np.linspace(1.0, 2.0, 2000), gx, gy, gz, log=True)
    assert np.isnan(vals).mean() < 0.05 and MIN_SURFACE_SAMPLES > 4
    assert (
        np.nanmin(vals) >= 1.0 - 1e-12 and np.nanmax(vals) <= 2.0 + 1e-12
    )  # an average of samples
