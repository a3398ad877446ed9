"""Uncertainty propagation: the paper's four experiments predicted as probabilities of failure
over the best estimates' scatter (``tensegrity-mj validate``, docs/validation.md).

N joint samples of every uncertain input (the catalog's ``best_estimate`` distributions of the
rod and string materials, and ``models/prediction_inputs.toml``: as-built pre-tension, the
concrete's and the end caps' stiffness, the masses, the quadcopter rods' clamped stiffening, the
prop guard's frame material and section) are drawn from a scrambled Sobol sequence or a Latin
hypercube (``scipy.stats.qmc``, seeded). For each experiment every (sample, attitude) pair is one
impact at the experiment's height or speed, one sample of the sweep runner
(:func:`tensegrity_mj.runner.sweep.run_sweep`: resumable, local processes or Dask), in the
prediction physics of ``properties.with_properties``: safety factor 1, dynamic buckling, the
clamped length stiffened (rods as beams), material damping at the sampled damping ratios.

A pair fails when a structural check's utilisation (1 / (1 + margin)) reaches 1 (string
strength, rod strength, dynamic buckling, joint-node strength; propeller exposure is no
breakage). Reported per experiment: p_fail over the pairs with a 90 % interval, the member kind
first to fail (the check with the highest utilisation, the one that reaches failure at the lowest
impact speed) and its share of the failing pairs, a fragility curve and the inputs that drive the
prediction (partial rank correlation coefficients, :func:`prcc`).

Fragility curve: the utilisation of each check grows about linearly with impact speed,
u(v) = u_0 + (u_exp - u_0) v / v_exp (u_0 the pre-tension's share at touchdown; the rule the
drop-limit search of docs/drop_tests.md rests on), so each pair's run at the experiment's speed
gives its failure speed and p_fail(v) is the share of pairs whose failure speed lies below v. At
the experiment's own speed the curve is the simulated p_fail exactly; away from it, it is that
extrapolation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from ..checks import (
    JOINT_NODE_STRENGTH,
    ROD_DYNAMIC_BUCKLING,
    ROD_STRENGTH,
    STRING_STRENGTH,
    STRUCTURAL,
    check_names,
)
from ..errors import SimulationError
from ..network import build_network
from ..properties import (
    BEST_ESTIMATE,
    Distribution,
    best_estimates,
    best_material,
    best_string,
    clamp_length,
    prediction_inputs,
)
from ..runner.sweep import run_sweep
from ..scenario import GRAVITY_MPS2
from ..spec import DampingSpec, VehicleSpec, load_materials
from ..viz.plots import pyplot, save_figure
from . import droplimits
from .validation import EXPERIMENTS, Experiment

MEMBER_KINDS = {
    STRING_STRENGTH: "string",
    ROD_STRENGTH: "rod",
    ROD_DYNAMIC_BUCKLING: "rod",
    JOINT_NODE_STRENGTH: "joint_node",
}
"""The member kind a failing check names (the ``first_failure`` keys)."""

SAMPLING_METHODS = ("sobol", "lhs")

PENALTY_AREA_OVER_LENGTH_M = 0.01 / 3.0
"""The paper's obstacle penalty spring E A / L: 0.01 m^2 over 3 m (``collision.
obstacle_stiffness_N_per_m`` = 14e9 x 0.01 / 3 in the specs); the sample varies E."""

END_CAP_MATERIAL = "pa66_gf30"
"""The catalog entry the printed end caps are made of, its modulus the sampled
``end_cap_modulus_Pa``."""

FRAME_MATERIAL = "pa66_gf30"
"""The prop guard's frame: a moulded polyamide with the sampled ``frame_*`` properties."""

TARGETS = {
    "a": ("below", "p_fail < 0.5"),
    "b": ("above", "p_fail > 0.5 and a string first in most failing samples"),
    "c": ("above", "p_fail > 0.5"),
    "d": ("below", "p_fail < 0.5"),
}
"""The issue's targets, per experiment."""

CONFIDENCE = 0.90
BOOTSTRAP_RESAMPLES = 2000


# ----------------------------------------------------------------------------------------------
# Inputs and samples
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Input:
    """One uncertain input of the study: its distribution and the vehicles it acts on."""

    name: str
    distribution: Distribution
    vehicles: tuple


_TENSEGRITY_INPUTS = (
    "pretension_N",
    "concrete_modulus_Pa",
    "end_cap_modulus_Pa",
    "end_cap_thickness_m",
    "shell_mass_kg",
    "quadcopter_mass_kg",
    "clamp_bending_stiffness_N_m2",
)
_PROP_GUARD_INPUTS = (
    "concrete_modulus_Pa",
    "quadcopter_mass_kg",
    "prop_guard_mass_kg",
    "frame_youngs_modulus_Pa",
    "frame_strength_Pa",
    "frame_density_kg_m3",
    "frame_damping_ratio",
    "frame_arm_mass_fraction",
)


VALIDATION_TOLERANCE = (1e-3, 1e-6)
"""The validation study's Radau tolerance (rtol, atol in m; ``tensegrity-mj validate``'s default),
looser than the solver's default (1e-4, 1e-7 m, which holds a single case's peaks to 0.1 %): a
prediction is a share of failing runs, and at this tolerance it moved by at most 0.005 (beams
N = 16, 32 x 24: 0.978 / 1.000 / 0.839 / 0.410 against 0.973 / 1.000 / 0.842 / 0.406; 42 of
3 072 runs crossed utilisation 1, both ways) at a third of the wall-clock (340 s against 1097 s,
docs/validation.md, "Timing"). ``--node-rtol 1e-4 --node-atol 1e-7`` gives the exact peaks."""


def study_inputs(spec: VehicleSpec, string_law: str = "catalog") -> list[Input]:
    """Every uncertain input, in the order of the sample's dimensions: the tensegrity's rod and
    string material properties (the catalog's best-estimate distributions), then the inputs of
    ``prediction_inputs.toml``. With ``string_law = "catalog"`` and a line that has a tabulated
    law, the line's modulus and strength give way to the law's curve and its break stress
    (normal, the law's ``break_stress_cv``)."""
    catalog = best_estimates()
    rod, line = spec.shell.rod_material.name, spec.shell.string_material.name
    out = [Input(f"{rod}.{p}", d, ("tensegrity",)) for p, d in catalog[rod].items()]
    law = spec.shell.string_material.law if string_law == "catalog" else None
    for prop, dist in catalog[line].items():
        if law is None or prop in ("density_kg_m3", "damping_ratio"):
            out.append(Input(f"{line}.{prop}", dist, ("tensegrity",)))
    if law is not None:  # the law's curve sets the stiffness; its break data the strength
        dist = Distribution(
            "break_stress_Pa", law.break_stress_Pa, "normal",
            {"sd": law.break_stress_cv * law.break_stress_Pa},
            f"the line's law [{line}.law]: {law.source}", "Pa",
        )  # fmt: skip
        out.append(Input(f"{line}.law.break_stress_Pa", dist, ("tensegrity",)))
    others = prediction_inputs()
    for name, dist in others.items():
        vehicles = tuple(
            v
            for v, names in (("tensegrity", _TENSEGRITY_INPUTS), ("prop_guard", _PROP_GUARD_INPUTS))
            if name in names
        )
        if vehicles:
            out.append(Input(name, dist, vehicles))
    return out


def draw_samples(inputs: list[Input], n: int, seed: int, method: str = "sobol") -> list[dict]:
    """``n`` joint samples {input: value}: the unit cube's points (scrambled Sobol or a Latin
    hypercube, seeded) through each input's quantile function. Inputs are drawn independently:
    no source gives their correlation."""
    from scipy.stats import qmc

    if method not in SAMPLING_METHODS:
        raise ValueError(
            f"sampling = {method!r} is unknown; allowed: {', '.join(SAMPLING_METHODS)}"
        )
    check_count(n, "samples")
    d = len(inputs)
    if method == "sobol":
        u = qmc.Sobol(d, scramble=True, seed=seed).random(n)  # n a power of 2 balances best
    else:
        u = qmc.LatinHypercube(d, seed=seed).random(n)
    cols = {i.name: i.distribution.ppf(u[:, k]) for k, i in enumerate(inputs)}
    return [{name: float(col[s]) for name, col in cols.items()} for s in range(n)]


def check_count(n, name: str) -> int:
    """An integer >= 1, or a ``ValueError`` naming ``name``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{name} = {n!r} is out of range; allowed integers >= 1")
    return int(n)


def _material(base, values: dict, prefix: str, keys: dict):
    return best_material(base, {prop: values[prefix + k] for prop, k in keys.items()})


_MATERIAL_KEYS = {
    p: p for p in ("density_kg_m3", "youngs_modulus_Pa", "yield_strength_Pa", "damping_ratio")
}
_FRAME_KEYS = {
    "density_kg_m3": "density_kg_m3",
    "youngs_modulus_Pa": "youngs_modulus_Pa",
    "yield_strength_Pa": "strength_Pa",
    "damping_ratio": "damping_ratio",
}


def _string(material, values: dict, string_law: str) -> dict:
    prefix = f"{material.name}."
    if string_law == "catalog" and material.law is not None:
        own = {k: values[prefix + k] for k in ("density_kg_m3", "damping_ratio")}
        own["break_stress_Pa"] = values[prefix + "law.break_stress_Pa"]
        return best_string(material, own)
    mat = _material(material, values, prefix, _MATERIAL_KEYS)
    return {"string_material": mat, "string_law": "linear"}


def sample_spec(
    spec: VehicleSpec,
    values: dict,
    vehicle: str,
    rod_segments: int | None = None,
    damping: str = "material",
    string_law: str = "catalog",
) -> VehicleSpec:
    """The spec of one property sample for ``vehicle``, in the prediction physics: sampled
    materials and inputs, safety factors 1, dynamic buckling, ``damping`` for every kind.

    The prop guard (experiment c) weighs ``prop_guard_mass_kg``; the quadcopter in it weighs
    ``quadcopter_mass_kg``; of the frame's rest a share ``frame_arm_mass_fraction`` forms the two
    arm rods the model builds and the rest (the ducts round the propellers) sits on the motor
    nodes."""
    sh, q = spec.shell, spec.quadcopter
    safety = dataclasses.replace(spec.safety, string_factor=1.0, rod_factor=1.0, buckling="dynamic")
    collision = dataclasses.replace(
        spec.collision,
        obstacle_stiffness_N_per_m=values["concrete_modulus_Pa"] * PENALTY_AREA_OVER_LENGTH_M,
    )
    out = spec.replace(
        safety=safety,
        collision=collision,
        damping=DampingSpec.uniform(damping),
        properties=BEST_ESTIMATE,
    )
    if vehicle == "tensegrity":
        cap = dataclasses.replace(
            best_material(load_materials()[END_CAP_MATERIAL]),
            youngs_modulus_Pa=values["end_cap_modulus_Pa"],
        )
        shell = dataclasses.replace(
            sh,
            rod_material=_material(
                sh.rod_material, values, f"{sh.rod_material.name}.", _MATERIAL_KEYS
            ),
            **_string(sh.string_material, values, string_law),
            pretension_N=values["pretension_N"],
            mass_kg=values["shell_mass_kg"],
            end_cap_material=cap,
            end_cap_thickness_m=values["end_cap_thickness_m"],
            end_cap_contact_radius_m=sh.rod_outer_radius_m,
        )
        quad = dataclasses.replace(
            q,
            mass_kg=values["quadcopter_mass_kg"],
            clamp_bending_stiffness_N_m2=values["clamp_bending_stiffness_N_m2"],
            clamp_length_m=clamp_length(q),
        )
        return out.replace(shell=shell, quadcopter=quad).with_rod_segments(rod_segments)
    frame_kg = values["prop_guard_mass_kg"] - values["quadcopter_mass_kg"]
    if frame_kg <= 0:
        raise ValueError(f"a sample's prop-guard frame mass {frame_kg:g} kg must be positive")
    arms_kg = values["frame_arm_mass_fraction"] * frame_kg
    frame = _material(load_materials()[FRAME_MATERIAL], values, "frame_", _FRAME_KEYS)
    shell = dataclasses.replace(
        sh, rod_material=frame, mass_kg=arms_kg, end_cap_material=None, end_cap_thickness_m=None,
        end_cap_contact_radius_m=None,
    )  # fmt: skip
    quad = dataclasses.replace(q, mass_kg=values["prop_guard_mass_kg"] - arms_kg)
    return out.replace(shell=shell, quadcopter=quad).with_rod_segments(rod_segments)


# ----------------------------------------------------------------------------------------------
# One (sample, attitude) pair
# ----------------------------------------------------------------------------------------------

_NETWORKS: dict = {}
"""Per worker process: the network of the last few (experiment, sample) pairs, so the attitudes
of one sample share one build."""


def _network(spec, values, vehicle, rod_segments, damping, string_law):
    key = (spec, vehicle, rod_segments, damping, string_law, tuple(sorted(values.items())))
    if key not in _NETWORKS:
        if len(_NETWORKS) > 8:
            _NETWORKS.clear()
        s = sample_spec(spec, values, vehicle, rod_segments, damping, string_law)
        _NETWORKS[key] = droplimits.with_safety_factor(build_network(s, vehicle), 1.0)
    return _NETWORKS[key]


def _pair_task(job: dict, index: int) -> list[dict]:
    """One impact of sample ``index // M`` in attitude ``index % M`` at the experiment's height."""
    m = len(job["attitudes"])
    s, a = divmod(index, m)
    exp: Experiment = job["experiment"]
    att = job["attitudes"][a]
    net = _network(
        job["spec"], job["samples"][s], exp.vehicle, job["rod_segments"], job["damping"],
        job["string_law"],
    )  # fmt: skip
    record = {"sample": s, "attitude": att.name}
    try:
        traj, report = droplimits.impact(
            net, exp.height_m, att.matrix, exp.impact, options=job["options"]
        )
    except SimulationError as exc:
        return [{**record, "error": str(exc).splitlines()[0], "failed": None}]
    u, u0 = {}, {}
    for name in job["checks"]:
        c = report.checks.get(name)
        if c is None:
            continue
        u[name] = 1.0 / (1.0 + c.margin) if c.margin > -1.0 else math.inf
        pre = droplimits.preload_utilisation(traj, name, c.member)
        if pre is None and name == ROD_DYNAMIC_BUCKLING and ROD_STRENGTH in report.checks:
            pre = droplimits.preload_utilisation(
                traj, ROD_STRENGTH, report.checks[ROD_STRENGTH].member
            )  # the rod's pre-compression: the dynamic check's load at touchdown
        u0[name] = 0.0 if pre is None else float(pre)
    broken = traj.extras.get("strings_broken") or []
    if broken and STRING_STRENGTH in u:  # the law broke a string: it failed whatever its peak
        u[STRING_STRENGTH] = max(u[STRING_STRENGTH], 1.0)
    critical = max(u, key=lambda k: u[k])
    return [
        {
            **record,
            "utilisation": u,
            "utilisation_touchdown": u0,
            "critical_check": critical,
            "critical_member": report.checks[critical].member,
            "failed": bool(u[critical] >= 1.0),
            "max_member_strain": report.info.get("max_member_strain"),
            "strings_broken": [b["string"] for b in broken],
        }
    ]


def _pair_batch(job: dict, chunk: tuple) -> dict:
    return {index: _pair_task(job, index) for index in chunk}


def run_experiment(
    spec: VehicleSpec,
    exp: Experiment,
    samples: list[dict],
    attitudes: int,
    *,
    seed: int = 0,
    rod_segments: int | None = None,
    damping: str = "material",
    string_law: str = "catalog",
    out_dir: str | Path | None = None,
    executor=None,
    progress: bool = True,
    options=None,
    config: dict | None = None,
) -> list[dict]:
    """Every (sample, attitude) pair of one experiment on the sweep runner: one record each, in
    the order sample-major (resumable in ``out_dir``)."""
    ref = build_network(spec.with_rod_segments(None), exp.vehicle)
    atts = droplimits.drop_attitudes(ref, attitudes, seed)
    job = {
        "spec": spec,
        "samples": samples,
        "attitudes": atts,
        "experiment": exp,
        "rod_segments": rod_segments,
        "damping": damping,
        "string_law": string_law,
        "seed": seed,
        "options": options,
        "checks": check_names(STRUCTURAL),
    }
    cfg = {
        **(config or {}),
        "experiment": exp.key,
        "height_m": exp.height_m,
        "impact": exp.impact,
        "attitudes": [droplimits._attitude_key(a) for a in atts],
        "rod_segments": rod_segments,
        "damping": damping,
        "string_law": string_law,
        "options": None if options is None else repr(options),
    }
    return run_sweep(
        None,
        range(len(samples) * len(atts)),
        out_dir,
        config=cfg,
        executor=executor,
        batch_task=partial(_pair_batch, job),
        chunk_size=len(atts),  # one property sample's attitudes: one network build, one pickle
        records_per_sample=1,
        progress=progress,
        desc=f"({exp.key}) {exp.label}",
        unit="run",
    )


# ----------------------------------------------------------------------------------------------
# What the runs say
# ----------------------------------------------------------------------------------------------


def _matrix(records: list[dict], n: int, m: int, key) -> np.ndarray:
    out = np.full((n, m), np.nan)
    for k, r in enumerate(records):
        s, a = divmod(k, m)
        out[s, a] = key(r)
    return out


def failure_matrix(records: list[dict], n: int, m: int) -> np.ndarray:
    """(N, M) 1 failed, 0 survived, nan a run that did not finish (its error is in the record)."""
    return _matrix(records, n, m, lambda r: np.nan if r["failed"] is None else float(r["failed"]))


def p_fail_interval(fails: np.ndarray, seed: int = 0) -> tuple[float, list[float]]:
    """p_fail over the finished pairs and its 90 % interval.

    The attitudes of one property sample share its properties, so the pairs are not independent:
    the interval is the wider of a bootstrap over the property samples (each resample keeps a
    sample's attitudes together; percentile interval, seeded) and the Clopper-Pearson interval of
    the per-sample mean taken as one trial per sample (the smallest effective count)."""
    from scipy import stats

    per_sample = np.nanmean(fails, axis=1)
    ok = np.isfinite(per_sample)
    per_sample = per_sample[ok]
    n = len(per_sample)
    p = float(np.nanmean(fails))
    rng = np.random.default_rng(seed)
    boot = per_sample[rng.integers(0, n, size=(BOOTSTRAP_RESAMPLES, n))].mean(axis=1)
    tail = 0.5 * (1.0 - CONFIDENCE)
    lo, hi = np.quantile(boot, [tail, 1.0 - tail])
    k = round(p * n)
    cp_lo = 0.0 if k == 0 else stats.beta.ppf(tail, k, n - k + 1)
    cp_hi = 1.0 if k == n else stats.beta.ppf(1.0 - tail, k + 1, n - k)
    return p, [float(min(lo, cp_lo)), float(max(hi, cp_hi))]


def first_failure(records: list[dict]) -> dict:
    """Member kind -> share of the failing pairs whose most utilised check is of that kind."""
    kinds = [
        MEMBER_KINDS.get(r["critical_check"], r["critical_check"]) for r in records if r["failed"]
    ]
    if not kinds:
        return {}
    names, counts = np.unique(kinds, return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return {str(names[i]): float(counts[i] / len(kinds)) for i in order}


def failure_speed_ratio(record: dict) -> float:
    """The impact speed at which this pair fails, over the experiment's (u linear in speed:
    min over checks of (1 - u_0) / (u - u_0)); inf if no check's utilisation grows."""
    if record.get("failed") is None:
        return math.nan
    best = math.inf
    for name, u in record["utilisation"].items():
        u0 = min(record["utilisation_touchdown"].get(name, 0.0), 0.999)
        if u > u0:
            best = min(best, (1.0 - u0) / (u - u0))
    return best


def _speed(exp: Experiment) -> float:
    """The simulated impact speed sqrt(2 g h) (the wall's equivalent height gives its speed)."""
    return math.sqrt(2.0 * GRAVITY_MPS2 * exp.height_m)


def fragility(records: list[dict], exp: Experiment, speeds_mps: np.ndarray) -> np.ndarray:
    """p_fail at each impact speed (the linear-in-speed extrapolation of each pair's run)."""
    ratio = np.array([failure_speed_ratio(r) for r in records])
    ratio = ratio[np.isfinite(ratio) | np.isinf(ratio)]
    crit = ratio * _speed(exp)
    return np.array([float(np.mean(crit <= v)) for v in speeds_mps])


def prcc(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Partial rank correlation coefficient of each column of ``x`` (N, D) with ``y`` (N,), and
    its two-sided p-value: the correlation of the ranks' residuals after a linear regression on
    the other inputs' ranks (Marino et al. 2008, J. Theor. Biol. 254:178, "A methodology for
    performing global uncertainty and sensitivity analysis in systems biology")."""
    from scipy import stats

    n, d = x.shape
    rx = np.column_stack([stats.rankdata(c) for c in x.T])
    ry = stats.rankdata(y)
    r = np.zeros(d)
    for k in range(d):
        others = np.column_stack([np.ones(n), np.delete(rx, k, axis=1)])
        res_x = rx[:, k] - others @ np.linalg.lstsq(others, rx[:, k], rcond=None)[0]
        res_y = ry - others @ np.linalg.lstsq(others, ry, rcond=None)[0]
        den = np.linalg.norm(res_x) * np.linalg.norm(res_y)
        r[k] = 0.0 if den == 0 else float(res_x @ res_y / den)
    dof = max(n - 2 - (d - 1), 1)
    t = r * np.sqrt(dof / np.maximum(1.0 - r**2, 1e-12))
    return r, 2.0 * stats.t.sf(np.abs(t), dof)


def sensitivity(records, samples, inputs, vehicle, m) -> list[dict]:
    """PRCC of every input the vehicle uses against each sample's mean (over the attitudes) of
    its failure-speed margin v_fail / v_exp (rank-based: any monotone measure gives the same),
    ordered by |PRCC|. Negative: raising the input lowers the failure speed (a weaker vehicle)."""
    used = [i for i in inputs if vehicle in i.vehicles]
    n = len(samples)
    ratio = _matrix(records, n, m, failure_speed_ratio)
    y = np.nanmedian(np.where(np.isinf(ratio), 1e3, ratio), axis=1)
    ok = np.isfinite(y)
    x = np.array([[s[i.name] for i in used] for s in samples])[ok]
    if ok.sum() < len(used) + 3:
        return []
    r, p = prcc(x, y[ok])
    rows = [
        {"input": i.name, "prcc": float(rk), "p_value": float(pk)} for i, rk, pk in zip(used, r, p)
    ]
    return sorted(rows, key=lambda row: -abs(row["prcc"]))


def conditional_p_fail(
    fails: np.ndarray, samples: list[dict], name: str, bins: int = 4, strings=None
) -> list:
    """p_fail within each quantile bin of one input's sampled values: how the prediction moves
    with that input alone across its cited range. [(low, high, p_fail, string share of the
    failing runs or None), ...] (``strings``: (N, M) 1 where a string failed first)."""
    v = np.array([s[name] for s in samples])
    edges = np.quantile(v, np.linspace(0.0, 1.0, bins + 1))
    out = []
    for k in range(bins):
        sel = (v >= edges[k]) & ((v <= edges[k + 1]) if k == bins - 1 else (v < edges[k + 1]))
        n_fail = np.nansum(fails[sel])
        share = None if strings is None or n_fail == 0 else float(np.nansum(strings[sel]) / n_fail)
        out.append([float(edges[k]), float(edges[k + 1]), float(np.nanmean(fails[sel])), share])
    return out


def target_met(exp: Experiment, p: float, kinds: dict) -> bool:
    side, _ = TARGETS[exp.key]
    if side == "below":
        return p < 0.5
    ok = p > 0.5
    if exp.key == "b":
        ok = ok and bool(kinds) and max(kinds, key=kinds.get) == "string" and kinds["string"] > 0.5
    return ok


def _bin_meets(exp: Experiment, b: list) -> bool:
    side, _ = TARGETS[exp.key]
    ok = b[2] < 0.5 if side == "below" else b[2] > 0.5
    if exp.key == "b":
        ok = ok and b[3] is not None and b[3] > 0.5
    return ok


def what_would_meet(exp, fails, samples, sens, inputs, strings=None, top: int = 3) -> list[dict]:
    """For a missed target: the leading inputs (by |PRCC|), p_fail (and for (b) the string share
    of the failing runs) in each quarter of each one's sampled range, and whether a quarter meets
    the target: the input alone moved there, the others still over their ranges."""
    by_name = {i.name: i for i in inputs}
    out = []
    for row in sens[:top]:
        bins = conditional_p_fail(fails, samples, row["input"], strings=strings)
        meets = [b for b in bins if _bin_meets(exp, b)]
        out.append(
            {
                "input": row["input"],
                "prcc": row["prcc"],
                "cited_range": list(by_name[row["input"]].distribution.support),
                "p_fail_by_quarter": bins,
                "inside_range_meets": bool(meets),
                "where": None if not meets else [meets[0][0], meets[0][1]],
            }
        )
    return out


def first_by_strength(records: list[dict], check: str = STRING_STRENGTH) -> float | None:
    """How far ``check``'s strength would have to fall (as a factor on it) for that check to be
    the first to fail in half the failing runs: the median over failing runs of its utilisation
    over the largest other one (utilisation ~ 1 / strength). None: no failing run has it."""
    q = [
        r["utilisation"][check] / max(v for k, v in r["utilisation"].items() if k != check)
        for r in records
        if r.get("failed") and check in r["utilisation"] and len(r["utilisation"]) > 1
    ]
    return float(np.median(q)) if q else None


def summarize(exp, records, samples, inputs, m, seed=0) -> dict:
    """Everything one experiment's runs say (the JSON summary's entry)."""
    n = len(samples)
    fails = failure_matrix(records, n, m)
    p, interval = p_fail_interval(fails, seed)
    kinds = first_failure(records)
    sens = sensitivity(records, samples, inputs, exp.vehicle, m)
    met = target_met(exp, p, kinds)
    strings = _matrix(
        records, n, m,
        lambda r: np.nan if r["failed"] is None
        else float(bool(r["failed"]) and MEMBER_KINDS.get(r["critical_check"]) == "string"),
    )  # fmt: skip
    return {
        "key": exp.key,
        "label": exp.label,
        "observed": "failed" if exp.observed_failure else "survived",
        "outcome": exp.outcome,
        "height_m": exp.height_m,
        "speed_mps": exp.speed_mps,
        "p_fail": p,
        "p_fail_interval": interval,
        "first_failure": kinds,
        "samples": n,
        "attitudes": m,
        "runs_failed_to_finish": int(np.isnan(fails).sum()),
        "max_member_strain_median": float(
            np.nanmedian([r.get("max_member_strain") or np.nan for r in records])
        ),
        "target": TARGETS[exp.key][1],
        "target_met": met,
        "sensitivity": sens,
        "string_first_strength_factor": first_by_strength(records),
        "what_would_meet": (
            [] if met else what_would_meet(exp, fails, samples, sens, inputs, strings)
        ),
    }


def json_entry(summary: dict) -> dict:
    """The ``--json`` entry of one experiment, in the issue's format and nothing else."""
    keys = ("key", "observed", "p_fail", "p_fail_interval", "first_failure", "samples", "attitudes")
    return {k: summary[k] for k in keys}


# ----------------------------------------------------------------------------------------------
# The whole study and its figure
# ----------------------------------------------------------------------------------------------


def run_study(
    spec: VehicleSpec,
    *,
    samples: int,
    attitudes: int,
    seed: int = 0,
    sampling: str = "sobol",
    rod_segments: int | None = None,
    damping: str = "material",
    string_law: str = "catalog",
    out_dir: str | Path | None = None,
    executor=None,
    progress: bool = True,
    options=None,
    experiments=tuple(e.key for e in EXPERIMENTS),
) -> dict:
    """The four experiments' predictions: {"summaries": [...], "records": {key: [...]},
    "samples": [...], "inputs": {name: distribution}, ...}. ``out_dir``: each experiment's runs in
    ``out_dir/<key>/results.jsonl`` (resumable)."""
    check_count(attitudes, "attitudes")
    if string_law not in ("catalog", "linear"):
        raise ValueError(f"string_law = {string_law!r} is unknown; allowed: catalog, linear")
    if spec.shell.string_material.law is None:
        string_law = "linear"  # a line without a tabulated law
    inputs = study_inputs(spec, string_law)
    values = draw_samples(inputs, samples, seed, sampling)
    config = {
        "seed": seed,
        "sampling": sampling,
        # A scrambled Sobol sequence is extensible (the first n of 4n points are the n points), so
        # a Sobol study's sample count is not part of its configuration: --samples 4N resumes an
        # N-sample folder and runs only the new samples. A Latin hypercube's points depend on n.
        "samples": None if sampling == "sobol" else samples,
        "string_law": string_law,
        "spec": spec.name,
        "inputs": {i.name: i.distribution.describe() for i in inputs},
    }
    summaries, records = [], {}
    for exp in EXPERIMENTS:
        if exp.key not in experiments:
            continue
        recs = run_experiment(
            spec, exp, values, attitudes, seed=seed, rod_segments=rod_segments, damping=damping,
            string_law=string_law,
            out_dir=None if out_dir is None else Path(out_dir) / exp.key, executor=executor,
            progress=progress, options=options, config=config,
        )  # fmt: skip
        records[exp.key] = recs
        summaries.append(summarize(exp, recs, values, inputs, attitudes, seed))
    return {
        "summaries": summaries,
        "records": records,
        "samples": values,
        "inputs": {
            i.name: {**i.distribution.describe(), "vehicles": list(i.vehicles)} for i in inputs
        },
        "rod_segments": rod_segments,
        "damping": damping,
        "string_law": string_law,
        "sampling": sampling,
        "seed": seed,
        "properties": BEST_ESTIMATE,
    }


def plot_fragility(result: dict, path: str | Path) -> Path:
    """Fragility curves: p_fail against drop height (tensegrity and prop guard) or wall impact
    speed, from each experiment's runs, with the simulated p_fail and its 90 % interval and the
    observed outcome (green: survived at 0, red: failed at 1) at the experiment."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    panels = {"a": 0, "b": 0, "c": 1, "d": 2}
    colors = {"a": "tab:blue", "b": "tab:purple", "c": "tab:orange", "d": "tab:blue"}
    by_key = {e.key: e for e in EXPERIMENTS}
    for s in result["summaries"]:
        exp = by_key[s["key"]]
        ax = axes[panels[exp.key]]
        wall = exp.impact == "wall"
        x = np.linspace(0.5, 16.0, 200) if wall else np.linspace(0.1, 16.0, 200)
        speeds = x if wall else np.sqrt(2.0 * GRAVITY_MPS2 * x)
        curve = fragility(result["records"][exp.key], exp, speeds)
        at = exp.speed_mps if wall else exp.height_m
        ax.plot(x, curve, color=colors[exp.key], label=f"from the runs of ({exp.key})")
        lo, hi = s["p_fail_interval"]
        ax.errorbar([at], [s["p_fail"]], yerr=[[s["p_fail"] - lo], [hi - s["p_fail"]]],
                    fmt="s", color=colors[exp.key], capsize=4, ms=6,
                    label=f"({exp.key}) simulated p_fail, 90 % interval")  # fmt: skip
        failed = exp.observed_failure
        ax.plot([at], [1.0 if failed else 0.0], "X" if failed else "o", ms=12,
                color="tab:red" if failed else "tab:green", zorder=5,
                label=f"({exp.key}) observed: {'failed' if failed else 'survived'}")  # fmt: skip
        ax.axvline(at, color="0.6", ls=":", lw=1)
        ax.set_xlabel("wall impact speed (m/s)" if wall else "drop height (m)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="center left" if wall else "lower right")
    titles = [
        "tensegrity drop: (a) 7 m, (b) 10.5 m",
        "prop guard drop: (c) 3.25 m",
        "tensegrity wall: (d) 7.8 m/s",
    ]
    for ax, t in zip(axes, titles):
        ax.set_title(t, fontsize=10)
        ax.set_ylabel("probability of failure")
    layout = "lumped" if result["rod_segments"] is None else f"beams N = {result['rod_segments']}"
    n, m = result["summaries"][0]["samples"], result["summaries"][0]["attitudes"]
    fig.suptitle(
        f"Fragility over the best estimates' scatter ({layout}, {result['damping']} damping, "
        f"{n} property samples x {m} attitudes; curves: linear-in-speed extrapolation of each run)",
        fontsize=10,
    )
    return save_figure(fig, path)


def table_markdown(result: dict) -> str:
    """The experiments' table: observed, p_fail (interval), first to fail, target."""
    layout = "lumped" if result["rod_segments"] is None else f"beam{result['rod_segments']}"
    lines = [
        "| experiment | observed | model | p_fail (90 % interval) | first to fail (share of "
        "failing runs) | target | met |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in result["summaries"]:
        kinds = ", ".join(f"{k} {v * 100:.0f} %" for k, v in s["first_failure"].items()) or "-"
        lo, hi = s["p_fail_interval"]
        lines.append(
            f"| ({s['key']}) {s['label']} | {s['outcome']} | {layout} | {s['p_fail']:.2f} "
            f"({lo:.2f}-{hi:.2f}) | {kinds} | {s['target']} | "
            f"{'yes' if s['target_met'] else 'no'} |"
        )
    return "\n".join(lines)


def inputs_markdown(result: dict) -> str:
    """The study's uncertain inputs: best estimate, distribution, sampled range, vehicles."""
    lines = ["| input | best | distribution | sampled range | vehicles |", "|---|---|---|---|---|"]
    for name, d in result["inputs"].items():
        params = ", ".join(f"{k} {d[k]:.4g}" for k in ("low", "high", "sd", "sigma") if k in d)
        lo, hi = d["range"]
        lines.append(
            f"| `{name}` | {d['best']:.4g} | {d['kind']} ({params}) | {lo:.4g} - {hi:.4g} | "
            f"{', '.join(d['vehicles'])} |"
        )
    return "\n".join(lines)


def sensitivity_markdown(result: dict, top: int = 5) -> str:
    lines = ["| experiment | input (PRCC with the failure-speed margin; p-value) |", "|---|---|"]
    for s in result["summaries"]:
        items = "; ".join(
            f"{r['input']} {r['prcc']:+.2f} (p {r['p_value']:.1g})" for r in s["sensitivity"][:top]
        )
        lines.append(f"| ({s['key']}) | {items} |")
    return "\n".join(lines)


__all__ = [
    "MEMBER_KINDS",
    "draw_samples",
    "first_failure",
    "fragility",
    "json_entry",
    "p_fail_interval",
    "plot_fragility",
    "prcc",
    "run_study",
    "sample_spec",
    "study_inputs",
]
