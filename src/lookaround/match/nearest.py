"""Nearest-neighbour baseline: the closest map descriptor of each query."""

from __future__ import annotations

import numpy as np

from lookaround.core.checks import finite_matrix
from lookaround.match.matches import Matches


def nearest_neighbour(D: np.ndarray) -> Matches:
    """Top-1 map row per query of a raw difference matrix.

    Args:
        D: ``(n_map, n_query)`` finite distances.

    Returns:
        Matches with ``score`` = the embedding distance (lower is better) and
        ``direction`` 0 (a single scan says nothing about the direction of travel).
    """
    D = finite_matrix(D, "D", "(n_map, n_query)")
    index = np.argmin(D, axis=0)
    score = D[index, np.arange(D.shape[1])]
    return Matches(
        index=index.astype(np.int64), score=score, direction=np.zeros(D.shape[1], dtype=np.int8)
    )
