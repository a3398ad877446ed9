"""The design checks (paper Sec. II-A, Eqs. StringStressLimit to RodJointStressLimit, and the
options beyond the paper), one function each, and :data:`CHECKS`, the registry that names them.

A check reads one trajectory's stress histories and the report's refined peaks
(:class:`CheckInputs`, built by :func:`tensegrity_mj.stress.analyze`) and returns a :class:`Check`
(pass/fail, margin, peak, allowable, member, equation), or None where it does not apply (a design
without strings has no string check). It is declared once, with the decorator
:func:`design_check`:

    @design_check(STRING_STRENGTH, part="string", kind=STRUCTURAL)
    def string_strength(inputs: CheckInputs) -> Check | None: ...

and from then on ``stress.analyze`` runs it and reports it, in registry order; the drop-limit
search counts it, the validation and the mission verdict judge the structure with it when it is
``STRUCTURAL``, and ``drop --find-limit --checks`` accepts its name (:func:`check_names`). Modules
that name one check use its constant (:data:`PROP_EXPOSURE`, ...), never the string.

Kinds: ``STRUCTURAL`` (failing means a component breaks), ``EXPOSURE`` (a propeller disc leaves
the shell) and ``RUN`` (the run itself: it ended before the collision did, so its peaks are not
final). A check that exists only with a spec option beyond the paper names it (``option``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import Callable

import numpy as np
from numba import njit

from . import jitcache  # noqa: F401 (the kernels' cache stamp, before any cached kernel)
from .forces import _rod_constants
from .network import Network
from .spec import DEFAULT_IMPERFECTION_RATIO, Material
from .trajectory import Trajectory, _sample_rod_forces, dense_pieces

DYNAMIC_BUCKLING_POINTS = 2001
"""Uniform samples (besides the stored ones) on which the dynamic buckling check follows each
rod's load, from the trajectory's dense output."""

STRUCTURAL = "structural"
EXPOSURE = "exposure"
RUN = "run"
KINDS = (STRUCTURAL, EXPOSURE, RUN)
"""What a failed check means: a component breaks, a propeller is exposed, the run is unfinished."""

STRING_STRENGTH = "string_strength"
ROD_STRENGTH = "rod_strength"
ROD_DYNAMIC_BUCKLING = "rod_dynamic_buckling"
JOINT_NODE_STRENGTH = "joint_node_strength"
PROP_EXPOSURE = "prop_exposure"
COLLISION_COMPLETE = "collision_complete"
"""The built-in checks' names (report keys), for the modules that name one of them."""


@dataclass
class Check:
    """One design check: pass/fail and margin (>= 0 passes).

    Stress checks: margin = allowable / (factor x peak) - 1. Exposure: margin = (clearance -
    threshold) / propeller radius (a length check has no factor).

    ``report_peaks`` holds peaks the check measured on its own (the dynamic buckling check's time
    above the Euler load), which the report adds to its peaks.
    """

    name: str
    passed: bool
    margin: float
    peak: float
    allowable: float
    factor: float
    member: str
    equation: str
    report_peaks: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "passed": bool(self.passed),
            "margin": report_number(self.margin),
            "peak": report_number(self.peak),
            "allowable": report_number(self.allowable),
            "safety_factor": self.factor,
            "member": self.member,
            "equation": self.equation,
        }


def report_number(x):
    """A report's number as plain JSON data: a float, None for NaN or missing, "inf"/"-inf"."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else (None if math.isnan(x) else ("inf" if x > 0 else "-inf"))


# --------------------------------------------------------------------------------------------
# Options beyond the paper (docs/validation.md): rate-dependent strengths, dynamic buckling.
# Both are spec options (``safety.strain_rate_strengths``, ``safety.buckling``), off by default.
# --------------------------------------------------------------------------------------------


def rate_factor(material: Material | None, rate_per_s: np.ndarray) -> np.ndarray:
    """Strength factor of the log-linear rate law, 1 + C ln(eps_dot / eps_dot_ref) above the
    reference rate and 1 below it (``Material.strain_rate_coefficient`` C and
    ``strain_rate_reference_per_s``); 1 everywhere for a material without rate data."""
    rate = np.asarray(rate_per_s, float)
    if material is None or material.strain_rate_coefficient is None:
        return np.ones_like(rate)
    ratio = np.maximum(rate / material.strain_rate_reference_per_s, 1.0)
    return 1.0 + material.strain_rate_coefficient * np.log(ratio)


def loading_rates(t: np.ndarray, stress: np.ndarray, youngs: np.ndarray) -> np.ndarray:
    """Mean strain rate of each column from the start of the collision to its peak (1/s):
    (sigma_peak - sigma(0)) / (E t_peak), the rate a coupon loaded to the same peak in the same
    time would see; 0 where the peak is at t = 0 or not above the start."""
    k = np.argmax(stress, axis=0)
    cols = np.arange(stress.shape[1])
    rise = stress[k, cols] - stress[0]
    t_pk = t[k] - t[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where((t_pk > 0) & (rise > 0), rise / (youngs * t_pk), 0.0)
    return rate


@njit(cache=True)
def _modal_growth(t, p, omega, w0, q0):  # pragma: no cover - compiled
    """First-mode amplitude of imperfect columns under a varying axial load (exact steps for the
    load held at its mid-step value, sub-stepped so that no step turns the mode by more than
    0.2 rad). Returns the largest |q| over each interval ending at every sample, (T, K)."""
    n_t, n_k = p.shape
    out = np.zeros((n_t, n_k))
    for k in range(n_k):
        q, v = q0[k], 0.0
        out[0, k] = abs(q)
        cap = 1e6 * w0[k]
        for i in range(1, n_t):
            h_all = t[i] - t[i - 1]
            if h_all <= 0.0:
                out[i, k] = abs(q)
                continue
            rate = omega[k] * math.sqrt(abs(1.0 - max(p[i - 1, k], p[i, k])) + 1.0)
            n_sub = max(1, int(math.ceil(h_all * rate / 0.2)))
            h = h_all / n_sub
            peak = abs(q)
            for j in range(n_sub):
                f = (j + 0.5) / n_sub
                pk = p[i - 1, k] + f * (p[i, k] - p[i - 1, k])
                a = omega[k] ** 2 * (1.0 - pk)
                b = omega[k] ** 2 * pk * w0[k]
                if a > 1e-12 * omega[k] ** 2:
                    w = math.sqrt(a)
                    qp = b / a
                    d = q - qp
                    c, sn = math.cos(w * h), math.sin(w * h)
                    q, v = qp + d * c + v / w * sn, -d * w * sn + v * c
                elif a < -1e-12 * omega[k] ** 2:
                    g = math.sqrt(-a)
                    qp = b / a
                    d = q - qp
                    c, sn = math.cosh(g * h), math.sinh(g * h)
                    q, v = qp + d * c + v / g * sn, d * g * sn + v * c
                else:
                    q, v = q + v * h + 0.5 * b * h * h, v + b * h
                if abs(q) > cap:  # far past any failure: stop the growth from overflowing
                    q = math.copysign(cap, q)
                    v = 0.0
                peak = max(peak, abs(q))
            out[i, k] = peak
    return out


def dynamic_buckling(net: Network, t: np.ndarray, rod_stress: np.ndarray) -> dict:
    """Dynamic buckling of every full rod (``safety.buckling = "dynamic"``).

    A pinned rod of length L (its buckling length, ``Network.buckling_length``) with an initial
    bow w0 sin(pi s / L), w0 = ``safety.buckling_imperfection_ratio`` x L, under the axial load
    P(t) (its most compressed piece): the first mode's extra amplitude q obeys
    M q'' + K (1 - P / P_E) q = K (P / P_E) w0 with K = E I (pi / L)^4 L / 2, P_E = pi^2 E I / L^2
    and the modal mass M = rho A L / 2 plus the quadcopter's rigid node masses on the rod times
    sin^2 (pi s / L). Above P_E the mode grows like cosh(omega sqrt(P / P_E - 1) t), so a load
    that passes the Euler load for a small part of the mode's period amplifies the bow little,
    and one that stays there long buckles the rod: the imperfection-amplification view of
    dynamic pulse buckling (N. J. Hoff, "The dynamic buckling of elastic columns", J. Appl. Mech.
    18 (1951) 68-74; H. E. Lindberg and A. L. Florence, "Dynamic Pulse Buckling", Martinus
    Nijhoff, 1987, ch. 2). The stress at the outer fibre is P / A + E r (pi / L)^2 |q|.

    Args:
        net: the design.
        t: (T,) sample times (s).
        rod_stress: (T, R) axial rod stress, compression positive, in ``net.rods`` order.

    Returns:
        {"stress": (T, K) outer-fibre stress (Pa), "pieces": K lists of rod columns,
        "time_above_euler_s": (K,), "omega_radps": (K,), "euler_load_N": (K,)}.
    """
    groups = _buckling_constants(net)[0]
    force = np.maximum(rod_stress, 0.0) * net.area[net.rods]
    return dynamic_buckling_of_loads(
        net, t, np.stack([force[:, g].max(axis=1) for g in groups], axis=1)
    )


def dynamic_buckling_of_loads(net: Network, t: np.ndarray, load: np.ndarray) -> dict:
    """:func:`dynamic_buckling` from each full rod's axial load (T, K), N, compression positive
    (its most compressed piece's, :func:`rod_loads_of_forces`)."""
    groups, (e, a, r, length, p_e, omega, w0) = _buckling_constants(net)
    p = load / p_e
    q0 = w0 * np.clip(p[0], 0.0, 0.99) / (1.0 - np.clip(p[0], 0.0, 0.99))  # at rest: static bow
    amp = _modal_growth(
        np.ascontiguousarray(t, float), np.ascontiguousarray(p, float), omega, w0, q0
    )
    stress = load / a + e * r * (math.pi / length) ** 2 * amp
    dt = np.diff(t, prepend=t[0])
    above = ((p > 1.0) * dt[:, None]).sum(axis=0)
    return {
        "stress": stress,
        "pieces": groups,
        "time_above_euler_s": above,
        "omega_radps": omega,
        "euler_load_N": p_e,
    }


def rod_loads_of_forces(net: Network, force: np.ndarray) -> np.ndarray:
    """Each full rod's compressive load (T, K), N, from the rod pieces' elastic forces (T, R)
    (tension positive): :func:`dynamic_buckling`'s loads of the stress -F / A, to the bit, by
    one compiled pass (:func:`_rod_loads_kernel`) without its (T, R) temporaries."""
    return _rod_loads_kernel(np.ascontiguousarray(force, float), *_rod_groups(net))


def rod_loads_at(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """:func:`rod_loads_of_forces` of ``traj.rod_forces_at(t)``, to the bit: over a compiled
    run's dense pieces one pass that keeps neither positions nor piece forces
    (:func:`_dense_rod_loads_kernel`)."""
    net = traj.network
    pieces = dense_pieces(traj)
    t = np.atleast_1d(np.asarray(t, float))
    if pieces is None:
        return rod_loads_of_forces(net, traj.rod_forces_at(t))
    ts, t_old, h, y_old, q, n_nodes = pieces
    seg = np.clip(np.searchsorted(ts, t, side="left") - 1, 0, len(h) - 1)
    return _dense_rod_loads_kernel(
        seg, t, t_old, h, y_old, q, n_nodes, *_rod_constants(net), *_rod_groups(net)
    )


@lru_cache(maxsize=128)
def _rod_groups(net: Network) -> tuple:
    """(the rod pieces' areas, each piece's full rod, the number of full rods), as the load
    kernels take them: once per design."""
    groups = _buckling_constants(net)[0]
    column_group = np.empty(len(net.rods), np.int64)
    for k, g in enumerate(groups):
        column_group[g] = k
    return np.ascontiguousarray(net.area[net.rods], float), column_group, len(groups)


@njit(cache=True, inline="always")
def _clipped_load(force, area):  # pragma: no cover - compiled
    """A rod piece's compressive load max(-F / A, 0) A: numpy's arithmetic in its order
    (np.maximum's NaN propagation; a stress of -0.0 gives +0.0, as np.maximum(x, 0.0) returns
    its second operand for equal zeros)."""
    stress = -force / area
    return (stress if (stress > 0.0 or stress != stress) else 0.0) * area


@njit(cache=True, inline="always")
def _take_loads(out, i, loads, column_group):  # pragma: no cover - compiled
    """Each full rod's load at sample ``i``: the largest of its pieces' ``loads`` (non-negative,
    so in any order), NaN where a piece's is NaN."""
    for c in range(len(loads)):
        f, k = loads[c], column_group[c]
        acc = out[i, k]
        if f != f or acc != acc:
            out[i, k] = math.nan
        elif f > acc:
            out[i, k] = f


@njit(cache=True)
def _rod_loads_kernel(force, area, column_group, n_groups):  # pragma: no cover - compiled
    """Each full rod's load (T, K) from its pieces' forces (T, R) (:func:`_clipped_load`,
    :func:`_take_loads`)."""
    n_t, n_r = force.shape
    out = np.full((n_t, n_groups), -1.0)
    loads = np.empty(n_r)
    for i in range(n_t):
        for c in range(n_r):  # branch-free: SIMD lanes
            loads[c] = _clipped_load(force[i, c], area[c])
        _take_loads(out, i, loads, column_group)
    return out


@njit(cache=True)
def _dense_rod_loads_kernel(seg, t, t_old, h, y_old, q, n_nodes, ends, stiffness, rest, floor,
                            area, column_group, n_groups):  # fmt: skip  # pragma: no cover
    """:func:`_rod_loads_kernel` of ``trajectory._rod_forces_kernel``'s forces, sample by sample
    (the same dense positions and piece forces): the same bits."""
    m, n_r = t.shape[0], ends.shape[0]
    out = np.full((m, n_groups), -1.0)
    x = np.empty(3 * n_nodes)
    force = np.empty(n_r)
    for i in range(m):
        _sample_rod_forces(i, seg, t, t_old, h, y_old, q, n_nodes, ends, stiffness, rest, floor,
                           x, force)  # fmt: skip
        for c in range(n_r):  # branch-free: SIMD lanes
            force[c] = _clipped_load(force[c], area[c])
        _take_loads(out, i, force, column_group)
    return out


@lru_cache(maxsize=128)
def _buckling_constants(net: Network) -> tuple:
    """The full rods of :func:`dynamic_buckling` (their piece columns) and their constants (E, A,
    r, buckling length, Euler load, first-mode frequency, initial bow), once per design."""
    rods = net.rods
    rod_ids = net.rod_id[rods]
    groups = [np.flatnonzero(rod_ids == k) for k in np.unique(rod_ids)]
    first = np.array([g[0] for g in groups])
    m = rods[first]
    e, i2, a, r = (net.youngs_modulus[m], net.second_moment[m], net.area[m], net.outer_radius[m])
    length = net.buckling_length[m]
    p_e = math.pi**2 * e * i2 / length**2
    k_modal = e * i2 * (math.pi / length) ** 4 * length / 2.0
    m_modal = net.rod_material.density_kg_m3 * a * length / 2.0
    spec = net.spec
    if spec is not None:
        q = spec.quadcopter
        rigid = (q.mass_kg - (q.mounted_mass_kg or 0.0)) / 4.0
        for g_k, grp in enumerate(groups):
            nodes = np.unique(net.members[rods[grp]])
            ends = [n for n in nodes if sum(n in net.members[rods[c]] for c in grp) == 1]
            for n in set(int(v) for v in net.prop_nodes) & set(int(v) for v in nodes):
                s_along = np.linalg.norm(net.x0_body[n] - net.x0_body[ends[0]])
                m_modal[g_k] += rigid * math.sin(math.pi * s_along / length[g_k]) ** 2
    omega = np.sqrt(k_modal / m_modal)
    ratio = spec.safety.buckling_imperfection_ratio if spec is not None else None
    w0 = (DEFAULT_IMPERFECTION_RATIO if ratio is None else ratio) * length
    return groups, (e, a, r, length, p_e, omega, w0)


# --------------------------------------------------------------------------------------------
# What a check reads, and the stages the strength checks share
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CheckInputs:
    """What a design check reads, in the stress measure the checks judge with.

    Attributes:
        traj: the trajectory (its network, times, dense output, scenario and status).
        string, rod, joint_node: (T, S), (T, R), (T, J) stress histories at the stored samples,
            Pa, as in :class:`tensegrity_mj.stress.StressHistory` (rod: compression positive).
        peaks: the report's peaks so far (``StressReport.peaks``: the refined string, rod and
            joint-node stresses, the smallest propeller clearance).
        peak_members: where each of them is (``StressReport.peak_members``).
    """

    traj: Trajectory
    string: np.ndarray
    rod: np.ndarray
    joint_node: np.ndarray
    peaks: dict
    peak_members: dict

    @property
    def net(self) -> Network:
        return self.traj.network

    @property
    def rated(self) -> bool:
        """Strengths rise with the loading rate (``safety.strain_rate_strengths``)."""
        return bool(self.net.safety.strain_rate_strengths)

    @property
    def dynamic(self) -> bool:
        """Buckling is judged by the dynamic rule (``safety.buckling = "dynamic"``)."""
        return self.net.safety.buckling == "dynamic"

    @cached_property
    def compression(self) -> np.ndarray:
        """(T, R) rod compression stress, Pa (0 in tension)."""
        return np.maximum(self.rod, 0.0)

    @cached_property
    def rod_strengths(self) -> np.ndarray:
        """(R,) each rod piece's strength, Pa: the rod yield, rate-raised when rated (shared by
        the rod strength and the dynamic buckling check)."""
        net = self.net
        if not self.rated:
            return np.full(len(net.rods), net.rod_material.yield_strength_Pa)
        return rate_raised(
            net.rod_material, self.traj.t, self.compression, net.youngs_modulus[net.rods]
        )


RATED = " with rate-raised strengths"
"""What a strength check's equation adds when each member is judged at its own loading rate."""


def rate_raised(
    material: Material, t: np.ndarray, stress: np.ndarray, youngs: np.ndarray
) -> np.ndarray:
    """Each column's strength at its own mean loading rate (:func:`loading_rates`): the yield
    strength times :func:`rate_factor`, Pa."""
    return material.yield_strength_Pa * rate_factor(material, loading_rates(t, stress, youngs))


def _critical(peaks: np.ndarray, allow: np.ndarray) -> int:
    """Column with the largest peak / allowable."""
    return int(np.argmax(peaks / allow))


TIE_RTOL = 1e-9
"""Stresses this close (relative) are tied (``stress.TIE_RTOL`` is this one): mirror-image members
of a symmetric attitude differ by round-off alone, 1e-15 to 1e-12."""


def _with_refined(
    c: int, top: float, allow: np.ndarray, members: list, peak: float, member: str
) -> tuple[int, float]:
    """The critical column and its peak, from the sampled critical column ``c`` (largest sample
    ``top``) and the report's refined peak ``peak`` at ``member``: the refined member where its
    utilisation is the larger (beyond a tie), else ``c`` with the larger of its two values.

    The refined peak is a true value of its member's stress between samples; the samples'
    critical column can be another member, a mirror image whose sampled value is round-off above
    the refined member's samples but whose own peak between samples was never refined. Judging
    that column by its samples alone under-reads the check by the sampling's miss (0.55 % on a
    beam drop)."""
    if member not in members:
        return c, top
    r = members.index(member)
    if r == c:
        return c, max(top, peak)
    if peak / allow[r] > (1.0 + TIE_RTOL) * top / allow[c]:
        return r, peak
    return c, top


def _yield_check(
    inputs: CheckInputs,
    name: str,
    key: str,
    members: list,
    material: Material,
    youngs: np.ndarray,
    factor: float,
    equation: str,
) -> Check:
    """A strength check of the stress history ``key`` (``CheckInputs.string``, ...) against the
    material's yield.

    Rate-independent: the report's refined peak ``{key}_stress_Pa`` at its member. Rated: every
    column against its own rate-raised strength; the critical column's largest sample (its refined
    peak where that is the same member)."""
    peak, member = inputs.peaks[f"{key}_stress_Pa"], inputs.peak_members[key]
    allowable = material.yield_strength_Pa
    if inputs.rated:
        history = getattr(inputs, key)
        allow = rate_raised(material, inputs.traj.t, history, youngs)
        col_max = history.max(axis=0)
        c = _critical(col_max, allow)
        c, peak = _with_refined(c, float(col_max[c]), allow, members, peak, member)
        allowable, member, equation = float(allow[c]), members[c], equation + RATED
    return _strength_check(name, peak, allowable, factor, member, equation)


def _strength_check(
    name: str, peak: float, allowable: float, factor: float, member: str, equation: str, **extra
) -> Check:
    """A stress check: factor x peak < allowable, margin allowable / (factor x peak) - 1."""
    return Check(
        name,
        factor * peak < allowable,
        allowable / (factor * max(peak, 1e-30)) - 1.0,
        peak,
        allowable,
        factor,
        member,
        equation,
        **extra,
    )


# --------------------------------------------------------------------------------------------
# The registry
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DesignCheck:
    """One registered check.

    Attributes:
        name: its report key (``StressReport.checks``) and ``--checks`` choice.
        judge: the check: :class:`CheckInputs` -> :class:`Check`, or None where it does not apply.
        part: what it judges, in words (the validation's tables).
        kind: ``STRUCTURAL``, ``EXPOSURE`` or ``RUN`` (what a failure means).
        option: the spec option beyond the paper that adds it; None for the paper's checks.
    """

    name: str
    judge: Callable[[CheckInputs], Check | None]
    part: str
    kind: str
    option: str | None = None


CHECKS: dict[str, DesignCheck] = {}
"""The registry, in report order: name -> check. ``stress.analyze`` runs every entry; the drop
limits, the validation, the mission verdict and the command line read their names from it."""


def register_check(check: DesignCheck) -> DesignCheck:
    """Add a check to the registry (after the ones there: the report lists checks in this order)."""
    if check.kind not in KINDS:
        raise ValueError(f"check {check.name!r} kind {check.kind!r} is unknown; allowed: {KINDS}")
    CHECKS[check.name] = check
    return check


def design_check(name: str, *, part: str, kind: str, option: str | None = None):
    """Decorator: register the function as the check ``name`` (see :class:`DesignCheck`)."""

    def register(judge: Callable[[CheckInputs], Check | None]):
        register_check(DesignCheck(name, judge, part, kind, option))
        return judge

    return register


def check_names(*kinds: str, paper_only: bool = False) -> tuple[str, ...]:
    """The registered checks of the given kinds (none given: all), in registry order;
    ``paper_only``: only the paper's (no spec option adds them)."""
    return tuple(
        name
        for name, c in CHECKS.items()
        if (not kinds or c.kind in kinds) and not (paper_only and c.option is not None)
    )


def choose_checks(names, option: str = "checks") -> tuple[str, ...]:
    """``names`` (a sequence, or one comma-separated string) as a tuple of design checks (the
    structural and exposure ones), or a ValueError naming the unknown ones and the choices."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",")]
    chosen = tuple(n for n in names if n)
    allowed = check_names(STRUCTURAL, EXPOSURE)
    bad = [n for n in chosen if n not in allowed]
    if bad:
        raise ValueError(
            f"{option} {', '.join(bad)} unknown; allowed: {', '.join(sorted(allowed))}"
        )
    return chosen


def run_checks(inputs: CheckInputs) -> dict[str, Check]:
    """Every registered check that applies, in registry order: name -> :class:`Check`."""
    out = {}
    for name, check in CHECKS.items():
        result = check.judge(inputs)
        if result is not None:
            out[name] = result
    return out


# --------------------------------------------------------------------------------------------
# The checks, in report order
# --------------------------------------------------------------------------------------------


@design_check(STRING_STRENGTH, part="string", kind=STRUCTURAL)
def string_strength(inputs: CheckInputs) -> Check | None:
    """Eq. StringStressLimit, eta_s sigma_s < sigma_sy: the strings against their yield."""
    net = inputs.net
    if not len(net.strings):
        return None
    law = net.string_law is not None
    return _yield_check(
        inputs,
        STRING_STRENGTH,
        "string",
        [net.member_names[k] for k in net.strings],
        string_design_material(net),
        net.youngs_modulus[net.strings],
        net.safety.string_factor,
        "eta_s sigma_s < sigma_sy (StringStressLimit"
        + (", sigma_sy = the string law's allowable break stress)" if law else ")"),
    )


def string_design_material(net) -> Material:
    """The string material as the string check reads it: the catalog entry, with a tabulated law
    (``shell.string_law = "catalog"``) its strength replaced by the law's allowable break stress
    (``allowable_break_stress_Pa``, docs/stress.md): the check stays a stress check with the
    spec's safety factor, judged against the break data the law was built from."""
    m = net.string_material
    if net.string_law is None:
        return m
    return dataclasses.replace(m, yield_strength_Pa=net.string_law.allowable_break_stress_Pa)


@design_check(ROD_STRENGTH, part="rod (strength or static buckling)", kind=STRUCTURAL)
def rod_strength(inputs: CheckInputs) -> Check | None:
    """Eqs. RodStressLimit and RodBucklingLimit, eta_r sigma_r < min(sigma_ry, sigma_rb): rod
    compression against the yield and the Euler stress of the whole rod (with the dynamic
    buckling rule the yield alone; buckling is then :func:`rod_dynamic_buckling`'s). The critical
    piece and sample are the ones of the largest utilisation."""
    net, factor = inputs.net, inputs.net.safety.rod_factor
    strength = inputs.rod_strengths
    if inputs.dynamic:
        allow = strength
        equation = "eta_r sigma_r < sigma_ry (RodStressLimit; buckling: rod_dynamic_buckling)"
    else:
        allow = np.minimum(strength, net.buckling_stress[net.rods])
        equation = "eta_r sigma_r < min(sigma_ry, sigma_rb) (RodStressLimit, RodBucklingLimit)"
    util = factor * inputs.compression / allow
    k, c = np.unravel_index(int(np.argmax(util)), util.shape)
    names = [net.member_names[m] for m in net.rods]
    c, peak = _with_refined(
        int(c),
        float(inputs.rod[k, c]),
        allow,
        names,
        inputs.peaks["rod_stress_Pa"],
        inputs.peak_members["rod"],
    )
    return _strength_check(ROD_STRENGTH, peak, float(allow[c]), factor, names[c], equation)


@design_check(
    ROD_DYNAMIC_BUCKLING,
    part="rod (dynamic buckling)",
    kind=STRUCTURAL,
    option='safety.buckling = "dynamic"',
)
def rod_dynamic_buckling(inputs: CheckInputs) -> Check | None:
    """Dynamic buckling (:func:`dynamic_buckling`): axial plus the grown bow's bending stress of
    every full rod against the strength of its weakest piece, on the rod load between the stored
    steps too where the trajectory has dense output."""
    if not inputs.dynamic:
        return None
    traj, net = inputs.traj, inputs.net
    r_idx = net.rods
    if traj.dense is not None and len(traj.t) > 1:
        t_b = np.union1d(traj.t, np.linspace(traj.t[0], traj.t[-1], DYNAMIC_BUCKLING_POINTS))
        load = rod_loads_at(traj, t_b)  # no velocities, positions or piece forces kept
        dyn = dynamic_buckling_of_loads(net, t_b, load)
    else:
        dyn = dynamic_buckling(net, traj.t, inputs.rod)
    strength = np.array([inputs.rod_strengths[g].min() for g in dyn["pieces"]])
    col_max = dyn["stress"].max(axis=0)
    c = _critical(col_max, strength)
    piece = r_idx[dyn["pieces"][c][0]]
    return _strength_check(
        ROD_DYNAMIC_BUCKLING,
        float(col_max[c]),
        float(strength[c]),
        net.safety.rod_factor,
        f"rod{int(net.rod_id[piece])}",
        "eta_r (P / A + E r (pi / L)^2 |q|) < sigma_ry, q the first mode grown from the "
        "initial bow (Hoff 1951; Lindberg & Florence 1987)",
        report_peaks={
            "rod_time_above_euler_s": float(dyn["time_above_euler_s"].max()),
            "rod_dynamic_buckling_stress_Pa": float(col_max[c]),
        },
    )


@design_check(JOINT_NODE_STRENGTH, part="joint node (bending)", kind=STRUCTURAL)
def joint_node_strength(inputs: CheckInputs) -> Check | None:
    """Eq. RodJointStressLimit, eta_r sigma_j < sigma_ry: bending plus axial stress at every
    bending joint's node against the rod yield."""
    net = inputs.net
    if not len(net.joints):
        return None
    rod = net.rod_material
    youngs = np.full(len(net.joints), rod.youngs_modulus_Pa)
    return _yield_check(
        inputs,
        JOINT_NODE_STRENGTH,
        "joint_node",
        list(net.joint_names),
        rod,
        youngs,
        net.safety.rod_factor,
        "eta_r sigma_j < sigma_ry (RodJointStressLimit)",
    )


@design_check(PROP_EXPOSURE, part="propeller discs (exposure)", kind=EXPOSURE)
def prop_exposure(inputs: CheckInputs) -> Check | None:
    """Exposure: the smallest propeller-disc clearance from the shell's face planes stays at or
    above ``safety.min_prop_clearance_m`` (no shell: no check)."""
    clearance = inputs.peaks["min_prop_clearance_m"]
    if clearance is None:
        return None
    net = inputs.net
    threshold = net.safety.min_prop_clearance_m
    return Check(
        PROP_EXPOSURE,
        clearance >= threshold,
        (clearance - threshold) / net.prop_radius_m,
        clearance,
        threshold,
        1.0,
        inputs.peak_members["clearance"],
        "min disc-to-face distance >= threshold (exposure)",
    )


@design_check(COLLISION_COMPLETE, part="the run", kind=RUN)
def collision_complete(inputs: CheckInputs) -> Check | None:
    """A run that reached its duration while the vehicle still moved into the obstacle fails: its
    peaks are not final (a run that stopped at rebound or separation has no check)."""
    traj = inputs.traj
    scen = traj.scenario
    if scen is None or traj.status != "duration":
        return None
    v_end = float(traj.com_velocity[-1] @ scen.normal)
    if not v_end < 0:
        return None
    return Check(
        COLLISION_COMPLETE,
        False,
        -1.0,
        v_end,
        0.0,
        1.0,
        "vehicle",
        "run ended while still moving into the obstacle: the peaks are not final; raise duration_s",
    )
