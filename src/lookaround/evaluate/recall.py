"""Recall@N: the retrieval metric of radar place-recognition papers since the paper.

For each query that has at least one map scan within the radius (an *eligible* query),
rank the map scans by the representation's distance, nearest first; the query is a hit
at N when one of its N best-ranked map scans lies within the radius. Recall@N is the
fraction of eligible queries that are hits. Ties in distance rank the lower map row
first, so the result does not depend on the sort.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lookaround.core.checks import finite_matrix, positive_int
from lookaround.core.errors import InputError
from lookaround.core.geometry import check_positions, check_radius, within_radius
from lookaround.match.matches import Matches

RECALL_NS = (1, 5, 10, 25)
"""The N of Recall@N reported by default."""


def recall_at_n(
    D: np.ndarray,
    map_xy: np.ndarray,
    query_xy: np.ndarray,
    radius: float,
    ns: Sequence[int] = RECALL_NS,
) -> dict[int, float]:
    """Recall@N of a difference matrix for every N in ``ns``.

    Args:
        D: ``(n_map, n_query)`` finite distances between map and query descriptors.
        map_xy, query_xy: ``(n_map, 2)`` and ``(n_query, 2)`` positions, metres.
        radius: ground-truth radius, metres.
        ns: the N, each >= 1 (an N beyond ``n_map`` counts every map scan).

    Returns:
        ``{N: recall}``; NaN for every N when no query is eligible.
    """
    D = finite_matrix(D, "D", "(n_map, n_query)")
    map_xy = check_positions(map_xy, "map_xy")
    query_xy = check_positions(query_xy, "query_xy")
    if D.shape != (len(map_xy), len(query_xy)):
        raise InputError(
            f"D is {D.shape} but map_xy has {len(map_xy)} and query_xy {len(query_xy)} positions"
        )
    ns = [positive_int(n, f"ns[{i}]") for i, n in enumerate(ns)]
    near = within_radius(map_xy, query_xy, check_radius(radius))
    eligible = near.any(axis=0)
    if not eligible.any():
        return {n: float("nan") for n in ns}
    D, near = D[:, eligible], near[:, eligible]
    # the best-ranked map scan within the radius: the smallest distance, then the lowest row
    closest = np.where(near, D, np.inf).min(axis=0)
    first = np.argmax(near & (D == closest), axis=0)
    rows = np.arange(len(D))[:, None]
    rank = ((D < closest) | ((D == closest) & (rows < first))).sum(axis=0)
    return {n: float(np.mean(rank < n)) for n in ns}


def recall_at_1_of_matches(
    matches: Matches, map_xy: np.ndarray, query_xy: np.ndarray, radius: float
) -> float:
    """Recall@1 of one match per query (a sequence search's top match): the fraction of
    eligible queries whose matched map scan lies within ``radius`` metres; a query
    without a match (index -1) is a miss. NaN when no query is eligible."""
    map_xy = check_positions(map_xy, "map_xy")
    query_xy = check_positions(query_xy, "query_xy")
    index = np.asarray(matches.index)
    if len(index) != len(query_xy):
        raise InputError(f"matches has {len(index)} queries but query_xy has {len(query_xy)}")
    if index.size and index.max() >= len(map_xy):
        raise InputError(
            f"a match refers to map row {int(index.max())} but map_xy has {len(map_xy)} positions"
        )
    near = within_radius(map_xy, query_xy, check_radius(radius))
    eligible = near.any(axis=0)
    if not eligible.any():
        return float("nan")
    hit = (index >= 0) & near[np.maximum(index, 0), np.arange(len(index))]
    return float(np.mean(hit[eligible]))
