"""``tensegrity-mj study montecarlo``, ``study scale`` and ``study compare``."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from ..jsonio import write_json
from ..runner.sweep import RESULTS_FILE, make_executor, read_results
from ..study.figures import scale_plot, sphere_maps
from ..study.montecarlo import (
    StudyConfig,
    compare_results,
    in_measure,
    read_directions,
    run_montecarlo,
    summary_text,
)
from ..study.scale import EXPONENT_RANGE, check_exponent, run_scale_study
from ..wording import count
from .options import (
    add_backend_argument,
    add_bending_arguments,
    add_damping_argument,
    add_executor_arguments,
    add_kernel_argument,
    add_prop_guard_joints_argument,
    add_properties_argument,
    add_rod_segments_arguments,
    add_spec_argument,
    add_stress_measure_argument,
    check_executor_options,
    check_output_path,
    vehicle_spec,
)


def _common(p: argparse.ArgumentParser) -> None:
    add_spec_argument(p, "table1")
    p.add_argument(
        "--samples",
        type=int,
        default=2000,
        help="number of sampled collision directions (default: %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="direction seed (same seed = same numbers)")
    add_backend_argument(p)
    add_kernel_argument(p)
    add_rod_segments_arguments(p)
    add_bending_arguments(p)
    add_damping_argument(p)
    add_stress_measure_argument(p)
    add_properties_argument(p)
    add_prop_guard_joints_argument(p)
    p.add_argument(
        "--vehicles",
        default="tensegrity,prop_guard",
        help="comma-separated vehicles to run (default: %(default)s, both; the summary pairs them)",
    )
    p.add_argument(
        "--speed", type=float, default=None, help="impact speed m/s (default: the spec's)"
    )
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: all cores)"
    )
    add_executor_arguments(p)
    p.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help="samples per batch: one batched simulate_batch per vehicle (MuJoCo: one threaded "
        "rollout), an item of the executor; 1: sample by sample (default: the backend's, "
        "study.montecarlo.CHUNK_SIZE; the records are the same)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="native threads of a batch in each worker (MuJoCo rollout nthread; default 1)",
    )
    p.add_argument(
        "--out", required=True, help="output directory (resumed if it holds the same study)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--rtol",
        type=float,
        default=None,
        help="node-model relative tolerance (default: the solver's 1e-4)",
    )
    p.add_argument(
        "--atol",
        type=float,
        default=None,
        help="node-model absolute position tolerance, m (velocities x 1e3 m/s; default: the "
        "solver's 1e-7, scaled with the design); a tight --rtol needs a tight --atol too",
    )


SCALE_RTOL = 1e-4
"""Node-model rtol of the scale study (see ``add_commands``)."""


def add_commands(subparsers) -> None:
    study = subparsers.add_parser(
        "study", help="Monte Carlo comparison and scale study (paper Sec. II-B)"
    )
    sub = study.add_subparsers(dest="study_command", required=True)

    mc = sub.add_parser(
        "montecarlo",
        help="tensegrity vs prop guard over sampled wall-collision directions",
        description="Paper Fig. 4: max stress of both vehicles over one octant of collision "
        "directions. Writes DIR/results.jsonl, DIR/summary.json and sphere-map PNGs.",
    )
    _common(mc)
    mc.add_argument(
        "--directions",
        default=None,
        help="CSV of x,y,z collision directions (study frame) to run instead of sampling "
        "(default: sample --samples directions from --seed)",
    )
    mc.set_defaults(func=cmd_montecarlo)

    sc = sub.add_parser(
        "scale",
        help="ratio of prop-guard to tensegrity max stress against scale (Fig. 5)",
        description="Scale both vehicles by s (lengths x s, masses and forces x s^3, materials "
        "fixed) and run the Monte Carlo at each scale.",
    )
    _common(sc)
    # Below s = 1 the fixed wall is stiff against the shrunken vehicle, and rtol 1e-3 misses peaks
    # by up to 27 % at s = 0.1 (measured against rtol 1e-7); 1e-4 holds them within 0.5 %.
    sc.set_defaults(samples=200, rtol=SCALE_RTOL)
    sc.add_argument(
        "--scales", default="0.1,0.2,0.5,1,2,5,10", help="comma-separated scale factors"
    )
    sc.add_argument(
        "--pretension-exponent",
        type=float,
        default=3.0,
        help="pre-tension scales with s^this (3: a force, default; 2: fixed pre-stress; "
        f"allowed [{EXPONENT_RANGE[0]:g}, {EXPONENT_RANGE[1]:g}])",
    )
    sc.add_argument(
        "--wall-exponent",
        type=float,
        default=0.0,
        help="wall stiffness scales with s^this (0: the same wall, default; 1: similar contact; "
        f"allowed [{EXPONENT_RANGE[0]:g}, {EXPONENT_RANGE[1]:g}])",
    )
    sc.add_argument(
        "--prop-guard",
        choices=("scaled", "fixed"),
        default="scaled",
        help="scaled: the prop guard is scaled with the tensegrity (default); fixed: it stays at "
        "scale 1, as the paper's released Monte Carlo script builds it",
    )
    sc.set_defaults(func=cmd_scale)

    cp = sub.add_parser(
        "compare",
        help="per-sample max-stress difference of two study runs (e.g. backends)",
        description="Match samples of two montecarlo output directories by index and vehicle "
        "and report the per-sample difference of max stress (B relative to A).",
    )
    cp.add_argument("a", help="study directory A (reference, e.g. the analytic run)")
    cp.add_argument("b", help="study directory B (e.g. the MuJoCo run of the same seed)")
    cp.add_argument(
        "--measure",
        choices=("elastic", "total"),
        default=None,
        help="compare the max stress in this stress measure (default: the runs' own, which must "
        "agree)",
    )
    cp.add_argument(
        "--out", default=None, help="write the comparison as JSON here (default: print only)"
    )
    cp.set_defaults(func=cmd_compare)


def _config(args, directions=None, spec=None):
    vehicles = tuple(v.strip() for v in args.vehicles.split(",") if v.strip())
    return StudyConfig(
        spec=vehicle_spec(args, spec),
        seed=args.seed,
        vehicles=vehicles,
        stress_measure=args.stress_measure,
        backend=args.backend,
        speed_mps=args.speed,
        directions=None if directions is None else tuple(map(tuple, directions)),
        rtol=args.rtol,
        kernel=args.kernel,
        atol_m=args.atol,
    )


def _factors_text(config) -> str:
    f, g = config.bending_stiffness_factor, config.prop_guard_bending_factor
    return f"bending factor {f:g}" + ("" if g == 1.0 else f", prop guard {g:g}")


def _joints_text(config) -> str:
    return "" if config.centre_straight_joints else ", 8-joint prop guard"


def _beams_text(config) -> str:
    """The rods' layout for a figure title: empty for the paper's."""
    sh = config.spec.shell
    if sh.rod_segments is None and sh.prop_guard_rod_segments is None:
        return ""
    if sh.rod_segments == sh.prop_guard_rod_segments:
        return f", rods as beams N={sh.rod_segments}"
    pg = sh.prop_guard_rod_segments or "paper"
    return f", rods as beams N={sh.rod_segments or 'paper'} (prop guard {pg})"


def cmd_montecarlo(args) -> int:
    check_output_path("--out", args.out, folder=True)
    check_executor_options(args)
    if args.samples < 1:
        raise ValueError(f"--samples = {args.samples} is out of range; allowed: integers >= 1")
    directions = read_directions(args.directions) if args.directions else None
    config = _config(args, directions)
    out = Path(args.out)
    with make_executor(args.executor, args.workers, args.scheduler) as ex:
        res = run_montecarlo(
            config,
            None if directions is not None else args.samples,
            out,
            executor=ex,
            progress=not args.no_progress,
            chunk_size=args.chunk_size,
            threads=args.threads,
        )
    print(summary_text(res.summary))
    print(
        f"wall-clock {res.wall_clock_s:.1f} s on {ex.n_workers} worker(s); results in "
        f"{out / 'results.jsonl'}, "
        f"summary in {out / 'summary.json'}"
    )
    if not args.no_figures and len(config.vehicles) == 2:
        with _figures_after_the_samples(out, res.summary["samples"]):
            png = sphere_maps(
                res.records,
                out / "sphere_maps.png",
                title=f"{config.spec.name}, {args.backend}, {_factors_text(config)}"
                f"{_joints_text(config)}{_beams_text(config)}, {args.stress_measure} stress, "
                f"{count(res.summary['samples'], 'direction')}",
            )
        print(f"figure: {png}")
    return 0


@contextlib.contextmanager
def _figures_after_the_samples(out: Path, samples: int):
    """Ctrl-C while the figures are drawn: every sample is on file by then, so say so, and that
    the same command writes the figures (it finds all samples done and runs none)."""
    try:
        yield
    except KeyboardInterrupt:
        raise KeyboardInterrupt(
            f"interrupted while writing the figures; the samples are all saved "
            f"({count(samples, 'sample')} in {out}): run the same command again to write the "
            "figures (it finds every sample done and runs none)"
        ) from None


def cmd_scale(args) -> int:
    check_output_path("--out", args.out, folder=True)
    check_executor_options(args)
    try:
        scales = [float(s) for s in args.scales.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--scales {args.scales!r} must be comma-separated numbers") from None
    if not scales or any(not (s > 0) for s in scales):
        raise ValueError(f"--scales {args.scales!r}: every scale factor must be > 0")
    if args.samples < 1:
        raise ValueError(f"--samples = {args.samples} is out of range; allowed: integers >= 1")
    check_exponent("--pretension-exponent", args.pretension_exponent)
    check_exponent("--wall-exponent", args.wall_exponent)
    config = _config(args)
    out = Path(args.out)
    with make_executor(args.executor, args.workers, args.scheduler) as ex:
        result = run_scale_study(
            config,
            scales,
            args.samples,
            out,
            pretension_exponent=args.pretension_exponent,
            wall_exponent=args.wall_exponent,
            prop_guard_scaled=args.prop_guard == "scaled",
            executor=ex,
            progress=not args.no_progress,
            chunk_size=args.chunk_size,
            threads=args.threads,
        )
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", result, default=float)
    print(
        f"{'s':>6} {'prop guard MPa':>15} {'tensegrity MPa':>15} {'ratio of means':>15} "
        f"{'median ratio':>13}"
    )
    for r in result["rows"]:
        if r["ratio_of_means"] is None:
            print(f"{r['scale']:6g}  no paired results")
            continue
        print(
            f"{r['scale']:6g} {r['mean_prop_guard_Pa'] / 1e6:15.1f} "
            f"{r['mean_tensegrity_Pa'] / 1e6:15.1f} "
            f"{r['ratio_of_means']:15.2f} {r['median_ratio']:13.2f}"
        )
    print(f"summary in {out / 'summary.json'}")
    if not args.no_figures:
        with _figures_after_the_samples(out, args.samples * len(scales)):
            png = scale_plot(
                result,
                out / "scale.png",
                title=f"scale study: {config.spec.name}, {args.backend}, {_factors_text(config)}"
                f"{_joints_text(config)}{_beams_text(config)}, {args.stress_measure} stress, "
                f"{args.samples} directions per "
                f"scale, pre-tension ~ s^{args.pretension_exponent:g}, wall ~ "
                f"s^{args.wall_exponent:g}, "
                f"prop guard {args.prop_guard}",
            )
        print(f"figure: {png}")
    return 0


def _pct(fraction: float | None) -> str:
    return "-" if fraction is None else f"{fraction * 100:.0f} %"


def cmd_compare(args) -> int:
    check_output_path("--out", args.out)
    recs = []
    for d in (args.a, args.b):
        path = Path(d) / RESULTS_FILE
        if not path.exists():
            raise ValueError(f"{path} not found; give two `study montecarlo --out` directories")
        recs.append(read_results(path))
    if args.measure:
        recs = [in_measure(r, args.measure) for r in recs]
    result = compare_results(*recs)
    if not result:
        raise ValueError(f"no sample is in both {args.a} and {args.b} with finite results")
    for veh, r in result.items():
        print(
            f"{veh}: {count(r['matched'], 'sample')}; |max stress difference| median "
            f"{r['median_abs_rel_diff'] * 100:.2f} %, "
            f"worst {r['worst_abs_rel_diff'] * 100:.2f} % (sample {r['worst_index']}), mean signed "
            f"{r['mean_rel_diff'] * 100:+.2f} %; same member {_pct(r['same_member_fraction'])}, "
            "same node "
            f"{_pct(r['same_node_fraction'])}; means {r['mean_max_stress_Pa'][0] / 1e6:.1f} vs "
            f"{r['mean_max_stress_Pa'][1] / 1e6:.1f} MPa"
        )
    if args.out:
        write_json(args.out, result)
    return 0
