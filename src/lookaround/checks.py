"""Input validation shared by the stages: each failure names the offending argument."""

from __future__ import annotations

import numpy as np

from lookaround.errors import InputError


def finite_matrix(x: np.ndarray, name: str, shape_hint: str = "(rows, columns)") -> np.ndarray:
    """Return ``x`` as a non-empty, finite, C-contiguous float64 2-D array, or raise InputError."""
    arr = np.asarray(x)
    if arr.ndim != 2:
        raise InputError(f"{name} must be a 2-D {shape_hint} array, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"{name} is empty (shape {arr.shape})")
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise InputError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    # NaN or inf anywhere makes the sum non-finite; only then (or on overflow) look closer.
    if not np.isfinite(arr.sum()):
        finite = np.isfinite(arr)
        if not finite.all():
            row, col = np.argwhere(~finite)[0]
            raise InputError(
                f"{name} contains NaN or inf (first at [{row}, {col}], value {arr[row, col]})"
            )
    return arr


def positive_int(value: object, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an int >= minimum, or raise InputError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise InputError(f"{name} must be >= {minimum}, got {value}")
    return int(value)
