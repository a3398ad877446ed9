"""The backend registry: every simulator of a collision behind one interface.

A backend turns a design (:class:`~tensegrity_mj.network.Network`) and a
:class:`~tensegrity_mj.scenario.Scenario` into a :class:`~tensegrity_mj.trajectory.Trajectory`.
Two are built in:

- ``analytic``: the paper's node model (Sec. II-A), Radau with an analytic Jacobian;
- ``mujoco``: the generated MJCF, stepped by MuJoCo (batches run in native threads).

Each backend names a frozen options dataclass (:class:`AnalyticOptions`, :class:`MujocoOptions`):
the studies, the command line and the drop-limit search build one and hand it over, and never
look inside it. A third backend (an MJX or another batched one) plugs in with
:func:`register_backend` and is then available to every study and command that takes
``--backend``, without touching them; ``tests/test_backend_contract.py`` runs every registered
backend through the same invariants.

A backend may name the ``libraries`` whose version its numbers depend on (the MuJoCo backend:
``("mujoco",)``; none for the node model, docs/conventions.md "Provenance"): a study on it keys
its results on their versions (:func:`backend_libraries`), so it does not resume under another.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Protocol, Sequence, runtime_checkable

from . import analytic
from .analytic.kernels import KERNELS
from .analytic.solver import DEFAULT_ATOL_M, DEFAULT_RTOL, MAX_RHS_EVALS
from .network import Network
from .scenario import Scenario
from .trajectory import Trajectory


@runtime_checkable
class Backend(Protocol):
    """What a simulator provides to the rest of the package."""

    name: str
    """Registry key, the ``--backend`` choice."""
    description: str
    """One line for ``--help``."""
    Options: type
    """Its frozen options dataclass; ``Options()`` are the defaults."""

    def simulate(self, net: Network, scenario: Scenario, options: Any = None) -> Trajectory:
        """One collision (``options`` None: the defaults)."""

    def simulate_batch(
        self, net: Network, scenarios: Sequence[Scenario], options: Any = None
    ) -> list[Trajectory]:
        """Many collisions of one design, in order (the backend decides how to parallelise)."""


def _check_flag(owner: str, name: str, value) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{owner} {name} = {value!r} must be True or False")


def _check_positive(owner: str, name: str, value, hi: float = math.inf) -> None:
    if value is None:
        return
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value < hi):
        raise ValueError(f"{owner} {name} = {value!r} is out of range; allowed (0, {hi:g})")


@dataclass(frozen=True)
class AnalyticOptions:
    """Options of the node model's Radau solve (:func:`tensegrity_mj.analytic.solver.simulate`).

    Attributes:
        rtol: relative tolerance.
        atol_m: absolute position tolerance (m); scale it with the vehicle (:meth:`scaled`).
        atol_mps: absolute velocity tolerance (m/s); None: ``atol_m`` x 1e3.
        first_step: initial step (s); None: SciPy chooses.
        max_rhs_evals: work limit of one run (beyond it the run stops with a SimulationError).
        kernel: "numba" (default: the right-hand side, Jacobian and Radau loop compiled,
            :mod:`tensegrity_mj.analytic.kernels`) or "numpy" (SciPy's Radau on the vectorized
            numpy model, the reference it is checked against; docs/node_model.md, "Compiled
            kernels").
        terminate: stop at the rebound (the centre of mass leaving the obstacle at the
            scenario's ``rebound_speed_mps``, the paper's rule) or at separation; False: run the
            scenario's whole duration, free vibration after separation included (as
            ``MujocoOptions.terminate``; docs/stress.md, "The rebound stop decides part of the
            tensegrity's peaks").
    """

    rtol: float = DEFAULT_RTOL
    atol_m: float = DEFAULT_ATOL_M
    atol_mps: float | None = None
    first_step: float | None = None
    max_rhs_evals: int = MAX_RHS_EVALS
    kernel: str = "numba"
    terminate: bool = True

    def __post_init__(self):
        _check_flag("analytic option", "terminate", self.terminate)
        for name in ("rtol", "atol_m", "atol_mps", "first_step"):
            _check_positive(
                "analytic option", name, getattr(self, name), 1.0 if name == "rtol" else math.inf
            )
        if not (isinstance(self.max_rhs_evals, int) and self.max_rhs_evals > 0):
            raise ValueError(
                f"analytic option max_rhs_evals = {self.max_rhs_evals!r} must be a positive integer"
            )
        if self.kernel not in KERNELS:
            raise ValueError(
                f"analytic option kernel = {self.kernel!r} is unknown; allowed: "
                f"{', '.join(KERNELS)}"
            )

    def scaled(self, length_scale: float) -> AnalyticOptions:
        """The same relative accuracy for a design ``length_scale`` times the size: positions to
        ``atol_m`` x scale, velocities to their unscaled tolerance (the scale study's
        rule)."""
        if length_scale == 1.0:
            return self
        mps = self.atol_mps if self.atol_mps is not None else self.atol_m * 1e3
        return dataclasses.replace(self, atol_m=self.atol_m * length_scale, atol_mps=mps)

    def solver_kwargs(self) -> dict:
        return _fields(self)


@dataclass(frozen=True)
class MujocoOptions:
    """Options of a MuJoCo run (:func:`tensegrity_mj.sim.scenarios.simulate`).

    Attributes:
        timestep: physics step (s); None: the step rule of :mod:`tensegrity_mj.mjcf.timestep`.
        record_every: keep every k-th physics step.
        rod_contact: rods collide along their length too (the node model: nodes only).
        contact_damping_ratio: obstacle contact damping as a fraction of critical.
        check_energy: stop with a SimulationError if the total energy grows (instability).
        terminate: stop at rebound or separation, as the node model does.
        nthread: threads of a batch (None: all cores; 0: the calling thread).
    """

    timestep: float | None = None
    record_every: int = 1
    rod_contact: bool = False
    contact_damping_ratio: float = 0.0
    check_energy: bool = True
    terminate: bool = True
    nthread: int | None = None

    def __post_init__(self):
        _check_flag("mujoco option", "terminate", self.terminate)
        _check_positive("mujoco option", "timestep", self.timestep, 1e-2)
        if not (isinstance(self.record_every, int) and self.record_every >= 1):
            raise ValueError(
                f"mujoco option record_every = {self.record_every!r} must be an integer >= 1"
            )
        if not (math.isfinite(self.contact_damping_ratio) and self.contact_damping_ratio >= 0):
            raise ValueError(
                f"mujoco option contact_damping_ratio = {self.contact_damping_ratio!r} is out of "
                "range; allowed [0, inf)"
            )

    def scaled(self, length_scale: float) -> MujocoOptions:
        """MuJoCo's step rule already follows the design (its stiffest oscillator)."""
        return self

    def solver_kwargs(self) -> dict:
        out = _fields(self)
        out.pop("nthread")
        return out


def _fields(options) -> dict:
    """An options dataclass's fields by name (every field is a number, a string or None, so
    ``dataclasses.asdict``'s recursive copy, 10 us a case, is not needed)."""
    return {f.name: getattr(options, f.name) for f in dataclasses.fields(options)}


class AnalyticBackend:
    name = "analytic"
    description = "the paper's node model, Radau"
    Options = AnalyticOptions
    libraries = ()

    def simulate(
        self, net: Network, scenario: Scenario, options: AnalyticOptions | None = None
    ) -> Trajectory:
        options = _options(self, options)
        return analytic.simulate(net, scenario, **options.solver_kwargs())

    def simulate_batch(
        self, net: Network, scenarios: Sequence[Scenario], options: AnalyticOptions | None = None
    ) -> list[Trajectory]:
        options = _options(self, options)
        return [analytic.simulate(net, sc, **options.solver_kwargs()) for sc in scenarios]


class MujocoBackend:
    name = "mujoco"
    description = "the generated MJCF"
    Options = MujocoOptions
    libraries = ("mujoco",)

    def simulate(
        self, net: Network, scenario: Scenario, options: MujocoOptions | None = None
    ) -> Trajectory:
        from . import sim  # lazy: MuJoCo loads with a MuJoCo run, not with the package

        options = _options(self, options)
        return sim.simulate(net, scenario, **options.solver_kwargs())

    def simulate_batch(
        self, net: Network, scenarios: Sequence[Scenario], options: MujocoOptions | None = None
    ) -> list[Trajectory]:
        from . import sim  # lazy: as above

        options = _options(self, options)
        return sim.simulate_batch(
            net, scenarios, nthread=options.nthread, **options.solver_kwargs()
        )


def _options(backend: Backend, options):
    if options is None:
        return backend.Options()
    if not isinstance(options, backend.Options):
        raise ValueError(
            f"backend {backend.name!r} takes {backend.Options.__name__}, got "
            f"{type(options).__name__}"
        )
    return options


BACKENDS: dict[str, Backend] = {}
"""The registry: name -> backend. The ``--backend`` choices and the studies' checks read it."""


def register_backend(backend: Backend) -> Backend:
    """Add a backend to the registry (its ``name`` becomes a ``--backend`` choice)."""
    if not isinstance(backend, Backend):
        raise TypeError(
            f"{backend!r} does not provide the Backend interface (name, description, Options, "
            "simulate, simulate_batch)"
        )
    BACKENDS[backend.name] = backend
    return backend


register_backend(AnalyticBackend())
register_backend(MujocoBackend())

DEFAULT_BACKEND = "analytic"


def get_backend(name: str) -> Backend:
    """The registered backend ``name``; a ValueError lists the allowed names."""
    try:
        return BACKENDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"backend {name!r} is unknown; allowed: {', '.join(BACKENDS)}") from None


def backend_libraries(name: str) -> tuple[str, ...]:
    """The libraries whose version the results of backend ``name`` depend on (its optional
    ``libraries``; none if it names none): what a study on it keys on besides its settings."""
    return tuple(getattr(get_backend(name), "libraries", ()))


def make_options(backend: str, **values) -> Any:
    """``backend``'s options with ``values`` set (a ValueError names an option it does not have)."""
    b = get_backend(backend)
    fields = {f.name for f in dataclasses.fields(b.Options)}
    unknown = sorted(set(values) - fields)
    if unknown:
        raise ValueError(
            f"backend {backend!r} has no option {', '.join(unknown)}; allowed: "
            f"{', '.join(sorted(fields))}"
        )
    return b.Options(**values)


def options_record(options) -> dict:
    """The options that differ from their backend's defaults, as a JSON-friendly dict: what a
    study or search records in its configuration (defaults leave it empty, so a record made with
    the defaults keeps its configuration key whatever defaults a backend adds later)."""
    if options is None:
        return {}
    if isinstance(options, dict):
        return dict(options)
    defaults = type(options)()
    return {
        f.name: getattr(options, f.name)
        for f in dataclasses.fields(options)
        if getattr(options, f.name) != getattr(defaults, f.name)
    }
