"""Run a collision on either backend, analyse it, write the report, trajectory and stress plot.

This is what ``tensegrity-mj wall`` and ``tensegrity-mj demo`` run; the ``drop`` command reuses
:func:`run_collision` and :func:`write_outputs`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .cli.options import add_collision_options, add_strict_argument, backend_options, note_unused_factor, with_damping
from .network import Network, build_network
from .viz.plots import save_figure
from .scenario import Scenario, check_impact_speed, wall_scenario
from .frames import parse_attitude
from .spec import DEFAULT_SPEC, load_spec, spec_to_dict
from .stress import DEFAULT_STRESS_MEASURE, StressReport, analyze, check_measure, stress_history
from .trajectory import Trajectory

BACKENDS = ("analytic", "mujoco")


def simulate(net: Network, scenario: Scenario, backend: str = "analytic", **options) -> Trajectory:
    """Simulate a scenario on the named backend ("analytic": the paper's node model with Radau;
    "mujoco": the generated MJCF). Both return the same :class:`Trajectory` type."""
    if backend == "analytic":
        from .analytic.solver import simulate as run
    elif backend == "mujoco":
        from .sim import simulate as run
    else:
        raise ValueError(f"backend {backend!r} is unknown; allowed: {', '.join(BACKENDS)}")
    return run(net, scenario, **options)


def run_collision(net: Network, scenario: Scenario, backend: str = "analytic",
                  stress_measure: str = DEFAULT_STRESS_MEASURE, **options) -> tuple[Trajectory, StressReport]:
    """Simulate and analyse one collision; the report's ``solve_time_s`` is the simulation alone.

    ``stress_measure`` ("elastic" or "total", ``tensegrity_mj.stress``) is what the checks judge
    with; ``options`` go to the backend's simulate."""
    check_measure(stress_measure)
    check_impact_speed(net, scenario)
    traj = simulate(net, scenario, backend, **options)
    t0 = time.perf_counter()
    report = analyze(traj, measure=stress_measure)
    report.info["analysis_time_s"] = time.perf_counter() - t0
    report.info["scenario_detail"] = scenario.describe()
    return traj, report


def stress_panels(traj: Trajectory, report: StressReport) -> list[dict]:
    """What each panel of :func:`plot_stress` shows: its stress histories (T, K) in the report's
    measure, the column names, the peak (value, time, member) and the allowable (Pa, or None)."""
    net = traj.network
    measure = report.info.get("stress_measure", DEFAULT_STRESS_MEASURE)
    hist = stress_history(traj, measure)
    names = np.array(net.member_names)
    rod_allow = min(net.rod_material.yield_strength_Pa, float(net.buckling_stress[net.rods].min())) / net.safety.rod_factor
    specs = []
    if len(net.strings):
        specs.append(("string stress (MPa)", hist.string, names[net.strings],
                      net.string_material.yield_strength_Pa / net.safety.string_factor, "allowable: strength / eta_s"))
    specs.append(("rod compression stress (MPa)", hist.rod, names[net.rods], rod_allow,
                  "allowable: min(yield, Euler buckling) / eta_r"))
    if len(net.joints):
        joints = np.array(net.joint_names)
        specs.append((f"{measure} bending stress at joints (MPa)", hist.bending, joints, None, None))
        specs.append(("joint node stress (MPa)", hist.joint_node, joints,
                      net.rod_material.yield_strength_Pa / net.safety.rod_factor, "allowable: rod yield / eta_r"))
    panels = []
    for label, data, cols, limit, limit_label in specs:
        k, c = np.unravel_index(int(np.argmax(data)), data.shape)
        panels.append({"label": label, "data": data, "columns": list(cols), "limit_Pa": limit,
                       "limit_label": limit_label, "peak_Pa": float(data[k, c]), "peak_time_s": float(traj.t[k]),
                       "peak_member": str(cols[c]), "peak_column": int(c)})
    return panels


def plot_stress(traj: Trajectory, report: StressReport, path: str | Path) -> Path:
    """PNG of the string, rod (compression), bending and joint-node stress of every member against
    time. Every member is a grey line; the one that peaks is coloured and named, its peak marked,
    the allowable drawn, the verdict in the title, and the legends kept outside the data."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    net = traj.network
    measure = report.info.get("stress_measure", DEFAULT_STRESS_MEASURE)
    panels = stress_panels(traj, report)
    t_ms = traj.t * 1e3
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.4 * len(panels)), sharex=True, squeeze=False)
    for ax, pn in zip(axes[:, 0], panels):
        data = pn["data"] / 1e6
        ax.plot(t_ms, data, color="0.75", lw=0.6)
        ax.plot(t_ms, data[:, pn["peak_column"]], color="C0", lw=1.4, label=f"{pn['peak_member']} (peak)")
        ax.plot(pn["peak_time_s"] * 1e3, pn["peak_Pa"] / 1e6, "o", color="C3", ms=5,
                label=f"peak {pn['peak_Pa'] / 1e6:.1f} MPa at {pn['peak_time_s'] * 1e3:.2f} ms")
        if pn["limit_Pa"] is not None:
            ax.axhline(pn["limit_Pa"] / 1e6, color="k", ls="--", lw=1,
                       label=f"{pn['limit_label']} = {pn['limit_Pa'] / 1e6:.1f} MPa")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        ax.set_title(pn["label"], loc="left", fontsize=9)
        ax.set_ylabel("MPa", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (ms)")
    scen = traj.scenario
    crit = report.critical_member
    verdict = (f"{'PASS' if report.passed else 'FAIL'}: critical {crit['member']} ({crit['check']}), "
               f"margin {crit['margin'] * 100:+.1f} %") if isinstance(crit.get("margin"), float) else \
        f"{'PASS' if report.passed else 'FAIL'}"
    fig.suptitle(f"{net.name}: {scen.kind} at {scen.speed_mps:.2f} m/s, {traj.backend} backend, "
                 f"bending factor {net.bending_stiffness_factor:g}, {measure} stress\n{verdict}", fontsize=10)
    return save_figure(fig, path, bbox_tight=True)


def write_outputs(traj: Trajectory, report: StressReport, out_dir: str | Path, extra: dict | None = None) -> dict:
    """Write ``report.json``, ``trajectory.npz`` and ``stress.png`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = report.to_dict()
    data["design"] = traj.network.summary()
    if traj.network.spec is not None:
        data["spec"] = spec_to_dict(traj.network.spec)
    data["solver"] = traj.extras
    if extra:
        data.update(extra)
    (out / "report.json").write_text(json.dumps(data, indent=2, default=_json_default))
    traj.save(out / "trajectory.npz")
    plot_stress(traj, report, out / "stress.png")
    return {"report": out / "report.json", "trajectory": out / "trajectory.npz", "plot": out / "stress.png"}


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def run_and_report(net: Network, scenario: Scenario, backend: str, out_dir: str | Path,
                   video: str | Path | None = None, extra: dict | None = None,
                   stress_measure: str = DEFAULT_STRESS_MEASURE, options: dict | None = None
                  ) -> tuple[Trajectory, StressReport]:
    """What the ``wall`` and ``drop`` commands do: simulate, analyse, write the outputs, print the
    report and the paths, and film the run if ``video`` is given (coloured in the same measure).
    ``options`` go to the backend's simulate (e.g. MuJoCo's ``timestep``)."""
    traj, report = run_collision(net, scenario, backend, stress_measure, **(options or {}))
    paths = write_outputs(traj, report, out_dir, extra=extra)
    print(report.text())
    for name, path in paths.items():
        print(f"  wrote {name}: {path}")
    if video:
        print(f"  wrote video: {render_video(traj, report, video)}")
    return traj, report


def render_video(traj: Trajectory, report: StressReport, path: str | Path) -> Path:
    """Write an MP4 of a trajectory (``tensegrity_mj.render``, off-screen EGL)."""
    from .viz.render import render_trajectory
    return Path(render_trajectory(traj, path, report=report))       # coloured in the report's measure


# ----------------------------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------------------------

def add_wall_command(sub) -> None:
    p = sub.add_parser("wall", help="wall collision: stress report, trajectory, plot (and video)",
                       description="Fly the vehicle into a wall (x = 0) at --speed in --attitude, on the chosen "
                                   "backend; print the stress report (peaks, design checks, critical member) and "
                                   "write report.json, trajectory.npz and stress.png into --out.")
    add_collision_options(p)
    p.add_argument("--speed", type=float, default=None, help="impact speed, m/s (default: the spec's)")
    p.add_argument("--attitude", default=None,
                   help="body->world attitude, degrees, e.g. yaw=-90,roll=45 (default: the spec's collision.attitude)")
    p.add_argument("--duration", type=float, default=None, help="longest simulated time, s (default: the spec's)")
    add_strict_argument(p)
    p.add_argument("--out", default="runs/wall", help="output folder (report.json, trajectory.npz, stress.png)")
    p.add_argument("--video", default=None, help="also write an MP4 of the collision here")
    p.set_defaults(func=_cmd_wall)


def _check_video_path(path) -> None:
    if path and Path(path).suffix.lower() not in (".mp4", ".m4v", ".mov"):
        raise ValueError(f"--video {path} must end in .mp4")


def _cmd_wall(args) -> int:
    _check_video_path(args.video)
    note_unused_factor(args)
    spec = with_damping(load_spec(args.spec), args.damping)
    net = build_network(spec, args.vehicle, args.bending_stiffness_factor, args.prop_guard_bending_factor)
    attitude = None if args.attitude is None else parse_attitude(args.attitude)
    scenario = wall_scenario(spec, args.speed, attitude, args.duration)
    _, report = run_and_report(net, scenario, args.backend, args.out, args.video, stress_measure=args.stress_measure,
                               options=backend_options(args))
    return 1 if args.strict and not report.passed else 0


def add_demo_command(sub) -> None:
    p = sub.add_parser("demo", help="run the default vehicle end to end: wall collision report, plot and video")
    p.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    p.add_argument("--no-video", action="store_true", help="skip the video")
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args) -> int:
    spec = load_spec(DEFAULT_SPEC)
    net = build_network(spec, "tensegrity")
    scenario = wall_scenario(spec)                   # the spec's speed and attitude: the paper's example
    out = Path(args.out)
    print(f"tensegrity-mj demo: {spec.name} ({spec.description})")
    runs = {}
    for backend, title in (("analytic", "node model (paper Sec. II-A)"), ("mujoco", "MuJoCo (generated MJCF)")):
        print(f"{title}:")
        runs[backend] = run_collision(net, scenario, backend)
        for name, path in write_outputs(*runs[backend], out / backend).items():
            print(f"  wrote {name}: {path}")
        print(runs[backend][1].text())
    video_traj, video_report = runs["mujoco"]
    if not args.no_video:
        path = render_video(video_traj, video_report, out / "wall_collision.mp4")
        print(f"  wrote video: {path}")
    return 0
