"""Solve the node model for a scenario with SciPy's Radau (the paper's solver) and return a
:class:`~tensegrity_mj.trajectory.Trajectory` of every accepted step plus dense output."""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import io
import math
import textwrap
import threading
import time
import tokenize
import warnings

import numpy as np
from scipy.integrate import Radau, solve_ivp
from scipy.integrate._ivp import radau as _scipy_radau
from scipy.linalg import lapack
from threadpoolctl import ThreadpoolController

from ..errors import SimulationError
from ..network import Network
from ..scenario import Scenario
from ..trajectory import Trajectory, _dense_kernel
from . import kernels
from .model import NodeModel

DEFAULT_RTOL = 1e-4
DEFAULT_ATOL_M = 1e-7
"""Default Radau tolerances, chosen by measurement (``scripts/peak_tolerance.py``, docs/stress.md,
"The default tolerance"): the loosest pair tried at which every elastic stress peak of 400 Table I
study cases is within 0.1 % of the rtol 1e-9, atol 1e-12 m solution (worst 9.1e-4). The peaks are
refined on the dense output, so what is left is the accepted steps' own error; at the former
1e-3 / 1e-6 m it reached 0.3 %."""
DEFAULT_ATOL_MPS = DEFAULT_ATOL_M * 1e3
"""Velocity tolerance (m/s) that goes with DEFAULT_ATOL_M
(``simulate``'s atol_mps = atol_m x 1e3)."""


_COLLOCATION_ARGS = (
    "fun",
    "t",
    "y",
    "h",
    "Z0",
    "scale",
    "tol",
    "LU_real",
    "LU_complex",
    "solve_lu",
)
_RADAU_CONSTANTS = (
    "T",
    "TI",
    "TI_REAL",
    "TI_COMPLEX",
    "C",
    "MU_REAL",
    "MU_COMPLEX",
    "NEWTON_MAXITER",
)
_KNOWN_COLLOCATION = frozenset({"c5f09c5c1e1c26b4"})
"""Fingerprints (:func:`_code_fingerprint`) of SciPy ``solve_collocation_system`` bodies the
batched iteration was checked against (SciPy 1.11.4, 1.13.1, 1.15.3, 1.16.2 and 1.17.1 share one).
Any other body is left alone: the node model then runs on SciPy's own function, unbatched."""


def _code_fingerprint(func) -> str | None:
    """Hash of a function's code tokens without its docstring, comments and layout (None if its
    source is not available): stable across Python versions and reformatting, changed by any edit
    of the code itself."""
    try:
        src = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return None
    skip = {
        tokenize.COMMENT,
        tokenize.NL,
        tokenize.NEWLINE,
        tokenize.INDENT,
        tokenize.DEDENT,
        tokenize.ENDMARKER,
    }
    tokens, header_done, body_started = [], False, False
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.NEWLINE and not header_done:
            header_done = True
        if tok.type in skip:
            continue
        if header_done and not body_started:
            body_started = True
            if tok.type == tokenize.STRING:  # the docstring
                continue
        tokens.append(tok.string)
    return hashlib.sha256(" ".join(tokens).encode()).hexdigest()[:16]


def _stage_collocation(scipy_collocation):
    """SciPy Radau's collocation solve, with the three stage evaluations of each Newton iteration
    done by one call when the right-hand side offers it.

    SciPy's ``solve_collocation_system`` evaluates the right-hand side at the three Radau IIA
    stages one after the other. The node model's right-hand side is vectorized over a leading axis,
    and for its few dozen unknowns three states in one call cost about 1.4x one state (65 vs 45 us),
    so evaluating the stages together cuts the cost of Newton's iterations by about half. The
    iteration below is the same simplified Newton iteration as SciPy's (Hairer & Wanner, Solving
    ODEs II, Sec. IV.8: the transformed unknowns W = T^-1 Z, one real and one complex linear solve
    per iteration, the same convergence-rate test and stopping rule, the same arithmetic, SciPy's
    constants read at every call), so the method's steps do not change; a right-hand side without
    ``stages`` goes to SciPy's own function unchanged.
    """

    def collocation(fun, t, y, h, Z0, scale, tol, LU_real, LU_complex, solve_lu):
        stages = getattr(fun, "stages", None)
        if stages is None:
            return scipy_collocation(fun, t, y, h, Z0, scale, tol, LU_real, LU_complex, solve_lu)
        tm, ti, ti_real, ti_complex, c_nodes, mu_real, mu_complex, max_iter = (
            getattr(_scipy_radau, name) for name in _RADAU_CONSTANTS
        )
        shift_real, shift_complex = mu_real / h, mu_complex / h
        times = t + h * c_nodes
        w_t = ti.dot(Z0)
        z = Z0
        step = np.empty_like(w_t)
        last_norm = rate = None
        for k in range(max_iter):
            f = stages(times, y + z)  # (3, n): all three stages at once
            if not np.all(np.isfinite(f)):
                return False, k + 1, z, rate
            real = solve_lu(LU_real, f.T.dot(ti_real) - shift_real * w_t[0])
            cplx = solve_lu(
                LU_complex, f.T.dot(ti_complex) - shift_complex * (w_t[1] + 1j * w_t[2])
            )
            step[0], step[1], step[2] = real, cplx.real, cplx.imag
            step_norm = np.linalg.norm(step / scale) / step.size**0.5  # RMS norm, as SciPy
            if last_norm is not None:
                rate = step_norm / last_norm
                # diverging, or too slow to reach tol within the remaining iterations
                if rate >= 1 or rate ** (max_iter - k) / (1 - rate) * step_norm > tol:
                    return False, k + 1, z, rate
            w_t += step
            z = tm.dot(w_t)
            if step_norm == 0 or (rate is not None and rate / (1 - rate) * step_norm < tol):
                return True, k + 1, z, rate
            last_norm = step_norm
        return False, max_iter, z, rate

    collocation.scipy_collocation = scipy_collocation
    return collocation


def _install_stage_collocation() -> bool:
    """Route SciPy Radau's collocation solve through :func:`_stage_collocation` (once per process).

    Only right-hand sides that carry a ``stages`` method (the node model's, through
    :class:`_Radau`) take the batched path; every other Radau run in the process calls SciPy's
    function exactly as before. A SciPy whose collocation function has another signature or a
    body not in ``_KNOWN_COLLOCATION`` (or whose constants are missing) is left alone: the node
    model then runs on SciPy's function, unbatched, with the same steps. Returns whether it is
    active (recorded as ``stage_batching`` in the trajectory's extras).
    """
    current = getattr(_scipy_radau, "solve_collocation_system", None)
    if current is None or current in _REFUSED_COLLOCATION:
        return False
    if hasattr(current, "scipy_collocation"):
        return True
    try:
        params = tuple(inspect.signature(current).parameters)
    except (TypeError, ValueError):
        params = None
    if (
        params != _COLLOCATION_ARGS
        or not all(hasattr(_scipy_radau, n) for n in _RADAU_CONSTANTS)
        or _code_fingerprint(current) not in _KNOWN_COLLOCATION
    ):
        _REFUSED_COLLOCATION.add(current)  # checked once: no source reading on every run
        return False
    _scipy_radau.solve_collocation_system = _stage_collocation(current)
    return True


_REFUSED_COLLOCATION: set = set()


class _Radau(Radau):
    """SciPy's Radau with the Newton iteration's linear algebra specialised to Eq. ODE.

    The method, its step-size and error control and its dense output are SciPy's own; only the
    two hooks ``Radau.__init__`` sets for the Newton iteration (``self.lu``, ``self.solve_lu``)
    are replaced. The node model's Jacobian is [[0, I], [K, C]] (positions, velocities), so each
    iteration matrix a I - J = [[a I, -I], [-K, a I - C]] reduces to its Schur complement
    S = a I - C - K / a of half the size: with [r; s] the right-hand side, q = S^-1 (s + K r / a)
    and p = (r + q) / a. One LU of half the size is 8x fewer flops, and LAPACK's getrf/getrs
    are called directly (the scipy.linalg wrappers' finiteness checks and batching layer cost
    more than the factorisation at 50-100 unknowns; the right-hand side is checked for NaN/inf
    on every call instead, ``NodeModel.rhs``). A matrix without that block structure (another
    Jacobian) is factorised whole. ``step_hook(h)``, if given, is told the step size before each
    step (the node model uses it as its Jacobian's contact look-ahead). ``stage_rhs(times, Y)``, if
    given, evaluates the right-hand side at the rows of Y (3, n) in one call; the Newton iteration
    then evaluates its three stages together (:func:`_stage_collocation`). ``accept_hook(y)``, if
    given, is told each accepted state before the next step (the node model's string-law history,
    ``NodeModel.update_history``).
    """

    def __init__(self, *args, step_hook=None, stage_rhs=None, accept_hook=None, **kwargs):
        self._step_hook = step_hook
        self._accept_hook = accept_hook
        super().__init__(*args, **kwargs)
        if stage_rhs is not None and _install_stage_collocation():
            self.fun = _StageFun(self, self.fun, stage_rhs)
        if not (hasattr(self, "lu") and hasattr(self, "solve_lu") and hasattr(self, "nlu")):
            return  # a SciPy that changed these hooks: keep its own
        funcs = {
            dt: lapack.get_lapack_funcs(("getrf", "getrs"), dtype=dt)
            for dt in (np.float64, np.complex128)
        }
        fallback_lu, fallback_solve = self.lu, self.solve_lu
        half = self.n // 2
        even = self.n % 2 == 0 and self.n >= 4

        def lu(a):
            getrf = funcs[a.dtype.type if a.dtype.type in funcs else np.float64][0]
            diag = a[0, 0]
            # [[a I, -I], ...]: a spot check of the top blocks (the node model's Jacobian always
            # has them)
            structured = (
                even
                and diag != 0
                and a[0, half] == -1.0
                and a[half - 1, self.n - 1] == -1.0
                and a[half - 1, 0] == 0.0
                and a[0, half + 1] == 0.0
            )
            if structured:
                k_block = a[half:, :half]  # -K
                lu_, piv, info = getrf(a[half:, half:] + k_block / diag, overwrite_a=True)
            else:
                lu_, piv, info = getrf(a, overwrite_a=False)
            if info != 0:  # singular or bad input: SciPy's own path warns
                return ("scipy", fallback_lu(a))
            self.nlu += 1
            return ("schur", lu_, piv, k_block, diag) if structured else ("full", lu_, piv)

        def solve_lu(factors, b):
            if factors[0] == "scipy":
                return fallback_solve(factors[1], b)
            getrs = funcs[factors[1].dtype.type if factors[1].dtype.type in funcs else np.float64][
                1
            ]
            if factors[0] == "full":
                return getrs(factors[1], factors[2], b)[0]
            _, lu_, piv, k_block, diag = factors
            r, s = b[:half], b[half:]
            q = getrs(lu_, piv, s - k_block @ r / diag)[0]
            return np.concatenate(((r + q) / diag, q))

        self.lu = lu
        self.solve_lu = solve_lu

    def _step_impl(self):
        if self._accept_hook is not None:
            self._accept_hook(self.y)  # the last accepted state (y0 before the first step)
        if self._step_hook is not None:
            self._step_hook(self.h_abs)  # the step size about to be tried
        return super()._step_impl()


class _StageFun:
    """The solver's right-hand side (SciPy's counting wrapper) plus ``stages``: several states in
    one call, counted as that many evaluations."""

    def __init__(self, solver, single, stage_rhs):
        self._solver, self._single, self._stage_rhs = solver, single, stage_rhs

    def __call__(self, t, y):
        return self._single(t, y)

    def stages(self, times, ys):
        self._solver.nfev += len(ys)
        return self._stage_rhs(times, ys)


_THREADPOOLS: ThreadpoolController | None = None
_BLAS_LOCK = threading.RLock()


@contextlib.contextmanager
def single_threaded_blas():
    """Context manager: BLAS and LAPACK on one thread (threadpoolctl) while the node model runs, the
    previous setting restored after; yields whether every BLAS library did go to one thread.

    The node model's LU factorisations are of 50-100 unknowns, where OpenBLAS's threads only cost
    synchronisation (and, in a process pool, one thread team per worker fighting over the cores).
    Threaded OpenBLAS also rounds differently from the serial one (here in the complex ``zgetrs``
    of the Newton iteration), and Radau's step sequence follows the roundoff: e.g. the table1 wall
    case at yaw -90, roll 45 takes 139 steps with SciPy's OpenBLAS on two threads and 135 on one.
    So every node-model run uses one thread, and its numbers do not depend on the machine's core
    count or the caller's thread settings (they still depend on the CPU's BLAS kernels).

    Thread counts are process-wide, so runs in several threads of one process take turns here (one
    lock; the node model is numpy-bound and gains nothing from threads). OpenBLAS lets only one
    thread change its count: if another thread holds a threadpoolctl limit of its own, the pin can
    fail, and :func:`simulate` warns and records ``blas_single_thread = False``.
    """
    global _THREADPOOLS
    with _BLAS_LOCK:
        if _THREADPOOLS is None:
            _THREADPOOLS = ThreadpoolController()
        with _THREADPOOLS.limit(limits=1, user_api="blas"):
            yield all(
                c.num_threads == 1 for c in _THREADPOOLS.lib_controllers if c.user_api == "blas"
            )


MAX_RHS_EVALS = 200_000
"""Work limit of one run (the reference case needs about 1 600): beyond it a run stops with a
SimulationError instead of grinding on (e.g. a bending_stiffness_factor of 1000)."""


def simulate(
    net: Network,
    scenario: Scenario,
    rtol: float = DEFAULT_RTOL,
    atol_m: float = DEFAULT_ATOL_M,
    first_step: float | None = None,
    max_rhs_evals: int = MAX_RHS_EVALS,
    atol_mps: float | None = None,
    kernel: str = "numpy",
    terminate: bool = True,
) -> Trajectory:
    """Run the node model (Eq. ODE) for a collision scenario.

    Args:
        net: the network (design).
        scenario: wall or drop, attitude, speed, duration, obstacle stiffness.
        rtol: Radau relative tolerance.
        atol_m: absolute tolerance on positions (m). Scale it with the vehicle: a design s times
            the size needs s x atol_m for the same relative accuracy (the scale study does this).
        atol_mps: absolute tolerance on velocities (m/s); None: atol_m x 1e3 (1/s).
        first_step: initial step (s); None lets SciPy choose.
        max_rhs_evals: stop with SimulationError after this many right-hand-side evaluations.
        kernel: "numpy" (SciPy's Radau on :class:`NodeModel`, the reference) or "numba" (the same
            method and model compiled, :mod:`tensegrity_mj.analytic.kernels`; about 10x faster,
            the same steps to roundoff, peaks within the numpy path's own roundoff spread). The
            backend (``AnalyticOptions.kernel``) defaults to "numba"; this function to "numpy",
            the implementation the other is checked against.
        terminate: stop at the terminal events (below); False: run the scenario's whole
            duration (status "duration").

    Returns:
        The trajectory at every accepted step, with ``dense`` set for true-peak refinement.
        Terminal events: rebound (centre of mass leaves the obstacle at ``rebound_speed_mps``) and
        separation (no node in contact any more, after the first contact).
    """
    if kernel not in kernels.KERNELS:
        raise ValueError(f"kernel {kernel!r} is unknown; allowed: {', '.join(kernels.KERNELS)}")
    model = NodeModel(
        net, scenario.obstacles(), gravity=scenario.gravity, max_rhs_evals=max_rhs_evals
    )
    x0, v0 = scenario.initial_state(net)
    y0 = np.concatenate([x0.ravel(), v0.ravel()])
    model.start_history(y0)
    n3 = 3 * net.n_nodes
    if atol_mps is None:
        atol_mps = atol_m * 1e3
    atol = np.r_[np.full(n3, atol_m), np.full(n3, atol_mps)]
    t0 = time.perf_counter()
    sol, pinned = _integrate(
        net, scenario, model, y0, rtol, atol, first_step, max_rhs_evals, kernel, terminate
    )
    # The first compiled run of a process compiles (or loads) the kernels first: not solve time.
    compile_time = float(getattr(sol, "compile_time_s", 0.0))
    solve_time = time.perf_counter() - t0 - compile_time
    _check_solution(sol, scenario, pinned)
    return _trajectory(
        net,
        scenario,
        model,
        sol,
        solve_time,
        {
            "rhs_evals": int(sol.nfev),
            "jac_evals": int(sol.njev),
            "lu_decompositions": int(sol.nlu),
            "steps": int(len(sol.t) - 1),
            "rtol": rtol,
            "atol_m": atol_m,
            "atol_mps": atol_mps,
            "blas_single_thread": bool(pinned),
            "stage_batching": kernel == "numpy" and _install_stage_collocation(),
            "kernel": kernel,
            # only where it applies, so a default layout's report keeps its fields
            **({"block_elimination": True} if getattr(sol, "block_elimination", False) else {}),
            **({} if terminate else {"terminate": False}),
            **({"compile_time_s": compile_time} if compile_time > 0 else {}),
        },
    )


def _terminal_events(net: Network, scenario: Scenario) -> tuple:
    """The run's terminal events, rebound and separation (``solve_ivp`` event functions), and the
    weights w (3N,) with y[3N:] . w the centre of mass's velocity along the obstacle normal."""
    n3 = 3 * net.n_nodes
    normal = scenario.normal
    w = np.multiply.outer(net.mass / net.mass.sum(), normal).ravel()  # np.kron's products

    def rebound(t, y):
        return float(y[n3:] @ w) - scenario.rebound_speed_mps

    rebound.terminal = True
    rebound.direction = 1.0

    def separation(t, y):
        # Largest penetration (negative once every node has left the obstacle), armed only once the
        # centre of mass moves away: single light nodes bounce off long before the vehicle does.
        if float(y[n3:] @ w) <= 0.0:
            return 1.0
        return float(-(y[:n3].reshape(-1, 3) @ normal).min())

    separation.terminal = True
    separation.direction = -1.0
    return (rebound, separation), w


def _integrate(
    net: Network,
    scenario: Scenario,
    model: NodeModel,
    y0: np.ndarray,
    rtol: float,
    atol: np.ndarray,
    first_step: float | None,
    max_rhs_evals: int,
    kernel: str,
    terminate: bool = True,
) -> tuple:
    """Radau from y0 with BLAS on one thread, compiled or on the numpy model; (solution in
    ``solve_ivp``'s fields, whether BLAS went to one thread). An instability is a
    SimulationError.

    Without ``terminate`` there are no events: SciPy gets none, and the compiled loop, whose two
    events are built in (``kernels._events``), gets zero weights and an infinite rebound speed,
    so its centre-of-mass speed is 0 throughout and neither event can change sign."""
    events, w = _terminal_events(net, scenario)
    speed = scenario.rebound_speed_mps
    if not terminate:
        events, w, speed = (), np.zeros_like(w), math.inf
    try:
        with single_threaded_blas() as pinned:
            if kernel == "numba":
                sol = kernels.solve(
                    net,
                    scenario.obstacles(),
                    scenario.gravity,
                    y0,
                    scenario.duration_s,
                    rtol,
                    atol,
                    first_step,
                    max_rhs_evals,
                    events,
                    (w, scenario.normal, speed),
                )
            else:
                sol = solve_ivp(
                    model.rhs,
                    (0.0, scenario.duration_s),
                    y0,
                    method=_Radau,
                    jac=model.jac,
                    rtol=rtol,
                    atol=atol,
                    dense_output=True,
                    events=events or None,
                    first_step=first_step,
                    step_hook=model.set_contact_lookahead,
                    stage_rhs=model.rhs_stages,
                    **({} if model.law_state is None else {"accept_hook": model.update_history}),
                )
    except (FloatingPointError, ValueError) as exc:
        raise SimulationError(
            f"node model went unstable in a {scenario.kind} at {scenario.speed_mps:g} m/s ({exc}); "
            "tighten rtol/atol_m, or check the spec's stiffness, mass and speed values and the "
            "bending_stiffness_factor"
        ) from None
    return sol, pinned


def _check_solution(sol, scenario: Scenario, pinned: bool) -> None:
    """Warn when BLAS was not on one thread; a failed or non-finite solve is a SimulationError."""
    if not pinned:
        warnings.warn(
            "the node model could not set BLAS/LAPACK to one thread (another thread holds a "
            "threadpoolctl limit?): this run's roundoff, and so its Radau steps, may differ from a "
            "single-threaded run",
            RuntimeWarning,
            stacklevel=3,
        )
    if sol.status < 0:
        raise SimulationError(
            f"Radau failed in a {scenario.kind} at {scenario.speed_mps:g} m/s: {sol.message}; "
            "the problem is too stiff for these tolerances: tighten rtol/atol_m or check the "
            "obstacle stiffness"
        )
    if not np.all(np.isfinite(sol.y)):
        raise SimulationError("node model produced NaN/inf; tighten rtol/atol_m")


def _dense_reader(dense_sol, n_nodes: int):
    """t -> (x, v) (m, N, 3) of a run's dense output: compiled over the pieces of the compiled
    kernel's ``RadauSolution`` (``trajectory._dense_kernel``; the reader carries them as
    ``pieces``, so the analysis can read positions alone), else (SciPy's ``OdeSolution``) by
    calling it."""
    n3 = 3 * n_nodes
    pieces = [getattr(dense_sol, a, None) for a in ("ts", "t_old", "h", "y_old", "q")]
    if any(p is None for p in pieces):

        def dense(t):
            yy = np.atleast_2d(dense_sol(np.atleast_1d(t)).T)
            return yy[:, :n3].reshape(-1, n_nodes, 3), yy[:, n3:].reshape(-1, n_nodes, 3)

        return dense
    ts, t_old, h, y_old, q = (np.ascontiguousarray(p, float) for p in pieces)

    def dense(t):
        tt = np.atleast_1d(np.asarray(t, float))
        seg = np.clip(np.searchsorted(ts, tt, side="left") - 1, 0, len(h) - 1)
        return _dense_kernel(seg, tt, t_old, h, y_old, q, n_nodes, np.ones(tt.shape[0], np.bool_))

    dense.pieces = (ts, t_old, h, y_old, q, n_nodes)  # trajectory.dense_pieces reads them
    return dense


def _trajectory(
    net: Network, scenario: Scenario, model: NodeModel, sol, solve_time: float, extras: dict
) -> Trajectory:
    """The solution as a trajectory: states at every accepted step, the dense output, the contact
    forces, why it stopped and the run's ``extras``."""
    n3 = 3 * net.n_nodes
    status = "duration"
    if sol.status == 1:
        status = "rebound" if len(sol.t_events[0]) else "separation"
    y = sol.y.T
    x = y[:, :n3].reshape(-1, net.n_nodes, 3)
    v = y[:, n3:].reshape(-1, net.n_nodes, 3)
    dense = _dense_reader(sol.sol, net.n_nodes)
    return Trajectory.from_states(
        net,
        sol.t,
        x,
        v,
        model.contact_forces(x),
        scenario=scenario,
        backend="analytic",
        solve_time_s=solve_time,
        status=status,
        dense=dense,
        extras=extras,
    )
