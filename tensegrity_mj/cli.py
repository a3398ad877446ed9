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

from .spec import SpecError

PLUGIN_MODULES = (
    "tensegrity_mj.mjcf.cli",      # generate
    "tensegrity_mj.sim.cli",       # drop, render
    "tensegrity_mj.reorient.cli",  # plan, reorient
    "tensegrity_mj.study.cli",     # study montecarlo, study scale
)


class UserError(Exception):
    """An error caused by the user's input; printed without a traceback."""


def add_spec_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--spec", default=None,
                   help="vehicle spec TOML (or a name in models/); default: models/reference_wall.toml")


def add_bending_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bending-stiffness-factor", type=float, default=1.0,
                   help="multiply joint stiffness and damping (1: paper's equations; 16: paper's released code)")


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

    from .collision import add_wall_command, add_demo_command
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
    except RuntimeError as exc:   # SimulationError and friends: say what happened, no traceback
        if type(exc).__name__.endswith("Error") and type(exc).__module__.startswith("tensegrity_mj"):
            print(f"error: {exc}", file=sys.stderr)
            return 3
        raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
