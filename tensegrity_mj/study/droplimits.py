"""Drop tests: one drop, and the search for the highest survivable drop height over attitudes.

A drop (``tensegrity_mj.scenario.drop_scenario``) starts with the lowest node just touching the
ground at the free-fall impact speed sqrt(2 g h) and runs with gravity until the vehicle rebounds.
"Survives" means the chosen design checks of ``tensegrity_mj.stress.analyze`` pass (by default all
of them: string strength, rod strength and buckling, joint-node strength and propeller exposure,
Eqs. StringStressLimit to RodJointStressLimit). ``safety_factor`` replaces the spec's eta_s and
eta_r, so ``safety_factor=1`` asks "does anything break" instead of "does the design pass".

The limit search finds, per attitude, the height at which the first check fails. By default it
places its drops by the physics of a spring network (peak forces grow about linearly with the
impact speed): a secant on (speed, utilisation) from the first drops, then two drops straddling
the predicted crossing (:data:`SEARCH_METHODS`); ``method="bisect"`` brackets and runs Brent's
method on the utilisation minus one, as the search did before. Both assume utilisation grows with
height, which holds for the stress checks of every case tried (the exposure check is not always
monotone, so there the two may settle on different crossings).
The search over attitudes (:func:`search_limits`) and the utilisation curves of the drop-test
study (:func:`sweep_curves`) run on the study sweep runner
(:func:`tensegrity_mj.runner.sweep.run_sweep`: one sample per attitude, in a results file that
several searches may share). Each attitude's result is appended as it finishes, so an interrupted
search resumes where it stopped, and a search reuses only the results of its own configuration
(:func:`search_config`).

Attitudes (body -> world, ``rotation_onto(down_body, -z)``: the named body direction points down;
a drop onto a frictionless plane does not depend on the heading): for a tensegrity the quadcopter
rods horizontal with propellers up ("props-up") and down ("props-down"), a takeoff face down, a
non-takeoff face down, a node down and a string edge down; for a prop guard flat, inverted, a
guard tip down and an arm at 45 degrees; then seeded uniform random directions to make up N.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from .. import geometry
from ..backends import DEFAULT_BACKEND, backend_libraries, options_record
from ..checks import (
    CHECKS,
    EXPOSURE,
    JOINT_NODE_STRENGTH,
    PROP_EXPOSURE,
    ROD_STRENGTH,
    STRING_STRENGTH,
    STRUCTURAL,
    check_names,
)
from ..collision import run_collision
from ..frames import rotation_onto, yaw_pitch_roll_deg
from ..network import Network
from ..runner.provenance import canonical
from ..runner.provenance import config_key as config_key  # the one configuration key (re-exported)
from ..runner.sweep import Executor, SerialExecutor, run_sweep
from ..scenario import drop_scenario, drop_speed, end_cap_stiffness, wall_scenario
from ..stress import DEFAULT_STRESS_MEASURE, StressReport, prop_clearance, utilisation_history

DOWN_WORLD = np.array([0.0, 0.0, -1.0])

IMPACTS = ("drop", "wall")
"""What a limit search hits: the ground under gravity ("drop", the default) or, for a flown
collision, the wall of a wall test at the same speed ("wall", no gravity, as the paper's wall
study). A wall search's heights are equivalent drop heights h = v^2 / 2 g of its impact speed v."""

_DOWN_ONTO_WALL = rotation_onto(DOWN_WORLD, np.array([-1.0, 0.0, 0.0]))
"""Takes world -z onto -x: a drop attitude's lowest side becomes the side that meets the wall."""


@dataclass(frozen=True)
class DropAttitude:
    """A named drop attitude: ``down_body`` (unit, body frame) is the direction that points down."""

    name: str
    down_body: tuple

    @property
    def matrix(self) -> np.ndarray:
        """R (3x3, body -> world) taking ``down_body`` onto world -z by the smallest rotation."""
        return rotation_onto(np.asarray(self.down_body, float), DOWN_WORLD)

    @classmethod
    def of_matrix(cls, name: str, matrix) -> DropAttitude:
        """The attitude of a body -> world rotation R: the body direction R^T (-z) points down."""
        return cls(name, _unit(np.asarray(matrix, float).T @ DOWN_WORLD))

    def describe(self) -> dict:
        ypr = yaw_pitch_roll_deg(self.matrix)
        return {
            "attitude": self.name,
            "down_body": [float(c) for c in self.down_body],
            "attitude_yaw_pitch_roll_deg": [round(float(a), 3) for a in ypr],
        }


def _unit(v) -> tuple:
    v = np.asarray(v, float)
    return tuple(float(c) for c in v / np.linalg.norm(v))


def named_attitudes(net: Network) -> list[DropAttitude]:
    """The canonical attitudes of a network (see the module docstring), from its own geometry."""
    x = net.x0_body - net.mass @ net.x0_body / net.mass.sum()
    out = [DropAttitude("props-up", (0.0, 0.0, -1.0)), DropAttitude("props-down", (0.0, 0.0, 1.0))]
    if net.face_nodes is not None:
        normals = geometry.face_normals(x[: geometry.N_SHELL_NODES])
        takeoff = (
            net.spec.reorientation.takeoff_faces[0]
            if net.spec is not None
            else geometry.TAKEOFF_FACES[0]
        )
        other = next(f for f in range(len(normals)) if f not in geometry.TAKEOFF_FACES)
        out.append(DropAttitude(f"face-{takeoff}-down", _unit(normals[takeoff])))
        out.append(DropAttitude(f"face-{other}-down", _unit(normals[other])))
        out.append(DropAttitude("node-0-down", _unit(x[0])))
        # An edge down: the bisector of its two faces' normals (perpendicular to the edge).
        nb = geometry.face_neighbours()[other][0]
        a, b = geometry.shared_edge(other, nb)
        out.append(DropAttitude(f"edge-{a}-{b}-down", _unit(normals[other] + normals[nb])))
    else:
        tips = [
            n
            for n in range(net.n_nodes)
            if n not in set(net.prop_nodes) and np.linalg.norm(x[n]) > 1e-9
        ]
        tip = x[tips[0]] / np.linalg.norm(x[tips[0]])
        out.append(DropAttitude(f"tip-{tips[0]}-down", _unit(tip)))
        out.append(DropAttitude("arm-45deg", _unit(tip + np.array([0.0, 0.0, -1.0]))))
    return out


def drop_attitudes(net: Network, n: int, seed: int = 0) -> list[DropAttitude]:
    """``n`` attitudes: the named ones first, then seeded uniform random down directions.

    Args:
        net: the vehicle.
        n: number of attitudes (>= 1); fewer than the named set keeps the first n named ones.
        seed: random seed; the same seed gives the same attitudes.
    """
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"number of attitudes = {n!r} is out of range; allowed integers >= 1")
    named = named_attitudes(net)
    if n <= len(named):
        return named[:n]
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n - len(named), 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return named + [DropAttitude(f"random-{seed}-{k}", _unit(v)) for k, v in enumerate(d)]


def with_safety_factor(net: Network, factor: float | None) -> Network:
    """The network with both eta_s and eta_r set to ``factor`` (None: unchanged)."""
    if factor is None:
        return net
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor > 0):
        raise ValueError(f"safety factor = {factor!r} is out of range; allowed (0, inf)")
    return dataclasses.replace(
        net,
        safety=dataclasses.replace(
            net.safety, string_factor=float(factor), rod_factor=float(factor)
        ),
    )


def drop(
    net: Network,
    height_m: float,
    attitude: np.ndarray | None = None,
    backend: str = DEFAULT_BACKEND,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
):
    """Simulate and analyse one drop from ``height_m`` (``options``: the backend's options
    dataclass). Returns (trajectory, report)."""
    if net.spec is None:
        raise ValueError("a drop needs a network built from a spec (net.spec is None)")
    scenario = drop_scenario(net.spec, height_m=height_m, attitude=attitude)
    return run_collision(net, scenario, backend, stress_measure, options)


def impact(
    net: Network,
    height_m: float,
    attitude: np.ndarray | None = None,
    kind: str = "drop",
    backend: str = DEFAULT_BACKEND,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
):
    """One impact at the speed of a free fall from ``height_m``: a :func:`drop` (``kind="drop"``)
    or a wall collision (``kind="wall"``) in which the side that would point down in the drop
    attitude meets the wall. Returns (trajectory, report)."""
    if kind == "drop":
        return drop(net, height_m, attitude, backend, stress_measure, options)
    if kind != "wall":
        raise ValueError(f"impact kind {kind!r} is unknown; allowed: {', '.join(IMPACTS)}")
    if net.spec is None:
        raise ValueError("a wall impact needs a network built from a spec (net.spec is None)")
    r = np.eye(3) if attitude is None else np.asarray(attitude, float)
    scenario = wall_scenario(net.spec, speed_mps=drop_speed(height_m), attitude=_DOWN_ONTO_WALL @ r)
    return run_collision(net, scenario, backend, stress_measure, options)


def check_utilisation(report: StressReport, checks: tuple | None = None) -> tuple[float, str, str]:
    """Utilisation of the critical check among ``checks`` (None: all): 1 / (1 + margin).

    Returns (utilisation, check name, member). Below 1 passes. Exposure margins are clearance
    over prop radius, so their "utilisation" is only a monotone stand-in with the same sign test.
    """
    chosen = [c for k, c in report.checks.items() if checks is None or k in checks]
    if not chosen:
        raise ValueError(f"no design check among {checks}; available: {', '.join(report.checks)}")
    crit = min(chosen, key=lambda c: c.margin)
    return 1.0 / (1.0 + crit.margin) if crit.margin > -1.0 else math.inf, crit.name, crit.member


@dataclass
class LimitResult:
    """Highest survivable drop of one attitude."""

    attitude: DropAttitude
    limit_height_m: float  # highest passing height found (0 if even h_min fails)
    fail_height_m: float | None  # lowest failing height found (None if h_max passes)
    failing_check: str | None
    failing_member: str | None
    simulations: int
    elapsed_s: float
    bound: str = (
        "bracketed"  # "bracketed", "below_range" (fails at h_min), "above_range" (passes h_max)
    )
    evaluations: list = field(default_factory=list)

    @property
    def limit_speed_mps(self) -> float:
        return drop_speed(self.limit_height_m) if self.limit_height_m > 0 else 0.0

    def to_dict(self) -> dict:
        return {
            **self.attitude.describe(),
            "limit_height_m": self.limit_height_m,
            "limit_speed_mps": self.limit_speed_mps,
            "fail_height_m": self.fail_height_m,
            "failing_check": self.failing_check,
            "failing_member": self.failing_member,
            "bound": self.bound,
            "simulations": self.simulations,
            "elapsed_s": self.elapsed_s,
            "evaluations": self.evaluations,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "LimitResult":
        return cls(
            DropAttitude(d["attitude"], tuple(d["down_body"])),
            d["limit_height_m"],
            d["fail_height_m"],
            d["failing_check"],
            d["failing_member"],
            d["simulations"],
            d["elapsed_s"],
            d["bound"],
            d.get("evaluations", []),
        )


SEARCH_METHODS = ("secant", "bisect")
"""How :func:`find_limit` places its drops. "secant" (the default): utilisation grows about
linearly with impact speed (u ~ a + b v: the pre-tension's utilisation a, peak forces of a spring
network proportional to v = sqrt(2 g h)), so one drop and its touchdown state predict the
crossing, a second drop goes a half tolerance past it and a third closes the bracket
(:func:`_secant_search`; 3 drops per attitude where the law holds, against 5 before). "bisect": the
search used before, a bracket from the start height and Brent's method on utilisation minus one
in height (:func:`_bracket_brent_search`), kept as the reference. Both return the same result (the
highest passing height below the lowest failing one, to ``rtol``); they differ in the drops
run."""

XTOL_M = 1e-4
"""Absolute part of the height tolerance (m): a search ends when the lowest failing height is
within ``rtol`` x limit + XTOL_M of the highest passing one (Brent's stopping rule)."""


def find_limit(
    net: Network,
    attitude: DropAttitude,
    *,
    checks: tuple | None = None,
    backend: str = "analytic",
    h_min_m: float = 0.05,
    h_max_m: float = 100.0,
    rtol: float = 0.01,
    h_start_m: float = 2.0,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
    kind: str = "drop",
    method: str = "secant",
) -> LimitResult:
    """Highest drop height (m) at which every chosen check passes, for one attitude.

    Args:
        net: the vehicle (its ``safety`` factors are the ones used).
        attitude: which way it falls.
        checks: names of the checks that count (None: all of ``analyze``'s checks).
        backend: a registered backend's name (``tensegrity_mj.backends``).
        h_min_m, h_max_m: search range (m); outside it the result says ``below_range`` or
            ``above_range``.
        rtol: relative tolerance on the limit height.
        h_start_m: first height tried; the next guesses scale it by the utilisation
            (stress ~ speed).
        kind: "drop" (default) or "wall" (:func:`impact`: the same speeds against the wall; the
            heights are then equivalent drop heights v^2 / 2 g).
        method: where the drops go (:data:`SEARCH_METHODS`: "secant", the default, or
            "bisect"); the result's definition does not depend on it.

    Returns:
        A :class:`LimitResult`; ``failing_check``/``failing_member`` are the critical check at the
        lowest failing height found: the first component to fail.
    """
    check_search_range(h_min_m, h_max_m, rtol, h_start_m)
    if kind not in IMPACTS:
        raise ValueError(f"impact kind {kind!r} is unknown; allowed: {', '.join(IMPACTS)}")
    check_search_method(method)
    R = attitude.matrix
    t0 = time.perf_counter()
    cache: dict[float, tuple] = {}

    def evaluate(h: float) -> tuple:
        if h not in cache:
            traj, report = impact(net, h, R, kind, backend, stress_measure, options)
            u, check, member = check_utilisation(report, checks)
            cache[h] = (u, check, member, preload_utilisation(traj, check, member, stress_measure))
        return cache[h]

    h0 = min(max(h_start_m, h_min_m), h_max_m)
    search = _secant_search if method == "secant" else _bracket_brent_search
    search(evaluate, h0, h_min_m, h_max_m, rtol)
    return _limit_result(attitude, cache, time.perf_counter() - t0)


def check_search_method(method: str) -> None:
    """A :data:`SEARCH_METHODS` name, or a ``ValueError`` naming the allowed ones."""
    if method not in SEARCH_METHODS:
        raise ValueError(
            f"limit search method {method!r} is unknown; allowed: {', '.join(SEARCH_METHODS)}"
        )


_PRELOADED_CHECKS = {
    STRING_STRENGTH: "member",
    ROD_STRENGTH: "member",
    JOINT_NODE_STRENGTH: "joint",
}
"""The checks whose utilisation at touchdown :func:`preload_utilisation` reads, and where
(``stress.utilisation_history``'s columns)."""


def preload_utilisation(
    traj, check: str, member: str, stress_measure: str = DEFAULT_STRESS_MEASURE
) -> float | None:
    """Utilisation of a check's critical member at touchdown (the first sample: the pre-tension
    alone, the structure in free fall): the offset a of u ~ a + b v, so one drop gives the line
    to the crossing. For the exposure check the "utilisation" of the clearance at touchdown (the
    shell at rest). None for checks without a member stress (dynamic buckling, the run) or a
    member the history does not hold."""
    net = traj.network
    if check == PROP_EXPOSURE:
        clearance = prop_clearance(net, traj.x[:1])
        if clearance is None:
            return None
        margin = (float(clearance.min()) - net.safety.min_prop_clearance_m) / net.prop_radius_m
        return 1.0 / (1.0 + margin) if margin > -1.0 else None
    column = _PRELOADED_CHECKS.get(check)
    if column is None:
        return None
    names = net.member_names if column == "member" else net.joint_names
    if member not in names:
        return None
    first = traj.derived(  # touchdown only, once per trajectory and measure (each check reads it)
        f"touchdown_utilisation_{stress_measure}",
        lambda: utilisation_history(traj, stress_measure, samples=slice(0, 1)),
    )
    return float(first[column][0, names.index(member)])


def _bracket(cache: dict) -> tuple:
    """(highest passing height below the lowest failing one or None, lowest failing height or
    None) of the drops run so far: the result's definition, whatever placed the drops."""
    failing = [h for h, v in cache.items() if v[0] >= 1.0]
    fail = min(failing) if failing else None
    passing = [h for h, v in cache.items() if v[0] < 1.0 and (fail is None or h < fail)]
    return (max(passing) if passing else None), fail


def _limit_result(attitude: DropAttitude, cache: dict, elapsed_s: float) -> LimitResult:
    limit, fail = _bracket(cache)
    if fail is None:
        bound = "above_range"
    elif limit is None:
        bound, limit = "below_range", 0.0
    else:
        bound = "bracketed"
    crit = cache[fail] if fail is not None else (None, None, None)
    evals = [
        {"height_m": k, "utilisation": v[0], "check": v[1], "member": v[2]}
        for k, v in sorted(cache.items())
    ]
    return LimitResult(
        attitude,
        float(limit),
        None if fail is None else float(fail),
        crit[1],
        crit[2],
        len(cache),
        elapsed_s,
        bound,
        evals,
    )


def _bracket_brent_search(evaluate, h0: float, h_min: float, h_max: float, rtol: float) -> None:
    """The "bisect" search: from ``h0``, step to where the utilisation (``evaluate(h)``: the
    critical check's utilisation, name and member) would reach 1 if stress ~ speed ~ sqrt(h)
    (with 10 % overshoot, at least a factor 2 in height per step) until a pass and a failure
    bracket it (or a range end is reached), then Brent's method on u - 1."""

    def u(h: float) -> float:
        return evaluate(h)[0]

    h, lo, hi = h0, None, None
    for _ in range(40):
        uh = u(h)
        if uh < 1.0:
            lo = h if lo is None else max(lo, h)
            if hi is not None or h >= h_max:
                break
            h = min(h_max, max(h * 2.0, h / max(uh, 1e-3) ** 2 * 1.1))
        else:
            hi = h if hi is None else min(hi, h)
            if lo is not None or h <= h_min:
                break
            h = max(h_min, min(h / 2.0, h / min(uh, 1e3) ** 2 / 1.1))
    if lo is not None and hi is not None:
        brentq(lambda x: u(x) - 1.0, lo, hi, rtol=rtol, xtol=XTOL_M)


_U_CAP = 1e3
"""Largest utilisation a secant step uses (a run that breaks outright reports inf)."""


def _secant_search(evaluate, h0: float, h_min: float, h_max: float, rtol: float) -> None:
    """The "secant" search: drops placed by the speed-linear utilisation model.

    Stages, on v = sqrt(h) (proportional to the impact speed):
      1. The first drop at ``h0`` and its touchdown state (v = 0, the pre-tension alone,
         :func:`preload_utilisation`) give the critical check's line; the second drop goes a
         half tolerance past its crossing (with no touchdown value, to v0 / u0, the crossing
         without a preload).
      2. Then the line through the failing check's drops nearest the crossing (once bracketed,
         inverse quadratic interpolation with a third drop, or with the touchdown value when
         there is none; the touchdown chord while every drop fails) predicts it again.
      3. A prediction within two tolerances of a bracket end puts the next drop one tolerance
         from that end, which closes the bracket if the prediction holds.
    Where the law holds that is 3 drops (2 when the crossing is predicted below ``h_min``).
    Safeguards: a prediction outside the bracket takes a geometric bisection step; a bracket that
    does not halve in log height over two drops steps twice as far from the end it is stuck to
    (at most to the bisection); a one-sided step that misses again doubles its length; the range
    ends are tried before giving a bound ("below_range", "above_range"), as the bisect search
    does.
    """
    seen = {h0: evaluate(h0)}
    widths: list[float] = []  # log bracket width before each bracketed drop
    misses = 0  # consecutive one-sided drops that stayed on the side they started from
    for _ in range(60):
        lo, hi = _bracket(seen)
        if lo is not None and hi is not None:
            if hi - lo <= rtol * lo + XTOL_M:
                return
            widths.append(math.log(hi / lo))
            h = _bracketed_step(seen, lo, hi, rtol, widths)
        elif (lo is None and hi <= h_min) or (hi is None and lo >= h_max):
            return  # fails at h_min or passes at h_max: a bound
        else:
            h = min(max(_one_sided_step(seen, lo, hi, rtol, misses), h_min), h_max)
        if h in seen:
            return  # nowhere new to go (only reached by a degenerate prediction)
        seen[h] = evaluate(h)
        if (lo is None or hi is None) and len(seen) > 2:  # not the step from one drop (a bound)
            misses = misses + 1 if (seen[h][0] >= 1.0) == (lo is None) else 0


def _excess(record: tuple, kind_of: tuple) -> float:
    """How far a drop is past failing, on the scale that grows linearly with impact speed: for a
    stress check u - 1 (peak force ~ a + b v), for the exposure check 1 - 1 / u (the clearance,
    r / u, shrinks about linearly with v). ``kind_of``: the record whose check picks the scale
    (the drop nearest the crossing), so all points of one step share it."""
    u = min(record[0], _U_CAP)
    check = CHECKS.get(kind_of[1])
    if check is not None and check.kind == EXPOSURE:
        return 1.0 - 1.0 / u
    return u - 1.0


def _crossing_speed(points: list) -> float:
    """Speed (sqrt m) where the line through two (v, excess) points reaches 0."""
    (v0, y0), (v1, y1) = points
    if y1 == y0:
        return math.nan
    return v0 - y0 * (v1 - v0) / (y1 - y0)


def _one_sided_step(seen: dict, lo, hi, rtol: float, misses: int) -> float:
    """Next height when every drop so far fails (``hi`` the lowest) or passes (``lo`` the
    highest): the predicted crossing, just past it, with a step doubled per repeated miss.

    The prediction is the line from the check's touchdown value (v = 0) through the edge drop
    when all drops fail: a utilisation that steepens with speed (contact stiffening, the
    clearance) lies below that chord, so the chord's crossing is at or below the true one and
    the next drop brackets it; the secant through the two drops nearest the edge otherwise (all
    passing: extrapolating up from below)."""
    failing = hi is not None
    edge = hi if failing else lo
    ue = min(seen[edge][0], _U_CAP)
    near = sorted(seen, key=lambda h: abs(math.log(h / edge)))[:2]
    v = math.sqrt(edge)
    a = seen[edge][3] if len(seen[edge]) > 3 else None
    if (len(near) < 2 or failing) and a is not None and 0.0 < a < min(ue, 1.0):
        # The line from the touchdown value at v = 0 through this drop, on the check's scale.
        vc = _crossing_speed(
            [(0.0, _excess((a,), seen[edge])), (v, _excess(seen[edge], seen[edge]))]
        )
    elif len(near) < 2:
        vc = v / ue  # no preload known: the crossing without one, a bound
    else:
        vc = _crossing_speed([(math.sqrt(h), _excess(seen[h], seen[edge])) for h in near])
        if not math.isfinite(vc) or vc <= 0 or (vc < v) != failing:
            vc = v / ue if (v / ue < v) == failing else v * (0.5 if failing else 2.0)
    hc = vc * vc
    close = 1.0 + rtol * (1.0 - 1e-9)
    near_edge = edge / close if failing else edge * close  # a bracket there is closed
    if (hc >= near_edge) if failing else (hc <= near_edge):
        return near_edge  # the crossing is predicted within the tolerance of the edge
    # Aim a half tolerance past the prediction, so a good one makes the bracket at once.
    hc = hc / math.sqrt(1.0 + rtol) if failing else hc * math.sqrt(1.0 + rtol)
    if misses:
        hc = edge * (hc / edge) ** (2.0**misses)
    return hc


def _bracketed_step(seen: dict, lo: float, hi: float, rtol: float, widths: list) -> float:
    """Next height inside (lo, hi): close the bracket from the side the prediction is near, else
    a half tolerance below the prediction; bisection when the prediction is unusable or the
    bracket stalls."""
    ref = seen[hi]  # the failing check: its own line predicts where it reaches 1

    def point(h: float) -> tuple:
        return math.sqrt(h), _excess(seen[h], ref)

    same = sorted(
        (h for h in seen if h != hi and seen[h][1] == ref[1]),
        key=lambda h: abs(math.log(h / hi)),
    )
    if seen[lo][1] != ref[1] and same:
        # Another check is critical below the crossing (a kink in the utilisation): the secant
        # through the failing check's two nearest drops, not across the kink.
        vc = _crossing_speed([point(hi), point(same[0])])
    else:
        vc = _crossing_speed([point(lo), point(hi)])
        third = [point(h) for h in same if h != lo][:1]
        a = ref[3] if len(ref) > 3 else None
        if not third and a is not None and 0.0 < a < 1.0:
            third = [(0.0, _excess((a,), ref))]  # the touchdown value: the curve's third point
        if seen[lo][1] == ref[1] and third:
            vq = _inverse_quadratic([point(lo), point(hi), third[0]])
            if math.isfinite(vq) and math.sqrt(lo) < vq < math.sqrt(hi):
                vc = vq
    hc = vc * vc if math.isfinite(vc) else math.nan
    if not (lo < hc < hi):
        return math.sqrt(lo * hi)
    close = 1.0 + rtol * (1.0 - 1e-9)  # a hair inside the tolerance, against roundoff
    up = lo * close  # a failure here closes the bracket
    down = hi / close  # a pass here closes it
    if len(widths) >= 3 and widths[-1] > 0.5 * widths[-3]:
        # Stalled: the predictions keep landing on one side (a curved utilisation). Step twice as
        # far from the end the prediction is near (at least to where a bracket closes), or
        # bisect when that leaves the bracket.
        near_lo = math.log(hc / lo) < math.log(hi / hc)
        mid = math.sqrt(lo * hi)
        if near_lo:
            h = max(up, lo * (hc / lo) ** 2)
            return h if h <= mid else mid  # never past the bisection
        h = min(down, hi * (hc / hi) ** 2)
        return h if h >= mid else mid
    # A prediction within two tolerances of an end: one tolerance from that end, where the
    # expected outcome closes the bracket (and the other moves the end a full tolerance on).
    if hc <= lo * close**2 and up < hi:
        return up
    if hc >= hi / close**2 and down > lo:
        return down
    return hc / math.sqrt(1.0 + rtol)


def _inverse_quadratic(points: list) -> float:
    """Speed at excess 0 of the quadratic v(excess) through three (v, excess) points (Brent's
    inverse quadratic interpolation); nan when two excesses coincide."""
    (a, fa), (b, fb), (c, fc) = points
    if fa == fb or fb == fc or fa == fc:
        return math.nan
    return (
        a * fb * fc / ((fa - fb) * (fa - fc))
        + b * fa * fc / ((fb - fa) * (fb - fc))
        + c * fa * fb / ((fc - fa) * (fc - fb))
    )


def check_search_range(
    h_min_m: float, h_max_m: float, rtol: float, h_start_m: float | None = None
) -> None:
    """The search range and tolerance (:func:`find_limit`'s), or a ``ValueError`` naming the
    field; :func:`search_config` checks them too, so a bad range stops before the first drop."""
    heights = (("h_min_m", h_min_m), ("h_max_m", h_max_m), ("h_start_m", h_start_m))
    for name, value in heights:
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(
                f"drop search {name} = {value!r} m is out of range; allowed (0, inf) m"
            )
    if h_min_m >= h_max_m:
        raise ValueError(
            f"drop search range [{h_min_m:g}, {h_max_m:g}] m is empty; need h_min_m < h_max_m"
        )
    if not 0 < rtol < 0.5:
        raise ValueError(f"drop search rtol = {rtol!r} is out of range; allowed (0, 0.5)")


def search_config(
    net: Network,
    *,
    checks,
    backend: str,
    h_min_m: float,
    h_max_m: float,
    rtol: float,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
    kind: str = "drop",
    method: str = "secant",
) -> dict:
    """What identifies a search, so a resumed run only reuses results of the same search
    (``options``: the backend's, e.g. a MuJoCo timestep; ``kind``: recorded only when not a
    drop, so the keys of drop searches stay what they were; ``method``: recorded unless
    "bisect", so results of the search used before keep their keys and a secant search never
    reuses them: the two place their drops differently, so their limits differ within ``rtol``)."""
    check_search_range(h_min_m, h_max_m, rtol)
    check_search_method(method)
    record = options_record(options)
    return {
        **({"options": record} if record else {}),
        **({"impact": kind} if kind != "drop" else {}),
        **({"search_method": method} if method != "bisect" else {}),
        "vehicle": net.name,
        "kind": net.kind,
        "total_mass_kg": round(net.total_mass, 9),
        "bending_stiffness_factor": net.bending_stiffness_factor,
        "bending_factors": net.bending_factors,
        "stress_measure": stress_measure,
        "damping": net.damping_record(),
        "string_factor": net.safety.string_factor,
        "rod_factor": net.safety.rod_factor,
        "design_options": design_options(net),
        "materials": [net.rod_material.name]
        + ([net.string_material.name] if net.string_material is not None else []),
        "checks": None if checks is None else sorted(checks),
        "backend": backend,
        "h_min_m": h_min_m,
        "h_max_m": h_max_m,
        "rtol": rtol,
    }


def design_options(net: Network) -> dict:
    """The design options beyond the paper's model that a network was built with, for a search's
    configuration: rods as beams, compliant mounts, end caps (the contact stiffness), the buckling
    rule and rate-dependent strengths. Each is absent at its default, so searches of the paper's
    model keep the keys they always had."""
    spec = net.spec
    out = {
        "rod_segments": net.rod_segments,
        "mounts": None if net.mounts is None else net.mounts.to_dict(),
        "buckling": net.safety.buckling,
        "buckling_imperfection_ratio": net.safety.buckling_imperfection_ratio,
        "strain_rate_strengths": net.safety.strain_rate_strengths,
    }
    if spec is not None:
        out["end_cap_stiffness_N_per_m"] = end_cap_stiffness(spec)
    return {k: v for k, v in out.items() if v is not None}


LIMITS_FILE = "limits.jsonl"
"""Default name of a search's results file (``drop --find-limit`` writes ``DIR/limits.jsonl``)."""


def _limit_sample(net: Network, attitudes: tuple, kw: dict, index: int) -> list[dict]:
    return [find_limit(net, attitudes[index], **kw).to_dict()]


def search_limits(
    net: Network,
    attitudes: list[DropAttitude],
    jsonl: str | Path | None = None,
    *,
    checks: tuple | None = None,
    backend: str = "analytic",
    h_min_m: float = 0.05,
    h_max_m: float = 100.0,
    rtol: float = 0.01,
    progress: bool = True,
    executor: Executor | None = None,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
    kind: str = "drop",
    desc: str | None = None,
    method: str = "secant",
) -> list[LimitResult]:
    """:func:`find_limit` for every attitude, appending each result to ``jsonl`` as it finishes.

    One sample of :func:`~tensegrity_mj.runner.sweep.run_sweep` per attitude, in a shared results
    file: lines already in ``jsonl`` with the same search configuration (:func:`search_config`)
    and attitude are reused, so an interrupted search resumes; lines of other searches stay and
    are left alone. The folder is locked while the search runs. ``executor``
    (``tensegrity_mj.runner.sweep.make_executor``) runs attitudes in parallel; None runs them here.
    ``jsonl`` None keeps nothing. ``kind``: "drop" or "wall" (:func:`find_limit`); ``desc``: the
    progress bar's label; ``method``: :data:`SEARCH_METHODS`. Returns the results in the order of
    ``attitudes``.
    """
    kw = dict(
        checks=checks,
        backend=backend,
        h_min_m=h_min_m,
        h_max_m=h_max_m,
        rtol=rtol,
        stress_measure=stress_measure,
        options=options,
        kind=kind,
        method=method,
    )
    config = search_config(net, **kw)
    path = None if jsonl is None else Path(jsonl)
    records = run_sweep(
        partial(_limit_sample, net, tuple(attitudes), kw),
        range(len(attitudes)),
        None if path is None else path.parent,
        config=config,
        executor=SerialExecutor() if executor is None else executor,
        records_per_sample=1,
        progress=progress,
        desc=desc or f"{kind} limit ({net.name}, {backend})",
        results_file=LIMITS_FILE if path is None else path.name,
        shared=True,
        sample_keys=[_attitude_key(a) for a in attitudes],
        unit="attitude",
        versions_of=backend_libraries(backend),
    )
    return [LimitResult.from_dict(r) for r in records]


def _attitude_key(a: DropAttitude) -> list:
    """What identifies an attitude among a search's results: its name and down direction."""
    return [a.name] + [round(float(c), 9) for c in a.down_body]


def summarize(results: list[LimitResult]) -> dict:
    """Worst case, distribution and failing components of a set of per-attitude limits.

    Attitudes that fail even at the lowest height searched (``bound == "below_range"``) have no
    limit, only the bound "below h_min": they are counted (``below_range``) and make the worst
    case "below h_min", but stay out of the height statistics, which cover the other attitudes.
    """
    below = [r for r in results if r.bound == "below_range"]
    inside = [r for r in results if r.bound != "below_range"]
    h = np.array([r.limit_height_m for r in inside])
    worst = below[0] if below else inside[int(np.argmin(h))]
    failing: dict[str, int] = {}
    checks: dict[str, int] = {}
    for r in results:
        if r.failing_check is not None:
            key = f"{r.failing_check}: {r.failing_member}"
            failing[key] = failing.get(key, 0) + 1
            checks[r.failing_check] = checks.get(r.failing_check, 0) + 1

    def stat(fn):
        return float(fn(h)) if len(h) else None

    return {
        "attitudes": len(results),
        "worst": worst.to_dict(),
        "worst_below_h_min": bool(below),
        "worst_height_m": None if below else stat(np.min),
        "worst_speed_mps": None if below else worst.limit_speed_mps,
        "statistics_over_attitudes": len(inside),
        "median_height_m": stat(np.median),
        "mean_height_m": stat(np.mean),
        "p10_height_m": stat(lambda a: np.percentile(a, 10)),
        "p90_height_m": stat(lambda a: np.percentile(a, 90)),
        "best_height_m": stat(np.max),
        "first_failure_counts": dict(sorted(failing.items(), key=lambda kv: -kv[1])),
        "failing_check_counts": dict(sorted(checks.items(), key=lambda kv: -kv[1])),
        "above_range": int(sum(r.bound == "above_range" for r in results)),
        "below_range": len(below),
    }


def summary_text(summary: dict, title: str = "") -> str:
    w = summary["worst"]
    lines = [title] if title else []
    lines.append(f"  attitudes: {summary['attitudes']}")
    first = f"first to fail: {w['failing_check']} ({w['failing_member']})"
    if summary["worst_below_h_min"]:
        lines.append(
            f"  worst case: below h_min ({summary['below_range']} attitude(s) fail even at the "
            f"lowest height searched, e.g. {w['attitude']}, {first}); lower --h-min to find "
            "their limit"
        )
    else:
        lines.append(
            f"  worst case: {summary['worst_height_m']:.2f} m "
            f"({summary['worst_speed_mps']:.1f} m/s), attitude {w['attitude']}, {first}"
        )
    n, excl = summary["statistics_over_attitudes"], summary["below_range"]
    if n:
        lines.append(
            "  distribution of the limit height"
            f"{f' (over {n}, without the {excl} below h_min)' if excl else ''}: "
            f"p10 {summary['p10_height_m']:.2f} m, median {summary['median_height_m']:.2f} m, p90 "
            f"{summary['p90_height_m']:.2f} m, best {summary['best_height_m']:.2f} m"
        )
    lines.append(
        "  first component to fail (attitudes): "
        + ", ".join(f"{k} x{v}" for k, v in summary["first_failure_counts"].items())
    )
    if summary["above_range"]:
        lines.append(
            f"  {summary['above_range']} attitude(s) pass at h_max: their limit is a lower bound"
        )
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Per-check utilisation against height (the drop-test study)
# ----------------------------------------------------------------------------------------------


def utilisation_curves(
    net: Network,
    attitude: DropAttitude,
    heights_m,
    backend: str = DEFAULT_BACKEND,
    options=None,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
) -> dict:
    """Unfactored utilisation (peak stress / allowable, safety factors 1) of each of the paper's
    structural checks (``check_names(STRUCTURAL, paper_only=True)``: the curves' columns do not
    depend on the spec's options) and the propeller clearance over a grid of drop heights, for one
    attitude (``options``: the backend's options dataclass; ``stress_measure``: what the checks
    judge with).

    Returns:
        {"heights_m": (H,), "speed_mps": (H,), check: {"utilisation": (H,), "member": [H names],
        "peak_Pa": (H,)}, ..., "min_prop_clearance_m": (H,) or None}. A factored check at eta
        fails where eta x utilisation >= 1.
    """
    unit = with_safety_factor(net, 1.0)
    h = np.asarray(heights_m, float)
    out: dict = {"heights_m": h, "speed_mps": np.array([drop_speed(v) for v in h])}
    structural = check_names(STRUCTURAL, paper_only=True)
    for name in structural:
        out[name] = {
            "utilisation": np.full(len(h), np.nan),
            "member": [""] * len(h),
            "peak_Pa": np.full(len(h), np.nan),
        }
    clearance = []
    R = attitude.matrix
    for k, hk in enumerate(h):
        _, report = drop(unit, float(hk), R, backend, stress_measure, options)
        for name in structural:
            c = report.checks.get(name)
            if c is None:
                out[name]["utilisation"][k] = 0.0
                continue
            out[name]["utilisation"][k] = 1.0 / (1.0 + c.margin)
            out[name]["member"][k] = c.member
            out[name]["peak_Pa"][k] = c.peak
        clearance.append(report.peaks.get("min_prop_clearance_m"))
    out["min_prop_clearance_m"] = None if clearance[0] is None else np.array(clearance, float)
    return out


def crossing_height(heights_m: np.ndarray, values: np.ndarray, level: float = 1.0) -> float:
    """First height where ``values`` reaches ``level``, interpolated log-log between grid points
    (stress grows like a power of height). 0 if already at the first point, inf if never."""
    h = np.asarray(heights_m, float)
    v = np.asarray(values, float)
    above = np.flatnonzero(v >= level)
    if len(above) == 0:
        return math.inf
    k = int(above[0])
    if k == 0:
        return 0.0
    lh0, lh1 = math.log(h[k - 1]), math.log(h[k])
    lv0, lv1 = math.log(max(v[k - 1], 1e-300)), math.log(max(v[k], 1e-300))
    w = (math.log(level) - lv0) / (lv1 - lv0) if lv1 != lv0 else 1.0
    return float(math.exp(lh0 + w * (lh1 - lh0)))


def curve_config(
    net: Network,
    heights_m,
    *,
    backend: str = DEFAULT_BACKEND,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
) -> dict:
    """What identifies a set of utilisation curves (as :func:`search_config` for a search: the
    rod layout, the design options and the materials included, so curves of different designs
    never share a cache)."""
    record = options_record(options)
    return {
        **({"options": record} if record else {}),
        "vehicle": net.name,
        "kind": net.kind,
        "total_mass_kg": round(net.total_mass, 9),
        "bending_factors": net.bending_factors,
        "damping": net.damping_record(),
        "design_options": design_options(net),
        "materials": [net.rod_material.name]
        + ([net.string_material.name] if net.string_material is not None else []),
        "stress_measure": stress_measure,
        "backend": backend,
        "heights_m": [float(h) for h in heights_m],
    }


def _curve_sample(net, attitudes, heights_m, backend, options, stress_measure, index) -> list:
    att = attitudes[index]
    curves = utilisation_curves(net, att, heights_m, backend, options, stress_measure)
    return [canonical({**att.describe(), **curves})]


def sweep_curves(
    net: Network,
    attitudes: list[DropAttitude],
    heights_m,
    jsonl: str | Path | None = None,
    *,
    backend: str = DEFAULT_BACKEND,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
    executor: Executor | None = None,
    progress: bool = True,
) -> list[dict]:
    """:func:`utilisation_curves` for every attitude, resumable as :func:`search_limits` is (one
    sample per attitude in the shared results file ``jsonl``, configuration
    :func:`curve_config`).

    Returns one record per attitude, in order: the attitude's fields (``DropAttitude.describe``)
    and its curves with lists for arrays.
    """
    path = None if jsonl is None else Path(jsonl)
    return run_sweep(
        partial(
            _curve_sample,
            net,
            tuple(attitudes),
            np.asarray(heights_m, float),
            backend,
            options,
            stress_measure,
        ),
        range(len(attitudes)),
        None if path is None else path.parent,
        config=curve_config(
            net, heights_m, backend=backend, stress_measure=stress_measure, options=options
        ),
        executor=SerialExecutor() if executor is None else executor,
        records_per_sample=1,
        progress=progress,
        desc=f"{net.kind} drops ({backend})",
        results_file="curves.jsonl" if path is None else path.name,
        shared=True,
        sample_keys=[_attitude_key(a) for a in attitudes],
        unit="attitude",
        versions_of=backend_libraries(backend),
    )
