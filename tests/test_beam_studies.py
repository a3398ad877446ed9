"""Rods as beams in the studies (issue 14, items 4 and 6): the node model's block elimination, the
``--rod-segments`` option and a small Monte Carlo end to end.

Run ``python -m pytest tests/test_beam_studies.py -q`` (about a minute; the compiled kernels load
from Numba's cache).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numba import njit

from tensegrity_mj.analytic import kernels
from tensegrity_mj.analytic.solver import simulate
from tensegrity_mj.cli import main as cli
from tensegrity_mj.cli.options import with_rod_segments
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.network import build_network
from tensegrity_mj.runner.sweep import read_results
from tensegrity_mj.scenario import wall_scenario
from tensegrity_mj.spec import load_spec
from tensegrity_mj.stress import analyze
from tensegrity_mj.study import beam_effects
from tensegrity_mj.study.scale import scaled_spec

ATTITUDE = "yaw=-90,roll=45"


def _state(net, spec, seed=1):
    """A perturbed state mid-collision: every member, joint and a contact contribute."""
    scen = wall_scenario(spec, 5.0, parse_attitude(ATTITUDE))
    x0, v0 = scen.initial_state(net)
    rng = np.random.default_rng(seed)
    y = np.r_[
        x0.ravel() + 1e-3 * rng.standard_normal(x0.size), v0.ravel() + rng.standard_normal(v0.size)
    ]
    return scen, y


def _reference_cases(segments):
    """(network, perturbed state, kernel parameters) of the reference wall case's two vehicles,
    lumped (``segments`` None) or with rods as beams of ``segments`` pieces."""
    spec = load_spec("reference_wall")
    spec = spec.with_rod_segments(segments) if segments else spec
    for vehicle in ("tensegrity", "prop_guard"):
        net = build_network(spec, vehicle)
        scen, y = _state(net, spec)
        yield net, y, kernels.kernel_params(net, scen.obstacles(), scen.gravity)


# ------------------------------------------------------------------------------------------------
# The node model's block elimination


def test_every_layout_gets_a_sparse_lu_on_its_node_graph():
    """The factors' pattern holds every member and joint coupling, the elimination order is a
    permutation of the nodes, and the counted work is far below the dense LU's: 4x fewer flops on
    the paper's layouts, and with rods as beams the minimum-degree order keeps the fill at about
    half the node graph's edges whatever the number of pieces (1.47-1.55x the edges, measured)."""
    spec = load_spec("reference_wall")
    for vehicle, segments in (("tensegrity", None), ("prop_guard", None), ("tensegrity", 4),
                              ("tensegrity", 16), ("prop_guard", 16)):  # fmt: skip
        net = build_network(spec.with_rod_segments(segments) if segments else spec, vehicle)
        st = kernels.elimination_structure(net)
        perm, rptr, rcol = st[0], st[1], st[2]
        assert sorted(perm.tolist()) == list(range(net.n_nodes))
        pos = np.argsort(perm)
        later = {(k, int(rcol[e])) for k in range(net.n_nodes) for e in range(rptr[k], rptr[k + 1])}
        pairs = [tuple(m) for m in net.members] + [
            (a, b) for t in np.asarray(net.joints).reshape(-1, 3) for a in t for b in t if a != b
        ]
        edges = {tuple(sorted((int(pos[a]), int(pos[b])))) for a, b in pairs}
        assert edges <= later
        assert len(later) <= 1.6 * len(edges)
        assert kernels.block_flops(st)[0] <= 0.3 * 2 / 3 * (3 * net.n_nodes) ** 3


@pytest.mark.parametrize(
    "vehicle, segments",
    [("tensegrity", None), ("prop_guard", None), ("tensegrity", 4), ("tensegrity", 16),
     ("prop_guard", 16)],
)  # fmt: skip
def test_block_elimination_solves_the_newton_system(vehicle, segments):
    """(shift I - J) x = b through the sparse factors equals a dense solve, real and complex
    shifts of a small and a large step, with no dense fallback."""
    spec = load_spec("reference_wall")
    spec = spec.with_rod_segments(segments) if segments else spec
    net = build_network(spec, vehicle)
    st = kernels.elimination_structure(net)
    assert st[0].size
    scen, y = _state(net, spec)
    params = kernels.kernel_params(net, scen.obstacles(), scen.gravity)
    half = y.size // 2
    kk, cc = np.zeros((half, half)), np.zeros((half, half))
    kernels.jacobian_pattern(params, y, 1e-4, kk, cc, st[7], st[8])
    jac = np.block([[np.zeros((half, half)), np.eye(half)], [kk, cc]])
    rng = np.random.default_rng(0)
    for h in (1e-6, 1e-4):
        for shift, factor in (
            (kernels._MU_REAL / h, kernels._block_factor_real),
            (kernels._MU_COMPLEX / h, kernels._block_factor_complex),
        ):
            dtype = np.complex128 if isinstance(shift, complex) else np.float64
            fac = kernels._block_storage(st, dtype)
            kernels._gather_blocks(kk, cc, st, fac)
            assert factor(kk, cc, shift, st, fac) == 0
            assert fac[6][1] == 0  # the sparse factors, not the dense fallback
            b = rng.standard_normal(2 * half).astype(dtype)
            out = np.empty(2 * half, dtype)
            kernels._block_solve(kk, st, fac, shift, b, out)
            ref = np.linalg.solve(shift * np.eye(2 * half) - jac, b)
            assert np.abs(out - ref).max() <= 1e-10 * np.abs(ref).max()


def test_a_zero_pivot_falls_back_to_the_dense_lu():
    """A node block of S that is singular on its own (C = shift I there, no K) stops the sparse
    LU, which pivots only inside the block; the dense LAPACK LU with partial pivoting takes that
    factorisation and the solve is still exact."""
    spec = load_spec("reference_wall")
    net = build_network(spec)
    st = kernels.elimination_structure(net)
    scen, y = _state(net, spec)
    params = kernels.kernel_params(net, scen.obstacles(), scen.gravity)
    half = y.size // 2
    kk, cc = np.zeros((half, half)), np.zeros((half, half))
    kernels.jacobian_pattern(params, y, 1e-4, kk, cc, st[7], st[8])
    shift = kernels._MU_REAL / 1e-5
    first = 3 * int(st[0][0])  # the first node eliminated
    kk[first : first + 3, first : first + 3] = 0.0
    cc[first : first + 3, first : first + 3] = shift * np.eye(3)
    fac = kernels._block_storage(st, np.float64)
    kernels._gather_blocks(kk, cc, st, fac)
    assert kernels._block_factor_real(kk, cc, shift, st, fac) == 0
    assert fac[6].tolist() == [1, 1]  # in use, once
    jac = np.block([[np.zeros((half, half)), np.eye(half)], [kk, cc]])
    b = np.random.default_rng(1).standard_normal(2 * half)
    out = np.empty(2 * half)
    kernels._block_solve(kk, st, fac, shift, b, out)
    ref = np.linalg.solve(shift * np.eye(2 * half) - jac, b)
    assert np.abs(out - ref).max() <= 1e-10 * np.abs(ref).max()
    kk[:], cc[:] = 0.0, 0.0  # a regular matrix again: the sparse LU takes it back
    kernels.jacobian_pattern(params, y, 1e-4, kk, cc, st[7], st[8])
    kernels._gather_blocks(kk, cc, st, fac)
    assert kernels._block_factor_real(kk, cc, shift, st, fac) == 0
    assert fac[6].tolist() == [0, 1]


@pytest.mark.parametrize("segments", [None, 16])
def test_fused_stage_rhs_and_paired_solves_are_the_separate_calls_bit_for_bit(segments):
    """The loop's fused kernels give the numbers of the kernels they fuse, to the bit: the three
    stages' right-hand sides in one pass (``rhs_stages``) those of three ``rhs`` calls, and the
    real and complex Newton solves of an iteration together (``_block_solve_pair``) those of two
    ``_block_solve`` calls; lumped and with N = 16 beams, on both vehicles."""
    for net, y, params in _reference_cases(segments):
        rng = np.random.default_rng(2)
        z = 1e-4 * rng.standard_normal((3, y.size))
        fused, scratch = np.empty((3, y.size)), kernels.stage_scratch(y.size)
        totals = kernels.rhs_stages(params[28], y, z, scratch, fused)
        for i in range(3):
            one = np.empty_like(y)
            assert kernels.rhs(params, y + z[i], one) == totals[i]
            assert np.array_equal(one, fused[i])
        st = kernels.elimination_structure(net)
        half = y.size // 2
        kk, cc = np.zeros((half, half)), np.zeros((half, half))
        kernels.jacobian_pattern(params, y, 1e-4, kk, cc, st[7], st[8])
        shifts = kernels._MU_REAL / 1e-5, kernels._MU_COMPLEX / 1e-5
        facs = kernels._block_storage(st, np.float64), kernels._block_storage(st, np.complex128)
        for fac in facs:
            kernels._gather_blocks(kk, cc, st, fac)
        assert kernels._block_factor_real(kk, cc, shifts[0], st, facs[0]) == 0
        assert kernels._block_factor_complex(kk, cc, shifts[1], st, facs[1]) == 0
        b_r = rng.standard_normal(2 * half)
        b_c = b_r + 1j * rng.standard_normal(2 * half)
        pair = np.empty(2 * half), np.empty(2 * half, complex)
        _solve_pair(kk, st, *facs, *shifts, b_r, b_c, *pair)
        for fac, shift, b, out in zip(facs, shifts, (b_r, b_c), pair):
            alone = np.empty_like(out)
            kernels._block_solve(kk, st, fac, shift, b, alone)
            assert np.array_equal(alone, out)


@pytest.mark.parametrize("segments", [None, 16])
def test_shared_stiffness_blocks_give_the_factors_of_separate_copies(segments):
    """``factor_storage`` gives the real and complex factorisations one copy of K's and C's
    blocks, which ``_jacobian`` then gathers once: both factors, pivots and growth flags equal
    those made from storages with a copy each (gathered twice), to the bit; lumped and with
    N = 16 beams, on both vehicles."""
    for net, y, params in _reference_cases(segments):
        st = kernels.elimination_structure(net)
        half = y.size // 2
        shifts = kernels._MU_REAL / 1e-5, kernels._MU_COMPLEX / 1e-5
        shared = kernels.factor_storage(st)
        assert shared[0][7] is shared[1][7] and shared[0][8] is shared[1][8]
        apart = kernels._block_storage(st, np.float64), kernels._block_storage(st, np.complex128)
        assert not np.shares_memory(apart[0][7], apart[1][7])
        for facs in (shared, apart):
            kk, cc = np.zeros((half, half)), np.zeros((half, half))
            kernels._jacobian(params, y, 1e-4, kk, cc, st, *facs)
            assert kernels._block_factor_real(kk, cc, shifts[0], st, facs[0]) == 0
            assert kernels._block_factor_complex(kk, cc, shifts[1], st, facs[1]) == 0
        assert np.any(shared[1][7])  # K reached the complex factorisation through the share
        for a, b in zip(shared, apart):
            for x, z in zip(a[:3] + a[6:], b[:3] + b[6:]):
                assert np.array_equal(x, z)


@njit
def _solve_pair(kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx):
    """``kernels._block_solve_pair`` (inlined where the loop calls it) as a compiled call."""
    kernels._block_solve_pair(
        kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx
    )


def test_the_packed_parameters_share_the_law_history():
    """p[25] and p[26] (the law history the numpy-facing code writes) are rows of the packed
    history the compiled loop reads and updates, and ``copy_params`` gives a run its own."""
    net = build_network(load_spec("reference_wall"))
    params = kernels.kernel_params(net)
    params[25][:] = 0.5
    assert np.all(params[28][8][0] == 0.5)
    fresh = kernels.copy_params(params)
    for a, b in zip(params[:28], fresh[:28]):
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b
    fresh[28][8][1][:] = 1.0
    assert np.all(fresh[26] == 1.0) and not np.any(params[26])


def test_pattern_jacobian_is_the_whole_jacobian_bit_for_bit():
    spec = load_spec("reference_wall").with_rod_segments(4)
    net = build_network(spec)
    st = kernels.elimination_structure(net)
    scen, y = _state(net, spec, seed=3)
    params = kernels.kernel_params(net, scen.obstacles(), scen.gravity)
    half = y.size // 2
    whole = np.zeros((half, half)), np.zeros((half, half))
    kernels.jacobian_blocks(params, y, 1e-4, *whole)
    pattern = np.zeros((half, half)), np.zeros((half, half))
    for _ in range(2):  # the second call starts from the first's values: zeroed on the pattern
        kernels.jacobian_pattern(params, y, 1e-4, *pattern, st[7], st[8])
    for a, b in zip(whole, pattern):
        assert np.array_equal(a, b)
    # nothing outside the pattern: the dense Jacobian is as sparse as the node graph says
    mask = np.zeros((half, half), bool)
    for r in range(half):
        mask[r, st[8][st[7][r] : st[7][r + 1]]] = True
    assert not np.any(whole[0][~mask]) and not np.any(whole[1][~mask])


def test_block_elimination_changes_a_beam_run_by_roundoff_only():
    """The compiled run with the sparse LU and with the dense LU: the same physics, peaks within
    the kernels' roundoff spread (docs/node_model.md: a few 1e-3 at most)."""
    spec = load_spec("reference_wall").with_rod_segments(4)
    net = build_network(spec)
    scen = wall_scenario(spec, 5.0, parse_attitude(ATTITUDE))
    block = simulate(net, scen, kernel="numba")
    saved = kernels.BLOCK_MIN_NODES
    kernels.BLOCK_MIN_NODES = 10**9
    try:
        dense = simulate(net, scen, kernel="numba")
    finally:
        kernels.BLOCK_MIN_NODES = saved
    assert block.extras.get("block_elimination") is True
    assert "block_elimination" not in dense.extras
    a, b = analyze(block).peaks, analyze(dense).peaks
    for q in ("string_force_N", "rod_force_N", "bending_stress_elastic_Pa"):
        assert a[q] == pytest.approx(b[q], rel=3e-3)
    assert abs(block.extras["steps"] - dense.extras["steps"]) <= 0.05 * dense.extras["steps"]


# ------------------------------------------------------------------------------------------------
# The option


class _Args:
    def __init__(self, rod_segments=None, prop_guard_rod_segments=None):
        self.rod_segments = rod_segments
        self.prop_guard_rod_segments = prop_guard_rod_segments


def test_rod_segments_option_sets_both_vehicles_unless_told_otherwise():
    spec = load_spec("table1")
    assert with_rod_segments(spec, _Args()) is spec
    both = with_rod_segments(spec, _Args("8")).shell
    assert (both.rod_segments, both.prop_guard_rod_segments) == (8, 8)
    split = with_rod_segments(spec, _Args("8", "paper")).shell
    assert (split.rod_segments, split.prop_guard_rod_segments) == (8, None)
    only_pg = with_rod_segments(spec.with_rod_segments(4), _Args(None, "2")).shell
    assert (only_pg.rod_segments, only_pg.prop_guard_rod_segments) == (4, 2)
    # the scale study keeps the counts at every scale
    assert scaled_spec(spec.with_rod_segments(16), 2.0).shell.rod_segments == 16


@pytest.mark.parametrize(
    "argv, option",
    [
        (["--rod-segments", "0"], "--rod-segments"),
        (["--rod-segments", "2.5"], "--rod-segments"),
        (["--rod-segments", "4", "--prop-guard-rod-segments", "257"], "--prop-guard-rod-segments"),
    ],
)
def test_bad_rod_segments_are_refused_naming_option_and_range(argv, option, tmp_path, capsys):
    for command in (["wall"], ["study", "montecarlo", "--samples", "1"]):
        rc = cli(command + argv + ["--out", str(tmp_path / "x")])
        err = capsys.readouterr().err
        assert rc == 2
        assert f"{option} = " in err and "[1, 256]" in err
    assert not (tmp_path / "x").exists()


def test_wall_report_records_the_rod_segments(tmp_path):
    out = tmp_path / "wall"
    assert (
        cli(
            ["wall", "--rod-segments", "4", "--prop-guard-rod-segments", "paper", "--out", str(out)]
        )
        == 0
    )
    report = json.loads((out / "report.json").read_text())
    text = json.dumps(report)
    assert '"rod_segments": 4' in text and '"prop_guard_rod_segments": null' in text
    # the beam tensegrity of the reference wall case: 34 nodes, bending far above the lumped rods'
    beam = analyze(
        simulate(
            build_network(load_spec("reference_wall").with_rod_segments(4)),
            wall_scenario(load_spec("reference_wall"), 5.0, parse_attitude(ATTITUDE)),
        )
    )
    lumped = analyze(
        simulate(
            build_network(load_spec("reference_wall")),
            wall_scenario(load_spec("reference_wall"), 5.0, parse_attitude(ATTITUDE)),
        )
    )
    assert beam.max_stress_Pa > 2.0 * lumped.max_stress_Pa


# ------------------------------------------------------------------------------------------------
# A Monte Carlo at N = 4, end to end


def test_montecarlo_at_four_segments_end_to_end(tmp_path, capsys):
    beams, lumped = tmp_path / "beams4", tmp_path / "lumped"
    common = [
        "study",
        "montecarlo",
        "--samples",
        "4",
        "--executor",
        "serial",
        "--no-progress",
        "--no-figures",
    ]
    assert cli(common + ["--rod-segments", "4", "--out", str(beams)]) == 0
    assert cli(common + ["--out", str(lumped)]) == 0
    config = json.loads((beams / "sweep.json").read_text())
    shell = config.get("config", config)["spec_tables"]["shell"]
    assert shell["rod_segments"] == 4 and shell["prop_guard_rod_segments"] == 4
    recs = {(r["index"], r["vehicle"]): r for r in read_results(beams / "results.jsonl")}
    ref = {(r["index"], r["vehicle"]): r for r in read_results(lumped / "results.jsonl")}
    assert set(recs) == set(ref) and len(recs) == 8
    nets = {
        v: build_network(load_spec("table1").with_rod_segments(4), v)
        for v in ("tensegrity", "prop_guard")
    }
    for key, r in recs.items():
        assert r["status"] != "error" and np.isfinite(r["max_stress_Pa"])
        net = nets[r["vehicle"]]
        assert r["member"] in net.joint_names or r["member"] in net.member_names
        # the beam rods bend between the paper's joints: more bending stress in every case
        assert r["max_stress_Pa"] > ref[key]["max_stress_Pa"]
    summary = json.loads((beams / "summary.json").read_text())
    assert summary["samples"] == 4
    # the same folder refuses a study of another count, naming what differs
    capsys.readouterr()
    assert cli(common + ["--rod-segments", "8", "--out", str(beams)]) == 2
    assert "spec_tables" in capsys.readouterr().err


def test_beam_effects_cases_resume_and_never_mix_layouts(tmp_path):
    layouts = ("paper", 4)
    first = beam_effects.run_beam_effects(
        tmp_path, layouts, drop_heights_m=(3.25, 7.0), progress=False
    )
    assert len(first) == len(beam_effects.cases(layouts, (3.25, 7.0)))
    assert {r["layout"] for r in first} == {"paper", 4}
    # a drop from 7 m loads every vehicle, layout and attitude more than one from 3.25 m
    drops = {}
    for r in first:
        if r["kind"] == "drop":
            drops.setdefault((r["vehicle"], r["layout"], r["attitude"]), {})[r["height_m"]] = r
    for pair in drops.values():
        assert pair[7.0]["max_utilisation"] > pair[3.25]["max_utilisation"]
        assert pair[7.0]["impact_speed_mps"] == pytest.approx(np.sqrt(2 * 9.81 * 7.0))
    # a second run reuses every case (the same configuration key for all of them)
    again = beam_effects.run_beam_effects(
        tmp_path, layouts, drop_heights_m=(3.25, 7.0), progress=False
    )
    assert [r["max_stress_Pa"] for r in again] == [r["max_stress_Pa"] for r in first]
    keys = {r["config_key"] for r in again}
    assert len(keys) == 1
    summary = beam_effects.summarize(first)
    assert set(summary) == {"paper", "4"}
    for row in summary.values():
        assert row["wall"]["prop_guard_over_tensegrity"] > 0
    with pytest.raises(Exception, match="layout"):
        beam_effects.check_layout(0)
