"""``tensegrity-mj wall``, ``demo``, ``drop`` and ``render``: one collision case at a time.

- ``wall``: fly the vehicle into a wall; stress report, trajectory, plot (and video).
- ``demo``: the default vehicle into the wall on both backends, with the video.
- ``drop --spec S --height H --attitude ...``: one drop onto the ground, with the same
  ``report.json``/``trajectory.npz``/``stress.png`` outputs as ``wall`` (and ``--video``).
- ``drop --spec S --find-limit [--attitudes N --seed K]``: the highest survivable drop height over
  a set of attitudes (:mod:`tensegrity_mj.study.droplimits`), worst case, distribution and the
  first component to fail; results written to ``DIR/limits.jsonl`` as they finish (resumable).
- ``render --trajectory DIR/trajectory.npz -o OUT.mp4`` or ``render --spec S ... -o OUT.mp4``:
  slow-motion MP4 (or a PNG still) of a saved or freshly simulated collision.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..checks import EXPOSURE, STRUCTURAL, check_names, choose_checks
from ..collision import render_video, run_and_report, run_collision, write_outputs
from ..jsonio import write_json
from ..network import build_network
from ..runner.sweep import config_differences, make_executor
from ..scenario import drop_scenario, wall_scenario
from ..spec import DEFAULT_SPEC, load_spec
from ..study import droplimits
from ..trajectory import load, read_report
from ..versions import library_versions
from ..viz import render
from ..viz.render import (
    check_clip_rate,
    check_frame_size,
    check_offscreen_rendering,
    render_trajectory,
)
from ..viz.video import VIDEO_SUFFIXES
from .options import (
    add_collision_options,
    add_executor_arguments,
    add_full_duration_argument,
    add_strict_argument,
    attitude_option,
    backend_options,
    check_executor_options,
    check_output_path,
    check_video_option,
    flag,
    given,
    note_unused_factor,
    refuse_together,
    refuse_unless,
    vehicle_spec,
)


def add_commands(subparsers) -> None:
    """Register ``wall``, ``demo``, ``drop`` and ``render``."""
    add_wall_command(subparsers)
    add_demo_command(subparsers)
    _add_drop(subparsers)
    _add_render(subparsers)


# ----------------------------------------------------------------------------------------------
# shared options
# ----------------------------------------------------------------------------------------------


def _vehicle_options(p: argparse.ArgumentParser, measure_default: str | None = "elastic") -> None:
    add_collision_options(p, measure_default)
    p.add_argument(
        "--structure-mass",
        type=float,
        default=None,
        metavar="KG",
        help="replace the spec's shell.mass_kg (the prop guard's frame mass), kg (default: the "
        "spec's)",
    )


def _video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--slowmo",
        type=float,
        default=None,
        help="slow-motion factor (default: 200, lowered to keep the clip <= 10 s)",
    )
    p.add_argument("--fps", type=int, default=30, help="video frames per second (default 30)")
    p.add_argument(
        "--size", default="640x480", help="video size WIDTHxHEIGHT in pixels (default 640x480)"
    )


DEMO_DEFORMATION_SCALE = 5.0
"""The demo video draws the deformation this many times (the reference case deforms by about 10 %
of the vehicle's size, hard to see at true scale); every frame says so."""


def _deformation_option(p: argparse.ArgumentParser, default: float = 1.0) -> None:
    p.add_argument(
        "--deformation-scale",
        type=float,
        default=default,
        metavar="K",
        help="video: draw every node at x_rigid + K (x - x_rigid), x_rigid the best rigid fit of "
        "the shape at contact, so the deformation shows K times (1: the true shape; the frames "
        "say K; docs/video.md)",
    )


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size {text!r} must look like WIDTHxHEIGHT, e.g. 640x480") from None
    check_frame_size(w, h, "--size")
    return w, h


def build_vehicle(args):
    """The network the options describe: the vehicle kind built from ``--spec`` with every
    design-knob flag applied (:func:`vehicle_spec`: damping, rods as beams, bending factors,
    structure mass)."""
    note_unused_factor(args)
    return build_network(vehicle_spec(args), args.vehicle)


# ----------------------------------------------------------------------------------------------
# drop
# ----------------------------------------------------------------------------------------------


def _add_drop(sub) -> None:
    p = sub.add_parser(
        "drop",
        help="drop onto the ground: stress report (or --find-limit: highest survivable height)",
        description="One drop (--height or --speed) with the wall command's outputs, or "
        "--find-limit: search (--search-method) the highest drop height at which every design "
        "check passes, "
        "over a seeded set of attitudes (face, node and edge down, quadcopter rods horizontal, "
        "random).",
    )
    _vehicle_options(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--height",
        type=float,
        default=None,
        help="drop height, m (impact speed sqrt(2 g h); default: none, give --height or --speed "
        "unless --find-limit)",
    )
    g.add_argument(
        "--speed",
        type=float,
        default=None,
        help="impact speed, m/s (default: none, give --height or --speed unless --find-limit)",
    )
    p.add_argument(
        "--attitude",
        default=None,
        help="body->world attitude, degrees, e.g. yaw=-90,roll=45 (default: props up; with "
        "--find-limit: search only this attitude)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="longest simulated time, s (default: the spec's)",
    )
    add_full_duration_argument(p)
    p.add_argument(
        "--safety-factor",
        type=float,
        default=None,
        help="use this for both eta_s and eta_r instead of the spec's (1: predict breakage; "
        "default: the spec's safety factors)",
    )
    p.add_argument(
        "--out", default=None, help="output folder (default runs/drop or runs/drop_limit)"
    )
    p.add_argument(
        "--video", default=None, help="also write an MP4 of the drop here (default: no video)"
    )
    _deformation_option(p)
    add_strict_argument(
        p,
        "a design check of the drop's report fails (with --find-limit --strict changes nothing: "
        "a finished search exits 0)",
    )
    lim = p.add_argument_group("--find-limit")
    lim.add_argument(
        "--find-limit", action="store_true", help="search the highest survivable drop height"
    )
    lim.add_argument(
        "--attitudes",
        type=int,
        default=12,
        help="number of attitudes (default 12: 6 named + random)",
    )
    lim.add_argument("--seed", type=int, default=0, help="seed of the random attitudes")
    lim.add_argument(
        "--checks",
        default=None,
        help="comma-separated checks that count (default all): "
        + ", ".join(check_names(STRUCTURAL, EXPOSURE)),
    )
    lim.add_argument(
        "--h-min", type=float, default=0.05, help="lowest height searched, m (default 0.05)"
    )
    lim.add_argument(
        "--h-max", type=float, default=100.0, help="highest height searched, m (default 100)"
    )
    lim.add_argument(
        "--rtol",
        type=float,
        default=0.01,
        help="relative tolerance on the limit height (default 0.01)",
    )
    lim.add_argument(
        "--search-method",
        choices=droplimits.SEARCH_METHODS,
        default="secant",
        help="where the drops go: secant on speed vs utilisation (default) or bisect (Brent's "
        "method, the search used before); the limit's definition is the same",
    )
    lim.add_argument(
        "--workers",
        type=int,
        default=None,
        help="attitudes searched in parallel processes (default 1, in this process; with "
        "--executor dask and no --scheduler: all cores)",
    )
    add_executor_arguments(lim)
    lim.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_drop)


_LIMIT_ONLY = (
    "attitudes",
    "seed",
    "checks",
    "h_min",
    "h_max",
    "rtol",
    "search_method",
    "workers",
    "executor",
    "scheduler",
    "no_progress",
)
"""The ``drop`` options that only ``--find-limit`` reads."""


def _check_drop_options(args) -> None:
    refuse_together(
        args,
        "find_limit",
        ("height", "speed", "duration", "video", "strict"),
        "the search picks its own heights between --h-min and --h-max and writes no video or "
        "verdict",
    )
    refuse_unless(args, "find_limit", _LIMIT_ONLY, "one drop reads none of the search's options")
    if not args.find_limit and args.height is None and args.speed is None:
        raise ValueError("drop needs --height H (m) or --speed V (m/s), or --find-limit")
    check_executor_options(args)
    attitude_option(args)
    check_output_path(
        "--out", args.out or ("runs/drop_limit" if args.find_limit else "runs/drop"), folder=True
    )
    check_video_option(args.video)
    render.check_deformation_scale(args.deformation_scale)


def _cmd_drop(args) -> int:
    _check_drop_options(args)
    net = droplimits.with_safety_factor(build_vehicle(args), args.safety_factor)
    if args.find_limit:
        return _cmd_find_limit(args, net)
    scenario = drop_scenario(
        net.spec,
        height_m=args.height,
        speed_mps=args.speed,
        attitude=attitude_option(args),
        duration_s=args.duration,
    )
    extra = {"drop_height_m": args.height, "impact_speed_mps": scenario.speed_mps}
    _, report = run_and_report(
        net,
        scenario,
        args.backend,
        args.out or "runs/drop",
        args.video,
        extra=extra,
        stress_measure=args.stress_measure,
        options=backend_options(args),
        deformation_scale=args.deformation_scale,
    )
    return 1 if args.strict and not report.passed else 0


def _cmd_find_limit(args, net) -> int:

    checks = choose_checks(args.checks, "--checks") if args.checks else None
    R = attitude_option(args)
    if R is not None:
        attitudes = [droplimits.DropAttitude.of_matrix(f"cli({args.attitude})", R)]
    else:
        attitudes = droplimits.drop_attitudes(net, args.attitudes, args.seed)
    out = Path(args.out or "runs/drop_limit")
    config = droplimits.search_config(
        net,
        checks=checks,
        backend=args.backend,
        h_min_m=args.h_min,
        h_max_m=args.h_max,
        rtol=args.rtol,
        stress_measure=args.stress_measure,
        options=backend_options(args),
        method=args.search_method,
    )
    _refuse_other_search(out / "limits_summary.json", config)
    workers, executor = args.workers, args.executor
    if executor == "local" and (workers or 1) == 1:
        executor, workers = "serial", 1  # one attitude at a time: no pool to start
    with make_executor(executor, workers, args.scheduler) as ex:
        results = droplimits.search_limits(
            net,
            attitudes,
            out / droplimits.LIMITS_FILE,
            checks=checks,
            backend=args.backend,
            h_min_m=args.h_min,
            h_max_m=args.h_max,
            rtol=args.rtol,
            progress=not args.no_progress,
            executor=ex,
            stress_measure=args.stress_measure,
            options=backend_options(args),
            method=args.search_method,
        )
    summary = droplimits.summarize(results)
    summary["config"] = config
    summary["versions"] = library_versions()  # of the run that wrote it; each record has its own
    summary["results"] = [r.to_dict() for r in results]
    write_json(out / "limits_summary.json", summary, default=float)
    sf = f"eta_s {net.safety.string_factor:g}, eta_r {net.safety.rod_factor:g}"
    print(
        droplimits.summary_text(
            summary,
            f"{net.name} ({net.kind}, {args.backend} backend, {sf}): highest survivable drop",
        )
    )
    print(f"  {'attitude':<22} {'limit m':>8} {'m/s':>6}  first to fail")
    for r in results:
        limit = (
            f"{'< h_min':>8} {'-':>6}"
            if r.bound == "below_range"
            else f"{r.limit_height_m:8.2f} {r.limit_speed_mps:6.1f}"
        )
        bound = "" if r.bound == "bracketed" else f"  [{r.bound}]"
        print(f"  {r.attitude.name:<22} {limit}  {r.failing_check} ({r.failing_member}){bound}")
    print(f"  wrote {out / droplimits.LIMITS_FILE} and {out / 'limits_summary.json'}")
    return 0


def _refuse_other_search(summary_path: Path, config: dict) -> None:
    """A folder holds one drop-limit search: refuse to overwrite its summary with another one's."""
    if not summary_path.exists():
        return
    try:
        old = json.loads(summary_path.read_text()).get("config", {})
    except (json.JSONDecodeError, AttributeError):
        raise ValueError(
            f"{summary_path} is not a drop-limit summary; use another --out directory"
        ) from None
    diff = config_differences(old, config)
    if diff:
        raise ValueError(
            f"{summary_path.parent} holds a drop-limit search with other settings (differs in: "
            f"{', '.join(diff)}); use another --out directory or delete this one"
        )


# ----------------------------------------------------------------------------------------------
# render
# ----------------------------------------------------------------------------------------------


def _add_render(sub) -> None:
    p = sub.add_parser(
        "render",
        help="slow-motion MP4 of a saved trajectory or a fresh wall/drop run",
        description="Off-screen (MUJOCO_GL=egl) video: members coloured green to red by "
        "utilisation, a camera following the vehicle, time and peak stress overlaid.",
    )
    p.add_argument(
        "--trajectory",
        default=None,
        help="a trajectory.npz written by wall/drop (the vehicle is the one the file embeds, for "
        "older files the one report.json beside it names, or --spec/--vehicle; default: simulate "
        "a fresh --scenario run)",
    )
    _vehicle_options(p, measure_default=None)
    p.add_argument(
        "--scenario",
        choices=("wall", "drop"),
        default="wall",
        help="without --trajectory: run this",
    )
    p.add_argument(
        "--speed", type=float, default=None, help="impact speed, m/s (default: the spec's)"
    )
    p.add_argument(
        "--height",
        type=float,
        default=None,
        help="drop height, m, with --scenario drop (default: none; a drop needs --height or "
        "--speed)",
    )
    p.add_argument(
        "--attitude",
        default=None,
        help="body->world attitude, degrees, e.g. yaw=-90,roll=45 (default: props up)",
    )
    _video_options(p)
    _deformation_option(p)
    p.add_argument(
        "--time-ms",
        type=float,
        default=None,
        help="with a .png output: the simulated time of the still (default: peak utilisation)",
    )
    p.add_argument(
        "-o", "--output", required=True, help="output .mp4 (video) or .png (one still frame)"
    )
    p.set_defaults(func=_cmd_render)


def _check_render_options(args) -> tuple[int, int]:
    """Everything ``render`` can refuse before it loads or simulates anything; the frame size."""
    refuse_together(
        args,
        "trajectory",
        (
            "scenario",
            "speed",
            "height",
            "attitude",
            "backend",
            "timestep",
            "kernel",
            "node_rtol",
            "node_atol",
        ),
        "it films the run saved in the file; --spec and --vehicle may name its vehicle",
    )
    if not args.trajectory and args.scenario == "wall" and given(args, "height"):
        raise ValueError(
            "--height applies only with --scenario drop (a wall run takes --speed); add "
            "--scenario drop or drop --height"
        )
    attitude_option(args)
    render.check_deformation_scale(args.deformation_scale)
    width, height = _size(args.size)
    out = str(args.output)
    still = out.lower().endswith(".png")
    if not still and Path(out).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(
            f"--output {out} must end in .png (one still frame) or .mp4 (a video; also "
            f"{', '.join(VIDEO_SUFFIXES[1:])})"
        )
    unused = ("slowmo", "fps") if still else ("time_ms",)
    for dest in unused:
        if given(args, dest):
            raise ValueError(
                f"{flag(args, dest)} does not apply with --output {out} ("
                + (
                    "a .png is one still frame, --time-ms picks it"
                    if still
                    else "--time-ms picks the frame of a .png still; a video shows the whole run"
                )
                + "); drop one of them"
            )
    check_clip_rate(args.fps, args.slowmo)
    check_output_path("--output", out)
    check_offscreen_rendering()  # no off-screen GL here: stop before loading or simulating
    return width, height


def _cmd_render(args) -> int:
    width, height = _check_render_options(args)
    if args.trajectory:
        traj = load_trajectory(args.trajectory, args)
        report = None
        rep = Path(args.trajectory).with_name("report.json")
        if rep.exists():
            report = read_report(rep)
    else:
        net = build_vehicle(args)
        R = attitude_option(args)
        R = np.eye(3) if R is None else R  # props up (not the spec's collision.attitude)
        if args.scenario == "drop":
            if (args.height is None) == (args.speed is None):
                raise ValueError(
                    "render --scenario drop needs exactly one of --height (m) or --speed (m/s)"
                )
            scenario = drop_scenario(
                net.spec, height_m=args.height, speed_mps=args.speed, attitude=R
            )
        else:
            scenario = wall_scenario(net.spec, args.speed, R)
        traj, report = run_collision(
            net, scenario, args.backend, args.stress_measure or "elastic", backend_options(args)
        )
    if args.stress_measure is None:  # the saved report's measure, so colours match its verdict
        info = report if isinstance(report, dict) else (report.info if report is not None else {})
        args.stress_measure = info.get("stress_measure", "elastic")
    if str(args.output).lower().endswith(".png"):
        return _still(traj, args, width, height, report)
    path = render_trajectory(
        traj,
        args.output,
        slowmo=args.slowmo,
        fps=args.fps,
        width=width,
        height=height,
        report=report,
        measure=args.stress_measure,
        deformation_scale=args.deformation_scale,
    )
    s = render.last_render_stats
    print(
        f"wrote {path}: {s['frames']} frames at {s['slowmo']:g}x slow motion, "
        f"rendered in {s['render_s']:.1f} s ({s['fps_rendered']:.1f} frames/s), "
        f"{s['total_s']:.1f} s with encoding"
    )
    return 0


def _still(traj, args, width: int, height: int, report) -> int:
    """Write one frame (PNG) at ``--time-ms`` or at the sample of peak utilisation."""
    from PIL import Image

    with render.TrajectoryRenderer(
        traj,
        width,
        height,
        measure=args.stress_measure,
        deformation_scale=args.deformation_scale,
    ) as r:
        if args.time_ms is None:
            k = int(np.argmax(r.loads.peak_ratio))
            t = float(traj.t[k])
        else:
            t = args.time_ms * 1e-3
            if not traj.t[0] <= t <= traj.t[-1]:
                raise ValueError(
                    f"--time-ms {args.time_ms:g} is outside the trajectory; allowed "
                    f"[{traj.t[0] * 1e3:g}, {traj.t[-1] * 1e3:g}] ms"
                )
        last = int(max(np.searchsorted(r.sampler.t, t, side="right") - 1, 0))
        verdict = render.verdict_line(report)
        img = r.frame(t, overlay=r.default_overlay(t, last) + (f"\n{verdict}" if verdict else ""))
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(args.output)
    print(f"wrote {args.output}: frame at t = {t * 1e3:.2f} ms")
    return 0


def load_trajectory(path: str | Path, args=None):
    """A saved trajectory; the vehicle from ``--spec``/``--vehicle``/... when given, else the one
    the file embeds (:func:`tensegrity_mj.trajectory.load`)."""
    net = build_vehicle(args) if args is not None and args.spec is not None else None
    if not Path(path).exists():
        raise ValueError(f"--trajectory {path} does not exist")
    return load(path, net)


# ----------------------------------------------------------------------------------------------
# wall and demo
# ----------------------------------------------------------------------------------------------


def add_wall_command(sub) -> None:
    p = sub.add_parser(
        "wall",
        help="wall collision: stress report, trajectory, plot (and video)",
        description="Fly the vehicle into a wall (x = 0) at --speed in --attitude, on the chosen "
        "backend; print the stress report (peaks, design checks, critical member) and "
        "write report.json, trajectory.npz and stress.png into --out.",
    )
    add_collision_options(p)
    p.add_argument(
        "--speed", type=float, default=None, help="impact speed, m/s (default: the spec's)"
    )
    p.add_argument(
        "--attitude",
        default=None,
        help="body->world attitude, degrees, e.g. yaw=-90,roll=45 "
        "(default: the spec's collision.attitude)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="longest simulated time, s (default: the spec's)",
    )
    add_full_duration_argument(p)
    add_strict_argument(
        p, "a design check of the report fails (string, rod, joint node, propeller exposure)"
    )
    p.add_argument(
        "--out", default="runs/wall", help="output folder (report.json, trajectory.npz, stress.png)"
    )
    p.add_argument(
        "--video",
        default=None,
        help="also write an MP4 of the collision here (default: no video; docs/video.md)",
    )
    _deformation_option(p)
    p.set_defaults(func=_cmd_wall)


def _cmd_wall(args) -> int:
    check_video_option(args.video)
    check_output_path("--out", args.out, folder=True)
    attitude = attitude_option(args)
    render.check_deformation_scale(args.deformation_scale)
    note_unused_factor(args)
    spec = vehicle_spec(args)
    net = build_network(spec, args.vehicle)
    scenario = wall_scenario(spec, args.speed, attitude, args.duration)
    _, report = run_and_report(
        net,
        scenario,
        args.backend,
        args.out,
        args.video,
        stress_measure=args.stress_measure,
        options=backend_options(args),
        deformation_scale=args.deformation_scale,
    )
    return 1 if args.strict and not report.passed else 0


def add_demo_command(sub) -> None:
    p = sub.add_parser(
        "demo", help="run the default vehicle end to end: wall collision report, plot and video"
    )
    p.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    p.add_argument("--no-video", action="store_true", help="skip the video")
    _deformation_option(p, DEMO_DEFORMATION_SCALE)
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args) -> int:
    check_output_path("--out", args.out, folder=True)
    render.check_deformation_scale(args.deformation_scale)
    spec = load_spec(DEFAULT_SPEC)
    net = build_network(spec, "tensegrity")
    scenario = wall_scenario(spec)  # the spec's speed and attitude: the paper's example
    out = Path(args.out)
    print(f"tensegrity-mj demo: {spec.name} ({spec.description})")
    runs = {}
    for backend, title in (
        ("analytic", "node model (paper Sec. II-A)"),
        ("mujoco", "MuJoCo (generated MJCF)"),
    ):
        print(f"{title}:")
        runs[backend] = run_collision(net, scenario, backend)
        for name, path in write_outputs(*runs[backend], out / backend).items():
            print(f"  wrote {name}: {path}")
        print(runs[backend][1].text())
    _print_agreement(runs["analytic"][1], runs["mujoco"][1], out / "agreement.json")
    video_traj, video_report = runs["mujoco"]
    if not args.no_video:
        path = render_video(
            video_traj, video_report, out / "wall_collision.mp4", args.deformation_scale
        )
        print(f"  wrote video: {path}")
    return 0


def _print_agreement(analytic, mujoco, path: Path) -> None:
    """The demo's cross-check: each stress peak of MuJoCo against the node model's, held to the
    cross-check's worst-case target (``study.crosscheck.TARGETS``); printed and written to
    ``path``."""
    from ..study.crosscheck import TARGETS as CROSSCHECK_TARGETS  # lazy: MuJoCo's batch runner

    rows = {}
    for q, (_, worst) in CROSSCHECK_TARGETS.items():
        a, m = analytic.peaks[q], mujoco.peaks[q]
        rows[q] = {"analytic": a, "mujoco": m, "rel_diff": (m - a) / a, "target": worst}
    ok = all(abs(r["rel_diff"]) <= r["target"] for r in rows.values())
    print('backends (MuJoCo against the node model, docs/mujoco_backend.md "Cross-check"):')
    for q, r in rows.items():
        print(
            f"  {q.removesuffix('_Pa'):18s} {r['rel_diff']:+7.2%}   "
            f"(target within {r['target']:.0%})"
        )
    print(f"  {'agree within the targets' if ok else 'DISAGREE beyond the targets'}")
    write_json(path, {"within_targets": ok, "peaks": rows})
    print(f"  wrote agreement: {path}")
