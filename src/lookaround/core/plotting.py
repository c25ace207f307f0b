"""Figures without a display: a new matplotlib figure, and saving one atomically in the
format its suffix names."""

from __future__ import annotations

import os
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path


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
