"""The paper's matrix figures (Figs. 3-5) and the Fig. 4 layout.

Every matrix is ``(n_map, n_query)``: rows are map scans (drawn top to bottom), columns
are query scans (left to right). Each plot function draws one image on the axis it is
given and returns it; saving is separate (:func:`save_figures`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lookaround.core.checks import finite_matrix
from lookaround.core.errors import InputError
from lookaround.core.plotting import save_figure


def _image(ax: Axes, data: np.ndarray, cmap: str, title: str | None, colorbar: bool) -> Axes:
    image = ax.imshow(data, cmap=cmap, interpolation="nearest", aspect="auto", origin="upper")
    ax.set_xlabel("query scan")
    ax.set_ylabel("map scan")
    if title:
        ax.set_title(title)
    if colorbar:
        ax.figure.colorbar(image, ax=ax)
    return ax


def plot_distance_matrix(
    ax: Axes, distances: np.ndarray, title: str | None = None, colorbar: bool = True
) -> Axes:
    """Fig. 3: ground-truth distances ``(n_map, n_query)`` in metres, near = dark."""
    distances = finite_matrix(distances, "distances", "(n_map, n_query)")
    if (distances < 0).any():
        raise InputError("distances must be >= 0 (metres)")
    return _image(ax, distances, "gray", title, colorbar)


def plot_difference_matrix(
    ax: Axes, difference: np.ndarray, title: str | None = None, colorbar: bool = True
) -> Axes:
    """Fig. 4 a-d: a difference matrix ``(n_map, n_query)``, raw or enhanced; low = dark."""
    difference = finite_matrix(difference, "difference", "(n_map, n_query)")
    return _image(ax, difference, "viridis", title, colorbar)


def _scores(scores: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(scores, dtype=np.float64)
    if arr.ndim != 2 or 0 in arr.shape:
        raise InputError(f"{name} must be a non-empty 2-D (n_map, n_query) array, got {arr.shape}")
    if np.isinf(arr).any():
        raise InputError(f"{name} contains inf; use NaN where the score is undefined")
    return arr


def plot_score_matrix(
    ax: Axes, scores: np.ndarray, title: str | None = None, colorbar: bool = True
) -> Axes:
    """Fig. 4 e-h: match scores ``(n_map, n_query)``, lower = better = dark, NaN left blank."""
    scores = np.ma.masked_invalid(_scores(scores, "scores"))
    return _image(ax, scores, "viridis", title, colorbar)


def plot_binarised_scores(
    ax: Axes, scores: np.ndarray, threshold: float, title: str | None = None
) -> Axes:
    """Fig. 5: black where ``scores <= threshold`` (accepted), white elsewhere and at NaN.

    The image data is ``1.0`` where accepted and ``0.0`` elsewhere, ``(n_map, n_query)``.
    """
    scores = _scores(scores, "scores")
    if not np.isfinite(threshold):
        raise InputError(f"threshold must be finite, got {threshold}")
    with np.errstate(invalid="ignore"):
        accepted = (scores <= threshold).astype(np.float64)
    ax.imshow(accepted, cmap="gray_r", vmin=0, vmax=1, interpolation="nearest", aspect="auto")
    ax.set_xlabel("query scan")
    ax.set_ylabel("map scan")
    ax.set_title(title if title is not None else f"score <= {threshold:g}")
    return ax


@dataclass(frozen=True)
class FigureFourPanels:
    """The eight ``(n_map, n_query)`` matrices of the paper's Fig. 4, all of one pair.

    Top row: difference matrices (before / after enhancement, vanilla then kRadar);
    bottom row: forward / backward match-score matrices (NaN where undefined).
    """

    vanilla_difference: np.ndarray
    vanilla_enhanced: np.ndarray
    kradar_difference: np.ndarray
    kradar_enhanced: np.ndarray
    vanilla_forward: np.ndarray
    vanilla_backward: np.ndarray
    kradar_forward: np.ndarray
    kradar_backward: np.ndarray


_FIGURE_FOUR_TITLES = (
    "(a) vanilla, raw",
    "(b) vanilla, enhanced",
    "(c) kRadar, raw",
    "(d) kRadar, enhanced",
    "(e) vanilla, forward",
    "(f) vanilla, backward",
    "(g) kRadar, forward",
    "(h) kRadar, backward",
)


def figure_four(panels: FigureFourPanels, width: float = 16.0, height: float = 7.0) -> Figure:
    """Lay out Fig. 4 (2 x 4 panels); every matrix must have the same shape."""
    arrays = {f.name: np.asarray(getattr(panels, f.name)) for f in fields(panels)}
    shape = arrays["vanilla_difference"].shape
    for name, array in arrays.items():
        if array.shape != shape:
            raise InputError(f"{name} has shape {array.shape}, but vanilla_difference has {shape}")
    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(2, 4)
    for ax, (name, array), title in zip(
        axes.ravel(), arrays.items(), _FIGURE_FOUR_TITLES, strict=True
    ):
        if name.endswith(("forward", "backward")):
            plot_score_matrix(ax, array, title=title)
        else:
            plot_difference_matrix(ax, array, title=title)
    return fig


def save_figures(fig: Figure, stem: str | os.PathLike, pdf: bool = False) -> list[Path]:
    """Save ``fig`` as ``stem.png`` (and ``stem.pdf`` if ``pdf``), atomically."""
    suffixes = (".png", ".pdf") if pdf else (".png",)
    return [save_figure(fig, f"{os.fspath(stem)}{suffix}") for suffix in suffixes]
