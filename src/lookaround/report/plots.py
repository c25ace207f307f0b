"""Figures. Each function draws on the axis it is given; saving is separate."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap

from lookaround.evaluate.metrics import PRCurve
from lookaround.match.registry import SEARCHES, check_search
from lookaround.report.names import display_name
from lookaround.represent.registry import REPRESENTATIONS, check_representation

LINE_STYLES = (":", "--", "-", "--", "-", "-.", "-.")
"""One line style per search, in :data:`lookaround.match.registry.SEARCHES` order (NN dotted,
SeqSLAM dashed, LAY solid, their speed-following versions the same but thick, the spaced
SeqSLAM and LAY dash-dotted, thin and thick, :data:`LINE_WIDTHS`; registered searches
reuse them in turn)."""

LINE_WIDTHS = (1.5, 1.5, 1.5, 3.0, 3.0, 1.5, 3.0)
"""The line width of each of :data:`LINE_STYLES`, points."""

COLOURS = "tab10"
"""The qualitative colour map of the representations, one colour each in
:data:`lookaround.represent.registry.REPRESENTATIONS` order (ten colours, reused in turn
beyond ten)."""


def row_style(representation: str, search: str) -> dict[str, Any]:
    """Matplotlib line properties of a (representation, search) row: the colour says the
    representation, the line style and width the search, the same in every figure."""
    representation = check_representation(representation, "representation")
    colours = colormaps[COLOURS]
    # a qualitative map: its colours are a tuple of RGB triples
    assert isinstance(colours, ListedColormap) and isinstance(colours.colors, tuple)
    style = list(SEARCHES).index(check_search(search, "search")) % len(LINE_STYLES)
    return {
        "color": colours.colors[list(REPRESENTATIONS).index(representation) % len(colours.colors)],
        "linestyle": LINE_STYLES[style],
        "linewidth": LINE_WIDTHS[style],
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
        style = {"linewidth": 1.5, **styles.get(name, {})}
        ax.plot(curve.recall, curve.precision, label=name, **style)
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
    return plot_pr_curves(
        ax,
        {labels[key]: curve for key, curve in curves.items()},
        {labels[key]: row_style(*key) for key in curves},
    )
