"""What one case costs, before and after: MuJoCo CPU per case, a single ``wall`` command's
start-up and wall-clock, and (through the other benchmarks) the node model's per-case parts.

Prints, in one run:

- **MuJoCo CPU per case** (user + sys of this process, ``time.process_time``): the reference wall
  case, the Table I prop guard's wall case and the experimental vehicle's 3.25 m drop, each
  simulated and analysed ``--rounds`` x ``--repeat`` times by a warm server process per checkout,
  a before run and an after run back to back; the minimum and the median, for this checkout
  ("after") and for ``--before REV`` ("before", the commit's files unpacked with ``git archive``
  into a temporary folder and put first on PYTHONPATH), with the ratios (of the minima, of the
  medians, and the median of the pairs' ratios) and whether the two give the same peaks (they
  must: the changes are pure speed-ups);
- **start-up**: a fresh ``python -m tensegrity_mj wall`` (the default node-model case, its report,
  trajectory and plot) timed ``--repeat`` times, wall-clock and CPU, after a warm-up run (the
  numba cache is then warm), for both checkouts; and ``python -X importtime`` of the command line's
  import, its largest packages;
- **the node model's share outside the solve**: CPU a case of the compiled solve and of the rest
  (the trajectory's member loads, ``stress.analyze``, a limit search's touchdown utilisation) on
  the lumped and the N = 16 layouts, best estimates (``validate``) and allowables (the Table I
  ``study montecarlo``), for this checkout and ``--share-before REV`` (default 288d14f); the
  target is at most 10 % of a case; with ``--share-floor`` the same runs again with the
  compiled kernels timed apart: how much of the rest is compiled arithmetic and how much Python,
  and the share the rest would have with its Python at zero (the floor of any fusion of the
  analysis into compiled code, with today's kernels);
- with ``--node-model``: ``scripts/bench_study.py`` (per-case time of each kernel and part, the
  ratio to the modelled limit) and ``scripts/bench_limit_search.py`` (simulations per attitude).

Every subprocess runs in the temporary folder, the old commit's ``models/`` as its package data:
run from the repository's root, ``python -c`` would import this checkout as "before" too.

The host's load average is printed beside every block: on a shared machine the wall-clock
figures measure the share of the cores this run got, the CPU figures much less so, and the
minimum is the least disturbed.

    python scripts/bench_case_cost.py [--before af6f50b] [--share-before 288d14f] [--repeat 7]
                                      [--rounds 3] [--skip mujoco startup share] [--node-model]
                                      [--share-floor]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEFORE = "af6f50b"
"""The commit before the case-cost work (main on 2026-12-24 morning)."""
SHARE_BEFORE = "288d14f"
"""The commit before the node model's analysis was compiled (main on 2026-12-24, 12:55)."""

MUJOCO_CASES = r"""
import json, sys, time
import numpy as np
from tensegrity_mj.backends import get_backend
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import drop_scenario, wall_scenario
from tensegrity_mj.spec import load_spec
from tensegrity_mj.stress import analyze

ref, tab, exp = (load_spec(n) for n in ("reference_wall", "table1", "experimental_vehicle"))
a_ref, a_pg, a_drop = (parse_attitude(a) for a in ("yaw=-90,roll=45", "yaw=45", "roll=0"))
cases = {
    "reference wall, tensegrity": (build_network(ref, "tensegrity"),
                                   wall_scenario(ref, speed_mps=5.0, attitude=a_ref)),
    "table1 wall, prop guard": (build_network(tab, "prop_guard"),
                                wall_scenario(tab, speed_mps=5.0, attitude=a_pg)),
    "3.25 m drop, experimental": (build_network(exp, "tensegrity"),
                                  drop_scenario(exp, height_m=3.25, attitude=a_drop)),
}
be = get_backend("mujoco")
for name, (net, sc) in cases.items():
    analyze(be.simulate(net, sc))  # model build and caches
print(json.dumps(list(cases)), flush=True)
for line in sys.stdin:  # one case a line, one timed run each (the parent pairs the two sides)
    net, sc = cases[line.strip()]
    c0 = time.process_time()
    rep = analyze(be.simulate(net, sc))
    cpu = time.process_time() - c0
    peaks = {k: None if v is None else float(v) for k, v in rep.peaks.items()}
    print(json.dumps({"cpu": cpu, "peaks": peaks}), flush=True)
"""
"""A server of the three MuJoCo cases: it builds and warms them, prints their names, then runs
and times the case each line of its input names."""


NODE_MODEL_SHARE = r"""
import json, sys, tempfile, time
from tensegrity_mj.analytic import kernels, solver
from tensegrity_mj import stress
from tensegrity_mj.cli import main as cli
from tensegrity_mj.study import droplimits

spent = {"solve": 0.0, "simulate": 0.0, "analyze": 0.0, "preload": 0.0, "cases": 0}


def timed(fn, key, count=False):
    def wrapper(*a, **kw):
        c0 = time.process_time()
        try:
            return fn(*a, **kw)
        finally:
            spent[key] += time.process_time() - c0
            spent["cases"] += count
    return wrapper


def rebind(old, new):
    # every binding of a function in every loaded module (``from x import f`` copies too)
    for mod in list(sys.modules.values()):
        for name, val in list(getattr(mod, "__dict__", {}).items()):
            if val is old:
                setattr(mod, name, new)


def patch(module_fn, key, count=False):
    rebind(module_fn, timed(module_fn, key, count))


import tensegrity_mj.study.validation, tensegrity_mj.study.montecarlo  # noqa: E401 (bindings)
state = {"case": 0, "solve": 0}


def scoped(key):  # inside a case (simulate, analyze, touchdown) / inside the solve
    def wrap(fn):
        def inner(*a, **kw):
            state[key] += 1
            try:
                return fn(*a, **kw)
            finally:
                state[key] -= 1
        return inner
    return wrap


def compiled(fn):  # a compiled kernel called from Python in a case, outside the solve
    def inner(*a, **kw):
        if not state["case"] or state["solve"]:
            return fn(*a, **kw)
        c0 = time.process_time()
        try:
            return fn(*a, **kw)
        finally:
            spent["compiled"] += time.process_time() - c0
    return inner


def patch_compiled():
    # every compiled kernel of the package, in every module that binds it, once all are loaded
    from numba.core.registry import CPUDispatcher
    seen = {}
    for mod in list(sys.modules.values()):
        if not getattr(mod, "__name__", "").startswith("tensegrity_mj"):
            continue
        for name, val in list(vars(mod).items()):
            if isinstance(val, CPUDispatcher):
                setattr(mod, name, seen.setdefault(id(val), compiled(val)))


patch(kernels.solve, "solve")
patch(solver.simulate, "simulate", count=True)
patch(stress.analyze, "analyze")
patch(droplimits.preload_utilisation, "preload")
args = json.loads(sys.argv[1])
with tempfile.TemporaryDirectory() as tmp:
    cli([a.replace("OUT", tmp) for a in args[0]])  # warm-up: compile or load the kernels
    if args[2]:
        spent["compiled"] = 0.0
        patch_compiled()
        for fn, key in ((kernels.solve, "solve"), (solver.simulate, "case"),
                        (stress.analyze, "case"), (droplimits.preload_utilisation, "case")):
            rebind(fn, scoped(key)(fn))
    for k in spent:
        spent[k] = 0 * spent[k]
    assert cli([a.replace("OUT", tmp + "/run") for a in args[1]]) == 0
print(json.dumps(spent))
"""
"""Per-case CPU of the node model's cases through the command line: the compiled solve
(``kernels.solve``) against the whole case: the simulation (``solver.simulate``: the solve and the
trajectory's member loads), the stress analysis (``stress.analyze``) and the limit search's
touchdown utilisation (``droplimits.preload_utilisation``)."""

SHARE_RUNS = {
    "lumped, best-estimate (validate)": ["validate", "--samples", "1", "--attitudes", "24"],
    "N = 16, best-estimate (validate)": [
        "validate", "--rod-segments", "16", "--samples", "1", "--attitudes", "6",
    ],
    "lumped, allowable (Table I study)": ["study", "montecarlo", "--samples", "40"],
    "N = 16, allowable (Table I study)": [
        "study", "montecarlo", "--samples", "10", "--rod-segments", "16",
    ],
}  # fmt: skip


def share_args(cmd: list[str], out: str) -> list[str]:
    tail = ["--workers", "1", "--no-progress", "--out", out]
    if cmd[0] == "validate":
        return cmd + tail + ["--json", out + ".json", "--no-figure"]
    return cmd + tail + ["--no-figures"]


def node_model_share(src: Path | None, floor: bool = False) -> dict:
    """{run: {"solve", "case", "preload" (CPU s), "cases"}} of :data:`SHARE_RUNS` on one checkout,
    each timed on its second run in the process: the first loads every compiled kernel the run
    reaches. (A warm-up of one case missed some, and an unpacked checkout's Numba cache starts
    empty, so the "before" validation line carried their loading: 34 % of the case instead of the
    25 % a warm process measures, 2026-12-24.)

    With ``floor``, also "compiled": the CPU inside the package's compiled kernels that Python
    calls in a case outside the solve (each wrapped after the warm-up run), what the rest would
    cost with its Python at zero; the wrappers add about 1 us a call to the rest."""
    out = {}
    for name, cmd in SHARE_RUNS.items():
        arg = json.dumps([share_args(cmd, "OUT/warm"), share_args(cmd, "OUT"), floor])
        res = subprocess.run(
            [sys.executable, "-c", NODE_MODEL_SHARE, arg],
            env=env_for(src),
            cwd=tempfile.gettempdir(),
            capture_output=True,
            text=True,
        )
        if res.returncode:
            raise SystemExit(f"{name} failed ({src or 'this checkout'}):\n{res.stderr[-2000:]}")
        out[name] = json.loads(res.stdout.splitlines()[-1])
    return out


def print_share(label: str, res: dict) -> None:
    for name, r in res.items():
        n = max(r["cases"], 1)
        total = r["simulate"] + r["analyze"] + r["preload"]
        rest = total - r["solve"]
        loads, analysis = (r["simulate"] - r["solve"]) / n * 1e3, r["analyze"] / n * 1e3
        print(f"  {label:<7} {name:<34} {n:4d} cases, a case: solve {r['solve'] / n * 1e3:6.1f} ms"
              f", the rest {rest / n * 1e3:6.1f} ms (loads {loads:.1f}, analysis {analysis:.1f}, "
              f"touchdown {r['preload'] / n * 1e3:.1f}) = {rest / total * 100:4.1f} % of the "
              "case")  # fmt: skip
        if "compiled" in r:
            c = r["compiled"]
            print(f"  {'':<7} {'':<34} of the rest in compiled kernels {c / n * 1e3:6.2f} ms, "
                  f"Python {(rest - c) / n * 1e3:.2f} ms: with the Python at zero the rest would "
                  f"be {c / (r['solve'] + c) * 100:4.1f} % of the case")  # fmt: skip


def load() -> str:
    return "load average " + " / ".join(f"{x:.1f}" for x in os.getloadavg())


def unpack(rev: str, into: Path) -> Path:
    """The files of commit ``rev`` in ``into`` (``git archive``; no worktree, no repository
    change), its ``models/`` as the package's data."""
    into.mkdir(parents=True, exist_ok=True)
    tar = into / "src.tar"
    with tar.open("wb") as fh:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=fh, check=True)
    with tarfile.open(tar) as tf:
        tf.extractall(into / "src", filter="data")
    # the package data tensegrity_mj.models is the top-level models/ (pyproject.toml maps it);
    # without it here the editable install's finder would serve this checkout's models instead
    (into / "src" / "tensegrity_mj" / "models").symlink_to(into / "src" / "models")
    return into / "src"


def env_for(src: Path | None) -> dict:
    """The environment of a subprocess on checkout ``src`` (None: the installed one). The
    subprocesses run in the temporary folder, not here: ``python -c`` and ``-m`` put the working
    directory first on sys.path, ahead of PYTHONPATH, so run from the repository's root they
    would import this checkout as "before" too (as they did up to 2026-12-24 12:55: the MuJoCo
    before/after ratios of docs/mujoco_backend.md compared this checkout with itself)."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")])
    return env


def interleaved(before: Path, repeat: int, rounds: int) -> dict:
    """{"before", "after": {case: {"cpu": [...], "pairs": [...], "peaks"}}}: one case server
    (:data:`MUJOCO_CASES`) per checkout, both warm, timing ``rounds`` x ``repeat`` runs of each
    case in pairs, before and after back to back (which goes first alternating): on a shared
    machine whose speed drifts within minutes (another engineer's job starting), a pair sees the
    same machine, where one block after the other would put the drift into the ratio."""
    servers = {
        label: subprocess.Popen(
            [sys.executable, "-c", MUJOCO_CASES],
            env=env_for(src),
            cwd=tempfile.gettempdir(),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for label, src in (("before", before), ("after", None))
    }
    try:
        names = [json.loads(_line(proc, label)) for label, proc in servers.items()][1]
        res = {label: {n: {"cpu": [], "peaks": None} for n in names} for label in servers}
        for k in range(rounds * repeat):
            for name in names:
                order = ("before", "after") if k % 2 == 0 else ("after", "before")
                for label in order:
                    servers[label].stdin.write(name + "\n")
                    servers[label].stdin.flush()
                    got = json.loads(_line(servers[label], label))
                    r = res[label][name]
                    if r["peaks"] is not None and got["peaks"] != r["peaks"]:
                        raise SystemExit(f"{label}: {name}'s peaks differ between two runs")
                    r["cpu"].append(got["cpu"])
                    r["peaks"] = got["peaks"]
    finally:
        for proc in servers.values():
            proc.stdin.close()
            proc.wait()
    return res


def _line(proc: subprocess.Popen, label: str) -> str:
    line = proc.stdout.readline()
    if not line:
        raise SystemExit(f"the MuJoCo cases failed ({label}): see the traceback above")
    return line


def startup(src: Path | None, repeat: int, out: Path) -> tuple[list[float], list[float]]:
    """(wall-clock, CPU) of ``repeat`` fresh ``wall`` commands after one warm-up."""
    cmd = [sys.executable, "-m", "tensegrity_mj", "wall", "--out", str(out)]
    walls, cpus = [], []
    for k in range(repeat + 1):
        r0 = os.times()
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env_for(src), capture_output=True, check=True, cwd=out.parent)
        wall = time.perf_counter() - t0
        r1 = os.times()
        if k:  # the first run warms the numba cache and the OS file cache
            walls.append(wall)
            user = r1.children_user - r0.children_user
            cpus.append(user + r1.children_system - r0.children_system)
    return walls, cpus


STARTUP_PARTS = r"""
import json, sys, time
t0 = time.perf_counter()
import tensegrity_mj.cli as cli
t_import = time.perf_counter() - t0
from tensegrity_mj import collision
from tensegrity_mj.analytic import kernels
from tensegrity_mj.viz import plots
spent = {}

def timed(mod, name, key):
    fn = getattr(mod, name)
    def wrapper(*a, **kw):
        t = time.perf_counter()
        try:
            return fn(*a, **kw)
        finally:
            spent[key] = spent.get(key, 0.0) + time.perf_counter() - t
    setattr(mod, name, wrapper)

timed(collision, "run_collision", "simulate and analyse")
timed(kernels, "_load_kernels", "kernel load")
timed(collision, "write_outputs", "outputs")
timed(plots, "pyplot", "matplotlib import")
timed(collision, "plot_stress", "plot")
cli.main(["wall", "--out", sys.argv[1]])
spent["imports"] = t_import
spent["in-process"] = time.perf_counter() - t0
print(json.dumps(spent))
"""
"""Where a ``wall`` command's wall-clock goes, in the process (the interpreter's own start-up is
the rest of the measured wall-clock): the command line's imports, loading the compiled kernels,
the simulation and analysis (which includes the kernel load), the outputs (which include the plot,
which includes matplotlib's import)."""


def startup_parts(src: Path | None, repeat: int, out: Path) -> dict[str, list[float]]:
    """Per part of :data:`STARTUP_PARTS`, its seconds in each of ``repeat`` fresh processes."""
    parts: dict[str, list[float]] = {}
    for _ in range(repeat):
        res = subprocess.run(
            [sys.executable, "-c", STARTUP_PARTS, str(out)],
            env=env_for(src),
            cwd=out.parent,
            capture_output=True,
            text=True,
            check=True,
        )
        for k, v in json.loads(res.stdout.splitlines()[-1]).items():
            parts.setdefault(k, []).append(v)
    return parts


def import_profile(src: Path | None, top: int = 8) -> tuple[float, list[tuple[float, str]]]:
    """Total import time of ``tensegrity_mj.cli`` (s) and its ``top`` largest top-level
    packages by self time, from ``python -X importtime``."""
    res = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import tensegrity_mj.cli"],
        env=env_for(src),
        cwd=tempfile.gettempdir(),
        capture_output=True,
        text=True,
        check=True,
    )
    by_package: dict[str, float] = {}
    total = 0.0
    for line in res.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        self_us, _cumulative, name = line.split(":", 1)[1].split("|")
        parts = name.strip().split(".")
        key = ".".join(parts[:2]) if parts[0] == "tensegrity_mj" else parts[0]
        by_package[key] = by_package.get(key, 0.0) + int(self_us) / 1e6
        total += int(self_us) / 1e6
    ranked = sorted(((v, k) for k, v in by_package.items()), reverse=True)[:top]
    return total, ranked


PEAK_RTOL = 1e-12
"""How far (relative) a MuJoCo peak may move between the two checkouts: the post-processing is
compiled, with its own order of operations on the same node states, so a peak moves by round-off
(a few 1e-16 a value, up to a few 1e-14 where a clearance is a small difference of two lengths);
1e-12 is far above that and far below anything physical (the solver's own error is 1e-3)."""


def peak_change(before: dict, after: dict) -> float:
    """The largest relative change of a report peak (inf where one is missing or None)."""
    worst = 0.0
    for k in set(before) | set(after):
        a, b = before.get(k), after.get(k)
        if a == b:
            continue
        if a is None or b is None:
            return math.inf
        worst = max(worst, abs(a - b) / max(abs(a), abs(b)))
    return worst


def stats(xs: list[float]) -> str:
    return f"min {min(xs) * 1e3:7.1f} ms, median {statistics.median(xs) * 1e3:7.1f} ms"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", default=BEFORE, help=f"the commit compared with (default {BEFORE})")
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="MuJoCo cases: --rounds x --repeat runs a case, before and after back to back",
    )
    p.add_argument("--node-model", action="store_true", help="also run bench_study, limit search")
    p.add_argument(
        "--share-before",
        default=SHARE_BEFORE,
        help=f"the commit the node model's share is compared with (default {SHARE_BEFORE})",
    )
    p.add_argument(
        "--share-floor",
        action="store_true",
        help="also time the compiled kernels apart in the share runs (the rest with no Python)",
    )
    p.add_argument("--skip", nargs="*", default=(), choices=("mujoco", "startup", "share"))
    args = p.parse_args(argv)
    head = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    print(f"after: this checkout ({head}); before: {args.before}; {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        before = unpack(args.before, Path(tmp) / "before")
        if "mujoco" not in args.skip:
            print(f"\nMuJoCo CPU per case (simulate + stress analysis), {args.rounds} x "
                  f"{args.repeat} runs a case, before and after back to back; "
                  f"{load()}")  # fmt: skip
            res = interleaved(before, args.repeat, args.rounds)
            for name in res["after"]:
                b, a = res["before"][name], res["after"][name]
                worst = peak_change(b["peaks"], a["peaks"])
                same = "identical" if worst == 0 else f"agree to {worst:.1e}"
                if worst > PEAK_RTOL:
                    same = f"DIFFERENT (worst relative change {worst:.1e})"
                ratio = min(b["cpu"]) / min(a["cpu"])
                ratio_median = statistics.median(b["cpu"]) / statistics.median(a["cpu"])
                paired = statistics.median(x / y for x, y in zip(b["cpu"], a["cpu"]))
                print(f"  {name:<28} before {stats(b['cpu'])} | after {stats(a['cpu'])} | "
                      f"{ratio:.2f}x (min), {ratio_median:.2f}x (median), {paired:.2f}x (paired: "
                      f"median of the back-to-back runs' ratios); "
                      f"peaks {same}")  # fmt: skip
            print(f"  (target 1.5x; peaks within {PEAK_RTOL:g} relative; {load()})")

        if "startup" not in args.skip:
            print(f"\nstart-up: fresh `python -m tensegrity_mj wall`, {args.repeat} runs; {load()}")
            for label, src in (("before", before), ("after", None)):
                out = Path(tmp) / f"wall_{label}"
                walls, cpus = startup(src, args.repeat, out)
                total, ranked = import_profile(src)
                print(f"  {label:<6} wall-clock {stats(walls)}; CPU {stats(cpus)}; "
                      f"import of tensegrity_mj.cli {total:.2f} s")  # fmt: skip
                print("         largest imports (self time): "
                      + ", ".join(f"{k} {v * 1e3:.0f} ms" for v, k in ranked))  # fmt: skip
            parts = startup_parts(None, args.repeat, Path(tmp) / "wall_parts")
            print("  after, in the process (median of "
                  f"{args.repeat}): " + ", ".join(f"{k} {statistics.median(v) * 1e3:.0f} ms"
                                                  for k, v in parts.items()))  # fmt: skip
            print(f"  target: a warm single case under 2 s wall-clock ({load()})")

        if "share" not in args.skip:
            print(f"\nnode model: CPU a case outside the compiled solve (the trajectory's loads, "
                  f"the stress analysis, the touchdown utilisation); {load()}")  # fmt: skip
            share_src = unpack(args.share_before, Path(tmp) / "share_before")
            for label, src in ((args.share_before, share_src), ("after", None)):
                print_share(label, node_model_share(src))
            if args.share_floor:
                print("  the floor: this checkout again, its compiled kernels timed apart")
                print_share("after", node_model_share(None, floor=True))
            print(f"  ({load()})")
    if args.node_model:
        for script, extra in (
            ("bench_study.py", ["--samples", "10"]),
            ("bench_limit_search.py", ["--attitudes", "4", "--rod-segments", "0"]),
        ):
            print(f"\n$ python scripts/{script} {' '.join(extra)}  ({load()})", flush=True)
            subprocess.run([sys.executable, str(ROOT / "scripts" / script), *extra], check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
