"""The ``tensegrity-mj`` command.

Subcommands live next to the code they drive: this module defines ``wall`` and ``demo`` and
collects the others from ``add_commands(subparsers)`` functions in
``tensegrity_mj.mjcf.cli`` (generate), ``tensegrity_mj.sim.cli`` (drop, render), ``tensegrity_mj.reorient.cli`` (plan, reorient)
and ``tensegrity_mj.study.cli`` (study). Each subcommand sets ``func(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from tensegrity_mj.errors import SpecError

PLUGIN_MODULES = (
    "tensegrity_mj.mjcf.cli",      # generate
    "tensegrity_mj.sim.cli",       # drop, render
    "tensegrity_mj.reorient.cli",  # plan, reorient
    "tensegrity_mj.study.cli",     # study montecarlo, study scale
)


class UserError(Exception):
    """An error caused by the user's input; printed without a traceback."""


def add_spec_argument(p: argparse.ArgumentParser, default: str | None = None) -> None:
    """``--spec``, worded the same everywhere (``default``: a built-in spec name; None: the default vehicle)."""
    p.add_argument("--spec", default=default,
                   help=f"vehicle spec: a TOML file or a built-in name from models/ (default: {default or 'reference_wall'})")


def add_vehicle_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", choices=("tensegrity", "prop_guard"), default="tensegrity",
                   help="the tensegrity vehicle (default) or the paper's prop-guarded comparison vehicle")


def add_backend_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=("analytic", "mujoco"), default="analytic",
                   help="analytic: the paper's node model, Radau (default); mujoco: the generated MJCF")


def add_strict_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when the result is a FAIL (a design check fails, or a re-orientation does not "
                        "reach a takeoff face); without it a completed run exits 0 whatever its verdict")


EXIT_CODES = {0: "the run completed (whatever its verdict, unless --strict)", 1: "--strict and the verdict is FAIL",
              2: "bad input (a field, a file, an option), with the reason", 3: "the simulation failed (unstable, diverged)",
              130: "interrupted (Ctrl-C); a study says what it kept"}
"""The command's exit codes, one rule for every subcommand (README, "Exit codes")."""


def add_bending_arguments(p: argparse.ArgumentParser) -> None:
    """``--bending-stiffness-factor`` (the tensegrity's joints) and ``--prop-guard-bending-factor``."""
    p.add_argument("--bending-stiffness-factor", type=float, default=1.0, metavar="F",
                   help="multiply the tensegrity's joint stiffness and damping by F (1: the paper's equations; "
                        "16: what the paper's released collision code simulates); the prop guard is left alone")
    p.add_argument("--prop-guard-bending-factor", type=float, default=1.0, metavar="G",
                   help="multiply the prop guard's joint stiffness and damping by G (default 1, as in the "
                        "paper's released code)")


def add_stress_measure_argument(p: argparse.ArgumentParser, default: str | None = "elastic") -> None:
    """``--stress-measure elastic|total`` (docs/stress.md); ``default=None`` lets the command take
    the measure of the run it reads (``render --trajectory``)."""
    p.add_argument("--stress-measure", choices=("elastic", "total"), default=default,
                   help="stress the checks judge with: elastic (default: Hooke forces and the rod's elastic "
                        "curvature with its true E I, as the paper's figures) or total (Eq. BendingStress "
                        "literally: the simulated moment with its damper, and the member dampers); reports "
                        "carry both" + ("" if default else "; default: the saved report's, else elastic"))


def add_collision_options(p: argparse.ArgumentParser, measure_default: str | None = "elastic") -> None:
    """The options every collision command (``wall``, ``drop``, ``render``) shares: the vehicle,
    the backend and its step, the bending factors, the damping and the stress measure."""
    add_spec_argument(p)
    add_vehicle_argument(p)
    add_backend_argument(p)
    add_bending_arguments(p)
    add_damping_argument(p)
    add_stress_measure_argument(p, measure_default)
    add_timestep_argument(p)


def add_damping_argument(p: argparse.ArgumentParser) -> None:
    """``--damping paper|material|ZETA`` for strings, rods and joints alike (docs/damping.md)."""
    p.add_argument("--damping", default=None, metavar="CHOICE",
                   help="member and joint damping for strings, rods and joints: paper (the paper's rule), "
                        "material (the catalog's damping ratios) or a damping ratio zeta, e.g. 0.05 "
                        "(default: the spec's [damping] table, else paper)")


def note_unused_factor(args) -> None:
    """A one-vehicle command whose other vehicle's bending factor was given: say it does nothing
    (the factors are scoped per vehicle, docs/stress.md)."""
    import sys
    unused = {"prop_guard": ("--bending-stiffness-factor", args.bending_stiffness_factor),
              "tensegrity": ("--prop-guard-bending-factor", args.prop_guard_bending_factor)}[args.vehicle]
    if unused[1] != 1.0:
        print(f"note: {unused[0]} {unused[1]:g} does not apply to the {args.vehicle.replace('_', ' ')} "
              f"(use {'--prop-guard-bending-factor' if args.vehicle == 'prop_guard' else '--bending-stiffness-factor'})",
              file=sys.stderr)


def add_timestep_argument(p: argparse.ArgumentParser) -> None:
    """``--timestep S``: the MuJoCo physics step (what an instability message asks to reduce)."""
    p.add_argument("--timestep", type=float, default=None, metavar="S",
                   help="MuJoCo backend: physics step in s (default: the backend's rule, about 4e-6 s; an "
                        "unstable run says which to try)")


def backend_options(args) -> dict:
    """The backend options a command's flags ask for (``--timestep`` is MuJoCo's)."""
    step = getattr(args, "timestep", None)
    if step is None:
        return {}
    if args.backend != "mujoco":
        raise ValueError(f"--timestep {step:g} applies to the MuJoCo backend; the node model ({args.backend}) "
                         "chooses its own steps (add --backend mujoco, or drop --timestep)")
    if not (step > 0 and step < 1e-2):
        raise ValueError(f"--timestep = {step!r} s is out of range; allowed (0, 0.01) s")
    return {"timestep": float(step)}


def with_damping(spec, choice: str | None):
    """The spec with ``--damping`` applied to every member kind (None: unchanged)."""
    if choice is None:
        return spec
    from tensegrity_mj.spec import DampingSpec, parse_damping_choice
    return spec.replace(damping=DampingSpec.uniform(parse_damping_choice(choice, "--damping")))


def _load_plugins(sub) -> None:
    for name in PLUGIN_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and name.startswith(exc.name):
                continue                      # that part of the package is not installed/written yet
            raise
        mod.add_commands(sub)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tensegrity-mj",
        description="MuJoCo sandbox for collision-resilient tensegrity aerial vehicles (paper Secs. II-IV)")
    sub = parser.add_subparsers(dest="command", required=True)

    from tensegrity_mj.cli.collision import add_wall_command, add_demo_command
    add_wall_command(sub)
    add_demo_command(sub)
    _load_plugins(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (SpecError, UserError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:      # output folder not writable, a file where a folder should be, ...
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"error: cannot read or write a file{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:   # Ctrl-C: say what was kept (a sweep's message says how to resume)
        print(f"\n{exc}" if str(exc) else "\ninterrupted", file=sys.stderr)
        return 130
    except RuntimeError as exc:   # SimulationError and friends: say what happened, no traceback
        if type(exc).__name__.endswith("Error") and type(exc).__module__.startswith("tensegrity_mj"):
            print(f"error: {exc}", file=sys.stderr)
            return 3
        raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
