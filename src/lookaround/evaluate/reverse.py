"""Reverse revisits: how well a search finds the places a query drives against the map.

A *reverse-revisit query* is a query scan that has at least one *opposite match*: a map
scan within the ground-truth radius whose direction of travel differs from the query's
by more than 90 degrees (:data:`OPPOSITE`). Over those queries only, a match counts as
correct only when it is an opposite match; a same-direction match within the radius (the
map may pass a place both ways) counts as wrong. A forward-only search (SeqSLAM) cannot
follow a trajectory driven against the map, so it should score near zero here; the
mirrored search (LAY) should not. A NaN heading (a path shorter than the heading
baseline) is never opposite.

- reverse-revisit recall: Recall@1 of the search's top match per reverse-revisit query
  (a query without a match is a miss);
- reverse-revisit AUC: the area under the PR curve over those queries, with the search's
  own scores: per query (its top match) for a sequence search, and for NN the ball search
  over their columns of the difference matrix, every opposite match a positive;
- opposite-direction recall (NN only): over the same queries, whether the nearest map
  scan *among those driven the other way* lies within the radius. The map often passes
  a reverse-revisit place both ways, and then the plain recall mostly measures whether
  the same-direction pass wins; this one isolates what rotation invariance buys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lookaround.core.checks import finite_matrix
from lookaround.core.errors import InputError
from lookaround.core.geometry import check_positions, check_radius, within_radius, wrap_angle
from lookaround.evaluate.metrics import auc, pr_curve
from lookaround.match.matches import Matches
from lookaround.match.nearest import nearest_neighbour

OPPOSITE = math.pi / 2
"""Headings differing by more than this (radians, 90 degrees) are opposite directions."""


@dataclass(frozen=True)
class ReverseRevisits:
    """A search's metrics over the reverse-revisit queries of one map/query pair.

    Attributes:
        n_queries: how many queries have an opposite match (0: the others are NaN).
        recall: Recall@1 of the top matches over those queries, in [0, 1].
        auc: area under their PR curve, in [0, 1].
        opposite_recall: Recall@1 over those queries of the nearest map scan among the
            ones driven the other way, in [0, 1]; NaN where not measured (sequence
            searches).
    """

    n_queries: int
    recall: float
    auc: float
    opposite_recall: float = math.nan

    @property
    def defined(self) -> bool:
        """Whether the pair has any reverse-revisit query."""
        return self.n_queries > 0


def _headings(heading: np.ndarray, n: int, name: str) -> np.ndarray:
    arr = np.asarray(heading, dtype=np.float64)
    if arr.shape != (n,):
        raise InputError(f"{name} must be ({n},) headings in radians, got shape {arr.shape}")
    if np.isinf(arr).any():
        raise InputError(f"{name} contains inf; use NaN for an unknown heading")
    return arr


def opposed_headings(map_heading: np.ndarray, query_heading: np.ndarray) -> np.ndarray:
    """``(n_map, n_query)`` bool: the map scan was driven the other way from the query scan
    (headings, radians, differing by more than :data:`OPPOSITE`; NaN is never opposite),
    wherever it lies."""
    map_heading = _headings(map_heading, np.size(map_heading), "map_heading")
    query_heading = _headings(query_heading, np.size(query_heading), "query_heading")
    with np.errstate(invalid="ignore"):
        turn = np.abs(wrap_angle(map_heading[:, None] - query_heading[None, :]))
        return turn > OPPOSITE


def opposite_matches(
    map_xy: np.ndarray,
    map_heading: np.ndarray,
    query_xy: np.ndarray,
    query_heading: np.ndarray,
    radius: float,
) -> np.ndarray:
    """``(n_map, n_query)`` bool: map scan within ``radius`` metres of the query scan and
    driven the other way (:func:`opposed_headings`).

    Args:
        map_xy, query_xy: ``(n_map, 2)`` and ``(n_query, 2)`` positions, metres.
        map_heading, query_heading: ``(n_map,)`` and ``(n_query,)`` directions of travel,
            radians, the same frame (:func:`lookaround.core.geometry.travel_headings`).
    """
    map_xy = check_positions(map_xy, "map_xy")
    query_xy = check_positions(query_xy, "query_xy")
    map_heading = _headings(map_heading, len(map_xy), "map_heading")
    query_heading = _headings(query_heading, len(query_xy), "query_heading")
    opposed = opposed_headings(map_heading, query_heading)
    return within_radius(map_xy, query_xy, check_radius(radius)) & opposed


def opposite_direction_recall(D: np.ndarray, opposite: np.ndarray, opposed: np.ndarray) -> float:
    """Over the reverse-revisit queries (a column of ``opposite`` with a True), the share
    whose nearest map scan in ``D`` among the rows ``opposed`` to it (driven the other
    way) is an opposite match, i.e. lies within the radius; NaN without such a query.

    Args:
        D: ``(n_map, n_query)`` raw difference matrix (lower = more similar).
        opposite: ``(n_map, n_query)`` from :func:`opposite_matches`.
        opposed: ``(n_map, n_query)`` from :func:`opposed_headings`.
    """
    D = finite_matrix(D, "D", "(n_map, n_query)")
    opposite = np.asarray(opposite, dtype=bool)
    opposed = np.asarray(opposed, dtype=bool)
    if opposite.shape != D.shape or opposed.shape != D.shape:
        raise InputError(
            f"D has shape {D.shape} but opposite has {opposite.shape} and opposed {opposed.shape}"
        )
    if (opposite & ~opposed).any():
        raise InputError("opposite marks a map scan that opposed does not: not the same pair")
    eligible = opposite.any(axis=0)
    if not eligible.any():
        return math.nan
    among = np.where(opposed[:, eligible], D[:, eligible], np.inf)
    nearest = np.argmin(among, axis=0)
    return float(opposite[:, eligible][nearest, np.arange(len(nearest))].mean())


_NONE = ReverseRevisits(0, math.nan, math.nan)


def reverse_revisits_of_matches(matches: Matches, opposite: np.ndarray) -> ReverseRevisits:
    """Reverse-revisit recall and AUC of one match per query (a sequence search, or NN's
    top match), with the matches' scores (lower is better).

    Args:
        matches: ``n_query`` matches; index -1 where there is none (never accepted).
        opposite: ``(n_map, n_query)`` from :func:`opposite_matches`.
    """
    opposite = np.asarray(opposite, dtype=bool)
    index = np.asarray(matches.index)
    if opposite.ndim != 2 or len(index) != opposite.shape[1]:
        raise InputError(
            f"matches has {len(index)} queries but opposite is {opposite.shape} (n_map, n_query)"
        )
    if index.size and index.max() >= len(opposite):
        raise InputError(f"a match refers to map row {int(index.max())} of {len(opposite)}")
    eligible = opposite.any(axis=0)
    if not eligible.any():
        return _NONE
    defined = index >= 0
    correct = defined & opposite[np.maximum(index, 0), np.arange(len(index))]
    score = np.where(defined, matches.score, np.nan)
    n = int(eligible.sum())
    curve = pr_curve(score[eligible], correct[eligible], n)
    return ReverseRevisits(n, float(correct[eligible].mean()), auc(curve))


def reverse_revisits_of_ball_search(
    D: np.ndarray, opposite: np.ndarray, opposed: np.ndarray | None = None
) -> ReverseRevisits:
    """Reverse-revisit recall and AUC of the nearest-neighbour search: the recall of its
    top match (:func:`lookaround.match.nearest_neighbour`), the AUC of the ball search
    over the reverse-revisit queries' columns of ``D``, their opposite matches the
    positives (a same-direction map scan within the radius is a false positive), and with
    ``opposed`` the opposite-direction recall (:func:`opposite_direction_recall`).

    Args:
        D: ``(n_map, n_query)`` raw difference matrix.
        opposite: ``(n_map, n_query)`` from :func:`opposite_matches`.
        opposed: ``(n_map, n_query)`` from :func:`opposed_headings`, or None.
    """
    D = finite_matrix(D, "D", "(n_map, n_query)")
    opposite = np.asarray(opposite, dtype=bool)
    if opposite.shape != D.shape:
        raise InputError(f"D has shape {D.shape} but opposite has {opposite.shape}")
    top = reverse_revisits_of_matches(nearest_neighbour(D), opposite)
    if not top.defined:
        return _NONE
    eligible = opposite.any(axis=0)
    truth = opposite[:, eligible]
    curve = pr_curve(D[:, eligible].ravel(), truth.ravel(), int(truth.sum()))
    invariant = math.nan if opposed is None else opposite_direction_recall(D, opposite, opposed)
    return ReverseRevisits(top.n_queries, top.recall, auc(curve), invariant)
