"""How far the node model's stress peaks are from the converged solution at each Radau tolerance,
and what each tolerance costs: the measurement behind the default tolerance (docs/stress.md,
"True peaks").

Runs ``--samples`` Table I study directions from ``--first`` on, of both vehicles (seed 0,
``--factor``, numba kernel) at each tolerance pair of ``--tolerances`` and at the reference rtol
1e-9, atol 1e-12 m, and prints per tolerance: the worst relative error of each report peak against
the reference (string, rod, bending and node stress in the elastic measure, the total-measure node
stress) and the case it is in, the median and 99th percentile of the worst-of-peaks error, the mean
solve time and Radau steps per case (best of ``--repeat`` solves), and the stress analysis
per case.

    python scripts/peak_tolerance.py [--samples 50] [--first 0] [--factor 16]
        [--tolerances 1e-3:1e-6 1e-4:1e-7]
        [--save-reference tests/data/peak_reference.npz]

``--save-reference`` writes the reference peaks (one row per case, columns ``PEAKS``) with the
cases' sample index and vehicle, for ``tests/test_peak_accuracy.py``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from tensegrity_mj import stress
from tensegrity_mj.backends import get_backend, make_options
from tensegrity_mj.spec import load_spec
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network

PEAKS = {
    "string": ("elastic", "string_stress_Pa"),
    "rod": ("elastic", "rod_stress_Pa"),
    "bending": ("elastic", "bending_stress_Pa"),
    "node": ("elastic", "node_stress_Pa"),
    "node, total": ("total", "node_stress_Pa"),
}
REFERENCE = (1e-9, 1e-12)


def case_peaks(net, scen, rtol: float, atol: float, repeat: int) -> tuple[dict, float, float, int]:
    """(peaks by name, best solve time, analysis time, Radau steps) of one case."""
    opts = make_options("analytic", kernel="numba", rtol=rtol, atol_m=atol)
    backend = get_backend("analytic")
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        traj = backend.simulate(net, scen, opts)
        best = min(best, time.process_time() - t0)
    t0 = time.process_time()
    reports = {m: stress.analyze(traj, measure=m) for m in ("elastic", "total")}
    analysis = (time.process_time() - t0) / 2
    peaks = {k: float(reports[m].peaks[key]) for k, (m, key) in PEAKS.items()}
    return peaks, best, analysis, int(traj.extras["steps"])


def save_reference(path: str, ref: dict, factor: float) -> None:
    """The reference peaks as arrays: ``sample``, ``vehicle``, ``peaks`` (cases x PEAKS)."""
    keys = sorted(ref)
    np.savez(
        path,
        sample=np.array([i for i, _ in keys]),
        vehicle=np.array([v for _, v in keys]),
        peak_names=np.array(list(PEAKS)),
        peaks=np.array([[ref[k][name] for name in PEAKS] for k in keys]),
        factor=factor,
        rtol=REFERENCE[0],
        atol_m=REFERENCE[1],
    )
    print(f"wrote {len(keys)} reference cases to {path}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=50)
    p.add_argument("--first", type=int, default=0, help="first study sample (default 0)")
    p.add_argument("--save-reference", default=None, help="write the reference peaks to this .npz")
    p.add_argument("--factor", type=float, default=16.0)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--tolerances", nargs="+", default=["1e-3:1e-6", "1e-4:1e-7", "1e-5:1e-8"])
    args = p.parse_args(argv)
    tols = [tuple(float(v) for v in s.split(":")) for s in args.tolerances]
    spec = load_spec("table1").with_bending(bending_stiffness_factor=args.factor)
    config = StudyConfig(spec)
    cases = [
        (i, veh, study_network(config, veh), case_scenario(config, config.direction(i), veh))
        for i in range(args.first, args.first + args.samples)
        for veh in config.vehicles
    ]
    get_backend("analytic").simulate(cases[0][2], cases[0][3], make_options("analytic"))
    ref = {(i, v): case_peaks(n, s, *REFERENCE, 1)[0] for i, v, n, s in cases}
    if args.save_reference:
        save_reference(args.save_reference, ref, args.factor)
    last = args.first + args.samples - 1
    print(f"{len(cases)} cases (samples {args.first}-{last}, seed 0, both vehicles, factor "
          f"{args.factor:g}), against rtol {REFERENCE[0]:g}, atol {REFERENCE[1]:g} m; load "
          f"average {os.getloadavg()[0]:.1f}")  # fmt: skip
    for rtol, atol in tols:
        errs = {k: [] for k in PEAKS}
        solve, analysis, steps = [], [], []
        for i, v, n, s in cases:
            peaks, t_solve, t_an, nsteps = case_peaks(n, s, rtol, atol, args.repeat)
            solve.append(t_solve)
            analysis.append(t_an)
            steps.append(nsteps)
            for k in PEAKS:
                r = ref[i, v][k]
                errs[k].append((abs(peaks[k] - r) / r if r else 0.0, f"{v} {i}"))
        worst_case = np.max([[e for e, _ in errs[k]] for k in PEAKS], axis=0)
        cells = ", ".join(
            f"{k} {max(errs[k])[0]:.1e} ({max(errs[k])[1]})" for k in PEAKS
        )  # fmt: skip
        print(f"  rtol {rtol:g}, atol {atol:g} m: worst {cells}; worst-of-peaks median "
              f"{np.median(worst_case):.1e}, p99 {np.percentile(worst_case, 99):.1e}; solve "
              f"{np.mean(solve) * 1e3:.1f} ms, {np.mean(steps):.0f} steps, analysis "
              f"{np.mean(analysis) * 1e3:.1f} ms per case (CPU); load average "
              f"{os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
