"""Where the compiled Radau loop's time goes, timed inside the loop (a counter build).

A profiler sees the compiled loop as one function, and timing each part apart (``analytic.cost
.compiled_profile``) leaves step control as a remainder. This script writes a copy of a
``kernels.py`` with the CPU's cycle counter (``llvm.readcyclecounter``) read around every part of
a step (factorisations, Newton solves, the stages' and the new state's right-hand sides, the
Jacobians in the Newton iteration and after a step, the error estimate, the step's records, the
stage guess, the law history and events), accumulated in the loop's own counter array, and runs
it on the cases given: the first Table I samples (as ``scripts/bench_study.py``) and the N = 16
drop of the validation (as its beams line). The cycles are turned into milliseconds by the
loop's own wall-clock time (best of ``--repeats``); "Newton vector work" is the Newton
iteration's time outside the parts it calls, "rest" the loop's time outside every part.

    python scripts/profile_radau_parts.py                       # this checkout's kernels
    python scripts/profile_radau_parts.py --kernels /tmp/kernels_before.py --samples 1

The timed copy rounds as the original (the counters only add reads of the clock), so its steps
are the original's.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_study import BEAM_DROP, capture_loops, factor_storage, fresh_params  # noqa: E402

from tensegrity_mj.analytic import kernels  # noqa: E402
from tensegrity_mj.backends import get_backend, make_options  # noqa: E402
from tensegrity_mj.cli import main as cli  # noqa: E402
from tensegrity_mj.spec import load_spec  # noqa: E402
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network  # noqa: E402

TICK = """
from numba.extending import intrinsic as _intrinsic
from llvmlite import ir as _ir
from numba.core import cgutils as _cgutils


@_intrinsic
def _tick(typingctx):
    def codegen(context, builder, signature, args):
        fnty = _ir.FunctionType(_ir.IntType(64), [])
        fn = _cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return types.int64(), codegen


@njit
def _tick_now():
    return _tick()
"""
PARTS = {
    3: "LU factorisations",
    5: "Newton solves",
    4: "RHS (stages)",
    12: "RHS (new state)",
    6: "Jacobian (Newton)",
    13: "Jacobian (after a step)",
    7: "error estimate",
    8: "advance + records",
    9: "stage guess",
    11: "law history + events",
}
SINGLE = (  # a one-line statement inside _newton or radau_loop -> its counter
    (r"info2? = _(block_)?factor_(real|complex)\(", 3),
    (r"^_(block_)?solve\(kk, ", 5),
    (r"^totals = rhs_stages\(", 4),
    (r"^_jacobian\(p, y, lookahead", 6),
    (r"^_jacobian\(p, y_new, lookahead", 13),
    (r"^_advance\(y_old", 8),
    (r"^ts, ys, qs, work = _record_step", 8),
    (r"^_predict_stages\(z0", 9),
    (r"^update_history\(p, y\)$", 11),
    (r"^_events\(y, w_ev, normal, speed, g_new\)", 11),
)
MULTI = (
    (r"error_norm = _error_estimate\($", 7),
    (r"= _newton\($", 10),
    (r"^_block_solve_pair\($", 5),
)


def timed_copy(src: str) -> str:
    """kernels.py's text with the cycle counters added (counters[3:] of the loop)."""
    lines, out, i, inside = src.split("\n"), [], 0, False
    while i < len(lines):
        line = lines[i]
        ind, s = line[: len(line) - len(line.lstrip())], line.strip()
        if line.startswith(("def ", "class ")):
            inside = line.startswith(("def _newton(", "def radau_loop("))
        if s.startswith("from scipy.optimize import brentq"):
            out += [line, TICK]
        elif inside and s.startswith("counters = np.zeros(3, np.int64)"):
            out.append(ind + "counters = np.zeros(16, np.int64)")
        elif s == "work[count] = counters":
            out.append(ind + "work[count] = counters[:3]")
        elif inside and (
            m := re.match(r"if not math\.isfinite\((rhs\(p, (ystage|y_new).*\))\):$", s)
        ):
            k = 4 if m.group(2) == "ystage" else 12
            out += [ind + "_t0 = _tick()", ind + f"_ok = math.isfinite({m.group(1)})"]
            out += [ind + f"counters[{k}] += _tick() - _t0", ind + "if not _ok:"]
        elif inside and (k := next((k for p, k in SINGLE if re.search(p, s)), None)):
            out += [ind + "_t0 = _tick()", line, ind + f"counters[{k}] += _tick() - _t0"]
        elif inside and (k := next((k for p, k in MULTI if re.search(p, s)), None)):
            out += [ind + f"_t{k} = _tick()", line]
            while lines[i + 1].strip() != ")":
                i += 1
                out.append(lines[i])
            i += 1
            out += [lines[i], ind + f"counters[{k}] += _tick() - _t{k}"]
        else:
            out.append(line)
        i += 1
    return "\n".join(out)


def load_timed(path: Path, folder: str):
    target = Path(folder) / "kernels_timed.py"
    target.write_text(timed_copy(path.read_text()))
    spec = importlib.util.spec_from_file_location("tensegrity_mj.analytic._kernels_timed", target)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def profile(mod, case, repeats: int) -> tuple[float, np.ndarray, int]:
    """(best wall-clock seconds, its counters, steps) of the timed loop on a captured case."""
    args, net = case
    st = mod.elimination_structure(net)
    best = None
    for _ in range(repeats + 1):
        p = fresh_params(mod, args[0])
        fac = factor_storage(mod, st)
        k0, t0 = mod._tick_now(), time.perf_counter()
        out = mod.radau_loop(p, *args[1:10], st, *fac)
        dt, k1 = time.perf_counter() - t0, mod._tick_now()
        if best is None or dt < best[0]:
            best = (dt, out[4] * (dt / (k1 - k0)), len(out[1]) - 1)
    return best


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kernels", type=Path, default=Path(kernels.__file__), help="a kernels.py")
    p.add_argument("--samples", type=int, default=2, help="Table I samples (both vehicles)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--no-beams", action="store_true", help="skip the N = 16 drop")
    args = p.parse_args(argv)
    config = StudyConfig(load_spec("table1"))
    cases = []
    for i in range(args.samples):
        for veh in config.vehicles:
            net, scen = study_network(config, veh), case_scenario(config, config.direction(i), veh)
            opts = make_options("analytic", kernel="numba")
            run = lambda: get_backend("analytic").simulate(net, scen, opts)  # noqa: E731
            cases.append((f"Table I sample {i}, {veh}", capture_loops(run)[0]))
    if not args.no_beams:
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
            cases.append(
                ("N = 16 drop", capture_loops(lambda: cli(BEAM_DROP + ["--out", tmp]))[-1])
            )
    print(f"compiled loop of {args.kernels}, parts timed inside the loop (ms, best of "
          f"{args.repeats}):")  # fmt: skip
    with tempfile.TemporaryDirectory() as folder, threadpool_limits(limits=1, user_api="blas"):
        mod = load_timed(args.kernels, folder)
        for name, case in cases:
            dt, c, steps = profile(mod, case, args.repeats)
            ms = {k: c[k] * 1e3 for k in PARTS}
            inner = c[3] + c[4] + c[5] + c[6]
            vector = (c[10] - inner) * 1e3
            rest = dt * 1e3 - sum(ms.values()) - vector
            share = lambda v: f"{v:.2f} ({v / (dt * 1e3):.0%})"  # noqa: E731
            parts = ", ".join(f"{PARTS[k]} {share(v)}" for k, v in ms.items())
            print(f"  {name}: {dt * 1e3:.2f} ms, {steps} steps: {parts}, Newton vector work "
                  f"{share(vector)}, rest {share(rest)}")  # fmt: skip
    print(f"load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
