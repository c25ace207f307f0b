"""The difference matrix between map and query descriptors."""

from __future__ import annotations

from enum import Enum

import numpy as np
from scipy.spatial.distance import cdist

from lookaround.checks import finite_matrix
from lookaround.errors import InputError
from lookaround.match.kernels import finish_squared


class Metric(str, Enum):
    """Distance between two descriptors."""

    EUCLIDEAN = "euclidean"  # the paper's choice
    COSINE = "cosine"  # 1 - cos(a, b), in [0, 2]
    L1 = "l1"  # sum |a - b|


def check_descriptors(desc: np.ndarray, name: str) -> np.ndarray:
    """Return ``desc`` as a finite float64 ``(N, d)`` array, or raise InputError naming it."""
    return finite_matrix(desc, name, "(N, d) descriptor")


def difference_matrix(
    map_desc: np.ndarray, query_desc: np.ndarray, metric: Metric | str = Metric.EUCLIDEAN
) -> np.ndarray:
    """Distances between every map and query descriptor.

    Args:
        map_desc: ``(n_map, d)`` map (reference) descriptors.
        query_desc: ``(n_query, d)`` query (live) descriptors.
        metric: ``"euclidean"`` (the paper), ``"cosine"`` (1 - cosine similarity) or ``"l1"``.

    Returns:
        ``D``: ``(n_map, n_query)`` float64, ``D[i, j]`` = distance(map i, query j) >= 0.
    """
    metric = Metric(metric)
    a = check_descriptors(map_desc, "map_desc")
    b = check_descriptors(query_desc, "query_desc")
    if a.shape[1] != b.shape[1]:
        raise InputError(
            "map_desc and query_desc have different descriptor sizes: "
            f"{a.shape[1]} != {b.shape[1]}"
        )
    if metric is Metric.L1:
        return cdist(a, b, metric="cityblock")
    if metric is Metric.COSINE:
        a = _unit_rows(a, "map_desc")
        b = _unit_rows(b, "query_desc")
        sq = _squared_euclidean(a, b)
        sq *= 0.5  # |a - b|^2 / 2 = 1 - cos for unit vectors, without cancellation
        return np.minimum(sq, 2.0, out=sq)
    sq = _squared_euclidean(a, b)
    return np.sqrt(sq, out=sq)


def _unit_rows(x: np.ndarray, name: str) -> np.ndarray:
    norms = np.linalg.norm(x, axis=1)
    if (norms == 0).any():
        raise InputError(
            f"{name} row {int(np.flatnonzero(norms == 0)[0])} is all zeros: cosine is undefined"
        )
    return x / norms[:, None]


def _squared_euclidean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances ``(n_a, n_b)``: BLAS expansion, then exact recomputation of the
    entries where the expansion cancels (see ``kernels.CANCELLATION_LIMIT``)."""
    # Distances do not change under translation; centring shrinks the norms and hence the
    # cancellation of the expansion.
    centre = (a.sum(axis=0) + b.sum(axis=0)) / (len(a) + len(b))
    a = np.ascontiguousarray(a - centre)
    b = np.ascontiguousarray(b - centre)
    sq = a @ b.T
    finish_squared(sq, a, b, np.einsum("ij,ij->i", a, a), np.einsum("ij,ij->i", b, b))
    return sq
