"""Figures: reward heatmaps, reward/objective curves. Uses ``matplotlib.figure.Figure`` directly,
so no pyplot state is touched and the user's backend is never switched."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from irlkit._io import atomic_path

__all__ = [
    "field_heatmaps",
    "grid_heatmaps",
    "lambda_sweep",
    "line_panels",
    "save_figure",
]


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` atomically (temporary name, then rename)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=path.suffix.lstrip(".") or "png")
    return path


def grid_heatmaps(
    panels: Sequence[tuple[str, NDArray[np.float64]]],
    *,
    suptitle: str | None = None,
    annotate: bool = True,
    cmap: str = "viridis",
) -> Figure:
    """Side-by-side heatmaps of square grids (row 0 drawn at the bottom), one colour bar each."""
    n = len(panels)
    fig = Figure(figsize=(3.6 * n, 3.4), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (title, grid) in zip(axes, panels, strict=True):
        g = np.asarray(grid, dtype=np.float64)
        im = ax.imshow(g, origin="lower", cmap=cmap, interpolation="nearest")
        ax.set_title(title, fontsize=10)
        ax.set_xticks(range(g.shape[1]))
        ax.set_yticks(range(g.shape[0]))
        if annotate and g.size <= 100:
            span = float(np.ptp(g)) or 1.0
            for (r, c), v in np.ndenumerate(g):
                light = (v - g.min()) / span < 0.5
                ax.text(
                    c,
                    r,
                    f"{v:.2f}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if light else "black",
                )
        fig.colorbar(im, ax=ax, shrink=0.8)
    if suptitle:
        fig.suptitle(suptitle)
    return fig


def lambda_sweep(
    lams: NDArray[np.float64],
    objective: NDArray[np.float64],
    l1_norm: NDArray[np.float64],
    *,
    lambda0: float | None = None,
) -> Figure:
    """The LP objective and ``||R||_1`` against lambda, with the phase transition marked."""
    fig = Figure(figsize=(6.4, 3.6), layout="constrained")
    ax = fig.subplots()
    ax.plot(lams, objective, marker="o", ms=3, label="LP objective", color="C0")
    ax.set_xlabel("lambda (L1 weight)")
    ax.set_ylabel("objective", color="C0")
    ax2 = ax.twinx()
    ax2.plot(lams, l1_norm, marker="s", ms=3, label="||R||_1", color="C1")
    ax2.set_ylabel("||R||_1", color="C1")
    if lambda0 is not None:
        ax.axvline(lambda0, color="0.4", ls="--", lw=1)
        ax.text(lambda0, ax.get_ylim()[1], " lambda0", va="top", fontsize=8, color="0.3")
    ax.set_title("Finite-state LP: objective and reward norm against lambda")
    return fig


def field_heatmaps(
    panels: Sequence[tuple[str, NDArray[np.float64]]],
    *,
    extent: tuple[float, float, float, float],
    xlabel: str,
    ylabel: str,
    suptitle: str | None = None,
    cmap: str = "viridis",
) -> Figure:
    """Side-by-side heatmaps of 2-D fields ``Z[iy, ix]`` over ``extent = (x0, x1, y0, y1)``."""
    n = len(panels)
    fig = Figure(figsize=(4.4 * n, 3.8), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (title, Z) in zip(axes, panels, strict=True):
        im = ax.imshow(
            np.asarray(Z),
            origin="lower",
            extent=extent,
            aspect="auto",
            cmap=cmap,
            interpolation="nearest",
        )
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        fig.colorbar(im, ax=ax, shrink=0.85)
    if suptitle:
        fig.suptitle(suptitle)
    return fig


def line_panels(
    x: NDArray[np.float64],
    panels: Sequence[tuple[str, NDArray[np.float64], str]],
    *,
    xlabel: str,
    suptitle: str | None = None,
) -> Figure:
    """Side-by-side line plots ``(title, y, ylabel)`` over a shared ``x``."""
    n = len(panels)
    fig = Figure(figsize=(4.4 * n, 3.4), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for i, (ax, (title, y, ylabel)) in enumerate(zip(axes, panels, strict=True)):
        ax.plot(x, y, color=f"C{i}")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if suptitle:
        fig.suptitle(suptitle)
    return fig
