"""Local contrast enhancement of a difference matrix along the map axis (SeqSLAM)."""

from __future__ import annotations

import numba
import numpy as np

from lookaround.checks import finite_matrix, positive_int


def enhance_contrast(D: np.ndarray, R: int = 10) -> np.ndarray:
    """Normalise each entry against its neighbourhood of map rows.

    For map row ``i`` the window is rows ``max(0, i - R//2) .. min(n_map - 1, i + R//2)``;
    each column is standardised over that window,
    ``DD[i, j] = (D[i, j] - mean) / std`` (``ddof=1``), and finally the global minimum of
    ``DD`` is subtracted so that ``DD >= 0``.

    Zero spread: where every value of a column's window is the same (or the window has a
    single row, or the spread underflows to 0), the entry is neither better nor worse than
    its neighbours and is set to 0 before the global minimum is subtracted. (pySeqSLAM
    would produce NaN there and spread it over the whole matrix.)

    Args:
        D: ``(n_map, n_query)`` finite difference matrix.
        R: window length in map rows, >= 2 (the paper tunes it; 10 in SeqSLAM).

    Returns:
        ``(n_map, n_query)`` float64 enhanced matrix, minimum exactly 0.
    """
    D = finite_matrix(D, "D", "(n_map, n_query)")
    R = positive_int(R, "R", minimum=2)
    out = np.empty_like(D)
    _enhance_rows(D, R // 2, out)
    out -= out.min()
    return out


@numba.njit(cache=True, parallel=True, fastmath=False)
def _enhance_rows(D, half, out):  # pragma: no cover - compiled
    n_map, n_query = D.shape
    for i in numba.prange(n_map):
        first = max(0, i - half)
        last = min(n_map - 1, i + half)
        count = last - first + 1
        mean = np.zeros(n_query)
        low = D[first].copy()
        high = D[first].copy()
        for k in range(first, last + 1):
            row = D[k]
            for j in range(n_query):
                value = row[j]
                mean[j] += value
                low[j] = min(low[j], value)
                high[j] = max(high[j], value)
        for j in range(n_query):
            mean[j] /= count
        var = np.zeros(n_query)
        for k in range(first, last + 1):
            row = D[k]
            for j in range(n_query):
                dev = row[j] - mean[j]
                var[j] += dev * dev
        for j in range(n_query):
            if count < 2 or low[j] == high[j] or var[j] == 0.0:
                out[i, j] = 0.0
            else:
                out[i, j] = (D[i, j] - mean[j]) / np.sqrt(var[j] / (count - 1))
