"""The ``tensegrity-mj`` command: one parser, one module per group of subcommands.

- :mod:`.options`: the options the subcommands share, defined once;
- :mod:`.collision_commands`: ``wall``, ``demo``, ``drop`` and ``render``;
- :mod:`.generate`: ``generate`` (MJCF of a spec);
- :mod:`.reorient`: ``plan`` and ``reorient``;
- :mod:`.study`: ``study montecarlo``, ``study scale`` and ``study compare``;
- :mod:`.mission`: ``mission`` and ``mission-batch`` (the forest mission, Sec. IV-D);
- :mod:`.design`: ``design`` (the component screen, docs/design.md);
- :mod:`.validate`: ``validate`` (the paper's experiments over the properties' scatter).

Every subcommand sets ``func(args) -> int``; :func:`main` turns the package's exceptions into the
exit codes of :data:`.options.EXIT_CODES` (0 done, 1 ``--strict`` FAIL, 2 bad input, 3 the
simulation failed or the video could not be made, 130 interrupted). Options that were typed are
in ``args.given`` (``{dest: "--flag"}``), so a command can refuse two that do not go together.
"""

from __future__ import annotations

import argparse
import gc
import sys

from .. import __version__
from ..errors import RenderError, SimulationError, SpecError, UserError
from . import collision_commands, design, generate, mission, reorient, study, validate
from .options import (
    CommandParser,
    TopHelpFormatter,
    exit_codes_text,
    name_the_option,
    typed_options,
)


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog="tensegrity-mj",
        description="MuJoCo sandbox for collision-resilient tensegrity aerial vehicles "
        "(paper Secs. II-IV)",
        epilog=exit_codes_text(),
        formatter_class=TopHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"tensegrity-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    collision_commands.add_commands(sub)  # wall, demo, drop, render
    generate.add_commands(sub)
    reorient.add_commands(sub)  # plan, reorient
    study.add_commands(sub)
    mission.add_commands(sub)  # mission, mission-batch
    design.add_commands(sub)
    validate.add_commands(sub)  # validate (the experiments over the properties' scatter)
    return parser


def _chosen_subparser(parser: argparse.ArgumentParser, args) -> argparse.ArgumentParser:
    """The innermost subcommand's parser (``study scale``'s for ``study scale ...``)."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        name = None if sub is None else getattr(args, sub.dest, None)
        if name is None:
            return parser
        parser = sub.choices[name]


def _freeze_imports() -> None:
    """Move the objects alive now (the imported libraries': NumPy, SciPy, Numba, MuJoCo,
    Matplotlib, some 150 000) out of the cyclic garbage collector's sight, once per process.
    Every full collection walks them otherwise: about 1 ms a collection, and a study case's
    analysis triggers about one (docs/stress.md, "The refinement compiled"). They live as long as
    the process; nothing is computed differently. Once only (nothing frozen yet): a second call
    (a test calling :func:`main` again) would also pin whatever the first run left."""
    if gc.get_freeze_count() == 0:  # no gc.collect() first: 60 ms at start-up, nothing to free
        gc.freeze()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the subcommand's usage line, not the top level's
        _chosen_subparser(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}")
    args.given = typed_options(build_parser(), argv)
    _freeze_imports()
    try:
        return int(args.func(args) or 0)
    except (SpecError, UserError, ValueError) as exc:
        print(f"error: {name_the_option(str(exc), args)}", file=sys.stderr)
        return 2
    except OSError as exc:  # output folder not writable, a file where a folder should be, ...
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"error: cannot read or write a file{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except (
        KeyboardInterrupt
    ) as exc:  # Ctrl-C: say what was kept (a sweep's message says how to resume)
        print(f"\n{exc}" if str(exc) else "\ninterrupted", file=sys.stderr)
        return 130
    except SimulationError as exc:  # unstable or diverged: say what happened and what to change
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except RenderError as exc:  # no off-screen GL: every other output is written by now
        print(f"error: no video written: {exc}", file=sys.stderr)
        return 3
