"""Wall-clock of the Monte Carlo study per backend, measured on N samples and extrapolated to 2000.

Runs ``study.montecarlo.run_montecarlo`` on fresh temporary directories with a process pool over
all cores (the study command's default), for each backend, and prints the measured rate, the
per-case solve and analysis times per vehicle, and the projected time of the paper's 2000-sample
study (target: <= 10 min on this 2-core machine; the paper's released code takes about 50 s per
sample pair here, about 28 h for the study).

    python scripts/bench_study.py               # 40 samples, analytic and MuJoCo
    python scripts/bench_study.py --samples 2000 --backends analytic   # the real thing
    python scripts/bench_study.py --from runs/mc_f1     # read a finished study's per-case times

Both backends run both vehicles: the MuJoCo backend's flexible model covers the prop guard too (the
10-joint layout, ``centre_straight_joints=True``: its centre joints become a star of hinges, see
``tensegrity_mj.mjcf.generator.star_centre``; the 8-joint layout has no MuJoCo model and is refused
with a ValueError). Measured single-threaded on an idle core (table1, 5 m/s, study attitudes):
prop guard about 0.2 s per collision (2 us steps, ~8900 steps, ~42 000 steps/s), tensegrity about
0.13 s (4 us steps, ~4000 steps).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tensegrity_mj.spec import load_spec
from tensegrity_mj.study.montecarlo import StudyConfig, run_montecarlo
from tensegrity_mj.study.sweep import RESULTS_FILE, LocalExecutor, read_results

STUDY_SAMPLES = 2000
TARGET_S = 600.0
PAPER_CODE_S_PER_PAIR = 50.0


def per_case(records: list[dict]) -> dict:
    out = {}
    for veh in sorted({r["vehicle"] for r in records}):
        rs = [r for r in records if r["vehicle"] == veh and r.get("solve_time_s") is not None]
        if not rs:
            continue
        solve = np.array([r["solve_time_s"] for r in rs])
        wall = np.array([r["wall_time_s"] for r in rs])
        out[veh] = {
            "n": len(rs),
            "solve_mean_s": solve.mean(),
            "solve_median_s": float(np.median(solve)),
            "analysis_mean_s": float((wall - solve).mean()),
            "case_mean_s": wall.mean(),
            "steps_median": statistics.median(r["steps"] for r in rs),
        }
    return out


def print_cases(cases: dict, workers: int) -> None:
    total = 0.0
    for veh, c in cases.items():
        total += c["case_mean_s"]
        print(
            f"    {veh:<11} {c['n']:5d} cases: solve {c['solve_mean_s']:.3f} s mean "
            f"({c['solve_median_s']:.3f} median), "
            f"analysis {c['analysis_mean_s']:.3f} s, {c['steps_median']:.0f} steps median"
        )
    proj = total * STUDY_SAMPLES / workers
    print(
        f"    sum of per-case means {total:.3f} s/sample -> {STUDY_SAMPLES} samples on {workers} "
        "workers "
        f"~ {proj / 60:.1f} min (from per-case times, no pool overhead)"
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=40)
    p.add_argument("--backends", default="analytic,mujoco")
    p.add_argument(
        "--bending-stiffness-factor", type=float, default=1.0, help="the tensegrity's joints"
    )
    p.add_argument("--stress-measure", choices=("elastic", "total"), default="elastic")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--seed", type=int, default=123)
    p.add_argument(
        "--from", dest="from_dir", default=None, help="report per-case times of a finished study"
    )
    args = p.parse_args(argv)

    from bench_wall import host_speed_s

    print(
        f"host speed: numpy reference loop {host_speed_s():.3f} s (0.17-0.33 s seen on this "
        "machine; it varies by "
        "25-50 % from run to run, and two processes on its two vCPUs give 1.3-1.5x one)"
    )
    print(
        f"machine: {os.cpu_count()} cores; paper's released code: ~{PAPER_CODE_S_PER_PAIR:.0f} s "
        "per sample pair, "
        f"~{PAPER_CODE_S_PER_PAIR * STUDY_SAMPLES / 3600:.0f} h for {STUDY_SAMPLES} samples"
    )
    if args.from_dir:
        recs = read_results(Path(args.from_dir) / RESULTS_FILE)
        print(f"{args.from_dir}: {len({r['index'] for r in recs})} samples")
        print_cases(per_case(recs), args.workers)
        return 0

    spec = load_spec("table1")
    for backend in [b.strip() for b in args.backends.split(",") if b.strip()]:
        vehicles = ("tensegrity", "prop_guard")
        cfg = StudyConfig(
            spec,
            seed=args.seed,
            bending_stiffness_factor=args.bending_stiffness_factor,
            stress_measure=args.stress_measure,
            backend=backend,
            vehicles=vehicles,
        )
        with tempfile.TemporaryDirectory() as tmp, LocalExecutor(args.workers) as ex:
            t0 = time.perf_counter()
            res = run_montecarlo(cfg, args.samples, tmp, executor=ex, progress=False)
            wall = time.perf_counter() - t0
        rate = args.samples / wall
        proj = STUDY_SAMPLES / rate
        print(
            f"{backend} ({', '.join(vehicles)}; factor {args.bending_stiffness_factor:g}, "
            f"{args.stress_measure} "
            f"stress): {args.samples} samples in "
            f"{wall:.1f} s on {args.workers} workers = {wall / args.samples:.3f} s/sample -> "
            f"{STUDY_SAMPLES} samples "
            f"~ {proj / 60:.1f} min (target {TARGET_S / 60:.0f} min: "
            f"{'met' if proj <= TARGET_S else 'missed'}; "
            f"{PAPER_CODE_S_PER_PAIR * STUDY_SAMPLES / proj:.0f}x the paper's code)"
        )
        print_cases(per_case(res.records), args.workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
