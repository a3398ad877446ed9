"""How much the rebound stop decides the Table I study's peaks.

The study runs each collision until the centre of mass leaves the wall at 0.1 m/s
(``collision.rebound_speed_mps``, the paper's rule) or no node touches it any more (separation).
The structure is not at rest then: the shell is still springing back and the quadcopter's masses
still swing. This script runs the study's first ``--samples`` directions (seed 0, the node
model's compiled kernel) three times for each vehicle: to the rebound; with the rebound stop off
(``rebound_speed_mps`` = 1000 m/s, so the run ends at separation); and over the whole 0.05 s
(``AnalyticOptions.terminate = False``, the free vibration after separation included). It
prints, per vehicle and rule, the mean of the max stress, the share of directions whose peak
rises by more than 0.1 % and 1 % over the study's rule, the largest rise, the median end time,
and the study's two fractions (tensegrity below half the prop guard, prop guard better).

    python scripts/rebound_stop.py [--samples 500] [--bending-stiffness-factor 16]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np
from tqdm import tqdm

from tensegrity_mj.backends import get_backend, make_options
from tensegrity_mj.spec import load_spec
from tensegrity_mj.stress import analyze
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network

NO_REBOUND_MPS = 1e3
"""A rebound speed no collision reaches: the run ends at separation or at the scenario's end."""

RULES = ("to the rebound", "to separation", "whole 0.05 s")
"""The three stopping rules, the study's first."""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=500, help="directions (default 500)")
    p.add_argument(
        "--bending-stiffness-factor",
        type=float,
        default=16.0,
        help="the tensegrity's factor (default 16, the released code's; the prop guard keeps 1)",
    )
    args = p.parse_args(argv)
    if args.samples < 1:
        raise SystemExit(f"--samples must be at least 1 (got {args.samples})")
    spec = load_spec("table1").with_bending(bending_stiffness_factor=args.bending_stiffness_factor)
    config = StudyConfig(spec)
    backend = get_backend("analytic")
    stop, no_stop = (make_options("analytic", kernel="numba", terminate=t) for t in (True, False))
    nets = {v: study_network(config, v) for v in config.vehicles}
    # per vehicle, sample and rule: (max stress, end time)
    out = {v: np.empty((args.samples, len(RULES), 2)) for v in config.vehicles}
    for i in tqdm(range(args.samples), desc="directions"):
        for v in config.vehicles:
            scenario = case_scenario(config, config.direction(i), v)
            runs = (
                (scenario, stop),
                (dataclasses.replace(scenario, rebound_speed_mps=NO_REBOUND_MPS), stop),
                (scenario, no_stop),
            )
            for j, (run, options) in enumerate(runs):
                traj = backend.simulate(nets[v], run, options)
                report = analyze(traj, measure=config.stress_measure)
                out[v][i, j] = report.max_stress_Pa, traj.t[-1]
    factor = args.bending_stiffness_factor
    print(f"{args.samples} directions of the Table I study (seed {config.seed}), tensegrity "
          f"bending factor {factor:g}, {config.stress_measure} stress")  # fmt: skip
    for v, a in out.items():
        base = a[:, 0, 0]
        for j, rule in enumerate(RULES):
            rise = a[:, j, 0] / base - 1.0
            line = f"  {v:<11} {rule:<15} mean max stress {a[:, j, 0].mean() / 1e6:7.2f} MPa"
            if j:
                line += (f" ({(a[:, j, 0].mean() / base.mean() - 1) * 100:+.2f} %); peak up by "
                         f"> 0.1 % in {np.mean(rise > 1e-3) * 100:.1f} % of directions, by > 1 % "
                         f"in {np.mean(rise > 1e-2) * 100:.1f} %, at most {rise.max() * 100:.1f} %"
                         f" (sample {int(rise.argmax())})")  # fmt: skip
            print(f"{line}; median end {np.median(a[:, j, 1]) * 1e3:.1f} ms")
    if {"tensegrity", "prop_guard"} <= set(out):
        for j, rule in enumerate(RULES):
            ratio = out["tensegrity"][:, j, 0] / out["prop_guard"][:, j, 0]
            print(f"  {rule:<15} tensegrity below half the prop guard in "
                  f"{np.mean(ratio < 0.5) * 100:.1f} % of directions, prop guard better in "
                  f"{np.mean(ratio > 1.0) * 100:.1f} %")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
