"""Saving matplotlib figures the same way everywhere (layout, folder, close)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, path, dpi: int = 110, bbox_tight: bool = False) -> Path:
    """Lay out ``fig`` (``tight_layout``, or a tight bounding box for figures with content outside
    the axes grid), create the folder, write the PNG, close the figure; returns the path."""
    import matplotlib.pyplot as plt        # lazily, as every plotting function here (Agg set by the caller)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if bbox_tight:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
    else:
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
