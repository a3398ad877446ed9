"""``tensegrity-mj validate``: the paper's four experiments as probabilities of failure over the
best estimates' scatter (:mod:`tensegrity_mj.study.uncertainty`, docs/validation.md)."""

from __future__ import annotations

import datetime
import time

from ..jsonio import write_json
from ..runner.provenance import code_version
from ..runner.sweep import make_executor
from ..spec import load_spec
from ..study import uncertainty
from ..study.validation import EXPERIMENTS
from .options import (
    add_executor_arguments,
    add_kernel_argument,
    add_node_tolerance_arguments,
    add_spec_argument,
    backend_options,
    check_executor_options,
    check_output_path,
)


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "validate",
        help="the paper's four experiments: predicted probability of failure over the best "
        "estimates' scatter",
        description="Draw N joint samples of the uncertain inputs (the catalog's best-estimate "
        "distributions and models/prediction_inputs.toml), run every (sample, attitude) pair of "
        "each experiment at its height or speed (resumable, --executor dask), and report p_fail "
        "with a 90 %% interval, the first component to fail, a fragility curve and the inputs "
        "that drive each prediction (docs/validation.md).",
    )
    add_spec_argument(p, "experimental_vehicle")
    p.add_argument(
        "--samples",
        type=int,
        default=128,
        help="property samples N (default 128); a Sobol study's folder extends: a larger N resumes "
        "it and runs only the new samples",
    )
    p.add_argument("--attitudes", type=int, default=24, help="attitudes M (default 24)")
    p.add_argument(
        "--rod-segments",
        type=int,
        default=None,
        metavar="K",
        help="rods as beams of K pieces, both vehicles (default: the paper's lumped layout)",
    )
    p.add_argument(
        "--damping",
        choices=("material", "paper"),
        default="material",
        help="material (the sampled damping ratios) or paper (the paper's rule) (default: "
        "material)",
    )
    p.add_argument(
        "--string-law",
        choices=("catalog", "linear"),
        default="catalog",
        help="the strings' law: catalog (the line's tabulated law with its break data; a line "
        "without one runs linear) or linear (Table I's law at the best-estimate modulus) "
        "(default: catalog)",
    )
    p.add_argument("--seed", type=int, default=0, help="sampling and attitude seed (default 0)")
    p.add_argument(
        "--sampling",
        choices=uncertainty.SAMPLING_METHODS,
        default="sobol",
        help="sobol (scrambled Sobol; N a power of 2 balances it) or lhs (Latin hypercube) "
        "(default: sobol)",
    )
    p.add_argument(
        "--experiments",
        default="abcd",
        help="which experiments, e.g. ab (default abcd, all four)",
    )
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    add_executor_arguments(p)
    add_kernel_argument(p)
    add_node_tolerance_arguments(
        p,
        uncertainty.VALIDATION_TOLERANCE,
        why="; p_fail moves by at most 0.01 from the solver's 1e-4, at a third to half the "
        "cost: docs/validation.md",
    )
    p.add_argument("--out", required=True, help="output folder (the runs; resumed if it exists)")
    p.add_argument("--json", required=True, metavar="OUT", help="the experiments' predictions")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figure", action="store_true", help="skip DIR/fragility.png")
    p.set_defaults(func=cmd_validate, backend="analytic")


def cmd_validate(args) -> int:
    check_executor_options(args)
    uncertainty.check_count(args.samples, "--samples")
    uncertainty.check_count(args.attitudes, "--attitudes")
    if args.rod_segments is not None:
        uncertainty.check_count(args.rod_segments, "--rod-segments")
    keys = tuple(args.experiments)
    known = [e.key for e in EXPERIMENTS]
    if not keys or any(k not in known for k in keys):
        raise ValueError(f"--experiments = {args.experiments!r}: allowed letters {''.join(known)}")
    out = check_output_path("--out", args.out, folder=True)
    json_out = check_output_path("--json", args.json)
    spec = load_spec(args.spec)
    t0 = time.perf_counter()
    with make_executor(args.executor, args.workers, args.scheduler) as executor:
        result = uncertainty.run_study(
            spec, samples=args.samples, attitudes=args.attitudes, seed=args.seed,
            sampling=args.sampling, rod_segments=args.rod_segments, damping=args.damping,
            string_law=args.string_law,
            out_dir=out, executor=executor, progress=not args.no_progress,
            options=backend_options(args), experiments=keys,
        )  # fmt: skip
    wall_s = time.perf_counter() - t0
    meta = {
        "date": datetime.date.today().isoformat(),
        "code_version": code_version(),
        "spec": spec.name,
        "properties": result["properties"],
        "string_law": result["string_law"],
        "rod_segments": result["rod_segments"],
        "damping": result["damping"],
        "sampling": result["sampling"],
        "seed": result["seed"],
        "wall_clock_s": wall_s,
    }
    write_json(
        json_out, {"experiments": [uncertainty.json_entry(s) for s in result["summaries"]], **meta}
    )
    write_json(
        out / "summary.json",
        {
            **meta,
            "summaries": result["summaries"],
            "inputs": result["inputs"],
            "samples": result["samples"],
        },
    )
    (out / "table.md").write_text(
        uncertainty.table_markdown(result)
        + "\n\n"
        + uncertainty.sensitivity_markdown(result)
        + "\n\n"
        + uncertainty.inputs_markdown(result)
        + "\n"
    )
    print(uncertainty.table_markdown(result))
    print()
    print(uncertainty.sensitivity_markdown(result))
    if not args.no_figure:
        print(f"wrote {uncertainty.plot_fragility(result, out / 'fragility.png')}")
    print(f"wrote {json_out}, {out / 'summary.json'}, {out / 'table.md'} ({wall_s:.1f} s)")
    return 0
