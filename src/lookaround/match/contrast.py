"""Local contrast enhancement of a difference matrix along the map axis (SeqSLAM).

The kernels (a matrix, one column online, one entry) are in :mod:`lookaround.match.kernels`.
"""

from __future__ import annotations

import numpy as np

from lookaround.core.checks import finite_matrix, positive_int
from lookaround.core.errors import InputError
from lookaround.match.kernels import enhance_rows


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
    enhance_rows(D, R // 2, out)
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
