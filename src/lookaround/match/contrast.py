"""Local contrast enhancement of a difference matrix along the map axis (SeqSLAM)."""

from __future__ import annotations

import numba
import numpy as np

from lookaround.checks import finite_matrix, positive_int
from lookaround.errors import InputError

_COLUMN_BLOCK = 256  # query columns per block: a window of rows then fits in cache


def enhance_contrast(D: np.ndarray, R: int = 10, shift: str = "minimum") -> np.ndarray:
    """Normalise each entry against its neighbourhood of map rows.

    For map row ``i`` the window is rows ``max(0, i - R//2) .. min(n_map - 1, i + R//2)``;
    each column is standardised over that window,
    ``DD[i, j] = (D[i, j] - mean) / std`` (``ddof=1``), and finally shifted so that
    ``DD >= 0``: ``shift="minimum"`` subtracts the global minimum of ``DD`` (pySeqSLAM);
    ``shift="bound"`` adds ``2h / sqrt(2h + 1)`` (``h = R//2``), the largest magnitude a
    negative standardised value of a window of at most ``2h + 1`` rows can reach. The bound
    needs no other column, so a column enhanced online equals the batch result.

    Zero spread: where every value of a column's window is the same (or the window has a
    single row, or the spread underflows to 0), the entry is neither better nor worse than
    its neighbours and is set to 0 before the global minimum is subtracted. (pySeqSLAM
    would produce NaN there and spread it over the whole matrix.)

    Args:
        D: ``(n_map, n_query)`` finite difference matrix.
        R: window length in map rows, >= 2 (the paper tunes it; 10 in SeqSLAM).
        shift: ``"minimum"`` or ``"bound"``, see above.

    Returns:
        ``(n_map, n_query)`` float64 enhanced matrix, minimum exactly 0.
    """
    D = finite_matrix(D, "D", "(n_map, n_query)")
    R = positive_int(R, "R", minimum=2)
    if shift not in ("minimum", "bound"):
        raise InputError(f"shift must be 'minimum' or 'bound', got {shift!r}")
    out = np.empty_like(D)
    _enhance_rows(D, R // 2, out)
    if shift == "minimum":
        out -= out.min()
    else:
        out += z_score_bound(R)
    return out


def z_score_bound(R: int) -> float:
    """``2h / sqrt(2h + 1)``, ``h = R//2``: no window of ``enhance_contrast`` yields a
    standardised value below minus this."""
    n = 2 * (R // 2) + 1
    return (n - 1) / np.sqrt(n)


@numba.njit(cache=True, parallel=True)
def _enhance_rows(D, half, out):  # pragma: no cover - compiled
    """Two-pass window mean and spread, over blocks of columns so the window stays cached."""
    n_map, n_query = D.shape
    n_blocks = (n_query + _COLUMN_BLOCK - 1) // _COLUMN_BLOCK
    for block in numba.prange(n_blocks):
        j0 = block * _COLUMN_BLOCK
        width = min(n_query, j0 + _COLUMN_BLOCK) - j0
        mean = np.empty(width)
        var = np.empty(width)
        spread = np.empty(width, dtype=np.bool_)
        for i in range(n_map):
            first = max(0, i - half)
            last = min(n_map - 1, i + half)
            count = last - first + 1
            mean[:] = 0.0
            spread[:] = False
            top = D[first, j0 : j0 + width]
            for k in range(first, last + 1):
                row = D[k, j0 : j0 + width]
                for j in range(width):
                    mean[j] += row[j]
                    spread[j] |= row[j] != top[j]
            for j in range(width):
                mean[j] /= count
            var[:] = 0.0
            for k in range(first, last + 1):
                row = D[k, j0 : j0 + width]
                for j in range(width):
                    dev = row[j] - mean[j]
                    var[j] += dev * dev
            centre = D[i, j0 : j0 + width]
            target = out[i, j0 : j0 + width]
            for j in range(width):
                if not spread[j] or var[j] == 0.0:
                    target[j] = 0.0
                else:
                    target[j] = (centre[j] - mean[j]) / np.sqrt(var[j] / (count - 1))


@numba.njit(cache=True, parallel=True)
def enhance_column(x, half, out):  # pragma: no cover - compiled
    """One column ``(n_map,)`` of :func:`enhance_contrast` (before the shift), into ``out``.

    Same arithmetic, in the same order, as the matrix kernel, so the values are identical;
    parallel over rows, for the online localiser.
    """
    n = x.shape[0]
    for i in numba.prange(n):
        out[i] = standardise(x, max(0, i - half), min(n - 1, i + half), i)


@numba.njit(cache=True)
def standardise(x, first, last, i):  # pragma: no cover - compiled
    """``x[i]`` standardised over ``x[first..last]`` (inclusive), as ``enhance_contrast``."""
    count = last - first + 1
    mean = 0.0
    spread = False
    for k in range(first, last + 1):
        mean += x[k]
        spread |= x[k] != x[first]
    mean /= count
    var = 0.0
    for k in range(first, last + 1):
        dev = x[k] - mean
        var += dev * dev
    if not spread or var == 0.0:
        return 0.0
    return (x[i] - mean) / np.sqrt(var / (count - 1))
