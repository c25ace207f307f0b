"""The difference matrix between map and query descriptors."""

from __future__ import annotations

from enum import Enum

import numpy as np
from scipy.spatial.distance import cdist

from lookaround.checks import finite_matrix
from lookaround.errors import InputError

# Squared distances below this fraction of |a|^2 + |b|^2 are recomputed from the differences:
# the expansion |a|^2 + |b|^2 - 2ab has an absolute error of about d * eps * (|a|^2 + |b|^2),
# so everything kept from it has a relative error below d * eps / 1e-4 (< 5e-9 for d = 4096,
# typically ~1e-11).
_CANCELLATION_LIMIT = 1e-4
_REFINE_ROWS = 1024  # map rows checked for cancellation at a time
_REFINE_CHUNK = 1 << 16  # pairs recomputed per vectorised chunk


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
        return np.clip(0.5 * _squared_euclidean(a, b), 0.0, 2.0)
    return np.sqrt(_squared_euclidean(a, b))


def _unit_rows(x: np.ndarray, name: str) -> np.ndarray:
    norms = np.linalg.norm(x, axis=1)
    if (norms == 0).any():
        raise InputError(
            f"{name} row {int(np.flatnonzero(norms == 0)[0])} is all zeros: cosine is undefined"
        )
    return x / norms[:, None]


def _squared_euclidean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact-to-~1e-11 squared distances ``(n_a, n_b)`` via BLAS plus refinement."""
    # Distances do not change under translation; centring shrinks the norms and hence the
    # cancellation of the expansion.
    centre = (a.sum(axis=0) + b.sum(axis=0)) / (len(a) + len(b))
    a = a - centre
    b = b - centre
    a2 = np.einsum("ij,ij->i", a, a)
    b2 = np.einsum("ij,ij->i", b, b)
    sq = a @ b.T
    sq *= -2.0
    sq += a2[:, None]
    sq += b2[None, :]
    np.maximum(sq, 0.0, out=sq)
    for top in range(0, len(a), _REFINE_ROWS):
        block = sq[top : top + _REFINE_ROWS]
        scale = a2[top : top + _REFINE_ROWS, None] + b2[None, :]
        rows, cols = np.nonzero(block < _CANCELLATION_LIMIT * scale)
        rows += top
        for start in range(0, len(rows), _REFINE_CHUNK):
            r = rows[start : start + _REFINE_CHUNK]
            c = cols[start : start + _REFINE_CHUNK]
            diff = a[r] - b[c]
            sq[r, c] = np.einsum("ij,ij->i", diff, diff)
    return sq
