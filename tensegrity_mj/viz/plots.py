"""Figures: one way to save them (layout, folder, close) and the stress report's plot.

Every figure is drawn with matplotlib's Agg backend (no display needed) and written as a PNG.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..stress import DEFAULT_STRESS_MEASURE, StressReport, stress_history
from ..trajectory import Trajectory


def pyplot():
    """matplotlib's pyplot on the Agg backend, imported when a figure is drawn: importing the
    package must not choose a backend for the user's own plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int = 110, bbox_tight: bool = False) -> Path:
    """Lay out ``fig`` (``tight_layout``, or a tight bounding box for figures with content outside
    the axes grid), create the folder, write the PNG, close the figure; returns the path."""
    plt = pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if bbox_tight:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
    else:
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def stress_panels(traj: Trajectory, report: StressReport) -> list[dict]:
    """What each panel of :func:`plot_stress` shows: its stress histories (T, K) in the report's
    measure, the column names, the peak (value, time, member) and the allowable (Pa, or None)."""
    net = traj.network
    measure = report.info.get("stress_measure", DEFAULT_STRESS_MEASURE)
    hist = stress_history(traj, measure)
    names = np.array(net.member_names)
    rod_allow = (
        min(net.rod_material.yield_strength_Pa, float(net.buckling_stress[net.rods].min()))
        / net.safety.rod_factor
    )
    specs = []
    if len(net.strings):
        specs.append(
            (
                "string stress (MPa)",
                hist.string,
                names[net.strings],
                net.string_material.yield_strength_Pa / net.safety.string_factor,
                "allowable: strength / eta_s",
            )
        )
    specs.append(
        (
            "rod compression stress (MPa)",
            hist.rod,
            names[net.rods],
            rod_allow,
            "allowable: min(yield, Euler buckling) / eta_r",
        )
    )
    if len(net.joints):
        joints = np.array(net.joint_names)
        specs.append(
            (f"{measure} bending stress at joints (MPa)", hist.bending, joints, None, None)
        )
        specs.append(
            (
                "joint node stress (MPa)",
                hist.joint_node,
                joints,
                net.rod_material.yield_strength_Pa / net.safety.rod_factor,
                "allowable: rod yield / eta_r",
            )
        )
    panels = []
    for label, data, cols, limit, limit_label in specs:
        k, c = np.unravel_index(int(np.argmax(data)), data.shape)
        panels.append(
            {
                "label": label,
                "data": data,
                "columns": list(cols),
                "limit_Pa": limit,
                "limit_label": limit_label,
                "peak_Pa": float(data[k, c]),
                "peak_time_s": float(traj.t[k]),
                "peak_member": str(cols[c]),
                "peak_column": int(c),
            }
        )
    return panels


def plot_stress(traj: Trajectory, report: StressReport, path: str | Path) -> Path:
    """PNG of the string, rod (compression), bending and joint-node stress of every member against
    time. Every member is a grey line; the one that peaks is coloured and named, its peak marked,
    the allowable drawn, the verdict in the title, and the legends kept outside the data."""
    plt = pyplot()
    net = traj.network
    measure = report.info.get("stress_measure", DEFAULT_STRESS_MEASURE)
    panels = stress_panels(traj, report)
    t_ms = traj.t * 1e3
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(10, 2.4 * len(panels)), sharex=True, squeeze=False
    )
    for ax, pn in zip(axes[:, 0], panels):
        data = pn["data"] / 1e6
        ax.plot(t_ms, data, color="0.75", lw=0.6)
        ax.plot(
            t_ms,
            data[:, pn["peak_column"]],
            color="C0",
            lw=1.4,
            label=f"{pn['peak_member']} (peak)",
        )
        ax.plot(
            pn["peak_time_s"] * 1e3,
            pn["peak_Pa"] / 1e6,
            "o",
            color="C3",
            ms=5,
            label=f"peak {pn['peak_Pa'] / 1e6:.1f} MPa at {pn['peak_time_s'] * 1e3:.2f} ms",
        )
        if pn["limit_Pa"] is not None:
            ax.axhline(
                pn["limit_Pa"] / 1e6,
                color="k",
                ls="--",
                lw=1,
                label=f"{pn['limit_label']} = {pn['limit_Pa'] / 1e6:.1f} MPa",
            )
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        ax.set_title(pn["label"], loc="left", fontsize=9)
        ax.set_ylabel("MPa", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (ms)")
    scen = traj.scenario
    crit = report.critical_member
    verdict = (
        (
            f"{'PASS' if report.passed else 'FAIL'}: critical {crit['member']} ({crit['check']}), "
            f"margin {crit['margin'] * 100:+.1f} %"
        )
        if isinstance(crit.get("margin"), float)
        else f"{'PASS' if report.passed else 'FAIL'}"
    )
    fig.suptitle(
        f"{net.name}: {scen.kind} at {scen.speed_mps:.2f} m/s, {traj.backend} backend, "
        f"bending factor {net.bending_stiffness_factor:g}, {measure} stress\n{verdict}",
        fontsize=10,
    )
    return save_figure(fig, path, bbox_tight=True)
