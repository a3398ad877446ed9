"""Per-case cost of the Monte Carlo study by backend and kernel, where it goes, and its limit.

Runs the first N Table I study cases of both vehicles (factor 1, elastic stress) side by side in
one process: for each case, the analytic backend with each kernel (numba, numpy) and, with
``--backends analytic,mujoco``, MuJoCo, one after the other, so the ratios are measured on the same
machine state. Prints per-case time (solve, stress analysis, case) per vehicle, the speed-up
ratios, a profile summary (share of RHS, Jacobian, LU, step control and stress analysis, numpy by
cProfile and compiled by timing each compiled part at the run's counts), and the modelled limit
(the case's flops over a single-threaded matmul's flop rate) with the gap to it. ``--study`` also
runs the whole study on a process pool (``run_montecarlo``, the default kernel) for its wall clock.

    python scripts/bench_study.py                        # 10 samples, analytic numba vs numpy
    python scripts/bench_study.py --backends analytic,mujoco --samples 5
    python scripts/bench_study.py --study 200            # plus a 200-sample pool study
    python scripts/bench_study.py --from runs/mc2000     # per-case times of a finished study
    python scripts/bench_study.py --rod-segments 16 --samples 5 --backends analytic
    python scripts/bench_study.py --from runs/study/mc_f1_beams16   # the 2000-sample beam study

``--rod-segments N`` runs the cases with rods as beams (both vehicles, ``shell.rod_segments``).

The modelled limit is printed per part (RHS, Jacobian, LU with its Newton solves) and in two
counts: the LU and solves counted as dense (the limit's definition) and as the sparse LU on the
node graph that the compiled path runs (fewer flops, so a stricter limit). The beams line times
the compiled solve of one N = 16 drop (``tensegrity-mj drop --spec experimental_vehicle --height
7 --rod-segments 16 --properties best-estimate``) and, with ``--before KERNELS_PY`` (another
commit's ``tensegrity_mj/analytic/kernels.py``, e.g. ``git show
288d14f:tensegrity_mj/analytic/kernels.py > /tmp/kernels_before.py``), the same loop of that commit
interleaved with this one, the first Table I samples' loops side by side too, and the whole
compiled solve of every case with that file's ``solve`` and loop (this checkout's Python around
them) timed right after this checkout's, against the same modelled limit:

    python scripts/bench_study.py --before /tmp/kernels_before.py
    python scripts/bench_study.py --share               # plus the share outside the solve

The summary line gives the compiled solve per case against the modelled limit and the target
(4x), and the line after it the Python around the compiled loop (a second pass of the cases
with the loop timed inside the solve); ``--share`` adds the share of a case outside the solve on
the four command-line runs of ``scripts/bench_case_cost.py`` (this checkout only; that script
compares two commits).
Every fresh run also reports the per-case CPU time and projects the study from it: this machine
is shared, and the CPU time does not count the time another process held the core. With
``--from`` the study's own wall-clock (``summary.json``) is printed beside its per-case times.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from tensegrity_mj import stress
from tensegrity_mj.analytic import cost, kernels
from tensegrity_mj.backends import get_backend, make_options
from tensegrity_mj.cli import main as cli
from tensegrity_mj.runner.sweep import RESULTS_FILE, LocalExecutor, read_results
from tensegrity_mj.spec import load_spec
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, run_montecarlo, study_network

STUDY_SAMPLES = 2000
TARGET_S = 120.0
BEAM_TARGET_S = 1800.0
"""Issue 14: a 2000-sample study with rods as beams (N = 16) in 30 min on this 2-core machine."""
LIMIT_TARGET = 4.0
"""The compiled solve's target: within this factor of the modelled limit (LU counted dense)."""
SHARE_TARGET = 0.10
"""The target share of a case outside the compiled solve (``--share``)."""


def runs(backends):
    out = []
    for b in backends:
        out += [("analytic", k) for k in ("numba", "numpy")] if b == "analytic" else [(b, None)]
    return out


BEAM_DROP = ["drop", "--spec", "experimental_vehicle", "--height", "7", "--rod-segments", "16",
             "--properties", "best-estimate"]  # fmt: skip
"""The validation's beam case the beams line times (issue 22 runs hundreds of them)."""


def load_kernels(path: str):
    """Another commit's kernels.py as a module (``cost.kernels_from_file``, this script's name)."""
    return cost.kernels_from_file(path, "_kernels_before")


def capture_loops(run) -> list:
    """The arguments of every compiled loop ``run()`` starts, (loop arguments without the
    factorisation's structure and storage, network): the cases the A/B timing replays."""
    import copy

    loops, nets = [], []
    loop, structure = kernels.radau_loop, kernels.elimination_structure

    class Recorder:
        signatures = property(lambda self: loop.signatures)

        def __call__(self, *a):
            if a[6] != 1:  # not kernels._load_kernels' one-evaluation load
                loops.append((copy.deepcopy(a[:10]), nets[-1]))
            return loop(*a)

    def record_net(net):
        nets.append(net)
        return structure(net)

    kernels.radau_loop, kernels.elimination_structure = Recorder(), record_net
    try:
        run()
    finally:
        kernels.radau_loop, kernels.elimination_structure = loop, structure
    return loops


def fresh_params(mod, p: tuple) -> tuple:
    """A captured case's parameters with a fresh law history for ``mod``'s loop (a module
    without ``copy_params`` reads the 28 unpacked arrays)."""
    if hasattr(mod, "copy_params"):
        return mod.copy_params(p)
    return tuple(np.copy(x) if isinstance(x, np.ndarray) else x for x in p[:28])


def factor_storage(mod, st) -> tuple:
    """The factorisations' work arrays as ``mod``'s solve makes them (one shared copy of K's and
    C's blocks where ``mod`` has ``factor_storage``, else a copy each)."""
    if hasattr(mod, "factor_storage"):
        return mod.factor_storage(st)
    return mod._block_storage(st, np.float64), mod._block_storage(st, np.complex128)


def _loop_time(mod, case) -> tuple[float, int]:
    """CPU seconds of one compiled loop of ``mod`` on a captured case, and its steps."""
    args, net = case
    st = mod.elimination_structure(net)
    p = fresh_params(mod, args[0])  # law history
    fac = factor_storage(mod, st)
    c0 = time.process_time()
    out = mod.radau_loop(p, *args[1:10], st, *fac)
    return time.process_time() - c0, len(out[1]) - 1


def ab_line(name: str, case, before, repeats: int) -> str:
    """Median CPU time of the compiled loop on ``case``: this checkout's and, if given, the
    ``before`` module's, interleaved (BLAS on one thread, as the solver runs it)."""
    mods = [kernels] + ([before] if before else [])
    with threadpool_limits(limits=1, user_api="blas"):
        for m in mods:
            _loop_time(m, case)
        times = [[_loop_time(m, case) for m in mods] for _ in range(repeats)]
    med = [np.median([t[i][0] for t in times]) for i in range(len(mods))]
    steps = [times[0][i][1] for i in range(len(mods))]
    text = f"  {name}: compiled solve {med[0] * 1e3:.1f} ms CPU ({steps[0]} steps)"
    if before:
        text += (
            f", before {med[1] * 1e3:.1f} ms ({steps[1]} steps): {med[1] / med[0]:.2f}x "
            f"(median of {repeats} interleaved)"
        )
    return text


def _solve_time(mod, run, warm: bool) -> float:
    """Wall-clock seconds of ``run()`` (one ``simulate``) with the solver's compiled kernels
    swapped for ``mod`` (another commit's ``kernels.py``: its ``solve`` and loop), once more
    first when ``warm`` (its load from Numba's cache, or its compile)."""
    from tensegrity_mj.analytic import solver

    solver.kernels = mod
    try:
        if warm:
            run()
        t0 = time.perf_counter()
        run()
        return time.perf_counter() - t0
    finally:
        solver.kernels = kernels


def glue_line(config, samples: int) -> str:
    """The Python around the compiled loop: each case's ``simulate`` run once more with the loop
    timed inside it (``time.perf_counter``), the mean of the solve less its loop per case (the
    parameters, BLAS pin, event root, dense output and the trajectory's loads and contact forces).
    A pass of its own, so the solve times above carry no timer of the loop."""
    loop, inner = kernels.radau_loop, []

    class Timed:
        signatures = property(lambda self: loop.signatures)

        def __call__(self, *a):
            t0 = time.perf_counter()
            out = loop(*a)
            inner.append(time.perf_counter() - t0)
            return out

    whole = []
    opts = make_options("analytic", kernel="numba")
    kernels.radau_loop = Timed()
    try:
        for i in range(samples):
            for veh in config.vehicles:
                net = study_network(config, veh)
                scen = case_scenario(config, config.direction(i), veh)
                t0 = time.perf_counter()
                get_backend("analytic").simulate(net, scen, opts)
                whole.append(time.perf_counter() - t0)
    finally:
        kernels.radau_loop = loop
    glue = np.array(whole) - np.array(inner[-len(whole) :])
    return (
        f"  Python around the compiled loop: {glue.mean() * 1e3:.2f} ms per case (median "
        f"{np.median(glue) * 1e3:.2f} ms) = {glue.sum() / sum(whole):.0%} of the solve, "
        f"a second pass of the {len(whole)} cases"
    )


def limit_lines(flops_by_count: dict, parts: dict, measured: float, rate: float) -> list:
    """The modelled limit (a case's flops at ``rate``) against the measured compiled solve, whole
    and per part, for each way of counting the LU's flops."""
    lines = []
    for counted, flops in flops_by_count.items():
        mean = {k: np.mean([f[k] for f in flops]) for k in flops[0]}
        limit = mean["total"] / rate
        lim = {"rhs": mean["rhs"], "jacobian": mean["jacobian"],
               "lu": mean["lu"] + mean["solves"]}  # fmt: skip
        per_part = ", ".join(
            f"{k} {parts[k] * 1e3:.2f} ms / {v / rate * 1e3:.3f} ms = {parts[k] / (v / rate):.1f}x"
            for k, v in lim.items()
        )
        lines.append(
            f"modelled limit, LU counted {counted}: {mean['total'] / 1e6:.1f} Mflop per case at "
            f"{rate / 1e9:.1f} Gflop/s (single-thread 512^3 matmul) = {limit * 1e3:.2f} ms; "
            f"compiled solve {measured * 1e3:.1f} ms = {measured / limit:.1f}x the limit"
        )
        lines.append(
            f"  per part (measured / limit): {per_part}; step control "
            f"{parts['step_control'] * 1e3:.2f} ms (no flops counted)"
        )
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=10)
    p.add_argument("--backends", default="analytic")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument(
        "--study", type=int, default=0, help="also run a pool study of this many samples"
    )
    p.add_argument("--from", dest="from_dir", default=None, help="a finished study's folder")
    p.add_argument(
        "--rod-segments", type=int, default=None, metavar="N", help="rods as beams (both vehicles)"
    )
    p.add_argument(
        "--before",
        default=None,
        metavar="KERNELS_PY",
        help="another commit's kernels.py: its compiled loop timed beside this one's",
    )
    p.add_argument("--repeats", type=int, default=5, help="interleaved repeats of the A/B lines")
    p.add_argument("--no-beams", action="store_true", help="skip the N = 16 drop line")
    p.add_argument(
        "--share",
        action="store_true",
        help="also the share of a case outside the solve on the four command-line runs of "
        "scripts/bench_case_cost.py (validate and study, lumped and N = 16; about 2 min)",
    )
    args = p.parse_args(argv)
    if args.from_dir:
        folder = Path(args.from_dir)
        recs = [r for r in read_results(folder / RESULTS_FILE) if r.get("steps")]
        for veh in sorted({r["vehicle"] for r in recs}):
            rs = [r for r in recs if r["vehicle"] == veh]
            print(
                f"{veh:<11} {len(rs)} cases: solve {np.mean([r['solve_time_s'] for r in rs]):.4f} s"
                f", case {np.mean([r['wall_time_s'] for r in rs]):.4f} s mean, "
                f"{np.mean([r['steps'] for r in rs]):.0f} Radau steps"
            )
        summary = folder / "summary.json"
        if summary.exists():
            s = json.loads(summary.read_text())
            sweep = folder / "sweep.json"
            config = json.loads(sweep.read_text()) if sweep.exists() else {}
            shell = config.get("config", config).get("spec_tables", {}).get("shell", {})
            wall = s.get("wall_clock_s_this_run")
            target = BEAM_TARGET_S if shell.get("rod_segments") else TARGET_S
            print(
                f"study: {s['samples']} samples, rod_segments {shell.get('rod_segments')}, "
                f"wall-clock of its last run {wall:.0f} s = {wall / 60:.1f} min "
                f"(target {target / 60:.0f} min: {'met' if wall <= target else 'not met'})"
            )
        return 0

    spec = load_spec("table1")
    if args.rod_segments is not None:
        spec = spec.with_rod_segments(args.rod_segments)
    config = StudyConfig(spec)
    combos = runs([b.strip() for b in args.backends.split(",") if b.strip()])
    times = {(c, v): [] for c in combos for v in config.vehicles}  # (solve, analysis)
    cpu = {(c, v): [] for c in combos for v in config.vehicles}  # CPU time of solve + analysis
    prof = {c: dict.fromkeys(cost.PARTS + ("stress_analysis",), 0.0) for c in combos}
    flops, limit_cases = {"dense": [], "sparse": []}, []
    before = load_kernels(args.before) if args.before else None
    before_cases = []  # the --before commit's compiled solve per case, timed beside this one's
    compiled_parts = dict.fromkeys(cost.PARTS, 0.0)
    for i in range(args.samples):
        for veh in config.vehicles:
            net, scen = study_network(config, veh), case_scenario(config, config.direction(i), veh)
            for backend, kernel in combos:
                opts = make_options(backend, **({"kernel": kernel} if kernel else {}))
                if i == 0:  # warm-up: the kernels' and the compiled analysis' load or compile
                    stress.analyze(get_backend(backend).simulate(net, scen, opts))
                c0, t0 = time.process_time(), time.perf_counter()
                traj = get_backend(backend).simulate(net, scen, opts)
                t1 = time.perf_counter()
                stress.analyze(traj, measure=config.stress_measure)
                t2 = time.perf_counter()
                cpu[(backend, kernel), veh].append(time.process_time() - c0)
                times[(backend, kernel), veh].append((t1 - t0, t2 - t1))
                prof[(backend, kernel)]["stress_analysis"] += t2 - t1
                if kernel == "numba":
                    for k, v in cost.compiled_profile(net, scen, traj, t1 - t0).items():
                        prof[(backend, kernel)][k] += v
                        compiled_parts[k] += v / (args.samples * len(config.vehicles))
                    for counted in flops:
                        flops[counted].append(cost.case_flops(net, traj.extras, counted=counted))
                    limit_cases.append(t1 - t0)
                    if before is not None:
                        before_cases.append(
                            _solve_time(
                                before,
                                lambda: get_backend(backend).simulate(net, scen, opts),
                                i == 0,
                            )
                        )
                elif kernel == "numpy" and i < 2:  # cProfile is slow: the first samples only
                    part = cost.numpy_profile(
                        lambda: get_backend(backend).simulate(net, scen, opts)
                    )
                    scale = (t1 - t0) / max(sum(part.values()), 1e-12)
                    for k, v in part.items():
                        prof[(backend, kernel)][k] += v * scale * args.samples / 2

    print(f"per-case time, mean of {args.samples} Table I samples (factor 1, elastic), one process")
    case = {}
    for (combo, veh), ts in times.items():
        s, a = np.array(ts).T
        case[combo, veh] = (s.mean(), (s + a).mean())
        name = combo[0] + (f"/{combo[1]}" if combo[1] else "")
        print(
            f"  {name:<15} {veh:<11} solve {s.mean() * 1e3:7.1f} ms, analysis {a.mean() * 1e3:5.1f}"
            f" ms, case {(s + a).mean() * 1e3:7.1f} ms"
        )
    if ("analytic", "numpy") in combos:
        ref = ("analytic", "numpy")
        for combo in [c for c in combos if c != ref]:
            for veh in config.vehicles:
                sol = case[ref, veh][0] / case[combo, veh][0]
                whole = case[ref, veh][1] / case[combo, veh][1]
                print(
                    f"  speed-up of {'/'.join(filter(None, combo))} over analytic/numpy, {veh}: "
                    f"solve {sol:.1f}x, case {whole:.1f}x"
                )
    print("profile summary (share of solve + stress analysis):")
    for combo, parts in prof.items():
        total = sum(parts.values())
        if total > 0:
            shares = ", ".join(f"{k} {v / total:.0%}" for k, v in parts.items() if k != "other")
            print(f"  {combo[0]}/{combo[1]}: {shares}")
    if limit_cases:
        rate = cost.machine_flop_rate()
        for line in limit_lines(flops, compiled_parts, float(np.mean(limit_cases)), rate):
            print(line)
        dense_limit = np.mean([f["total"] for f in flops["dense"]]) / rate
        ratio = float(np.mean(limit_cases)) / dense_limit
        print(
            f"compiled solve {np.mean(limit_cases) * 1e3:.2f} ms per case = {ratio:.1f}x the "
            f"modelled limit (LU counted dense; target {LIMIT_TARGET:g}x: "
            f"{'met' if ratio <= LIMIT_TARGET else 'not met'}); load average "
            f"{os.getloadavg()[0]:.1f}"
        )
        print(glue_line(config, args.samples))
        if before_cases:
            b = float(np.mean(before_cases))
            print(
                f"  --before's compiled solve (its kernels.py's solve and loop, this checkout's "
                f"Python around them), each case right after this checkout's: {b * 1e3:.2f} ms "
                f"per case = {b / dense_limit:.1f}x the same limit; this checkout "
                f"{b / np.mean(limit_cases):.2f}x faster"
            )
    if before is not None and ("analytic", "numba") in combos:
        print("compiled loop, this checkout against --before (CPU, interleaved):")
        for i in range(min(args.samples, 2)):
            for veh in config.vehicles:
                net = study_network(config, veh)
                scen = case_scenario(config, config.direction(i), veh)
                opts = make_options("analytic", kernel="numba")
                loop_case = capture_loops(
                    lambda net=net, scen=scen, opts=opts: get_backend("analytic").simulate(
                        net, scen, opts
                    )
                )[0]
                print(ab_line(f"Table I sample {i}, {veh}", loop_case, before, args.repeats))
    if not args.no_beams and ("analytic", "numba") in combos:
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
            loop_case = capture_loops(lambda: cli(BEAM_DROP + ["--out", tmp]))[-1]
        print("beams line (" + " ".join(["tensegrity-mj"] + BEAM_DROP) + "):")
        print(ab_line("N = 16 drop", loop_case, before, args.repeats))
    per_sample = sum(v[1] for (c, _), v in case.items() if c == combos[0])
    per_sample_cpu = sum(np.mean(v) for (c, _), v in cpu.items() if c == combos[0])
    target = BEAM_TARGET_S if args.rod_segments else TARGET_S
    label = f", rod_segments {args.rod_segments}" if args.rod_segments else ""
    print(
        f"projected {STUDY_SAMPLES}-sample study ({'/'.join(filter(None, combos[0]))}{label}): "
        f"{per_sample * STUDY_SAMPLES / args.workers:.0f} s on {args.workers} workers from "
        f"per-case wall-clock times, {per_sample_cpu * STUDY_SAMPLES / args.workers:.0f} s from "
        f"per-case CPU times (the study on idle cores; target {target:.0f} s); load average "
        f"{os.getloadavg()[0]:.1f}"
    )
    if args.share:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import bench_case_cost

        print(
            "outside the compiled solve, share of a case (CPU: the trajectory's loads, the "
            f"stress analysis, the touchdown utilisation; target {SHARE_TARGET:.0%}); "
            f"{bench_case_cost.load()}"
        )
        bench_case_cost.print_share("now", bench_case_cost.node_model_share(None))
        print(f"  ({bench_case_cost.load()})")
    if args.study:
        with tempfile.TemporaryDirectory() as tmp, LocalExecutor(args.workers) as ex:
            t0 = time.perf_counter()
            run_montecarlo(config, args.study, tmp, executor=ex, progress=False)
            wall = time.perf_counter() - t0
        print(
            f"pool study: {args.study} samples in {wall:.1f} s on {args.workers} workers -> "
            f"{STUDY_SAMPLES} samples ~ {wall / args.study * STUDY_SAMPLES:.0f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
