"""Property sets, the prediction physics and the uncertainty study (docs/validation.md).

- the best-estimate set: every catalog property has a best estimate inside its distribution,
  ``--properties best-estimate`` runs at safety factor 1 with dynamic buckling and the line's
  law, the report records the set, the default stays the allowables;
- the clamped quadcopter-rod stiffening: exactly the joints inside the clamped length bend with
  the tube's E I plus the mounts', from the dimensions the docs give;
- the study: Sobol samples on the quantile functions, p_fail with an interval that holds it,
  partial rank correlation on a known relation, and a tiny ``validate`` run whose JSON has the
  issue's format and that resumes without a new run.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from tensegrity_mj.cli import main as cli
from tensegrity_mj.errors import SpecError
from tensegrity_mj.network import QUAD_NODES, build_network
from tensegrity_mj.properties import (
    MATERIAL_PROPERTIES,
    best_estimates,
    clamp_length,
    parse_distribution,
    prediction_inputs,
    with_properties,
)
from tensegrity_mj.spec import load_materials, load_spec, spec_to_dict
from tensegrity_mj.study import uncertainty

EV = "experimental_vehicle"


# ----------------------------------------------------------------------------------------------
# Item 2: best-estimate and allowable property sets
# ----------------------------------------------------------------------------------------------


def test_every_catalog_property_has_a_best_estimate_inside_its_distribution():
    catalog, materials = best_estimates(), load_materials()
    assert set(catalog) == set(materials)
    for name, dists in catalog.items():
        assert set(dists) == set(MATERIAL_PROPERTIES)
        for prop, d in dists.items():
            lo, hi = d.support  # the sampled range: bounded kinds cut 1e-6 inside their ends
            slack = 2e-6 * (hi - lo)
            assert lo - slack <= d.best <= hi + slack, (name, prop)
            assert d.source.strip()
            # the median of the distribution is what half the samples fall below
            u = np.linspace(0.001, 0.999, 999)
            assert np.all(np.diff(d.ppf(u)) >= 0)
    nylon = catalog["braided_nylon"]["youngs_modulus_Pa"]
    assert nylon.best == pytest.approx(1.05e9) and nylon.params["high"] == pytest.approx(2.05e9)
    assert nylon.support[1] == pytest.approx(2.05e9, rel=1e-3)  # a triangle's tail is thin


def test_best_estimate_run_is_safety_factor_one_dynamic_buckling_and_recorded(tmp_path):
    spec = load_spec(EV)
    assert with_properties(spec, "allowable") is spec
    be = with_properties(spec, "best-estimate")
    assert (be.safety.string_factor, be.safety.rod_factor) == (1.0, 1.0)
    assert be.safety.buckling == "dynamic"
    assert be.shell.string_law == "catalog"  # the line's tabulated law
    law = spec.shell.string_material.law
    assert be.shell.string_material.yield_strength_Pa == law.break_stress_Pa
    assert be.shell.rod_material.youngs_modulus_Pa == pytest.approx(9.75e10)
    assert spec_to_dict(be)["properties"] == "best-estimate"
    assert "properties" not in spec_to_dict(spec)  # the allowables' reports keep their keys
    out = tmp_path / "drop"
    args = ["drop", "--spec", EV, "--height", "3", "--out", str(out)]
    assert cli(args + ["--properties", "best-estimate"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["properties"] == "best-estimate"
    assert rep["allowable_Pa"]["string"] == pytest.approx(law.break_stress_Pa)
    assert rep["allowable_Pa"]["rod"] == pytest.approx(8.0e8)
    assert "rod_dynamic_buckling" in rep["checks"]
    # margin = allowable / (factor x peak) - 1 at factor 1
    s = rep["checks"]["string_strength"]
    assert 1.0 + s["margin"] == pytest.approx(
        law.break_stress_Pa / rep["peaks"]["string_stress_Pa"]
    )
    assert cli(args) == 0
    rep0 = json.loads((out / "report.json").read_text())
    assert "properties" not in rep0 and rep0["allowable_Pa"]["string"] == pytest.approx(2.0e8)


def test_a_malformed_distribution_is_one_line_naming_the_field():
    with pytest.raises(SpecError, match=r"x: k.best = 5 is out of range; allowed \[1, 2\]"):
        parse_distribution(
            {"best": 5, "kind": "uniform", "low": 1, "high": 2, "source": "s"}, "k", "x"
        )
    with pytest.raises(SpecError, match="k.source is missing"):
        parse_distribution({"best": 1.5, "kind": "uniform", "low": 1, "high": 2}, "k", "x")
    with pytest.raises(SpecError, match="k.kind = 'beta' is not allowed"):
        parse_distribution({"best": 1.5, "kind": "beta", "source": "s"}, "k", "x")
    with pytest.raises(SpecError, match="must stay positive"):
        parse_distribution({"best": 1.0, "kind": "normal", "sd": 1.0, "source": "s"}, "k", "x")


# ----------------------------------------------------------------------------------------------
# Item 3: prediction physics (dynamic buckling, the clamped quadcopter rods)
# ----------------------------------------------------------------------------------------------


def test_clamped_length_stiffens_exactly_the_joints_inside_it():
    spec = with_properties(load_spec(EV), "best-estimate")
    q = spec.quadcopter
    assert clamp_length(q) == pytest.approx(2 * 0.034 + 0.010)  # motor to motor + one mount
    assert (
        q.clamp_bending_stiffness_N_m2 == prediction_inputs()["clamp_bending_stiffness_N_m2"].best
    )
    beams = build_network(spec.with_rod_segments(16))
    e_rod = spec.shell.rod_material.youngs_modulus_Pa
    i_rod = beams.second_moment[beams.rods[0]]
    ratio = beams.joint_second_moment / i_rod
    clamped = ratio > 1.0
    # the stiffened joints: on a quadcopter rod, within half the clamped length of its middle
    x = beams.x0_body
    for k, (_, m, _) in enumerate(beams.joints):
        on_quad_rod = abs(x[m][2]) < 1e-9 and abs(abs(x[m][0]) - abs(x[QUAD_NODES[0]][0])) < 1e-9
        inside = on_quad_rod and abs(x[m][1]) <= 0.5 * clamp_length(q) + 1e-12
        assert clamped[k] == inside, beams.joint_names[k]
    assert clamped.sum() >= 6 and clamped.sum() % 2 == 0  # both rods alike
    added = q.clamp_bending_stiffness_N_m2 / (e_rod * i_rod)
    assert ratio[clamped] == pytest.approx(1.0 + added)
    # xi = E I / l_v grows by the same factor; the joint's own stress M r / I stays the tube's
    bare = dataclasses.replace(q, clamp_bending_stiffness_N_m2=None, clamp_length_m=None)
    plain = build_network(spec.replace(quadcopter=bare).with_rod_segments(16))
    assert beams.joint_stiffness[clamped] / plain.joint_stiffness[clamped] == pytest.approx(
        1 + added
    )
    assert np.array_equal(beams.joint_stiffness[~clamped], plain.joint_stiffness[~clamped])
    # the lumped layout ignores the clamp
    lumped = build_network(spec)
    assert np.all(lumped.joint_second_moment == lumped.second_moment[lumped.rods[0]])


def test_best_estimate_drop_judges_buckling_dynamically():
    from tensegrity_mj.study import droplimits

    be = with_properties(load_spec(EV), "best-estimate")
    net = build_network(be)
    _, rep = droplimits.drop(net, 2.0)
    assert "rod_dynamic_buckling" in rep.checks
    # the static Euler cap no longer limits rod_strength: its allowable is the rod strength
    assert rep.checks["rod_strength"].allowable == pytest.approx(8.0e8)


# ----------------------------------------------------------------------------------------------
# Item 4: the uncertainty study
# ----------------------------------------------------------------------------------------------


def test_samples_follow_the_distributions_and_the_seed():
    inputs = uncertainty.study_inputs(load_spec(EV))
    names = [i.name for i in inputs]
    for must in ("pretension_N", "concrete_modulus_Pa", "end_cap_modulus_Pa", "shell_mass_kg",
                 "quadcopter_mass_kg", "frame_youngs_modulus_Pa", "frame_arm_mass_fraction",
                 "braided_nylon.law.break_stress_Pa"):  # fmt: skip
        assert must in names
    a = uncertainty.draw_samples(inputs, 64, seed=3)
    b = uncertainty.draw_samples(inputs, 64, seed=3)
    assert a == b and a != uncertainty.draw_samples(inputs, 64, seed=4)
    pre = np.array([s["pretension_N"] for s in a])
    assert pre.min() >= 10.0 and pre.max() <= 30.0
    assert pre.mean() == pytest.approx(20.0, abs=0.3)  # a scrambled Sobol set is balanced
    lhs = uncertainty.draw_samples(inputs, 16, seed=0, method="lhs")
    # a Latin hypercube puts exactly one sample in each 1/16 of every input's probability
    u = np.sort((np.array([s["pretension_N"] for s in lhs]) - 10.0) / 20.0)
    assert np.array_equal(np.floor(u * 16), np.arange(16))


def test_p_fail_interval_and_prcc():
    rng = np.random.default_rng(0)
    fails = (rng.random((64, 8)) < 0.3).astype(float)
    p, (lo, hi) = uncertainty.p_fail_interval(fails)
    assert p == pytest.approx(fails.mean()) and lo < p < hi
    p0, (lo0, hi0) = uncertainty.p_fail_interval(np.zeros((20, 4)))
    assert p0 == 0.0 and lo0 == 0.0
    assert hi0 == pytest.approx(1.0 - 0.05 ** (1 / 20))  # Clopper-Pearson, 0 of 20 at 90 %
    x = rng.random((200, 3))
    y = np.exp(3 * x[:, 0]) - 2 * x[:, 2] + 0.05 * rng.normal(size=200)
    r, pv = uncertainty.prcc(x, y)
    assert r[0] > 0.9 and r[2] < -0.6 and abs(r[1]) < 0.2 and pv[1] > 0.01


def test_validate_command_writes_the_issue_format_and_resumes(tmp_path):
    out, js = tmp_path / "v", tmp_path / "v.json"
    args = ["validate", "--samples", "4", "--attitudes", "2", "--experiments", "ac", "--executor",
            "serial", "--out", str(out), "--json", str(js), "--no-progress"]  # fmt: skip
    assert cli(args) == 0
    data = json.loads(js.read_text())
    assert [e["key"] for e in data["experiments"]] == ["a", "c"]
    for e in data["experiments"]:
        assert list(e) == ["key", "observed", "p_fail", "p_fail_interval", "first_failure",
                           "samples", "attitudes"]  # fmt: skip
        assert (e["samples"], e["attitudes"]) == (4, 2)
        lo, hi = e["p_fail_interval"]
        assert 0.0 <= lo <= e["p_fail"] <= hi <= 1.0
        assert e["p_fail"] * 8 == pytest.approx(round(e["p_fail"] * 8))
        if e["p_fail"] > 0:
            assert sum(e["first_failure"].values()) == pytest.approx(1.0)
            assert set(e["first_failure"]) <= {"string", "rod", "joint_node"}
    assert [e["observed"] for e in data["experiments"]] == ["survived", "failed"]
    assert data["properties"] == "best-estimate" and data["string_law"] == "catalog"
    assert (out / "fragility.png").stat().st_size > 10_000
    runs = [json.loads(line) for line in (out / "a" / "results.jsonl").read_text().splitlines()]
    assert len(runs) == 8 and all(r["failed"] in (True, False) for r in runs)
    # a failing run is one whose most utilised structural check reaches 1
    for r in runs:
        assert r["failed"] == (max(r["utilisation"].values()) >= 1.0)
        assert math.isfinite(uncertainty.failure_speed_ratio(r)) or not r["failed"]
    before = (out / "a" / "results.jsonl").read_text()
    assert cli(args) == 0  # resumes: nothing new runs, the same answer
    assert (out / "a" / "results.jsonl").read_text() == before
    assert json.loads(js.read_text())["experiments"] == data["experiments"]
    assert cli(["validate", "--samples", "0", "--out", str(out), "--json", str(js)]) == 2


def test_a_sobol_study_extends_without_redoing_a_sample(tmp_path):
    """--samples 4 on a 2-sample Sobol folder runs only samples 2 and 3, and its records are those
    of a fresh 4-sample study (the first n Sobol points do not depend on how many are drawn)."""
    base = ["validate", "--attitudes", "2", "--experiments", "d", "--executor", "serial",
            "--no-progress"]  # fmt: skip
    grown, fresh = tmp_path / "grown", tmp_path / "fresh"
    assert (
        cli([*base, "--samples", "2", "--out", str(grown), "--json", str(tmp_path / "g.json")]) == 0
    )
    first = (grown / "d" / "results.jsonl").read_text().splitlines()
    assert (
        cli([*base, "--samples", "4", "--out", str(grown), "--json", str(tmp_path / "g.json")]) == 0
    )
    assert (
        cli([*base, "--samples", "4", "--out", str(fresh), "--json", str(tmp_path / "f.json")]) == 0
    )

    def runs(folder):
        recs = [
            json.loads(line) for line in (folder / "d" / "results.jsonl").read_text().splitlines()
        ]
        return {(r["sample"], r["attitude"]): r["utilisation"] for r in recs}

    lines = (grown / "d" / "results.jsonl").read_text().splitlines()
    assert lines[: len(first)] == first and len(first) == 4 and len(lines) == 8
    assert runs(grown) == runs(fresh)
    # A Latin hypercube's points depend on n: its sample count stays in the configuration.
    lhs = [
        *base,
        "--sampling",
        "lhs",
        "--out",
        str(tmp_path / "lhs"),
        "--json",
        str(tmp_path / "l.json"),
    ]
    assert cli([*lhs, "--samples", "2"]) == 0
    assert cli([*lhs, "--samples", "4"]) == 2


def test_validate_runs_at_its_own_tolerance_unless_told():
    """``validate`` defaults to VALIDATION_TOLERANCE (a share of failing runs needs no 0.1 % peak;
    docs/validation.md, "Timing"); ``--node-rtol/--node-atol`` override it, and the options reach
    the runs' configuration (so a folder made at one tolerance refuses the other)."""
    from tensegrity_mj.cli import build_parser
    from tensegrity_mj.cli.options import backend_options

    rtol, atol = uncertainty.VALIDATION_TOLERANCE
    base = ["validate", "--out", "o", "--json", "o.json"]
    opts = backend_options(build_parser().parse_args(base))
    assert (opts.rtol, opts.atol_m) == (rtol, atol) == (1e-3, 1e-6)
    told = backend_options(
        build_parser().parse_args([*base, "--node-rtol", "1e-4", "--node-atol", "1e-7"])
    )
    assert (told.rtol, told.atol_m) == (1e-4, 1e-7)
    wall = backend_options(build_parser().parse_args(["wall"]))
    assert (wall.rtol, wall.atol_m) == (1e-4, 1e-7)  # every other command: the solver's default
