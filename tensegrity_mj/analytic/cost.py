"""Where a node-model run's time goes, and what it would cost at this machine's flop rate.

Used by ``scripts/bench_study.py`` and ``scripts/bench_wall.py`` (docs/node_model.md, "Compiled
kernels"):

- :func:`numpy_profile`: cProfile of numpy-kernel runs, each function's own time attributed to
  RHS, Jacobian, LU (factorisations and solves), step control (SciPy's Radau and solve_ivp, the
  collocation loop, event handling) or other;
- :func:`compiled_profile`: the compiled path cannot be profiled from Python, so each compiled
  part is timed on the case's own state and multiplied by the run's counts (a Newton
  iteration's three stages and two solves as the loop runs them, fused: ``rhs_stages``,
  ``_block_solve_pair``); step control is what is left of the compiled loop's time;
- :func:`case_flops` and :func:`machine_flop_rate`: the modelled limit, the arithmetic of one case
  (RHS, Jacobian, LU, Newton solves, as counted by the run) over a single-threaded dense matmul's
  flop rate; the LU and solves counted as dense (the limit's definition) or as the sparse LU that
  runs (stricter).
"""

from __future__ import annotations

import cProfile
import importlib.util
import pstats
import sys
import time

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

from .. import jitcache  # noqa: F401 (the kernels' cache stamp, before any cached kernel)
from ..network import Network
from . import kernels

PARTS = ("rhs", "jacobian", "lu", "step_control", "other")

_NUMPY_PARTS = {
    "rhs": ("model.py:", ("_accelerations", "rhs", "rhs_stages", "_count_evaluations")),
    "rhs_forces": ("forces.py:", ("node_forces_gathered", "_member_terms", "_joint_terms")),
    "jacobian": ("model.py:", ("jac", "_joint_derivatives", "_jacobian_index")),
    "lu": ("solver.py:", ("lu", "solve_lu")),
}


def _part_of(func: tuple, stats: dict, depth: int = 0) -> str:
    """A profiled function's part: by name for the model's and solver's own functions, SciPy's
    integrator is step control, anything else (numpy, LAPACK wrappers) goes to the part of the
    caller that spent the most time in it."""
    filename, _, name = func
    path = filename.replace("\\", "/")
    base = path.rsplit("/", 1)[-1] + ":"
    for part, (fname, names) in _NUMPY_PARTS.items():
        if base == fname and name in names:
            return "rhs" if part == "rhs_forces" else part
    if "scipy/integrate" in path or base == "solver.py:":
        return "step_control"
    callers = stats[func][4] if func in stats else {}
    if depth > 4 or not callers:
        return "other"
    caller = max(callers, key=lambda c: callers[c][2])
    return "other" if caller == func else _part_of(caller, stats, depth + 1)


def kernels_from_file(path: str, name: str):
    """Another commit's ``kernels.py`` as the module ``tensegrity_mj.analytic.<name>`` (its
    relative imports read this checkout's modules), for the benchmarks' before/after lines. Each
    benchmark passes a name of its own: Numba caches a module's kernels under its name, and a
    cache written for one file under a name breaks another file loaded under the same one."""
    spec = importlib.util.spec_from_file_location(f"tensegrity_mj.analytic.{name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def numpy_profile(run) -> dict:
    """Seconds per part of ``run()`` (numpy kernel), from cProfile's own-time per function."""
    prof = cProfile.Profile()
    prof.enable()
    run()
    prof.disable()
    stats = pstats.Stats(prof).stats  # func -> (cc, nc, tt, ct, callers)
    out = dict.fromkeys(PARTS, 0.0)
    for func, (_, _, own, _, _) in stats.items():
        out[_part_of(func, stats)] += own
    return out


def _timed(fn, repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


@njit(cache=True)
def _noop(a, b, c, d, e, f):
    return 0


@njit(cache=True)
def _rep_rhs(p, y, dy, n):
    for _ in range(n):
        kernels.rhs(p, y, dy)


@njit(cache=True)
def _rep_stages(pk, y, z, ys, out, n):
    for _ in range(n):
        kernels.rhs_stages(pk, y, z, ys, out)


@njit(cache=True)
def _rep_jacobian(p, y, kk, cc, st, fac_r, fac_c, n):
    for _ in range(n):
        kernels._jacobian(p, y, 1e-6, kk, cc, st, fac_r, fac_c)


@njit(cache=True)
def _rep_factor(kk, cc, shift_r, shift_c, st, fac_r, fac_c, n):
    for _ in range(n):
        kernels._block_factor_real(kk, cc, shift_r, st, fac_r)
        kernels._block_factor_complex(kk, cc, shift_c, st, fac_c)


@njit(cache=True)
def _rep_solve(kk, st, fac, shift, b, out, n):
    for _ in range(n):
        kernels._block_solve(kk, st, fac, shift, b, out)


@njit(cache=True)
def _rep_pair(kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx, n):
    for _ in range(n):
        kernels._block_solve_pair(
            kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx
        )


def _per_call(fn, args: tuple, n: int) -> float:
    """Seconds per call of a compiled part repeated ``n`` times inside one compiled loop (the
    one dispatch from Python, a few us, spread over the n calls)."""
    fn(*args, 1)
    t0 = time.perf_counter()
    fn(*args, n)
    return (time.perf_counter() - t0) / n


def _sparse_profile(params, y, kk, cc, st, h, ex) -> dict:
    """:func:`compiled_profile`'s parts on the sparse LU, each timed inside a compiled loop."""
    n3 = y.size // 2
    mu_r, mu_c = kernels._MU_REAL / h, kernels._MU_COMPLEX / h
    fac_r, fac_c = kernels.factor_storage(st)  # as the solve makes them
    b_r, b_c = np.ones(2 * n3), np.ones(2 * n3, complex)
    o_r, o_c = np.empty(2 * n3), np.empty(2 * n3, complex)
    z, ys, fs = np.zeros((3, y.size)), kernels.stage_scratch(y.size), np.empty((3, y.size))
    dy = np.empty_like(y)
    jac = (params, y, kk, cc, st, fac_r, fac_c)
    _rep_jacobian(*jac, 1)
    _rep_factor(kk, cc, mu_r, mu_c, st, fac_r, fac_c, 1)
    newton, solves = newton_iterations(ex)
    with threadpool_limits(limits=1, user_api="blas"):
        t_rhs = _per_call(_rep_rhs, (params, y, dy), 2000)
        t_stages = _per_call(_rep_stages, (params[28], y, z, ys, fs), 1000)
        t_jac = _per_call(_rep_jacobian, jac, 200)
        t_lu = _per_call(_rep_factor, (kk, cc, mu_r, mu_c, st, fac_r, fac_c), 500)
        t_solve_r = _per_call(_rep_solve, (kk, st, fac_r, mu_r, b_r, o_r), 2000)
        pair = (kk, st, fac_r, fac_c, mu_r, mu_c, b_r, b_c, o_r, o_c)
        t_pair = _per_call(_rep_pair, pair, 2000)
    # the Newton iterations' stages and solves as the loop runs them (fused), the rest one by one
    return {
        "rhs": t_stages * newton + t_rhs * (ex["rhs_evals"] - 3 * newton),
        "jacobian": t_jac * ex["jac_evals"],
        "lu": t_lu * ex["lu_decompositions"] / 2
        + newton * t_pair
        + (solves - 2 * newton) * t_solve_r,
    }


def compiled_profile(net: Network, scenario, traj, solve_s: float) -> dict:
    """Seconds per part of one compiled run (``traj``, which took ``solve_s``): each compiled
    part timed on the run's final state and multiplied by its counts; step control is the rest.

    A call from Python costs a dispatch (unboxing the arguments: about 5 us for the parameter
    tuple) that the compiled loop does not pay, so each part is repeated inside a compiled loop
    (:func:`_per_call`); on the dense LU (:data:`kernels.BLOCK_MIN_NODES`) the factorisations and
    solves are called from Python and a no-op call with the same arguments is subtracted."""
    obstacles = scenario.obstacles()
    params = kernels.kernel_params(net, obstacles, scenario.gravity)
    y = np.r_[traj.x[-1].ravel(), traj.v[-1].ravel()]
    n3 = y.size // 2
    kk, cc = np.zeros((n3, n3)), np.zeros((n3, n3))
    st = kernels.elimination_structure(net)
    h = float(np.median(np.diff(traj.t)))
    ex = traj.extras
    out = (_sparse_profile if st[0].shape[0] else _dense_profile)(params, y, kk, cc, st, h, ex)
    out["step_control"] = max(solve_s - sum(out.values()), 0.0)
    out["other"] = 0.0
    return out


def _dense_profile(params, y, kk, cc, st, h, ex) -> dict:
    """:func:`compiled_profile`'s parts on the dense LAPACK LU."""
    n3 = y.size // 2
    mu_r, mu_c = kernels._MU_REAL / h, kernels._MU_COMPLEX / h
    b_r, b_c = np.ones(2 * n3), np.ones(2 * n3, complex)
    o_r, o_c = np.empty(2 * n3), np.empty(2 * n3, complex)
    lu_r, lu_c = np.empty((n3, n3)), np.empty((n3, n3), complex)
    piv = np.empty(n3, np.int32)
    z, ys, fs = np.zeros((3, y.size)), kernels.stage_scratch(y.size), np.empty((3, y.size))
    dy = np.empty_like(y)
    kernels.jacobian_blocks(params, y, 1e-6, kk, cc)
    kernels._factor_real(kk, cc, mu_r, lu_r, piv)
    kernels._factor_complex(kk, cc, mu_c, lu_c, piv)
    newton, solves = newton_iterations(ex)
    with threadpool_limits(limits=1, user_api="blas"):
        t_rhs = _per_call(_rep_rhs, (params, y, dy), 2000)
        t_stages = _per_call(_rep_stages, (params[28], y, z, ys, fs), 1000)
        call = _timed(lambda: _noop(params, y, 1e-6, kk, cc, mu_c), 2000)
        t_jac = _timed(lambda: kernels.jacobian_blocks(params, y, 1e-6, kk, cc), 200) - call
        call = _timed(lambda: _noop(kk, cc, mu_r, lu_r, piv, 0), 2000)
        t_lu = (
            _timed(lambda: kernels._factor_real(kk, cc, mu_r, lu_r, piv), 500)
            + _timed(lambda: kernels._factor_complex(kk, cc, mu_c, lu_c, piv), 500)
            - 2 * call
        )
        t_solve_r = _timed(lambda: kernels._solve(kk, lu_r, piv, mu_r, b_r, o_r), 2000) - call
        t_solve_c = _timed(lambda: kernels._solve(kk, lu_c, piv, mu_c, b_c, o_c), 2000) - call
    return {
        "rhs": t_stages * newton + t_rhs * (ex["rhs_evals"] - 3 * newton),
        "jacobian": t_jac * ex["jac_evals"],
        "lu": t_lu * ex["lu_decompositions"] / 2
        + newton * (t_solve_r + t_solve_c)
        + (solves - 2 * newton) * t_solve_r,
    }


def newton_iterations(extras: dict) -> tuple[int, int]:
    """(Newton iterations, linear solves) of a run from its counts: every iteration evaluates
    three stages and does one real and one complex solve; every step adds one evaluation (the
    new state's derivative) and one real solve (the error estimate); two more evaluations start
    the run (the initial derivative and the initial step's probe)."""
    newton = max((extras["rhs_evals"] - 2 - extras["steps"]) // 3, 0)
    return newton, 2 * newton + extras["steps"]


def case_flops(net: Network, extras: dict, n_obstacles: int = 1, counted: str = "dense") -> dict:
    """Floating-point operations of one case by part, from the run's counts (``traj.extras``).

    Per evaluation: a member about 30 flops, a joint about 150, a node 9 (+ 8 per obstacle). A
    Jacobian: members about 150 flops each, the joints 13 kernel calls each, plus the (3N)^2
    scaling of both blocks. ``counted="dense"`` (the modelled limit as first defined): an
    LU pair of the Schur complement (size m = 3N) 2/3 m^3 real plus 8/3 m^3 complex, a Newton
    solve the K r product and two triangular solves, 4 m^2 real, 16 m^2 complex, whatever
    factorisation ran. ``counted="sparse"``: the sparse LU's own factorisation and solve flops
    on the node graph (``kernels.block_flops``, complex 4x real) and a Jacobian scaled on K's
    pattern, the arithmetic the compiled path does (a lower, stricter limit).
    """
    if counted not in ("dense", "sparse"):
        raise ValueError(f"counted: 'dense' or 'sparse', not {counted!r}")
    n, nm, nj = net.n_nodes, net.n_members, len(net.joints)
    m = 3 * n
    rhs = 30 * nm + 150 * nj + (9 + 8 * n_obstacles) * n + 2 * 3 * n
    st = kernels.elimination_structure(net)
    if counted == "sparse" and st[0].shape[0]:
        factor, solve = kernels.block_flops(st)
        jac = 150 * nm + 13 * 150 * nj + 4 * len(st[8])
    else:
        factor, solve = 2 / 3 * m**3, 4 * m * m
        jac = 150 * nm + 13 * 150 * nj + 2 * m * m
    newton, solves = newton_iterations(extras)
    out = {
        "rhs": rhs * extras["rhs_evals"],
        "jacobian": jac * extras["jac_evals"],
        "lu": 5 * factor * extras["lu_decompositions"] / 2,
        "solves": newton * 5 * solve + (solves - 2 * newton) * solve,
    }
    out["total"] = sum(out.values())
    return out


def machine_flop_rate(n: int = 512, repeats: int = 5) -> float:
    """Flops per second of a single-threaded dense float64 matmul (n x n, best of ``repeats``):
    this machine's arithmetic ceiling for one worker."""
    rng = np.random.default_rng(0)
    a, b = rng.random((n, n)), rng.random((n, n))
    best = np.inf
    with threadpool_limits(limits=1, user_api="blas"):
        a @ b
        for _ in range(repeats):
            t0 = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - t0)
    return 2 * n**3 / best
