"""The paper's teach-and-repeat protocol (section IV-B, IV-F) as pure functions.

Traversals are numbered in dataset order. The map is the first traversal not reserved for
training; every other non-training traversal is a query localised against it on its test
portion: the last fraction of its duration (``time``), or the scans nearest to the map's
test portion (``region``, the paper's split of the route, for traversals in any direction).
A seeded random choice of queries tunes R and W and is left out of the final numbers.
Optionally the test rows are thinned to a minimum spacing along the path
(:func:`spaced_rows`), which drops the scans of stops.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np
from scipy.spatial import cKDTree

from lookaround.errors import InputError


def choose_map(n_traversals: int, training: Sequence[int], map_index: int | None = None) -> int:
    """The map traversal: ``map_index`` if given, else the first one not in ``training``."""
    if map_index is not None:
        if map_index in training or not 0 <= map_index < n_traversals:
            raise InputError(f"map traversal {map_index} is a training traversal or out of range")
        return map_index
    for index in range(n_traversals):
        if index not in training:
            return index
    raise InputError(f"all {n_traversals} traversals are reserved for training: no map is left")


def query_traversals(n_traversals: int, training: Sequence[int], map_index: int) -> list[int]:
    """Every traversal that is neither the map nor a training traversal, in order."""
    return [i for i in range(n_traversals) if i != map_index and i not in training]


def choose_tuning_pairs(queries: Sequence[int], n_pairs: int, seed: int) -> list[int]:
    """``n_pairs`` queries drawn without replacement with ``seed``, sorted.

    At least one query must remain for the final evaluation.
    """
    if not 1 <= n_pairs < len(queries):
        raise InputError(
            f"tuning_pairs = {n_pairs} must leave at least one of the {len(queries)} query "
            "traversals for the final evaluation"
        )
    rng = np.random.default_rng(seed)
    return sorted(int(q) for q in rng.choice(np.asarray(queries), size=n_pairs, replace=False))


def final_pairs(queries: Sequence[int], tuning: Sequence[int]) -> list[int]:
    """The queries evaluated in the final numbers: all but the tuning ones."""
    return [q for q in queries if q not in tuning]


def time_portion(timestamps: np.ndarray, start: float, stop: float) -> tuple[int, int]:
    """Rows ``[first, last)`` of the scans whose time lies in fraction ``[start, stop)`` of
    the traversal's duration (``stop = 1`` includes the last scan).

    Args:
        timestamps: ``(N,)`` increasing, any unit.
        start, stop: fractions, ``0 <= start < stop <= 1``.
    """
    t = np.asarray(timestamps, dtype=np.float64)
    if t.ndim != 1 or len(t) == 0:
        raise InputError(f"timestamps must be a non-empty (N,) array, got shape {t.shape}")
    if not 0 <= start < stop <= 1:
        raise InputError(f"portion [{start}, {stop}) must satisfy 0 <= start < stop <= 1")
    duration = t[-1] - t[0]
    first = int(np.searchsorted(t, t[0] + start * duration, side="left"))
    last = len(t) if stop >= 1 else int(np.searchsorted(t, t[0] + stop * duration, "left"))
    return first, last


def cut_test_portion(timestamps: np.ndarray, train: float, valid: float) -> tuple[int, int]:
    """Rows ``[first, last)`` of the test portion: after the train and valid fractions."""
    return time_portion(timestamps, train + valid, 1.0)


def region_portion(map_xy: np.ndarray, map_rows: tuple[int, int], xy: np.ndarray) -> np.ndarray:
    """Rows of a traversal in the region of the map's rows ``[first, last)``: those whose
    nearest map scan by position lies there, whichever way the traversal drives.

    Args:
        map_xy: ``(n_map, 2)`` map positions, metres; ``xy``: ``(N, 2)`` in the same frame.
    Returns increasing ``(n,)`` int64 row indices.
    """
    map_xy, xy = np.asarray(map_xy, dtype=np.float64), np.asarray(xy, dtype=np.float64)
    if map_xy.ndim != 2 or map_xy.shape[1] != 2 or xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError(f"positions must be (N, 2), got {map_xy.shape} and {xy.shape}")
    if not (np.isfinite(map_xy).all() and np.isfinite(xy).all()):
        raise InputError("positions must be finite to assign scans to a region")
    _, nearest = cKDTree(map_xy).query(xy)
    first, last = map_rows
    return np.flatnonzero((nearest >= first) & (nearest < last))


def spaced_rows(xy: np.ndarray, min_spacing: float) -> np.ndarray:
    """Rows of a path at least ``min_spacing`` metres from the previously kept row.

    The first finite row is kept, then each row whose position is ``>= min_spacing`` from
    the last kept one. This drops the scans of a stop (a vehicle standing at a junction
    repeats one place for many scans, which breaks SeqSLAM's constant-speed trajectories)
    and evens out the spacing of the rest. Rows with unknown (non-finite) positions are
    never kept.

    Args:
        xy: ``(N, 2)`` positions along the path, metres, in driving order.
        min_spacing: metres, ``>= 0``; 0 keeps every finite row.
    Returns increasing ``(n,)`` int64 row indices.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError(f"xy must be (N, 2) positions, got shape {xy.shape}")
    if not (math.isfinite(min_spacing) and min_spacing >= 0):
        raise InputError(f"min_spacing must be a finite number of metres >= 0, got {min_spacing}")
    return _spaced_rows(xy, float(min_spacing))


@numba.njit(cache=True)
def _spaced_rows(xy, min_spacing):  # pragma: no cover - compiled
    keep = np.empty(xy.shape[0], dtype=np.int64)
    n = 0
    last_x = last_y = 0.0
    for i in range(xy.shape[0]):
        x, y = xy[i, 0], xy[i, 1]
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        if n == 0 or math.hypot(x - last_x, y - last_y) >= min_spacing:
            keep[n] = i
            n += 1
            last_x, last_y = x, y
    return keep[:n].copy()
