"""The design screen's optimiser: NSGA-II over continuous rod and line sizes and the pre-tension,
snapped to catalog stock at the end (docs/design.md, "Optimiser").

The enumeration (``study.design``) checks every stock pair; the optimiser searches the continuous
space around the stock instead: per trial a rod material and a line material (categorical, among
the catalog entries given), the rod's outer diameter and inner/outer ratio, the line's diameter
(each within the range the catalog's entries of that material span) and the pre-tension (within
the grid's range). A trial is a candidate of made-to-size stock weighed from the material's density
(the catalog's derived entries are weighed the same way) and checked exactly as a catalog
candidate (:func:`tensegrity_mj.study.design.evaluate`). The objectives are the screen's: shell
mass down, smallest margin up.

At the end every trial of the optimiser's Pareto front is snapped to the catalog stock nearest it
in its materials (:func:`snap`: the two nearest rods by (outer, inner) diameter, the two nearest
lines by diameter, the two nearest grid pre-tensions, every combination), the snapped candidates
are checked, and their Pareto front is the result.

Why optuna's NSGA-II sampler (``optuna.samplers.NSGAIISampler``), not pymoo: the space mixes
categorical choices (materials) with continuous sizes, which optuna's define-by-run trials express
directly; the sampler is seeded, so a run is reproducible; and the package is pure Python with a
small dependency set, where pymoo brings a compiled core and several plotting dependencies the
sandbox does not need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..backends import DEFAULT_BACKEND
from ..components import Line, Rod
from ..stress import DEFAULT_STRESS_MEASURE
from . import design

MARGIN_FLOOR = -10.0
"""A trial whose run failed (no margin) counts as this margin, so the sampler still ranks it."""


@dataclass(frozen=True)
class Space:
    """The continuous space: per rod material the (outer diameter, inner/outer ratio) range of its
    catalog entries, per line material the diameter range, and the pre-tension range."""

    rods: dict
    lines: dict
    rod_ranges: dict
    line_ranges: dict
    pretensions: tuple

    @classmethod
    def of(cls, rods: dict, lines: dict, pretensions: tuple) -> "Space":
        rod_ranges, line_ranges = {}, {}
        for r in rods.values():
            od, ratio = r.outer_diameter_m, r.inner_diameter_m / r.outer_diameter_m
            lo = rod_ranges.get(r.material.name, (od, od, ratio, ratio))
            rod_ranges[r.material.name] = (
                min(lo[0], od), max(lo[1], od), min(lo[2], ratio), max(lo[3], ratio)
            )  # fmt: skip
        for ln in lines.values():
            lo = line_ranges.get(ln.material.name, (ln.diameter_m, ln.diameter_m))
            line_ranges[ln.material.name] = (min(lo[0], ln.diameter_m), max(lo[1], ln.diameter_m))
        return cls(rods, lines, rod_ranges, line_ranges, tuple(sorted(pretensions)))

    def material(self, kind: str, name: str):
        entries = self.rods if kind == "rod" else self.lines
        return next(e.material for e in entries.values() if e.material.name == name)


def _suggest(trial, name: str, lo: float, hi: float) -> float:
    return trial.suggest_float(name, lo, hi) if hi > lo else lo


def trial_stock(trial, space: Space) -> tuple[Rod, Line, float]:
    """The made-to-size rod and line and the pre-tension of one trial."""
    rm = trial.suggest_categorical("rod_material", sorted(space.rod_ranges))
    od_lo, od_hi, q_lo, q_hi = space.rod_ranges[rm]
    od = _suggest(trial, f"rod_od_{rm}", od_lo, od_hi)
    ratio = _suggest(trial, f"rod_ratio_{rm}", q_lo, q_hi)
    lm = trial.suggest_categorical("line_material", sorted(space.line_ranges))
    d = _suggest(trial, f"line_d_{lm}", *space.line_ranges[lm])
    t = _suggest(trial, "pretension_N", space.pretensions[0], space.pretensions[-1])
    rod_mat, line_mat = space.material("rod", rm), space.material("line", lm)
    rod = Rod(
        "made_to_size", rod_mat, od, od * ratio,
        rod_mat.density_kg_m3 * math.pi / 4 * od**2 * (1 - ratio**2), "optimiser trial",
    )  # fmt: skip
    line = Line(
        "made_to_size", line_mat, d, line_mat.density_kg_m3 * math.pi / 4 * d**2, "optimiser trial"
    )
    return rod, line, t


SNAP_NEIGHBOURS = 2
"""Stock items per kind a Pareto trial snaps to: the nearest rods, lines and grid pre-tensions
(a continuous optimum between two stock sizes may map to either side on the stock front)."""


def snap(
    rod: Rod, line: Line, pretension: float, space: Space, k: int = SNAP_NEIGHBOURS
) -> list[tuple[str, str, float]]:
    """The ``k`` nearest catalog rods and lines of the trial's materials (relative distance in the
    diameters) and the ``k`` nearest grid pre-tensions, every combination, nearest first."""

    def rod_distance(r: Rod) -> float:
        return math.hypot(
            (r.outer_diameter_m - rod.outer_diameter_m) / rod.outer_diameter_m,
            (r.inner_diameter_m - rod.inner_diameter_m) / rod.outer_diameter_m,
        )

    rods = [r for r in space.rods.values() if r.material.name == rod.material.name]
    lines = [ln for ln in space.lines.values() if ln.material.name == line.material.name]
    near_rods = sorted(rods, key=rod_distance)[:k]
    near_lines = sorted(lines, key=lambda x: abs(x.diameter_m - line.diameter_m))[:k]
    near_t = sorted(space.pretensions, key=lambda p: abs(p - pretension))[:k]
    return [(r.key, ln.key, t) for r in near_rods for ln in near_lines for t in near_t]


def corner_trials(space: Space) -> list[dict]:
    """The two ends of the front per material pair, tried first: the lightest corner (thinnest
    rod wall and line, lowest pre-tension) and the stiffest (thickest), so the front's ends are
    anchored whatever the sampler draws."""
    out = []
    for rm, (od_lo, od_hi, q_lo, q_hi) in sorted(space.rod_ranges.items()):
        for lm, (d_lo, d_hi) in sorted(space.line_ranges.items()):
            for od, q, d, t in (
                (od_lo, q_hi, d_lo, space.pretensions[0]),
                (od_hi, q_lo, d_hi, space.pretensions[-1]),
            ):
                params = {"rod_material": rm, "line_material": lm}
                for key, value, lo, hi in (
                    (f"rod_od_{rm}", od, od_lo, od_hi),
                    (f"rod_ratio_{rm}", q, q_lo, q_hi),
                    (f"line_d_{lm}", d, d_lo, d_hi),
                    ("pretension_N", t, space.pretensions[0], space.pretensions[-1]),
                ):
                    if hi > lo:
                        params[key] = value
                out.append(params)
    return out


def optimise(
    base_raw: dict,
    spec,
    rods: dict,
    lines: dict,
    req: design.Requirement,
    *,
    pretensions: tuple,
    rod_length_m: float,
    fittings_mass_kg: float,
    trials: int = 40,
    seed: int = 0,
    population: int = 10,
    backend: str = DEFAULT_BACKEND,
    stress_measure: str = DEFAULT_STRESS_MEASURE,
    options=None,
    rod_segments=None,
) -> dict:
    """Run NSGA-II for ``trials`` trials, snap its Pareto front to stock and check the snapped
    designs. Returns ``{"trials": [...], "snapped": [records], "front": [records]}``: every trial's
    parameters and objectives, the snapped candidates' records and their Pareto front (lightest
    first)."""
    if not (isinstance(trials, int) and trials >= 2):
        raise ValueError(f"--trials = {trials!r} is out of range; allowed integers >= 2")
    space = Space.of(rods, lines, pretensions)
    kw = dict(
        backend=backend, stress_measure=stress_measure, options=options, rod_segments=rod_segments
    )
    done: list[dict] = []

    def objective(trial):
        rod, line, t = trial_stock(trial, space)
        rec = design.evaluate(
            base_raw, design.Candidate(rod, line, t, rod_length_m, fittings_mass_kg), req, **kw
        )
        m = rec["min_margin"]
        margin = m if m is not None and math.isfinite(m) else MARGIN_FLOOR
        done.append({"params": dict(trial.params), "shell_mass_kg": rec["shell_mass_kg"],
                     "min_margin": margin, "passed": rec["passed"]})  # fmt: skip
        return rec["shell_mass_kg"], max(margin, MARGIN_FLOOR)

    import optuna  # lazy: 0.1 s (asyncio, sqlite) on every command's start-up otherwise

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.NSGAIISampler(population_size=population, seed=seed)
    study = optuna.create_study(directions=["minimize", "maximize"], sampler=sampler)
    for params in corner_trials(space):
        study.enqueue_trial(params)
    study.optimize(objective, n_trials=trials)
    picks = []
    for trial in study.best_trials:
        rod, line, t = trial_stock(optuna.trial.FixedTrial(trial.params), space)
        picks += snap(rod, line, t, space)
    snapped = []
    for rk, lk, t in dict.fromkeys(picks):
        cand = design.Candidate(rods[rk], lines[lk], t, rod_length_m, fittings_mass_kg)
        snapped.append(design.evaluate(base_raw, cand, req, **kw))
    front = [snapped[i] for i in design.pareto_front(snapped)]
    return {"trials": done, "snapped": snapped, "front": front}


def front_agreement(found: list[dict], reference: list[dict], mass_rtol: float = 0.02) -> list:
    """The reference Pareto designs the optimiser's front misses: a reference design counts as
    found when the same (rod, line, pre-tension) is on the found front, or a found design is
    within ``mass_rtol`` of its mass at an equal or larger margin."""
    missed = []
    for ref in reference:
        same = any(
            (f["rod"], f["line"], f["pretension_N"])
            == (ref["rod"], ref["line"], ref["pretension_N"])
            for f in found
        )
        close = any(
            f["shell_mass_kg"] <= ref["shell_mass_kg"] * (1 + mass_rtol)
            and f["min_margin"] >= ref["min_margin"] - 1e-12
            for f in found
        )
        if not (same or close):
            missed.append(ref)
    return missed


def as_array(records: list[dict]) -> np.ndarray:
    """(mass, margin) rows of records, for plots and checks."""
    return np.array([[r["shell_mass_kg"], r["min_margin"]] for r in records], float)
