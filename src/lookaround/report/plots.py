"""Figures. Each function draws on the axis it is given; saving is separate."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lookaround.errors import InputError
from lookaround.evaluate.metrics import PRCurve
from lookaround.io import atomic_path
from lookaround.registry import (
    REPRESENTATIONS,
    SEARCHES,
    check_representation,
    check_search,
    display_name,
)

LINE_STYLES = (":", "--", "-")
"""One line style per search, in :data:`lookaround.registry.SEARCHES` order (NN dotted,
SeqSLAM dashed, LAY solid)."""

COLOURS = "tab10"
"""The qualitative colour map of the representations, one colour each in
:data:`lookaround.registry.REPRESENTATIONS` order (ten colours)."""


def row_style(representation: str, search: str) -> dict[str, Any]:
    """Matplotlib line properties of a (representation, search) row: the colour says the
    representation, the line style the search, the same in every figure."""
    representation = check_representation(representation, "representation")
    return {
        "color": colormaps[COLOURS].colors[list(REPRESENTATIONS).index(representation)],
        "linestyle": LINE_STYLES[list(SEARCHES).index(check_search(search, "search"))],
    }


def plot_pr_curves(
    ax: Axes,
    curves: Mapping[str, PRCurve],
    styles: Mapping[str, Mapping[str, Any]] | None = None,
) -> Axes:
    """Draw one precision-recall curve per name (recall on x, precision on y), each with
    its line properties from ``styles`` (matplotlib's defaults where none)."""
    styles = styles or {}
    for name, curve in curves.items():
        ax.plot(curve.recall, curve.precision, label=name, linewidth=1.5,
                **styles.get(name, {}))  # fmt: skip
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.grid(True, alpha=0.3)
    if curves:
        ax.legend(loc="lower left", fontsize="small", ncol=2 if len(curves) > 6 else 1)
    return ax


def plot_row_pr_curves(ax: Axes, curves: Mapping[tuple[str, str], PRCurve]) -> Axes:
    """Fig. 6: one curve per (representation, search) row, labelled with the display
    names and styled by :func:`row_style`."""
    labels = {key: f"{display_name(key[0])} {display_name(key[1])}" for key in curves}
    return plot_pr_curves(ax, {labels[key]: curve for key, curve in curves.items()},
                          {labels[key]: row_style(*key) for key in curves})  # fmt: skip


def new_figure(width: float = 5.0, height: float = 4.0) -> tuple[Figure, Axes]:
    """A figure with one axis, not attached to any display (no pyplot, no window)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.add_subplot()


def check_figure_path(path: str | os.PathLike) -> Path:
    """``path`` as a Path if its suffix is an image format matplotlib writes (.png, .pdf,
    .svg, ...), else InputError naming the path and the formats."""
    path = Path(path)
    formats = sorted(Figure().canvas.get_supported_filetypes())
    if path.suffix.lstrip(".").lower() not in formats:
        raise InputError(
            f"{path}: unsupported figure format {path.suffix or '(no suffix)'!r}; use one of "
            f"{', '.join('.' + f for f in formats)}"
        )
    return path


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 150) -> Path:
    """Save ``fig`` atomically; the format follows the suffix (.png, .pdf, see
    :func:`check_figure_path`)."""
    path = check_figure_path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".").lower())
    return path
