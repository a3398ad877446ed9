"""Benchmark: the compiled Radau loop of this checkout against another commit's, in one process.

Both loops run the same inputs, interleaved (a ratio, so the machine's speed cancels), with BLAS
on one thread as ``analytic.simulate`` runs them; each case also says whether the two loops' steps,
states and counters are bit-identical. Cases: the reference wall case and a Table I 3 m drop (the
dense LU), the Table I prop guard wall case, and the tensegrity with rods as beams (N = 16, block
elimination).

    git show b189e02:tensegrity_mj/analytic/kernels.py > /tmp/kernels_base.py
    python scripts/bench_radau_ab.py /tmp/kernels_base.py [--repeats 9]

Run it twice: a loop compiled in the process runs a few per cent slower than the same loop loaded
from Numba's cache, so the first run (which compiles the other commit's loop) reads low.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from tensegrity_mj.analytic import cost, kernels
from tensegrity_mj.analytic.solver import DEFAULT_ATOL_M, DEFAULT_RTOL, MAX_RHS_EVALS
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import drop_scenario, wall_scenario
from tensegrity_mj.spec import load_spec


def load_kernels(path: str):
    """Another commit's kernels.py as a module (``cost.kernels_from_file``, this script's name)."""
    return cost.kernels_from_file(path, "_kernels_other")


def loop_inputs(mod, net, scenario) -> tuple:
    """radau_loop's arguments as ``kernels.solve`` builds them (default tolerances)."""
    x0, v0 = scenario.initial_state(net)
    n3 = 3 * net.n_nodes
    st = mod.elimination_structure(net)
    return (
        mod.kernel_params(net, scenario.obstacles(), scenario.gravity),
        np.concatenate([x0.ravel(), v0.ravel()]),
        float(scenario.duration_s),
        DEFAULT_RTOL,
        np.r_[np.full(n3, DEFAULT_ATOL_M), np.full(n3, DEFAULT_ATOL_M * 1e3)],
        -1.0,
        MAX_RHS_EVALS,
        np.kron(net.mass / net.mass.sum(), scenario.normal),
        np.asarray(scenario.normal, float),
        float(scenario.rebound_speed_mps),
        st,
    )


def run(mod, args: tuple):
    st = args[-1]
    return mod.radau_loop(
        *args, mod._block_storage(st, np.float64), mod._block_storage(st, np.complex128)
    )


def cases() -> dict:
    """name -> (network, scenario) of the benchmark's collisions."""
    ref, t1 = load_spec("reference_wall"), load_spec("table1")
    beams = t1.with_rod_segments(16)
    return {
        "reference wall (dense LU)": (
            build_network(ref),
            wall_scenario(ref, 5.0, parse_attitude("yaw=-90,roll=45")),
        ),
        "table1 prop guard wall": (build_network(t1, "prop_guard"), wall_scenario(t1)),
        "table1 tensegrity drop 3 m": (build_network(t1), drop_scenario(t1, height_m=3.0)),
        "tensegrity N=16 wall (block elim.)": (build_network(beams), wall_scenario(beams)),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("other", help="the other commit's tensegrity_mj/analytic/kernels.py")
    p.add_argument("--repeats", type=int, default=9)
    opt = p.parse_args()
    for line in compare(load_kernels(opt.other), opt.repeats):
        print(line, flush=True)


def compare(other, repeats: int):
    """Each case's line: the median loop time with either commit's kernels, their ratio and
    whether the steps are the same bits."""
    with threadpool_limits(1, user_api="blas"):
        for name, (net, scenario) in cases().items():
            a_other, a_this = loop_inputs(other, net, scenario), loop_inputs(kernels, net, scenario)
            r_other, r_this = run(other, a_other), run(kernels, a_this)  # compile or load first
            same = r_other[0] == r_this[0] and all(
                np.array_equal(x, y) for x, y in zip(r_other[1:], r_this[1:])
            )
            t_other, t_this = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                run(other, a_other)
                t_other.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                run(kernels, a_this)
                t_this.append(time.perf_counter() - t0)
            m_other, m_this = statistics.median(t_other), statistics.median(t_this)
            yield (
                f"{name:36s} steps {len(r_this[1]) - 1:4d}  other {m_other * 1e3:7.2f} ms  "
                f"this {m_this * 1e3:7.2f} ms  this/other {m_this / m_other:5.3f}  "
                f"bit-identical: {same}"
            )


if __name__ == "__main__":
    main()
