"""Input validation shared by the stages: each failure names the offending argument."""

from __future__ import annotations

import os

import numpy as np

from lookaround.core.errors import InputError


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


def positive_int(value: object, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """Return ``value`` as an int in ``[minimum, maximum]`` (no upper bound when None), or
    raise InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise InputError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise InputError(f"{name} must be <= {maximum}, got {value}")
    return int(value)


def physical_memory() -> int:
    """Bytes of physical memory of this machine (0 where the platform does not say)."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 0


def fits_in_memory(n_bytes: int, what: str) -> None:
    """InputError naming ``what`` when ``n_bytes`` exceed this machine's physical memory."""
    total = physical_memory()
    if total and n_bytes > total:
        raise InputError(
            f"{what} would need {n_bytes / 2**30:.1f} GiB, more than this machine's "
            f"{total / 2**30:.1f} GiB of memory"
        )


MAX_SEED = 2**63 - 1  # numpy and torch take any seed in [0, 2**63)


def check_seed(value: object, name: str = "seed") -> int:
    """Return ``value`` as an int seed in ``[0, 2**63)``, or raise InputError naming ``name``."""
    seed = positive_int(value, name, minimum=0)
    if seed > MAX_SEED:
        raise InputError(f"{name} must be < 2**63, got {seed}")
    return seed
