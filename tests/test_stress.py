"""Stress analysis (Eqs. StringStress to RodJointStressLimit) on trajectories: formulas, true peaks,
design checks and the exposure check."""

import math

import numpy as np
import pytest

from tensegrity_mj.analytic.solver import simulate
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.scenario import wall_scenario
from tensegrity_mj.stress import analyze, stress_from_loads, stress_history, utilisation_history
from tensegrity_mj.trajectory import Trajectory


@pytest.fixture(scope="module")
def ref_run(ref_net):
    scen = wall_scenario(ref_net.spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    traj = simulate(ref_net, scen)
    return traj, analyze(traj)


def test_stress_formulas_by_hand(ref_net):
    net = ref_net
    tension = np.zeros((1, net.n_members))
    tension[0, net.strings[0]] = 10.0  # 10 N in one string
    tension[0, net.rods[0]] = -100.0  # 100 N compression in the first rod piece
    moment = np.zeros((1, len(net.joints)))
    moment[0, 0] = 2.0  # 2 N m at joint (4, 12, 13)
    string, rod, bending, joint_node, node = stress_from_loads(net, tension, moment)
    assert string[0, 0] == pytest.approx(10.0 / (math.pi * 0.0005**2))
    a_rod = math.pi * (0.004**2 - 0.003**2)
    i_rod = math.pi * (0.004**4 - 0.003**4) / 4
    assert rod[0, 0] == pytest.approx(100.0 / a_rod)
    assert bending[0, 0] == pytest.approx(2.0 * 0.004 / i_rod)
    # node 12 joins rod pieces (4,12) and (12,13): sigma_j = sigma_b + max |sigma_r|
    # (Eq. NodeStress)
    piece_4_12 = list(net.rods).index(net.member_names.index("rod2_4_12"))
    expect = bending[0, 0] + abs(rod[0, piece_4_12])
    assert joint_node[0, 0] == pytest.approx(expect)
    assert node[0, 12] == pytest.approx(expect)


def test_buckling_limit_is_euler_over_the_whole_rod(ref_net):
    import dataclasses

    k = ref_net.rods
    i_rod = math.pi * (0.004**4 - 0.003**4) / 4
    a_rod = math.pi * (0.004**2 - 0.003**2)
    # every piece of a split rod buckles with the full rod's rest length (about 0.22 m)
    full = np.array(
        [
            ref_net.rest_length[(ref_net.rod_id == ref_net.rod_id[m]) & ~ref_net.is_string].sum()
            for m in k
        ]
    )
    assert np.allclose(full, 0.22, rtol=1e-3)
    expect = math.pi**2 * 3.2e10 * i_rod / (a_rod * full**2)
    assert np.allclose(ref_net.buckling_stress[k], expect)
    assert np.all(np.isinf(ref_net.buckling_stress[ref_net.strings]))
    per_piece = dataclasses.replace(ref_net, buckling_length_rule="piece")
    assert np.allclose(
        per_piece.buckling_stress[k],
        math.pi**2 * 3.2e10 * i_rod / (a_rod * ref_net.rest_length[k] ** 2),
    )


def test_true_peaks_are_at_least_the_sampled_peaks(ref_run):
    traj, rep = ref_run
    hist = stress_history(traj)
    assert rep.peaks["string_stress_Pa"] >= hist.string.max()
    assert rep.peaks["bending_stress_Pa"] >= hist.bending.max()
    assert rep.peaks["string_force_N"] == pytest.approx(
        rep.peaks["string_stress_Pa"] * math.pi * 0.0005**2
    )
    # reading peaks only at 0.5 ms output points (as the paper's released code does) misses them
    coarse = analyze(traj, output_interval_s=5e-4)
    assert coarse.peaks["node_stress_Pa"] < rep.peaks["node_stress_Pa"]


def test_reference_case_checks_and_critical_member(ref_run):
    traj, rep = ref_run
    d = rep.to_dict()
    for key in (
        "string_force_N",
        "string_stress_Pa",
        "rod_force_N",
        "rod_stress_Pa",
        "bending_stress_Pa",
        "node_stress_Pa",
        "min_prop_clearance_m",
    ):
        assert math.isfinite(d["peaks"][key])
    assert set(d["checks"]) == {
        "string_strength",
        "rod_strength",
        "joint_node_strength",
        "prop_exposure",
    }
    margins = {k: v["margin"] for k, v in d["checks"].items()}
    assert d["critical_member"]["margin"] == pytest.approx(min(margins.values()))
    for name, c in d["checks"].items():
        assert c["passed"] == (c["margin"] >= 0)
    # the strings load well above pre-tension; the rods carry more than the sqrt(6) x 20 N preload
    assert rep.peaks["string_force_N"] > 40.0
    assert rep.peaks["rod_force_N"] > math.sqrt(6) * 20 * 2
    assert traj.status == "rebound"


def test_exposure_clearance_at_rest_matches_geometry(ref_net):
    x = ref_net.x0_body[None]
    traj = Trajectory.from_states(
        ref_net,
        np.array([0.0]),
        x,
        np.zeros_like(x),
        np.zeros_like(x),
        scenario=None,
        backend="analytic",
    )
    clr = stress_history(traj).clearance
    assert clr.min() == pytest.approx(ref_net.info["rest_prop_clearance_m"], abs=1e-12)


def test_utilisation_is_factored_stress_over_allowable(ref_run):
    traj, rep = ref_run
    u = utilisation_history(traj)
    s = traj.network.strings
    peak_util = u["member"][:, s].max()
    net = traj.network
    expect = (
        net.safety.string_factor
        * stress_history(traj).string.max()
        / net.string_material.yield_strength_Pa
    )
    assert peak_util == pytest.approx(expect)
    assert u["joint"].shape == (len(traj.t), len(net.joints))


def test_stress_plot_marks_the_reports_peaks_and_allowables(ref_run, tmp_path):
    """The stress plot's data (issue 12, item 10; issue 20, item 5): each panel marks the report's
    peak (the refined one, read from the report: value, time and member) and draws the checks'
    allowables (rod: min(yield, Euler buckling) / eta_r). The refined peaks sit at or above every
    stored sample, so a peak found again from the samples would be lower."""
    from tensegrity_mj.viz.plots import plot_stress, stress_panels

    traj, rep = ref_run
    panels = {p["label"].split(" (")[0]: p for p in stress_panels(traj, rep)}
    for key, which in (
        ("string stress", "string"),
        ("rod compression stress", "rod"),
        ("elastic bending stress at joints", "bending"),
        ("joint node stress", "joint_node"),
    ):
        p = panels[key]
        assert p["peak_Pa"] == rep.peaks[f"{which}_stress_Pa"]
        assert p["peak_time_s"] == rep.peak_times_s[which]
        assert p["peak_member"] == rep.peak_members[which]
        assert p["columns"][p["peak_column"]] == rep.peak_members[which]
        assert p["data"].max() <= p["peak_Pa"] * (1 + 1e-12)  # refined >= sampled
    # The rod peak of this case falls between samples: 0.15 % above the largest sample at the
    # default tolerance (0.8-1.7 % at the former rtol 1e-3, whose steps were sparser), so a plot of
    # the sampled maximum would fail here.
    rod = panels["rod compression stress"]
    assert rod["peak_Pa"] > 1.001 * rod["data"].max()
    assert panels["rod compression stress"]["limit_Pa"] == pytest.approx(
        rep.checks["rod_strength"].allowable / rep.checks["rod_strength"].factor
    )
    assert panels["joint node stress"]["limit_Pa"] == pytest.approx(
        rep.checks["joint_node_strength"].allowable / rep.checks["joint_node_strength"].factor
    )
    assert panels["elastic bending stress at joints"]["limit_Pa"] is None
    png = plot_stress(traj, rep, tmp_path / "s.png")
    assert png.stat().st_size > 20_000


def test_stress_plot_joint_node_panel_names_the_text_reports_joint(ref_run, tmp_path, monkeypatch):
    """The joint-node panel names the joint the text report names for the joint-node peak and its
    check, at the report's value (issue 20, item 5), and it follows the report, not the samples: a
    report naming another joint gets that joint highlighted."""
    import dataclasses
    import re

    from tensegrity_mj.viz import plots

    traj, rep = ref_run
    text = rep.text()
    line = re.search(r"joint node stress\s+([\d.]+) MPa\s+\((\w+)\)", text)
    assert line, text
    value_mpa, joint = float(line.group(1)), line.group(2)
    assert joint == rep.checks["joint_node_strength"].member
    assert f"({joint}; eta_r sigma_j < sigma_ry" in text

    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path, **kw: figures.append(fig) or path)
    plots.plot_stress(traj, rep, tmp_path / "s.png")
    ax = figures[0].axes[-1]
    assert ax.get_title(loc="left").startswith("joint node stress")
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[0] == f"{joint} (peak)"
    assert f"report's peak {value_mpa:.2f} MPa" in legend[1]

    # Another joint named by the report: the panel highlights that one, at the report's value.
    other = next(n for n in traj.network.joint_names if n != joint)
    moved = dataclasses.replace(rep, peak_members={**rep.peak_members, "joint_node": other})
    panel = plots.stress_panels(traj, moved)[-1]
    assert panel["peak_member"] == other
    assert panel["columns"][panel["peak_column"]] == other
    assert panel["peak_Pa"] == rep.peaks["joint_node_stress_Pa"]


SCAN_POINTS = 200
"""Points per accepted step of the oracle's uniform scan of the dense output."""

SCAN_RESOLUTION = 1e-5
"""How far (relative) a peak may sit above the scan's maximum: the scan under-reads a sharp peak
by up to 1.5e-6 on 100 Table I cases (prop guard case 30's rod; 3e-10 at 2 000 points per step).
The clearance's, in mm: 1e-5 (it under-reads the smallest clearance by up to 4.2e-7 mm there)."""


def _study_case(i, vehicle):
    from tensegrity_mj.spec import load_spec
    from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network

    config = StudyConfig(load_spec("table1"))
    net = study_network(config, vehicle)
    return net, case_scenario(config, config.direction(i), vehicle)


def _scan_extremes(traj) -> dict:
    """The oracle: each elastic stress series' largest value and the smallest propeller clearance
    over a uniform scan of the whole run's dense output, SCAN_POINTS per accepted step."""
    from tensegrity_mj.stress import _loads_at, prop_clearance

    t = traj.t
    u = np.linspace(0.0, 1.0, SCAN_POINTS, endpoint=False)
    tt = np.r_[(t[:-1, None] + np.diff(t)[:, None] * u).ravel(), t[-1]]
    x, tension, moment = _loads_at(traj, tt, "elastic")
    series = stress_from_loads(traj.network, tension, moment)
    keys = ("string", "rod", "bending", "joint_node", "node")
    out = {k: float(s.max()) for k, s in zip(keys, series) if s.size}
    clearance = prop_clearance(traj.network, x)
    if clearance is not None:
        out["clearance"] = float(clearance.min())
    return out


def _refinement_errors(traj) -> dict:
    """(refined - scanned) / scanned of every report peak; the clearance's as its shortfall
    below the scan's smallest, in mm."""
    rep, scan = analyze(traj), _scan_extremes(traj)
    err = {k: (rep.peaks[f"{k}_stress_Pa"] - v) / v for k, v in scan.items() if k != "clearance"}
    if "clearance" in scan:
        err["clearance_mm"] = (scan["clearance"] - rep.peaks["min_prop_clearance_m"]) * 1e3
    return err


@pytest.mark.parametrize("i, vehicle", [(13, "tensegrity"), (0, "prop_guard")])
def test_refined_peaks_are_the_dense_outputs_extremes(i, vehicle):
    """On the two Table I cases whose peaks refining only the largest sample missed most (string
    stress 7.6e-4 below the dense output's maximum in tensegrity case 13, rod stress 9e-5 in prop
    guard case 0; docs/stress.md, "True peaks"), every peak is the maximum of the whole run's
    dense output: at least a 200-points-per-step scan's, and above it by no more than the scan's
    own resolution (SCAN_RESOLUTION); the smallest propeller clearance likewise at most the
    scan's."""
    net, scen = _study_case(i, vehicle)
    err = _refinement_errors(simulate(net, scen, kernel="numba"))
    clearance = err.pop("clearance_mm", 0.0)
    assert all(-1e-9 <= e <= SCAN_RESOLUTION for e in err.values()), err
    assert -1e-9 <= clearance <= SCAN_RESOLUTION, clearance


@pytest.mark.slow
def test_refined_peaks_are_the_dense_outputs_extremes_on_100_study_cases():
    """The same on 50 Table I samples of both vehicles (100 collisions) at the default
    tolerance."""
    for i in range(50):
        for vehicle in ("tensegrity", "prop_guard"):
            net, scen = _study_case(i, vehicle)
            err = _refinement_errors(simulate(net, scen, kernel="numba"))
            clearance = err.pop("clearance_mm", 0.0)
            assert all(-1e-9 <= e <= SCAN_RESOLUTION for e in err.values()), (i, vehicle, err)
            assert -1e-9 <= clearance <= SCAN_RESOLUTION, (i, vehicle, clearance)


def test_a_symmetric_drop_names_the_same_members_on_both_kernels():
    """Props-up, the experimental vehicle's two mirror-image halves are loaded alike: mirror-image
    members are tied at the peak to round-off (1e-14 to 1e-13 relative), and the tie rule
    (``stress.TIE_RTOL``: the first of them) makes both kernels name the same one, the lower
    column, where round-off alone decided before (it named node_13 and prop_1 on one kernel)."""
    from tensegrity_mj.network import build_network
    from tensegrity_mj.scenario import drop_scenario
    from tensegrity_mj.spec import load_spec
    from tensegrity_mj.stress import TIE_RTOL
    from tensegrity_mj.study.droplimits import drop_attitudes

    spec = load_spec("experimental_vehicle")
    net = build_network(spec, "tensegrity")
    props_up = next(a for a in drop_attitudes(net, 2, 0) if a.name == "props-up")
    scen = drop_scenario(spec, height_m=3.25, attitude=props_up.matrix)
    trajs = {k: simulate(net, scen, kernel=k) for k in ("numba", "numpy")}
    reports = {k: analyze(tr) for k, tr in trajs.items()}
    assert reports["numba"].peak_members == reports["numpy"].peak_members
    hist = stress_history(trajs["numba"])
    named = reports["numba"].peak_members
    for key, series, name in (
        ("node", hist.node, lambda c: f"node_{c}"),
        ("bending", hist.bending, lambda c: net.joint_names[c]),
        ("clearance", -hist.clearance, lambda c: f"prop_{c}"),
    ):
        row = series[int(np.argmax(series.max(axis=1)))]
        tied = np.flatnonzero(row >= row.max() - TIE_RTOL * abs(row.max()))
        assert len(tied) >= 2, (key, tied)  # mirror images (the four quadcopter nodes)
        assert named[key] == name(int(tied[0])), (key, named[key], tied)
