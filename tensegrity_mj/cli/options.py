"""Options every ``tensegrity-mj`` subcommand shares, each defined once with its help text.

A command module adds the options it needs (``add_spec_argument``, ``add_collision_options``, ...)
and turns parsed flags into library objects (``backend_options``); a design-knob flag only edits
the spec (``vehicle_spec``: every knob is a spec field, ``network.build_network`` reads nothing
else); the exit-code rule is :data:`EXIT_CODES`.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

from ..analytic.kernels import KERNELS
from ..backends import BACKENDS, DEFAULT_BACKEND, make_options
from ..errors import UserError
from ..frames import parse_attitude
from ..jsonio import write_json
from ..properties import ALLOWABLE, PROPERTY_SETS, with_properties
from ..runner import dask_executor  # noqa: F401  (registers "dask"; Dask itself loads only when used)
from ..runner.sweep import EXECUTORS
from ..spec import (
    MAX_ROD_SEGMENTS,
    PROP_GUARD_JOINT_LAYOUTS,
    STRING_DAMPING_LAWS,
    STRING_LAWS,
    VehicleSpec,
    load_spec,
)
from ..viz.video import VIDEO_SUFFIXES


def typed_options(parser: argparse.ArgumentParser, argv: list[str]) -> dict[str, str]:
    """The options the user typed in ``argv``, as ``{dest: "--flag"}`` (the long flag).

    ``parser`` must be a fresh parser that is not used again: every default of it and of its
    subparsers is suppressed, so a second parse leaves out whatever was not typed (a default of
    None cannot tell "not given" from "given", e.g. ``--scenario wall`` with ``--trajectory``).
    """
    flags: dict[str, str] = {}
    todo = [parser]
    while todo:
        p = todo.pop()
        p._defaults.clear()  # set_defaults(func=..., samples=...)
        for action in p._actions:
            action.default = argparse.SUPPRESS
            if action.option_strings:
                long = [o for o in action.option_strings if o.startswith("--")]
                flags.setdefault(action.dest, (long or action.option_strings)[0])
            if isinstance(action, argparse._SubParsersAction):
                todo.extend(action.choices.values())
    given = vars(parser.parse_args(argv))
    return {dest: flags[dest] for dest in given if dest in flags}


def given(args: argparse.Namespace, dest: str) -> bool:
    """Whether the user typed the option of ``dest`` (``args.given``, set by ``main``)."""
    return dest in getattr(args, "given", {})


def flag(args: argparse.Namespace, dest: str) -> str:
    """The long flag of the option ``dest`` (``--find-limit``; ``--output`` for ``-o``)."""
    return getattr(args, "given", {}).get(dest, "--" + dest.replace("_", "-"))


FIELD_OPTIONS = (
    (r"\bspeed_mps\b", "speed"),
    (r"\bduration_s\b", "duration"),
    (r"^safety factor\b", "safety_factor"),
    (r"^drop search rtol\b", "rtol"),
    (r"^drop search (range|h_min_m)\b", "h_min"),
    (r"^drop search (range|h_max_m)\b", "h_max"),
    (r"^number of attitudes\b", "attitudes"),
    (r"^max_time_s\b", "max_time"),
    (r"^push_N\b", "push"),
    (r"^zeta_r\b", "zeta"),
    (r"^omega_r", "omega"),
    (r"^trajectory_time_s\b", "trajectory_time"),
    (r"^fps\b", "fps"),
    (r"^slowmo\b", "slowmo"),
    (r"^rtol\b", "rtol"),
    (r"^atol_m\b", "atol"),
)
"""A lower layer's field (a regular expression on its message) and the option that sets it."""


def name_the_option(message: str, args: argparse.Namespace) -> str:
    """``message`` (from a layer that names its own field, ``scenario speed_mps = -2.0 ...``)
    with the option the user typed in front (``--speed -2: ...``), so the user sees what to
    change; unchanged when it names an option already or the field came from elsewhere (the
    spec)."""
    if "--" in message:
        return message
    for pattern, dest in FIELD_OPTIONS:
        if given(args, dest) and re.search(pattern, message):
            return f"{flag(args, dest)} {getattr(args, dest)}: {message}"
    return message


def refuse_together(args: argparse.Namespace, dest: str, others, why: str) -> None:
    """A ``UserError`` naming both options when ``dest`` and any of ``others`` were typed (one of
    them would be ignored silently); ``why`` says what the first one does instead."""
    if not given(args, dest):
        return
    for other in others:
        if given(args, other):
            raise UserError(
                f"{flag(args, other)} does not apply with {flag(args, dest)} ({why}); "
                f"drop one of them"
            )


def check_output_path(option: str, path, *, folder: bool = False) -> Path | None:
    """Refuse an output the command could not write, before any work: ``path`` (a file, or with
    ``folder`` the folder the outputs go into) must be creatable, i.e. its nearest existing
    ancestor is a folder this process can create files in (tried with a temporary file that is
    deleted at once; nothing else is created). None passes (the option was not given).

    Every command checks each of its output options (``--out``, ``--video``, ``--json``, ``-o``,
    ``--figure``) with this first, so a bad path costs no simulation."""
    if path is None:
        return None
    p = Path(path)
    if str(path).strip() == "":
        raise UserError(f"{option} is empty; give a {'folder' if folder else 'file'} name")
    if folder and p.exists() and not p.is_dir():
        raise UserError(f"{option} {path} is a file; give a folder for the outputs")
    if not folder and p.is_dir():
        raise UserError(f"{option} {path} is a folder; give a file name")
    existing = p if folder else p.parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UserError(f"{option} {path} cannot be written: {existing} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise UserError(
            f"{option} {path} cannot be written: no new file can be made in {existing} "
            f"({exc.strerror or exc})"
        ) from None
    return p


def refuse_unless(args: argparse.Namespace, dest: str, others, why: str) -> None:
    """A ``UserError`` when any of ``others`` was typed without ``dest`` (it would be ignored)."""
    if given(args, dest):
        return
    for other in others:
        if given(args, other):
            raise UserError(
                f"{flag(args, other)} applies only with {flag(args, dest)} ({why}); add "
                f"{flag(args, dest)} or drop {flag(args, other)}"
            )


def attitude_option(args: argparse.Namespace, dest: str = "attitude"):
    """The rotation matrix ``--attitude`` gives, or None when it was left out (the command's
    default); an empty or blank value is refused rather than read as (0, 0, 0)."""
    text = getattr(args, dest, None)
    if text is None:
        return None
    if not str(text).replace(",", " ").strip():
        raise UserError(
            f"{flag(args, dest)} {text!r} is empty; give name=degrees, e.g. yaw=-90,roll=45 "
            "(names: yaw, pitch, roll), or leave the option out for the default"
        )
    try:
        return parse_attitude(text)
    except ValueError as exc:
        raise UserError(f"{flag(args, dest)}: {exc}") from None


def check_video_option(path, option: str = "--video") -> Path | None:
    """``--video``: an MP4 name (.mp4, .m4v, .mov) in a folder that can be written (None: no
    video asked for)."""
    if path is None:
        return None
    if Path(path).suffix.lower() not in VIDEO_SUFFIXES:
        raise UserError(
            f"{option} {path} must end in .mp4 (or {', '.join(VIDEO_SUFFIXES[1:])}): videos are "
            "H.264 through ffmpeg"
        )
    return check_output_path(option, path)


def check_executor_options(args: argparse.Namespace) -> None:
    """``--workers`` (integers >= 1) and the executor it sizes: ``--executor serial`` runs one
    sample at a time in this process, so a worker count there would be ignored."""
    workers = getattr(args, "workers", None)
    if workers is not None and not workers >= 1:
        raise UserError(f"--workers = {workers!r} is out of range; allowed: integers >= 1")
    if getattr(args, "executor", None) == "serial" and given(args, "workers"):
        raise UserError(
            f"--workers {workers} does not apply with --executor serial (one sample at a time, "
            "in this process); drop --workers, or use --executor local for a process pool"
        )


_FLAG_ACTIONS = (
    argparse._StoreTrueAction,
    argparse._StoreFalseAction,
    argparse._StoreConstAction,
    argparse._CountAction,
    argparse._HelpAction,
    argparse._VersionAction,
)


def shows_default(action: argparse.Action) -> bool:
    """Whether an option's help must name its default: every option that takes a value and is
    not required (a flag is off unless given; a positional or required option has no default)."""
    return (
        bool(action.option_strings)
        and not action.required
        and not isinstance(action, _FLAG_ACTIONS)
        and action.default is not argparse.SUPPRESS
        and action.help is not argparse.SUPPRESS
    )


class HelpFormatter(argparse.HelpFormatter):
    """Every value option's help ends with its default: help text that says nothing of a default
    gets " (default: VALUE)"; help that speaks of it already (an option whose default is None
    says there what None means, e.g. "default: the spec's") is left as written. The walk over
    every subcommand in tests/test_cli.py holds both to the parser's actual defaults."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if shows_default(action) and action.default is not None and "default" not in text:
            text += " (default: %(default)s)"
        return text


class CommandParser(argparse.ArgumentParser):
    """The parser of ``tensegrity-mj`` and every subcommand (``add_subparsers`` makes its
    subparsers of the same class): :class:`HelpFormatter` unless told otherwise."""

    def __init__(self, *args, formatter_class=HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)


class TopHelpFormatter(argparse.RawDescriptionHelpFormatter, HelpFormatter):
    """The top-level help: the epilog's table of exit codes keeps its lines."""


def exit_codes_text() -> str:
    """The exit-code table of the top-level ``--help`` (:data:`EXIT_CODES`)."""
    return "exit codes:\n" + "\n".join(
        f"  {code:<4} {meaning}" for code, meaning in EXIT_CODES.items()
    )


def add_spec_argument(p: argparse.ArgumentParser, default: str | None = None) -> None:
    """``--spec``, worded the same everywhere (``default``: a built-in spec name; None: the default
    vehicle)."""
    p.add_argument(
        "--spec",
        default=default,
        help="vehicle spec: a TOML file or a built-in name from models/ "
        f"(default: {default or 'reference_wall'})",
    )


def add_vehicle_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vehicle",
        choices=("tensegrity", "prop_guard"),
        default="tensegrity",
        help="the tensegrity vehicle (default) or the paper's prop-guarded comparison vehicle",
    )


def add_backend_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--backend",
        choices=tuple(BACKENDS),
        default=DEFAULT_BACKEND,
        help="; ".join(
            f"{name}: {b.description}" + (" (default)" if name == DEFAULT_BACKEND else "")
            for name, b in BACKENDS.items()
        ),
    )


def add_strict_argument(p: argparse.ArgumentParser, fail: str) -> None:
    """``--strict``: exit 1 on this command's FAIL, which ``fail`` says (e.g. "any design check
    of the report fails")."""
    p.add_argument(
        "--strict",
        action="store_true",
        help=f"exit 1 on a FAIL: {fail}; without --strict a completed run exits 0 whatever its "
        "verdict",
    )


def add_executor_arguments(p: argparse.ArgumentParser) -> None:
    """``--executor local|serial|dask`` and ``--scheduler ADDRESS`` for every sweep
    (docs/cluster.md); ``--workers`` stays with each command, whose default differs."""
    p.add_argument(
        "--executor",
        choices=tuple(EXECUTORS),
        default="local",
        help="where samples run: local (a process pool of --workers processes, default), serial "
        "(in this process) or dask (Dask distributed: a local cluster of --workers processes, or "
        "the cluster at --scheduler; pip install tensegrity-mj[cluster]; docs/cluster.md)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="with --executor dask: the running Dask scheduler to use, tcp://HOST:8786 or the "
        "JSON file `dask scheduler --scheduler-file` writes (default: start a local cluster)",
    )


EXIT_CODES = {
    0: "the run completed (whatever its verdict, unless --strict)",
    1: "--strict and the verdict is FAIL",
    2: "bad input (a field, a file, an option), with the reason",
    3: "the simulation failed (unstable, diverged), or the video asked for could not be made (no "
    "off-screen OpenGL: the message says what is missing; every other output is written)",
    130: "interrupted (Ctrl-C); a study says what it kept",
}
"""The command's exit codes, one rule for every subcommand (README, "Exit codes")."""


def add_bending_arguments(p: argparse.ArgumentParser) -> None:
    """``--bending-stiffness-factor`` (the tensegrity's joints) and
    ``--prop-guard-bending-factor``: the spec's ``[bending]`` factors (:func:`with_bending`)."""
    p.add_argument(
        "--bending-stiffness-factor",
        type=float,
        default=None,
        metavar="F",
        help="multiply the tensegrity's joint stiffness and damping by F (1: the paper's "
        "equations; 16: what the paper's released collision code simulates); the prop guard is "
        "left alone (default: the spec's [bending] bending_stiffness_factor, else 1)",
    )
    p.add_argument(
        "--prop-guard-bending-factor",
        type=float,
        default=None,
        metavar="G",
        help="multiply the prop guard's joint stiffness and damping by G (default: the spec's "
        "[bending] prop_guard_bending_factor, else 1, as in the paper's released code)",
    )


def add_prop_guard_joints_argument(p: argparse.ArgumentParser) -> None:
    """``--prop-guard-joints 10|8``: the spec's ``bending.prop_guard_joints``."""
    p.add_argument(
        "--prop-guard-joints",
        type=int,
        choices=PROP_GUARD_JOINT_LAYOUTS,
        default=None,
        help="prop-guard centre: 10 joints (a straight joint per rod) or the 8-joint layout "
        "(default: the spec's [bending] prop_guard_joints, else 10)",
    )


def with_bending(spec: VehicleSpec, args) -> VehicleSpec:
    """The spec with ``--bending-stiffness-factor``, ``--prop-guard-bending-factor`` and
    ``--prop-guard-joints`` applied to its ``[bending]`` table (those not given: unchanged)."""
    changes = {
        key: getattr(args, key)
        for key in ("bending_stiffness_factor", "prop_guard_bending_factor", "prop_guard_joints")
        if getattr(args, key, None) is not None
    }
    return spec.with_bending(**changes) if changes else spec


def vehicle_spec(args, spec: VehicleSpec | None = None) -> VehicleSpec:
    """The spec the command's flags describe: ``--spec`` (or ``spec``) with every design-knob flag
    the command has applied to it, damping, rods as beams, bending factors, prop-guard joints and
    ``--structure-mass`` (a flag not given leaves the spec's value)."""
    spec = load_spec(args.spec) if spec is None else spec
    spec = with_damping(
        spec, getattr(args, "damping", None), getattr(args, "string_damping_law", None)
    )
    spec = with_bending(with_rod_segments(spec, args), args)
    if getattr(args, "string_law", None) is not None:
        spec = spec.with_string_law(args.string_law, "--string-law")
    mass = getattr(args, "structure_mass", None)
    spec = spec if mass is None else spec.with_structure_mass(mass, "--structure-mass")
    return with_properties(spec, getattr(args, "properties", None) or ALLOWABLE)


def add_properties_argument(p: argparse.ArgumentParser) -> None:
    """``--properties allowable|best-estimate`` (``tensegrity_mj.properties``)."""
    p.add_argument(
        "--properties",
        choices=PROPERTY_SETS,
        default=ALLOWABLE,
        help="material property set: allowable (the catalog's lower-bound allowables with the "
        "spec's safety factors: the paper's design checks) or best-estimate (the catalog's best "
        "estimates at safety factor 1, dynamic buckling, the quadcopter rods' clamped length "
        "stiffened: a prediction; docs/validation.md); the report records it",
    )


def add_stress_measure_argument(
    p: argparse.ArgumentParser, default: str | None = "elastic"
) -> None:
    """``--stress-measure elastic|total`` (docs/stress.md); ``default=None`` lets the command take
    the measure of the run it reads (``render --trajectory``)."""
    p.add_argument(
        "--stress-measure",
        choices=("elastic", "total"),
        default=default,
        help="stress the checks judge with: elastic (default: Hooke forces and the rod's elastic "
        "curvature with its true E I, as the paper's figures) or total (Eq. BendingStress "
        "literally: the simulated moment with its damper, and the member dampers); reports "
        "carry both" + ("" if default else "; default: the saved report's, else elastic"),
    )


def add_collision_options(
    p: argparse.ArgumentParser, measure_default: str | None = "elastic"
) -> None:
    """The options every collision command (``wall``, ``drop``, ``render``) shares: the vehicle,
    the backend and its step, rods as beams, the bending factors, the damping and the stress
    measure."""
    add_spec_argument(p)
    add_vehicle_argument(p)
    add_backend_argument(p)
    add_rod_segments_arguments(p)
    add_bending_arguments(p)
    add_damping_argument(p)
    add_stress_measure_argument(p, measure_default)
    add_properties_argument(p)
    add_timestep_argument(p)
    add_kernel_argument(p)
    add_node_tolerance_arguments(p)


def add_rod_segments_arguments(p: argparse.ArgumentParser) -> None:
    """``--rod-segments N`` and ``--prop-guard-rod-segments M``: rods as beams (docs/beams.md,
    ``shell.rod_segments``); applied to the spec by :func:`with_rod_segments`."""
    p.add_argument(
        "--rod-segments",
        default=None,
        metavar="N",
        help="rods as beams: split every rod of both vehicles into at least N pieces "
        f"(1..{MAX_ROD_SEGMENTS}) with a bending joint E I / l_v at every interior node; "
        "'paper': the paper's layout (default: the spec's shell.rod_segments, else the paper's "
        "layout)",
    )
    p.add_argument(
        "--prop-guard-rod-segments",
        default=None,
        metavar="M",
        help="the prop guard's own count (1..256 or 'paper'; default: the same as "
        "--rod-segments, else the spec's shell.prop_guard_rod_segments)",
    )


def _segment_count(option: str, text: str) -> int | None:
    """A ``--rod-segments``-style value: an integer in [1, MAX_ROD_SEGMENTS], or "paper" (None:
    the paper's layout)."""
    if str(text).strip().lower() == "paper":
        return None
    try:
        value = int(str(text).strip())
    except ValueError:
        value = None
    if value is None or not 1 <= value <= MAX_ROD_SEGMENTS:
        raise ValueError(
            f"{option} = {text!r} is out of range; allowed: an integer in "
            f"[1, {MAX_ROD_SEGMENTS}], or 'paper' for the paper's layout"
        )
    return value


def with_rod_segments(spec, args):
    """The spec with ``--rod-segments`` / ``--prop-guard-rod-segments`` applied (neither given:
    unchanged). The counts land in ``spec.shell``, so every report, trajectory and study
    configuration that records the spec records them, and results of different counts never
    share a configuration key."""
    tensegrity = getattr(args, "rod_segments", None)
    prop_guard = getattr(args, "prop_guard_rod_segments", None)
    if tensegrity is None and prop_guard is None:
        return spec
    n = (
        spec.shell.rod_segments
        if tensegrity is None
        else _segment_count("--rod-segments", tensegrity)
    )
    if prop_guard is not None:
        m = _segment_count("--prop-guard-rod-segments", prop_guard)
    elif tensegrity is not None:
        m = n
    else:
        m = spec.shell.prop_guard_rod_segments
    return spec.with_rod_segments(n, prop_guard=m)


def add_damping_argument(p: argparse.ArgumentParser) -> None:
    """``--damping paper|material|ZETA`` for strings, rods and joints alike (docs/damping.md)."""
    p.add_argument(
        "--damping",
        default=None,
        metavar="CHOICE",
        help="member and joint damping for strings, rods and joints: paper (the paper's rule), "
        "material (the catalog's damping ratios) or a damping ratio zeta, e.g. 0.05 "
        "(default: the spec's [damping] table, else paper)",
    )
    p.add_argument(
        "--string-damping-law",
        choices=STRING_DAMPING_LAWS,
        default=None,
        help="how string dampers act: paper (c dL/dt, slack or not, the paper's Eq. for D_ij) or "
        "cable (only while taut, capped by the spring force: MuJoCo's cable tendon, 4.1 and "
        "later; docs/damping.md) (default: the spec's [damping] string_law, else paper)",
    )
    p.add_argument(
        "--string-law",
        choices=STRING_LAWS,
        default=None,
        help="the strings' material law: linear (Table I's T = EA (L - L0) / L0, the paper's) or "
        "catalog (the string material's tabulated [<material>.law]: loading curve, permanent "
        "set, break; docs/string_laws.md) (default: the spec's shell.string_law, else linear)",
    )


def note_unused_factor(args) -> None:
    """A one-vehicle command whose other vehicle's bending factor was given: say it does nothing
    (the factors are scoped per vehicle, docs/stress.md)."""
    unused = {
        "prop_guard": ("--bending-stiffness-factor", args.bending_stiffness_factor),
        "tensegrity": ("--prop-guard-bending-factor", args.prop_guard_bending_factor),
    }[args.vehicle]
    if unused[1] not in (None, 1.0):
        print(
            f"note: {unused[0]} {unused[1]:g} does not apply to the "
            f"{args.vehicle.replace('_', ' ')} (use "
            + (
                "--prop-guard-bending-factor"
                if args.vehicle == "prop_guard"
                else "--bending-stiffness-factor"
            )
            + ")",
            file=sys.stderr,
        )


def add_timestep_argument(p: argparse.ArgumentParser) -> None:
    """``--timestep S``: the MuJoCo physics step (what an instability message asks to reduce)."""
    p.add_argument(
        "--timestep",
        type=float,
        default=None,
        metavar="S",
        help="MuJoCo backend: physics step in s (default: the backend's rule, about 4e-6 s; an "
        "unstable run says which to try)",
    )


def add_kernel_argument(p: argparse.ArgumentParser) -> None:
    """``--kernel numba|numpy``: the node model's implementation (docs/node_model.md, "Compiled
    kernels")."""
    p.add_argument(
        "--kernel",
        choices=KERNELS,
        default=None,
        help="analytic backend: numba (default: the model and its Radau loop compiled) or numpy "
        "(SciPy's Radau on the numpy model, the reference the compiled one is checked against)",
    )


def add_node_tolerance_arguments(
    p: argparse.ArgumentParser, defaults: tuple[float, float] | None = None, why: str = ""
) -> None:
    """``--node-rtol`` and ``--node-atol``: the node model's Radau tolerances
    (``AnalyticOptions.rtol``, ``atol_m``; a drop-limit search's own ``--rtol`` is its height's).
    ``defaults`` (rtol, atol in m): a command's own, ``why`` said in the help; None: the
    solver's."""
    rtol, atol = ("the solver's 1e-4", "the solver's 1e-7") if defaults is None else defaults
    p.add_argument(
        "--node-rtol",
        type=float,
        default=None if defaults is None else rtol,
        help=f"analytic backend: the node model's relative tolerance (default: {rtol}{why})",
    )
    p.add_argument(
        "--node-atol",
        type=float,
        default=None if defaults is None else atol,
        help="analytic backend: the node model's absolute position tolerance, m (velocities x "
        f"1e3 m/s; default: {atol}); a tight --node-rtol needs a tight --node-atol too",
    )


def add_full_duration_argument(p: argparse.ArgumentParser) -> None:
    """``--full-duration``: run the scenario's whole ``--duration`` instead of stopping at the
    rebound or separation (``AnalyticOptions.terminate`` / ``MujocoOptions.terminate`` False)."""
    p.add_argument(
        "--full-duration",
        action="store_true",
        help="run the whole --duration instead of stopping at the rebound (the centre of mass "
        "leaving at collision.rebound_speed_mps, the paper's rule) or at separation: the free "
        "vibration after the impact can hold a higher peak (docs/stress.md)",
    )


_NODE_OPTIONS = {"kernel": "kernel", "node_rtol": "rtol", "node_atol": "atol_m"}
"""The node model's flags (their ``dest``) and the ``AnalyticOptions`` field each sets."""


def backend_options(args):
    """The backend's options dataclass the command's flags ask for (``--timestep`` is MuJoCo's;
    ``--kernel``, ``--node-rtol`` and ``--node-atol`` the node model's; ``--full-duration``
    both's)."""
    step = getattr(args, "timestep", None)
    values = {"terminate": False} if getattr(args, "full_duration", False) else {}
    for dest, name in _NODE_OPTIONS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        if args.backend != "analytic":
            option = flag(args, dest)
            raise ValueError(
                f"{option} {value} applies to the analytic backend (the node model); MuJoCo "
                f"({args.backend}) has no such choice (add --backend analytic, or drop {option})"
            )
        values[name] = value
    if step is None:
        return make_options(args.backend, **values)
    if args.backend != "mujoco":
        raise ValueError(
            f"--timestep {step:g} applies to the MuJoCo backend; the node model ({args.backend}) "
            "chooses its own steps (add --backend mujoco, or drop --timestep)"
        )
    if not (step > 0 and step < 1e-2):
        raise ValueError(f"--timestep = {step!r} s is out of range; allowed (0, 0.01) s")
    return make_options(args.backend, timestep=float(step), **values)


def with_damping(spec, choice: str | None, string_law: str | None = None):
    """The spec with ``--damping`` applied to every member kind and ``--string-damping-law`` to
    the strings (None: unchanged)."""
    return spec.with_damping(choice, string_law, name="--damping")


def finish_episode(args: argparse.Namespace, result, *, indent: int = 2, default=None) -> int:
    """The end of a closed-loop command (``reorient``, ``mission``): write ``--json`` (the
    result's ``to_dict()``), report ``--video`` or why it failed, and return the exit code (3 no
    video written, 1 ``--strict`` and the run missed its goal, else 0)."""
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, result.to_dict(), indent=indent, default=default)
        print(f"wrote {path}")
    if args.video:
        if result.video_error:
            print(f"error: no video written: {result.video_error}", file=sys.stderr)
            return 3
        print(f"wrote {args.video} ({result.render_time_s:.1f} s of off-screen rendering)")
    return 1 if args.strict and not result.success else 0
