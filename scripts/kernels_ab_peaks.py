"""How far another commit's compiled loop moves the peaks, at the default and a tight tolerance.

Runs the first N Table I samples of both vehicles through ``analytic.simulate`` (compiled
kernel) and ``stress.analyze`` twice, once with this checkout's loop and once with the loop,
factorisation structure and storage of another commit's ``kernels.py``, and prints the largest
and the median relative move of the four peaks (string, rod, bending, node stress). A change that
only rounds differently moves them by the step-size control's amplified roundoff, which shrinks
with the tolerance; a model change would not shrink.

    git show 288d14f:tensegrity_mj/analytic/kernels.py > /tmp/kernels_288d14f.py
    python scripts/kernels_ab_peaks.py /tmp/kernels_288d14f.py --samples 5
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_study import load_kernels  # noqa: E402

from tensegrity_mj.analytic import kernels  # noqa: E402
from tensegrity_mj.analytic.solver import simulate  # noqa: E402
from tensegrity_mj.spec import load_spec  # noqa: E402
from tensegrity_mj.stress import analyze  # noqa: E402
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network  # noqa: E402

PEAKS = ("string_stress_Pa", "rod_stress_Pa", "bending_stress_Pa", "node_stress_Pa")
SWAPPED = ("radau_loop", "elimination_structure", "_block_storage")
TOLERANCES = {"default": {}, "rtol 1e-8, atol 1e-11 m": {"rtol": 1e-8, "atol_m": 1e-11}}


def peaks(net, scen, other, **tolerance) -> dict:
    """The compiled run's peaks, with ``other``'s loop if given (swapped in for the call)."""
    own = {k: getattr(kernels, k) for k in SWAPPED}
    if other is not None:
        for k in SWAPPED:
            setattr(kernels, k, getattr(other, k))
    try:
        return analyze(simulate(net, scen, kernel="numba", **tolerance)).peaks
    finally:
        for k, v in own.items():
            setattr(kernels, k, v)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("other", help="another commit's kernels.py")
    p.add_argument("--samples", type=int, default=5)
    args = p.parse_args(argv)
    other = load_kernels(args.other)
    config = StudyConfig(load_spec("table1"))
    for label, tolerance in TOLERANCES.items():
        moves = []
        for i in range(args.samples):
            for veh in config.vehicles:
                net = study_network(config, veh)
                scen = case_scenario(config, config.direction(i), veh)
                a, b = peaks(net, scen, other, **tolerance), peaks(net, scen, None, **tolerance)
                rel = [abs(a[q] - b[q]) / abs(a[q]) for q in PEAKS if a[q] != 0]
                moves.append((max(rel, default=0.0), i, veh))
        worst = max(moves)
        print(
            f"{label}: {len(moves)} cases, largest peak move {worst[0]:.2e} (sample {worst[1]}, "
            f"{worst[2]}), median case {np.median([m[0] for m in moves]):.1e}",
            flush=True,
        )
    print(f"load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
