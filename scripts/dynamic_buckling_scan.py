"""How the dynamic-buckling check's value depends on its scan's point count.

The check (``checks.rod_dynamic_buckling``) follows each full rod's axial load on the stored
steps and ``checks.DYNAMIC_BUCKLING_POINTS`` uniform points of the dense output, grows the rod's
first bending mode under it (``checks._modal_growth``: the load linear between points, each
interval cut into sub-steps of at most 0.2 rad of the mode) and judges the largest outer-fibre
stress P / A + E r (pi / L)^2 |q| over the points. This script runs ``tensegrity-mj validate`` on
the built-in experiments (one best-estimate sample, ``--attitudes`` attitudes, the lumped or the
beam layout), keeps every trajectory the check scanned, and re-scans each with other point counts
against a converged scan (``--reference`` points). It prints, per point count, the largest and
the median relative error over the cases of the check's stress, of its axial part (the largest
P / A over the points) and of its bow part (the largest E r (pi / L)^2 |q|), and the scan's CPU a
case (the loads at the points and the mode's growth).

The sub-step limit is not what sets the error: with sub-steps 10x shorter, the mode's growth on
the 2001 points gives the same errors to 1e-6 (2026-12-24). The points' spacing does,
through the load peaks between points and the growth, exponential above the Euler load, under a
load read between points as a straight line.

    python scripts/dynamic_buckling_scan.py [--attitudes 24] [--rod-segments 0]
                                            [--points 0 501 1001 2001 4001 10001]
                                            [--reference 40001]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time

import numpy as np

from tensegrity_mj import checks
from tensegrity_mj.cli import main as cli


def validation_trajectories(attitudes: int, rod_segments: int) -> list:
    """The trajectories the dynamic check scans in ``validate --samples 1``: its
    ``checks.rod_loads_at`` is wrapped for the run to keep them (one per drop, in run order)."""
    kept, scan = [], checks.rod_loads_at

    def keep(traj, t):
        kept.append(traj)
        return scan(traj, t)

    args = ["validate", "--samples", "1", "--attitudes", str(attitudes), "--workers", "1"]
    args += ["--rod-segments", str(rod_segments)] if rod_segments else []
    checks.rod_loads_at = keep
    try:
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
            args += ["--no-progress", "--out", tmp, "--json", tmp + ".json", "--no-figure"]
            if cli(args):
                raise SystemExit("validate failed")
    finally:
        checks.rod_loads_at = scan
    return kept


def scan(traj, points: int) -> tuple[float, float, float, float, int]:
    """(largest stress, largest axial part, largest bow part (Pa), CPU s, points scanned) of the
    check's scan of ``traj`` on its stored steps and ``points`` uniform points: the check's own
    loads and growth (``checks.rod_loads_at``, ``checks.dynamic_buckling_of_loads``), the bow
    part the stress less P / A."""
    net, t = traj.network, np.asarray(traj.t, float)
    c0 = time.process_time()
    t_b = np.union1d(t, np.linspace(t[0], t[-1], points))
    load = checks.rod_loads_at(traj, t_b)
    stress = checks.dynamic_buckling_of_loads(net, t_b, load)["stress"]
    cpu = time.process_time() - c0
    axial = load / checks._buckling_constants(net)[1][1]
    return float(stress.max()), float(axial.max()), float((stress - axial).max()), cpu, len(t_b)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--attitudes", type=int, default=24, help="validate --attitudes (default 24)")
    p.add_argument("--rod-segments", type=int, default=0, help="0: lumped (default); N: beams")
    p.add_argument("--points", type=int, nargs="+", default=[0, 501, 1001, 2001, 4001, 10001])
    p.add_argument("--reference", type=int, default=40001, help="the converged scan's points")
    args = p.parse_args(argv)
    trajs = validation_trajectories(args.attitudes, args.rod_segments)
    ref = np.array([scan(tr, args.reference)[:3] for tr in trajs])
    layout = f"N = {args.rod_segments}" if args.rod_segments else "lumped"
    print(f"{len(trajs)} drops of validate --samples 1 --attitudes {args.attitudes} ({layout}); "
          f"reference: the stored steps and {args.reference} points; now "
          f"checks.DYNAMIC_BUCKLING_POINTS = {checks.DYNAMIC_BUCKLING_POINTS}")  # fmt: skip
    print("  uniform  scanned   relative error, largest / median:")
    print(f"  {'points':>7} {'a case':>8}   {'stress':>17} {'axial part':>17} {'bow part':>17}"
          "   CPU a case")  # fmt: skip
    for n in args.points:
        rows = [scan(tr, n) for tr in trajs]
        got = np.array([row[:3] for row in rows])
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.abs(got / ref - 1.0)
        err = np.where(ref == got, 0.0, err)  # a zero part equal in both
        size = int(np.median([row[4] for row in rows]))
        cells = " ".join(
            f"{np.nanmax(err[:, j]) * 100:7.3f} / {np.nanmedian(err[:, j]) * 100:6.3f} %"
            for j in range(3)
        )
        cpu = np.mean([row[3] for row in rows]) * 1e3
        print(f"  {n:7d} {size:8d}   {cells}   {cpu:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
