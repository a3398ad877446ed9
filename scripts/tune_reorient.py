"""Sweep the re-orientation controller's T, zeta_r, omega_r over all 18 start faces (dm_env task).

Each combination runs the paper's controller (FSM + tracking controller + QP mixer) as the policy of
:class:`tensegrity_mj.reorient.env.ReorientEnv` from every non-takeoff face and reports the success
rate, the mean time to reach a takeoff face (successful episodes) and the peak |thrust|.

    python scripts/tune_reorient.py [--spec experimental_vehicle] [--T 0.3,0.4,0.6,1]
        [--zeta 0.5,1] [--omega 5,10,20] [--push 0] [--workers 2]
        [--json runs/tune_reorient.json] [--figure docs/reorient_tuning.png]
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def _floats(text: str) -> list[float]:
    try:
        out = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        out = []
    if not out or not all(np.isfinite(out)) or min(out) <= 0:
        raise argparse.ArgumentTypeError(
            f"{text!r} must be a comma-separated list of positive numbers"
        )
    return out


def _run_combo(args) -> dict:
    spec_name, t, zeta, omega, push, max_time = args
    from tensegrity_mj.reorient.closed_loop import ReorientConfig
    from tensegrity_mj.reorient.env import ControllerPolicy, ReorientEnv, run_episode
    from tensegrity_mj.spec import load_spec

    spec = load_spec(spec_name)
    cfg = ReorientConfig.from_spec(
        spec, trajectory_time_s=t, zeta=zeta, omega_radps=omega, push_N=push, max_time_s=max_time
    )
    env = ReorientEnv(spec, config=cfg)
    policy = ControllerPolicy(env, cfg)
    t0 = time.perf_counter()
    episodes = [run_episode(env, policy, f) for f in env.start_faces]
    wall = time.perf_counter() - t0
    ok = [e for e in episodes if e["success"]]
    return {
        "T_s": t,
        "zeta": zeta,
        "omega_radps": omega,
        "push_N": push,
        "success_rate": len(ok) / len(episodes),
        "successes": len(ok),
        "episodes": len(episodes),
        "mean_time_s": float(np.mean([e["time_s"] for e in ok])) if ok else float("nan"),
        "max_time_s": float(np.max([e["time_s"] for e in ok])) if ok else float("nan"),
        "peak_thrust_N": float(np.max([e["peak_thrust_N"] for e in episodes])),
        "failed_faces": [e["start_face"] for e in episodes if not e["success"]],
        "simulated_s": float(sum(e["time_s"] for e in episodes)),
        "wall_s": wall,
    }


def plot(rows: list[dict], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tensegrity_mj.viz.plots import save_figure

    ts = sorted({r["T_s"] for r in rows})
    zs = sorted({r["zeta"] for r in rows})
    ws = sorted({r["omega_radps"] for r in rows})
    fig, axes = plt.subplots(3, len(ts), figsize=(3.4 * len(ts), 10.0), squeeze=False)
    fig.subplots_adjust(hspace=0.4)
    panels = (
        ("success_rate", "success rate", "RdYlGn", (0, 1)),
        ("mean_time_s", "mean time to takeoff face (s)", "viridis", None),
        ("peak_thrust_N", "peak |thrust| (N)", "magma", None),
    )
    for row, (key, label, cmap, lim) in enumerate(panels):
        vals = np.array([r[key] for r in rows], float)
        vmin, vmax = lim if lim else (np.nanmin(vals), np.nanmax(vals))
        for col, t in enumerate(ts):
            grid = np.full((len(zs), len(ws)), np.nan)
            for r in rows:
                if r["T_s"] == t:
                    grid[zs.index(r["zeta"]), ws.index(r["omega_radps"])] = r[key]
            ax = axes[row, col]
            im = ax.imshow(grid, origin="lower", cmap=cmap, vmin=vmin, vmax=vmax, aspect="auto")
            for i, j in itertools.product(range(len(zs)), range(len(ws))):
                txt = (
                    "-"
                    if np.isnan(grid[i, j])
                    else (f"{grid[i, j]:.0%}" if key == "success_rate" else f"{grid[i, j]:.2f}")
                )
                light = key == "success_rate" or (
                    not np.isnan(grid[i, j])
                    and vmax > vmin
                    and (grid[i, j] - vmin) / (vmax - vmin) > 0.6
                )
                ax.text(
                    j, i, txt, ha="center", va="center", fontsize=8, color="k" if light else "w"
                )
            ax.set_xticks(range(len(ws)), [f"{w:g}" for w in ws])
            ax.set_yticks(range(len(zs)), [f"{z:g}" for z in zs])
            ax.set_xlabel("omega_r (rad/s)")
            if col == 0:
                ax.set_ylabel(f"{label}\nzeta_r")
            if row == 0:
                ax.set_title(f"T = {t:g} s")
        fig.colorbar(im, ax=axes[row, :].tolist(), fraction=0.02, pad=0.01)
    fig.suptitle(title)
    save_figure(fig, path, dpi=100, bbox_tight=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spec", default="experimental_vehicle")
    p.add_argument("--T", type=_floats, default=[0.3, 0.4, 0.6, 1.0], help="trajectory times (s)")
    p.add_argument("--zeta", type=_floats, default=[0.5, 1.0])
    p.add_argument("--omega", type=_floats, default=[5.0, 10.0, 20.0], help="rad/s")
    p.add_argument(
        "--push",
        type=float,
        default=0.0,
        help="push (N) along the first rotation, as in `reorient --push`",
    )
    p.add_argument("--max-time", type=float, default=20.0, help="episode limit (simulated s)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", default="runs/tune_reorient.json")
    p.add_argument("--figure", default="docs/reorient_tuning.png")
    p.add_argument(
        "--replot",
        default=None,
        metavar="JSON",
        help="only redraw the figure from a previous --json",
    )
    a = p.parse_args(argv)
    if a.replot:
        d = json.loads(Path(a.replot).read_text())
        plot(d["rows"], a.figure, f"{d['spec']}: re-orientation from the 18 non-takeoff faces")
        print(f"wrote {a.figure}")
        return 0
    combos = [
        (a.spec, t, z, w, a.push, a.max_time) for t, z, w in itertools.product(a.T, a.zeta, a.omega)
    ]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, a.workers)) as pool:
        rows = list(pool.map(_run_combo, combos))
    wall = time.perf_counter() - t0
    print(
        f"{'T':>5} {'zeta':>5} {'omega':>6} {'success':>8} {'mean t':>7} {'max t':>6} {'peak f':>7}  failed"
    )
    for r in rows:
        print(
            f"{r['T_s']:5.2f} {r['zeta']:5.2f} {r['omega_radps']:6.1f} {r['successes']:4d}/{r['episodes']:<3d} "
            f"{r['mean_time_s']:7.2f} {r['max_time_s']:6.2f} {r['peak_thrust_N']:7.2f}  {r['failed_faces'] or ''}"
        )
    sim = sum(r["simulated_s"] for r in rows)
    print(
        f"{len(rows)} combinations x 18 faces: {sim:.0f} s simulated in {wall:.0f} s wall "
        f"({a.workers} workers, {sim / wall:.1f}x real time overall)"
    )
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps({"spec": a.spec, "rows": rows, "wall_s": wall}, indent=1))
    plot(
        rows,
        a.figure,
        f"{a.spec}: re-orientation from the 18 non-takeoff faces"
        + (f", push {a.push:g} N" if a.push else ""),
    )
    print(f"wrote {a.json} and {a.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
