"""Choosing the sequence-search hyper-parameters R and W by grid search (paper, IV-F).

Each grid point ``(R, W)`` (contrast-enhancement window ``R`` and sequence length ``W``,
both in scans) has been evaluated on the tuning pairs into a PR curve. The chosen point
is the one whose curve has the highest precision at 80 % recall.

Tie rule: among points with exactly equal precision at 80 % recall the higher AUC wins,
then the smaller ``W`` (a shorter sequence localises sooner and costs less), then the
smaller ``R``. The AUC matters when no curve reaches 80 % recall: every point then
scores 0, and without it the smallest grid point would win whatever its curve.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from lookaround.core.errors import InputError
from lookaround.evaluate.metrics import PRCurve, PRSummary, summarise

GridResult = PRCurve | PRSummary
"""What one grid point yields: its PR curve, or that curve's summary."""


@dataclass(frozen=True)
class GridChoice:
    """The chosen grid point of one (representation, search).

    Attributes:
        R: contrast-enhancement window, scans.
        W: sequence length, scans.
        precision_at_r80: the precision at 80 % recall that won, in [0, 1].
        auc: that point's area under the PR curve (the first tie-break), in [0, 1].
    """

    R: int
    W: int
    precision_at_r80: float
    auc: float


def _grid_key(key: object) -> tuple[int, int]:
    if (
        not isinstance(key, tuple)
        or len(key) != 2
        or not all(isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in key)
    ):
        raise InputError(f"grid: keys must be (R, W) pairs of positive integers, got {key!r}")
    return key[0], key[1]


def _scores(result: object, key: tuple[int, int]) -> tuple[float, float]:
    """``(precision at 80 % recall, AUC)`` of one grid point."""
    if isinstance(result, PRCurve):
        result = summarise(result)
    if isinstance(result, PRSummary):
        values = (result.precision_at_r80, result.auc)
    else:
        raise InputError(
            f"grid: point {key} must be a PRCurve or PRSummary, got {type(result).__name__}"
        )
    for name, value in zip(("precision at 80 % recall", "AUC"), values, strict=True):
        if not math.isfinite(value):
            raise InputError(f"grid: point {key} has a non-finite {name}")
    return float(values[0]), float(values[1])


def select_grid_point(grid: Mapping[tuple[int, int], GridResult]) -> GridChoice:
    """Pick the ``(R, W)`` with the highest precision at 80 % recall (ties: higher AUC,
    then smaller W, then smaller R).

    Args:
        grid: ``{(R, W): PR curve or summary}`` for one (representation, search).
    """
    if not grid:
        raise InputError("grid is empty: no (R, W) point to choose from")
    scored = [(_scores(v, _grid_key(k)), _grid_key(k)) for k, v in grid.items()]
    (precision, auc), (R, W) = min(
        scored, key=lambda item: (-item[0][0], -item[0][1], item[1][1], item[1][0])
    )
    return GridChoice(R=R, W=W, precision_at_r80=precision, auc=auc)


def select_grid_points(
    grids: Mapping[tuple[str, str], Mapping[tuple[int, int], GridResult]],
) -> dict[tuple[str, str], GridChoice]:
    """Apply :func:`select_grid_point` to each ``(representation, search)`` grid."""
    if not grids:
        raise InputError("grids is empty: no (representation, search) to tune")
    chosen = {}
    for name, grid in grids.items():
        try:
            chosen[name] = select_grid_point(grid)
        except InputError as error:
            raise InputError(f"grids[{name!r}]: {error}") from None
    return chosen
