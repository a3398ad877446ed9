"""Per-call time of the sparse LU's parts, this checkout against another commit's kernels.py.

Times the real and the complex factorisation (``_block_factor_real``/``_complex``), the paired
Newton solve (``_block_solve_pair``) and the single real solve (``_block_solve``, the error
estimate's) on the Jacobian of each vehicle's first Table I study case at its last state and median
step, each repeated inside a compiled loop (no dispatch per call), the two commits interleaved
(median of the repeats), with the load average and a pure-Python probe beside the figures: the
machine is shared, and the ratio is what counts. It also checks that both commits' factors and
solutions are the same bits on those matrices.

    git show 321c946:tensegrity_mj/analytic/kernels.py > /tmp/kernels_lu_before.py
    python scripts/bench_block_lu.py --before /tmp/kernels_lu_before.py [--repeats 7]

Give the other commit's file a name no other benchmark loads (Numba caches its machine code next
to the file under the module name it was first loaded with).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

from tensegrity_mj.analytic import cost, kernels
from tensegrity_mj.backends import get_backend, make_options
from tensegrity_mj.spec import load_spec
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network

CALLS = 2000
PARTS = ("real factorisation", "complex factorisation", "pair solve", "real solve")


def load_kernels(path: str):
    """Another commit's kernels.py as a module (``cost.kernels_from_file``, this script's name)."""
    return cost.kernels_from_file(path, "_kernels_lu_ab")


def repeaters(mod) -> tuple:
    """Compiled loops calling each part of ``mod`` n times."""

    @njit
    def factor_real(kk, cc, shift, st, fac, n):
        for _ in range(n):
            mod._block_factor_real(kk, cc, shift, st, fac)

    @njit
    def factor_complex(kk, cc, shift, st, fac, n):
        for _ in range(n):
            mod._block_factor_complex(kk, cc, shift, st, fac)

    @njit
    def pair(kk, st, fr, fc, mr, mc, br, bc, out_r, out_c, n):
        for _ in range(n):
            mod._block_solve_pair(kk, st, fr, fc, mr, mc, br, bc, out_r, out_c)

    @njit
    def solve(kk, st, fr, mr, br, out_r, n):
        for _ in range(n):
            mod._block_solve(kk, st, fr, mr, br, out_r)

    return factor_real, factor_complex, pair, solve


def probe() -> float:
    """Seconds of a fixed pure-Python loop: the machine's speed right now."""
    t = time.perf_counter()
    sum(i * i for i in range(10**7))
    return time.perf_counter() - t


def case_inputs(veh, config):
    """(network, structure, K, C, state, real and complex shift) of the vehicle's first case."""
    net = study_network(config, veh)
    scen = case_scenario(config, config.direction(0), veh)
    traj = get_backend("analytic").simulate(net, scen, make_options("analytic", kernel="numba"))
    st = kernels.elimination_structure(net)
    p = kernels.kernel_params(net, scen.obstacles(), scen.gravity)
    y = np.r_[traj.x[-1].ravel(), traj.v[-1].ravel()]
    h = float(np.median(np.diff(traj.t)))
    return net, st, p, y, kernels._MU_REAL / h, kernels._MU_COMPLEX / h


def run_parts(mod, reps, st, p, y, mr, mc, n):
    """Factorise and solve with ``mod`` (calls each part n times); the outputs and inputs."""
    half = y.size // 2
    kk, cc = np.zeros((half, half)), np.zeros((half, half))
    fr, fc = mod.factor_storage(st)
    mod._jacobian(p, y, 1e-6, kk, cc, st, fr, fc)
    rng = np.random.default_rng(0)
    br = rng.standard_normal(2 * half)
    bc = br + 1j * rng.standard_normal(2 * half)
    out = np.empty(2 * half), np.empty(2 * half, complex), np.empty(2 * half)
    times = []
    t0 = time.perf_counter()
    reps[0](kk, cc, mr, st, fr, n)
    times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    reps[1](kk, cc, mc, st, fc, n)
    times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    reps[2](kk, st, fr, fc, mr, mc, br, bc, out[0], out[1], n)
    times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    reps[3](kk, st, fr, mr, br, out[2], n)
    times.append(time.perf_counter() - t0)
    return [t / n * 1e6 for t in times], out, (fr, fc)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", required=True, help="another commit's analytic/kernels.py")
    ap.add_argument("--repeats", type=int, default=7, help="interleaved repeats (median)")
    args = ap.parse_args()
    before = load_kernels(args.before)
    mods = {"this": (kernels, repeaters(kernels)), "before": (before, repeaters(before))}
    config = StudyConfig(load_spec("table1"))
    print(f"load average {os.getloadavg()[0]:.2f}, pure-Python probe {probe():.3f} s")
    with threadpool_limits(limits=1, user_api="blas"):
        for veh in config.vehicles:
            net, st, p, y, mr, mc = case_inputs(veh, config)
            outs = {k: run_parts(m, r, st, p, y, mr, mc, 1)[1:] for k, (m, r) in mods.items()}
            same = all(
                np.array_equal(a, b) for a, b in zip(outs["this"][0], outs["before"][0])
            ) and all(
                fa[6][0] == fb[6][0] and np.array_equal(fa[1], fb[1])
                for fa, fb in zip(outs["this"][1], outs["before"][1])
            )
            med = {k: [[] for _ in PARTS] for k in mods}
            for rep in range(args.repeats):
                for k in ("this", "before") if rep % 2 else ("before", "this"):
                    m, r = mods[k]
                    for lst, t in zip(med[k], run_parts(m, r, st, p, y, mr, mc, CALLS)[0]):
                        lst.append(t)
            print(
                f"{veh} ({net.n_nodes} nodes, {int(st[1][-1])} stored off-diagonal blocks), "
                f"median of {args.repeats} interleaved x {CALLS} calls; solutions and pivots "
                f"the same bits: {same}"
            )
            for i, name in enumerate(PARTS):
                a, b = np.median(med["before"][i]), np.median(med["this"][i])
                print(f"  {name:22s} before {a:6.2f} us  this {b:6.2f} us  {a / b:5.2f}x")
    print(f"load average {os.getloadavg()[0]:.2f}, pure-Python probe {probe():.3f} s")


if __name__ == "__main__":
    main()
