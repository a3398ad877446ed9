"""The compiled node model (tensegrity_mj.analytic.kernels) against the numpy path it replaces.

Three levels: the compiled right-hand side and Jacobian equal NodeModel's to roundoff; the compiled
Radau loop takes SciPy Radau's steps (the same work counters and step times to roundoff until the
step-size control has amplified the roundoff); the stress peaks of whole collisions agree within
the numpy path's own roundoff floor (docs/node_model.md, "Compiled kernels": a 1-ulp change of
the impact speed moves the numpy path's peaks by up to ~1e-3, so no implementation that rounds
differently can agree to 1e-6 on every case).
"""

import argparse
import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tensegrity_mj.analytic import kernels
from tensegrity_mj.analytic.model import NodeModel
from tensegrity_mj.analytic.solver import simulate
from tensegrity_mj.backends import AnalyticOptions, make_options, options_record
from tensegrity_mj.cli import main
from tensegrity_mj.cli.options import backend_options
from tensegrity_mj.errors import SimulationError
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.scenario import drop_scenario, wall, wall_scenario
from tensegrity_mj.spec import load_spec
from tensegrity_mj.stress import analyze
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network

PEAKS = ("string_stress_Pa", "rod_stress_Pa", "bending_stress_Pa", "node_stress_Pa")

PEAK_RTOL = 2e-2
"""Agreement of the two kernels' peaks at the default tolerance (set when it was rtol 1e-3). Both
run the same Radau steps to roundoff, but the step-size control amplifies a last-bit difference
until the step sequences drift apart within the tolerance: each run's peaks are its own dense
output's maxima, and the two dense outputs differ within the tolerance. Measured without fast-math,
when peaks were still refined only around the largest sample (docs/node_model.md, "Compiled
kernels"): on 100 Table I collisions the median case agrees to 1.4e-5 and 92 within 1e-3; in 2 cases
the compiled path's rod-stress peak falls between samples the refinement does not search (0.5 % and
1.4 % below the rtol 1e-8 solution, the numpy path within 0.01 % there). That the two are the same
model is asserted at a tight tolerance, to 1e-6 (``TIGHT``)."""


def reference_case(net):
    return wall_scenario(net.spec, 5.0, parse_attitude("yaw=-90,roll=45"))


def perturbed_state(net, seed):
    rng = np.random.default_rng(seed)
    x = net.x0_body + 2e-3 * rng.standard_normal(net.x0_body.shape)
    x[:, 0] -= x[:, 0].min() + 1e-3  # the lowest nodes inside the wall
    v = rng.standard_normal(x.shape)
    return x, v


@pytest.mark.parametrize(
    "which, string_law", [("ref_net", "paper"), ("ref_net", "cable"), ("guard_net", "paper")]
)
def test_compiled_rhs_and_jacobian_equal_the_numpy_model(which, string_law, request):
    """Accelerations to roundoff (1e-13 of the largest); Jacobian blocks K/m and C/m to the forward
    differences' accuracy in the joint blocks (1e-8 of the largest entry), contact look-ahead
    included; under both string damping laws."""
    net = dataclasses.replace(request.getfixturevalue(which), string_damping_law=string_law)
    obstacles = (wall(4.7e7),)
    model = NodeModel(net, obstacles, gravity=True)
    params = kernels.kernel_params(net, obstacles, True)
    n3 = 3 * net.n_nodes
    for seed in range(3):
        x, v = perturbed_state(net, seed)
        y = np.r_[x.ravel(), v.ravel()]
        dy = np.empty_like(y)
        total = kernels.rhs(params, y, dy)
        ref = model.rhs(0.0, y)
        np.testing.assert_allclose(dy, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
        assert total == pytest.approx(ref[n3:].sum(), rel=1e-9)
        model.set_contact_lookahead(1e-5)
        jac = model.jac(0.0, y)
        kk, cc = np.empty((n3, n3)), np.empty((n3, n3))
        kernels.jacobian_blocks(params, y, 1e-5, kk, cc)
        np.testing.assert_allclose(kk, jac[n3:, :n3], rtol=0, atol=1e-8 * np.abs(jac).max())
        np.testing.assert_allclose(
            cc, jac[n3:, n3:], rtol=0, atol=1e-8 * np.abs(jac[n3:, n3:]).max()
        )
    y[0] = np.nan
    assert not np.isfinite(kernels.rhs(params, y, dy))


def test_joint_jacobian_is_forward_differences_of_the_joint_forces_to_the_bit(guard_net):
    """The Jacobian's joint blocks (the prop guard's 10 joints, members taken out) are the forward
    differences of ``joint_forces`` with every evaluation from scratch, to the last bit: the
    compiled Jacobian reuses a joint's shape terms (square root, atan2) where only a rate moves."""
    members = {0, 1, 2, 3, 4, 5, 20, 21, 25, 26, 27}  # p's per-member arrays
    full = kernels.kernel_params(guard_net, (), False)
    p = kernels._with_packed(tuple(a[:0] if k in members else a for k, a in enumerate(full[:28])))
    jb, jm, je, rest, alpha, beta, xi, c, inv_mass = p[6:15]
    n3 = 3 * guard_net.n_nodes
    for seed in range(3):
        x, v = perturbed_state(guard_net, seed)
        kk, cc = np.empty((n3, n3)), np.empty((n3, n3))
        kernels.jacobian_blocks(p, np.r_[x.ravel(), v.ravel()], 0.0, kk, cc)
        ref = np.zeros((2, n3, n3))
        steps = (1e-7 * max(np.abs(x).max(), 1e-3), 1e-7 * max(np.abs(v).max(), 1.0))
        fb0, fe0, fb, fe = (np.empty(3) for _ in range(4))
        for q, (b, m, e) in enumerate(zip(jb, jm, je)):
            pieces = [x[b] - x[m], x[e] - x[m], v[b] - v[m], v[e] - v[m]]
            args = (rest[q], alpha[q], beta[q], xi[q], c[q])
            kernels.joint_forces(*pieces, *args, fb0, fe0)
            for var in range(4):
                h = steps[var >= 2]
                for axis in range(3):
                    moved = [a.copy() for a in pieces]
                    moved[var][axis] += h
                    kernels.joint_forces(*moved, *args, fb, fe)
                    col, col_m = 3 * (b if var % 2 == 0 else e) + axis, 3 * m + axis
                    for k in range(3):
                        dfb, dfe = (fb[k] - fb0[k]) / h, (fe[k] - fe0[k]) / h
                        for val, row in ((dfb, 3 * b + k), (-(dfb + dfe), 3 * m + k),
                                         (dfe, 3 * e + k)):  # fmt: skip
                            ref[int(var >= 2), row, col] += val
                            ref[int(var >= 2), row, col_m] -= val
        ref *= np.repeat(inv_mass, 3)[None, :, None]
        assert np.array_equal(kk, ref[0]) and np.array_equal(cc, ref[1])
        assert np.abs(cc).max() > 0 and np.abs(kk).max() > 0


def test_compiled_radau_takes_scipys_steps(ref_net):
    """On the reference wall case the compiled loop's accepted steps are SciPy Radau's to 1e-9
    relative for the first 15 (of about 124) steps, with the same evaluation, Jacobian and LU
    counts after each; the run ends the same way, within a tenth of the steps (after the first
    steps the sequences drift apart within the tolerance, see PEAK_RTOL)."""
    scen = reference_case(ref_net)
    numpy_run = simulate(ref_net, scen, kernel="numpy")
    numba_run = simulate(ref_net, scen, kernel="numba")
    np.testing.assert_allclose(numba_run.t[:16], numpy_run.t[:16], rtol=1e-9, atol=0)
    np.testing.assert_allclose(numba_run.x[:16], numpy_run.x[:16], rtol=0, atol=1e-12)
    assert numba_run.status == numpy_run.status == "rebound"
    assert (
        abs(numba_run.extras["steps"] - numpy_run.extras["steps"])
        <= 0.1 * numpy_run.extras["steps"]
    )
    assert numba_run.t[-1] == pytest.approx(numpy_run.t[-1], rel=1e-3)
    assert numba_run.extras["kernel"] == "numba" and numpy_run.extras["kernel"] == "numpy"
    x, v = numba_run.dense(numba_run.t[5] + 0.5 * (numba_run.t[6] - numba_run.t[5]))
    xr, vr = numpy_run.dense(numpy_run.t[5] + 0.5 * (numpy_run.t[6] - numpy_run.t[5]))
    np.testing.assert_allclose(x, xr, rtol=0, atol=1e-12)


TIGHT = {"rtol": 1e-8, "atol_m": 1e-11}
"""A tolerance far below the roundoff amplification of the step-size control: there the two kernels
must be the same model to 1e-6 (the issue's bar), which a different model could not meet. Not
1e-7 / 1e-10: a rod's stress K (L - L0) / A is a small difference of lengths, so the solutions'
position differences reach it amplified by L / (L - L0) (about 2 000 at Table I sample 13's
4.6e-4 peak strain), and there the two kernels' rod peaks are 1.4e-6 apart, as the maxima of their
dense outputs on a uniform scan are too (the solver's, not the refinement's); at rtol 1e-8 5e-9."""


def _agreement(net, scen, **tolerance):
    a = analyze(simulate(net, scen, kernel="numpy", **tolerance)).peaks
    b = analyze(simulate(net, scen, kernel="numba", **tolerance)).peaks
    return {q: abs(a[q] - b[q]) / max(abs(a[q]), 1e-300) for q in PEAKS}


def _study_cases(n):
    config = StudyConfig(load_spec("table1"))
    for i in range(n):
        for vehicle in config.vehicles:
            yield (
                vehicle,
                i,
                study_network(config, vehicle),
                case_scenario(config, config.direction(i), vehicle),
            )


def test_kernel_peaks_agree_on_the_reference_case_and_study_cases(ref_net):
    """The reference wall case and the first three Table I samples (both vehicles): every stress
    peak of the compiled path within PEAK_RTOL of the numpy path's."""
    worst = _agreement(ref_net, reference_case(ref_net))
    assert max(worst.values()) < PEAK_RTOL, worst
    for vehicle, i, net, scen in _study_cases(3):
        diff = _agreement(net, scen)
        assert max(diff.values()) < PEAK_RTOL, (vehicle, i, diff)


def test_kernel_peaks_agree_on_a_drop(ref_net, guard_net):
    """A drop onto the ground (gravity, the ground's normal +z) of both vehicles: the same peaks
    within PEAK_RTOL and the same end of the run."""
    for net in (ref_net, guard_net):
        scen = drop_scenario(net.spec, height_m=1.0, attitude=parse_attitude("roll=30,pitch=10"))
        a = simulate(net, scen, kernel="numpy")
        b = simulate(net, scen, kernel="numba")
        assert a.status == b.status
        pa, pb = analyze(a).peaks, analyze(b).peaks
        for q in PEAKS:
            assert pb[q] == pytest.approx(pa[q], rel=PEAK_RTOL, abs=1e-3), (net.kind, q)


def test_kernels_are_the_same_model_to_1e6_at_a_tight_tolerance(ref_net):
    """At rtol 1e-8 the two paths' peaks agree within 1e-6 on the reference case and a study
    sample of each vehicle: the default tolerance's differences are the solver's, not the
    model's."""
    worst = _agreement(ref_net, reference_case(ref_net), **TIGHT)
    assert max(worst.values()) < 1e-6, worst
    for vehicle, i, net, scen in _study_cases(1):
        diff = _agreement(net, scen, **TIGHT)
        assert max(diff.values()) < 1e-6, (vehicle, i, diff)


@pytest.mark.slow
def test_kernels_are_the_same_model_to_1e6_on_50_study_samples():
    """The same bar on 50 Table I samples of both vehicles (100 collisions) at rtol 1e-8."""
    for vehicle, i, net, scen in _study_cases(50):
        diff = _agreement(net, scen, **TIGHT)
        assert max(diff.values()) < 1e-6, (vehicle, i, diff)


@pytest.mark.slow
def test_kernel_peaks_agree_on_50_study_samples():
    """50 Table I samples of both vehicles (100 collisions): PEAK_RTOL, and most cases far
    closer (median of the worst peak per case below 1e-4)."""
    worst = []
    for vehicle, i, net, scen in _study_cases(50):
        diff = _agreement(net, scen)
        assert max(diff.values()) < PEAK_RTOL, (vehicle, i, diff)
        worst.append(max(diff.values()))
    assert np.median(worst) < 1e-4


def test_compiled_path_stops_like_the_numpy_path(ref_net):
    """The work limit and non-finite states end a compiled run with the numpy path's errors."""
    scen = reference_case(ref_net)
    for kernel in ("numpy", "numba"):
        with pytest.raises(SimulationError, match="right-hand-side evaluations"):
            simulate(ref_net, scen, kernel=kernel, max_rhs_evals=200)
    broken = dataclasses.replace(ref_net, mass=ref_net.mass * np.nan)
    with pytest.raises(SimulationError, match="not finite"):
        simulate(broken, scen, kernel="numba")
    with pytest.raises(ValueError, match="allowed: numba, numpy"):
        simulate(ref_net, scen, kernel="fortran")


def test_kernel_option_and_its_record():
    """AnalyticOptions.kernel: numba by default (so a default study's recorded options stay
    empty and its configuration key unchanged), numpy recorded when chosen, others refused; the
    command line's --kernel is refused for MuJoCo."""
    assert AnalyticOptions().kernel == "numba"
    assert options_record(AnalyticOptions()) == {}
    assert options_record(make_options("analytic", kernel="numpy")) == {"kernel": "numpy"}
    with pytest.raises(ValueError, match="kernel"):
        AnalyticOptions(kernel="fortran")
    args = argparse.Namespace(backend="analytic", kernel="numpy", timestep=None)
    assert backend_options(args).kernel == "numpy"
    with pytest.raises(ValueError, match="--kernel numpy applies to the analytic backend"):
        backend_options(argparse.Namespace(backend="mujoco", kernel="numpy", timestep=None))
    with pytest.raises(ValueError, match="--timestep"):
        backend_options(argparse.Namespace(backend="analytic", kernel="numba", timestep=1e-6))


def test_compiled_dense_output_is_scipys_ode_solution(ref_net):
    """RadauSolution evaluates SciPy's OdeSolution of RadauDenseOutput pieces (same segments at
    step ends and beyond the ends) to roundoff, in one vectorized call."""
    from scipy.integrate._ivp.common import OdeSolution
    from scipy.integrate._ivp.radau import RadauDenseOutput

    rng = np.random.default_rng(0)
    ts = np.r_[0.0, np.cumsum(rng.uniform(1e-6, 1e-5, 12))]
    ys = rng.standard_normal((13, 6))
    qs = rng.standard_normal((12, 6, 3))
    ours = kernels.RadauSolution(ts, ys, qs).ending_at(ts[-1] - 1e-7)
    pieces = [RadauDenseOutput(ts[k], ts[k + 1], ys[k], qs[k]) for k in range(12)]
    theirs = OdeSolution(np.r_[ts[:-1], ts[-1] - 1e-7], pieces)
    t = np.r_[ts, rng.uniform(-1e-6, ts[-1] + 1e-6, 50)]
    np.testing.assert_allclose(ours(t), theirs(t), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(ours(ts[3]), theirs(ts[3]), rtol=1e-13, atol=1e-13)


def test_event_roots_last_step_is_scipys_dense_output_bit_for_bit():
    """The event root's evaluator of the last step (kernels._last_step) gives SciPy's
    RadauDenseOutput's numbers exactly, so brentq takes the same iterates and root."""
    from scipy.integrate._ivp.radau import RadauDenseOutput

    rng = np.random.default_rng(3)
    t_old, t = 1.25e-3, 1.25e-3 + 3.7e-6
    y_old, q = rng.standard_normal(96), rng.standard_normal((96, 3))
    theirs, ours = RadauDenseOutput(t_old, t, y_old, q), kernels._last_step(t_old, t, y_old, q)
    for tt in np.r_[t_old, t, rng.uniform(t_old, t, 40)]:
        assert ours(float(tt)).tobytes() == theirs(float(tt)).tobytes()


def _params_equal(a, b):
    flat = [(x, y) for x, y in zip(a[:28], b[:28])] + list(zip(a[28], b[28]))
    return len(a) == len(b) and all(
        np.asarray(x).shape == np.asarray(y).shape
        and np.asarray(x).tobytes() == np.asarray(y).tobytes()
        for x, y in flat
    )


def test_cached_solve_params_follow_the_network_and_obstacles(ref_net):
    """kernels.solve_params caches the parameter arrays by network and obstacles: a hit is
    kernel_params' tuple bit for bit with its own law history; another network (a changed
    stiffness), another obstacle stiffness or normal (-0.0 is not 0.0) and gravity are other
    keys, never the stale arrays."""
    obstacles = (wall(4.7e7),)
    first = kernels.solve_params(ref_net, obstacles, False)
    assert _params_equal(first, kernels.kernel_params(ref_net, obstacles, False))
    first[28][8][0, :] = 1.0  # a run writes its history; the next run starts unrun
    again = kernels.solve_params(ref_net, obstacles, False)
    assert _params_equal(again, kernels.kernel_params(ref_net, obstacles, False))
    assert again[28][8] is not first[28][8] and again[25].base is again[28][8]
    stiffer = dataclasses.replace(ref_net, stiffness=ref_net.stiffness * 1.5)
    changed = [
        (stiffer, obstacles, False),
        (ref_net, (wall(5.0e7),), False),
        (ref_net, obstacles, True),
        (ref_net, (dataclasses.replace(obstacles[0], normal=(1.0, -0.0, 0.0)),), False),
    ]
    for net, obs, gravity in changed:
        got = kernels.solve_params(net, obs, gravity)
        assert _params_equal(got, kernels.kernel_params(net, obs, gravity))
        assert not _params_equal(got, kernels.kernel_params(ref_net, obstacles, False))


def test_a_changed_design_or_obstacle_runs_on_its_own_parameters(ref_net):
    """A compiled run after another design's or obstacle's run (the cache warm) gives the run of an
    empty cache, the same bits; the changes do move the trajectory (stale parameters would not)."""
    scen = reference_case(ref_net)
    stiffer = dataclasses.replace(ref_net, stiffness=ref_net.stiffness * 1.5)
    harder = dataclasses.replace(
        scen, obstacle_stiffness_N_per_m=2 * scen.obstacle_stiffness_N_per_m
    )
    base = simulate(ref_net, scen, kernel="numba")
    warm = [simulate(stiffer, scen, kernel="numba"), simulate(ref_net, harder, kernel="numba")]
    kernels._PARAMS.clear()
    cold = [simulate(stiffer, scen, kernel="numba"), simulate(ref_net, harder, kernel="numba")]
    for w, c in zip(warm, cold):
        assert w.x.tobytes() == c.x.tobytes() and w.t.tobytes() == c.t.tobytes()
        assert w.x.shape != base.x.shape or not np.array_equal(w.x, base.x)


def test_a_study_records_its_kernel_and_refuses_to_resume_under_the_other(tmp_path, capsys):
    """The default (numba) keeps the study's configuration key; a numpy study is told apart, and
    resuming a folder with the other kernel is refused with the field that differs."""
    base = ["study", "montecarlo", "--samples", "2", "--no-progress", "--no-figures"]
    base += ["--executor", "serial", "--vehicles", "tensegrity"]
    assert main(base + ["--out", str(tmp_path / "a")]) == 0
    assert main(base + ["--out", str(tmp_path / "a"), "--kernel", "numpy"]) == 2
    assert "kernel" in capsys.readouterr().err
    assert (
        StudyConfig(load_spec("table1")).describe()
        == StudyConfig(load_spec("table1"), kernel="numba").describe()
    )
    assert "kernel" in StudyConfig(load_spec("table1"), kernel="numpy").describe()


@pytest.mark.slow
def test_a_first_compile_says_so_once_and_a_cached_run_is_quiet(tmp_path):
    """On a fresh install the first run compiles for about 20 s: it warns before, so it does not
    look hung; the next process loads the cache and says nothing."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    argv = [sys.executable, "-m", "tensegrity_mj", "wall", "--speed", "2", "--out"]
    first = subprocess.run(argv + [str(tmp_path / "a")], capture_output=True, text=True, env=env)
    again = subprocess.run(argv + [str(tmp_path / "b")], capture_output=True, text=True, env=env)
    assert first.returncode == again.returncode == 0
    assert first.stderr.count("compiling the node model's kernels") == 1
    assert "compiling" not in again.stderr


CLI_TIGHT = {"rtol": str(TIGHT["rtol"]), "atol": str(TIGHT["atol_m"])}
"""``TIGHT`` as the command line gives it: a tight --rtol needs a tight --atol too. At --rtol 1e-7
with the default 1e-6 m position tolerance the run is barely tighter than the default one (sample
0 of seed 5: 147 steps against 125 at the default, 1 148 at atol 1e-10), so the two kernels'
records differed there by up to 0.7 % (1.1 % in the parts read at the max's time)."""

AT_MAX_RTOL = 1e-4
"""Agreement of what a study record reads at the max's time (``*_at_max_Pa``, the time itself):
the time of a maximum is known only to about the square root of the value's agreement, and the
parts change fast there (the damper moment c theta_dot crosses zero at a bending maximum), so two
solutions whose peaks agree to 1e-9 give parts up to 5.3e-6 apart at rtol 1e-8 (1.1e-5 at 1e-7;
10 samples of seed 5), while every other field agrees to 1.6e-7 (8.7e-7 at 1e-7)."""

_UNCOMPARED = {"solve_time_s", "compile_time_s", "wall_time_s", "elapsed_s", "steps"}
_UNCOMPARED |= {"code_version", "versions", "config", "config_key"}


def _records_differ(a, b, where="") -> list[str]:
    """Where two JSON records differ: a float by more than 1e-6 relative (AT_MAX_RTOL for the
    fields read at the max's time), anything else at all; timings, step counts and the
    configuration (which names the kernel) are not compared."""
    if isinstance(a, dict):
        keys = (set(a) | set(b)) - _UNCOMPARED
        return [d for k in sorted(keys) for d in _records_differ(a.get(k), b.get(k), k)]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for x, y in zip(a, b) for d in _records_differ(x, y, where)]
    if isinstance(a, float) and isinstance(b, float):
        bar = AT_MAX_RTOL if ("at_max" in where or where == "max_stress_time_s") else 1e-6
        return [] if abs(a - b) <= bar * max(abs(b), 1e-300) else [f"{where}: {a!r} vs {b!r}"]
    return [] if a == b else [f"{where}: {a!r} vs {b!r}"]


def _jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_kernels_agree_through_the_cli_at_a_tight_tolerance(tmp_path):
    """Through the command line at ``CLI_TIGHT``: every record of a one-sample study (both
    vehicles) and of a one-attitude drop-limit search is the same under --kernel numba and
    --kernel numpy to 1e-6 (the fields read at the max's time to AT_MAX_RTOL)."""
    study = ["study", "montecarlo", "--samples", "1", "--seed", "5", "--no-progress"]
    study += ["--no-figures", "--executor", "serial"]
    study += ["--rtol", CLI_TIGHT["rtol"], "--atol", CLI_TIGHT["atol"]]
    # An attitude without symmetry: props-up drops two propellers (and two members of each kind)
    # equally, and which of two exactly equal members a record names is decided by round-off.
    search = ["drop", "--find-limit", "--attitude", "yaw=10,pitch=20,roll=30", "--no-progress"]
    search += ["--node-rtol", CLI_TIGHT["rtol"], "--node-atol", CLI_TIGHT["atol"]]
    records = {}
    for kernel in ("numba", "numpy"):
        out = tmp_path / kernel
        assert main(study + ["--kernel", kernel, "--out", str(out / "study")]) == 0
        assert main(search + ["--kernel", kernel, "--out", str(out / "limit")]) == 0
        records[kernel] = (
            _jsonl(out / "study" / "results.jsonl"),
            _jsonl(out / "limit" / "limits.jsonl"),
        )
        config = json.loads((out / "limit" / "limits_summary.json").read_text())["config"]
        assert config["options"]["atol_m"] == TIGHT["atol_m"]  # the tolerance reached the search
    (study_a, limit_a), (study_b, limit_b) = records["numba"], records["numpy"]
    assert len(study_a) == len(study_b) == 2 and len(limit_a) == len(limit_b) == 1
    key = lambda r: (r["index"], r["vehicle"])  # noqa: E731
    study_b = {key(r): r for r in study_b}
    for rec in study_a:
        assert rec["steps"] > 1000  # the tight tolerance reached the solver
        assert not _records_differ(rec, study_b[key(rec)]), _records_differ(rec, study_b[key(rec)])
    assert not _records_differ(limit_a[0], limit_b[0]), _records_differ(limit_a[0], limit_b[0])


def test_kernels_agree_through_a_validation_search_at_a_tight_tolerance():
    """A validation run's options reach its limit searches: one attitude of the experimental
    vehicle's drop search (lumped, the paper's damping) under both kernels at ``TIGHT`` gives the
    same result record to 1e-6, and the configuration that keys its cache names the options."""
    from tensegrity_mj.study import droplimits, validation

    spec = load_spec("experimental_vehicle")
    variant = validation.VARIANTS["lumped_paper"]
    results = {}
    for kernel in ("numba", "numpy"):
        options = AnalyticOptions(kernel=kernel, **TIGHT)
        found = validation.run_searches(
            spec,
            variant,
            "baseline",
            1,
            0,
            None,
            progress=False,
            searches=("tensegrity_drop",),
            options=options,
        )["tensegrity_drop"]
        results[kernel] = json.loads(json.dumps(found[0].to_dict(), default=float))
        net = validation.vehicle_network(variant.apply(spec), "tensegrity")
        config = droplimits.search_config(
            net,
            checks=None,
            backend="analytic",
            h_min_m=0.05,
            h_max_m=100.0,
            rtol=0.01,
            options=options,
        )
        assert config["options"]["atol_m"] == TIGHT["atol_m"]
    assert results["numba"]["simulations"] > 2
    assert not _records_differ(results["numba"], results["numpy"]), _records_differ(
        results["numba"], results["numpy"]
    )
