"""Label matches against ground-truth positions and turn them into PR curves."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from lookaround.core.checks import finite_matrix
from lookaround.core.errors import InputError
from lookaround.core.geometry import check_positions, check_radius, nearest_distance, within_radius
from lookaround.evaluate.metrics import PRCurve, PRSummary, pr_curve, summarise
from lookaround.match.matches import Matches

DEFAULT_RADIUS = 15.0  # metres: the paper's true-positive radius


@dataclass(frozen=True)
class Evaluation:
    """A PR curve, its summary, and what it was computed over.

    Attributes:
        curve: the PR curve.
        summary: its Table II statistics.
        correct: ``(n_query,)`` bool per-query correctness (per-query evaluations only).
        radius: the ground-truth radius in metres.
    """

    curve: PRCurve
    summary: PRSummary
    correct: np.ndarray | None
    radius: float


@dataclass(frozen=True)
class Coverage:
    """How many query scans a search matches, and how many of those it matches right:
    search quality and coverage apart (their product is the correct share of all scans).

    Attributes:
        coverage: the share of query scans that got a match (index >= 0).
        precision: the share of those whose match lies within the radius; NaN when none
            got one.
    """

    coverage: float
    precision: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def match_coverage(matches: Matches, correct: np.ndarray) -> Coverage:
    """The :class:`Coverage` of ``matches`` given ``(n_query,)`` bool ``correct``, whether
    each query's match is right (:attr:`Evaluation.correct` of :func:`evaluate_matches`)."""
    defined = np.asarray(matches.defined)
    correct = np.asarray(correct, dtype=bool)
    if correct.shape != defined.shape:
        raise InputError(f"correct has {correct.size} values for {defined.size} matches")
    if defined.size == 0:
        raise InputError("matches is empty: coverage is undefined")
    n = int(defined.sum())
    precision = float(correct[defined].sum() / n) if n else float("nan")
    return Coverage(float(n / defined.size), precision)


def evaluate_matches(
    matches: Matches, map_xy: np.ndarray, query_xy: np.ndarray, radius: float = DEFAULT_RADIUS
) -> Evaluation:
    """Per-query PR of one match per query (sequence search or nearest neighbour).

    A match is correct when its map position lies within ``radius`` metres of the query
    position. Recall counts the queries that have at least one map position within the
    radius; queries without a match (index -1) are never accepted. Matches that record
    the size of their map (:attr:`Matches.n_map`) must have one row per position of
    ``map_xy``.
    """
    radius = check_radius(radius)
    map_xy = check_positions(map_xy, "map_xy")
    query_xy = check_positions(query_xy, "query_xy")
    if len(matches) != len(query_xy):
        raise InputError(
            f"matches has {len(matches)} queries but query_xy has {len(query_xy)} positions"
        )
    if matches.n_map is not None and matches.n_map != len(map_xy):
        raise InputError(
            f"the matches were made against a map of {matches.n_map} rows but map_xy has "
            f"{len(map_xy)} positions: the map poses of another map?"
        )
    index = np.asarray(matches.index)
    if index.size and index.max() >= len(map_xy):
        raise InputError(
            f"a match refers to map row {int(index.max())} but map_xy has {len(map_xy)} positions"
        )
    defined = index >= 0
    gap = np.full(len(query_xy), np.inf)
    gap[defined] = np.linalg.norm(map_xy[index[defined]] - query_xy[defined], axis=1)
    correct = gap <= radius
    has_positive = nearest_distance(map_xy, query_xy) <= radius
    if not has_positive.any():
        raise InputError(f"no query position lies within radius={radius} m of any map position")
    score = np.where(defined, matches.score, np.nan)
    curve = pr_curve(score, correct, int(has_positive.sum()))
    return Evaluation(curve=curve, summary=summarise(curve), correct=correct, radius=radius)


def evaluate_ball_search(
    D: np.ndarray, map_xy: np.ndarray, query_xy: np.ndarray, radius: float = DEFAULT_RADIUS
) -> Evaluation:
    """PR of the paper's nearest-neighbour ball search over all query-map pairs.

    Every map scan whose descriptor lies within an embedding distance ``t`` of the query's
    is retrieved; sweeping ``t`` over every distinct entry of ``D`` gives the curve. The
    positives are all pairs whose positions lie within ``radius`` metres.

    Args:
        D: ``(n_map, n_query)`` raw (not enhanced) difference matrix.
    """
    D = finite_matrix(D, "D", "(n_map, n_query)")
    radius = check_radius(radius)
    truth = within_radius(map_xy, query_xy, radius)
    if truth.shape != D.shape:
        raise InputError(
            f"D has shape {D.shape} but the positions give (n_map, n_query) = {truth.shape}"
        )
    n_positives = int(truth.sum())
    if n_positives == 0:
        raise InputError(f"no map-query pair lies within radius={radius} m")
    curve = pr_curve(D.ravel(), truth.ravel(), n_positives)
    return Evaluation(curve=curve, summary=summarise(curve), correct=None, radius=radius)
