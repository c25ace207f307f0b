"""The paper's teach-and-repeat protocol (section IV-B, IV-F) as pure functions.

Traversals are numbered in dataset order. The map is the first traversal not reserved for
training; every other non-training traversal is a query localised against it on its test
portion: the last fraction of its duration (``time``), or the test region of the route
(``place``, the paper's split): the map is cut by arc length into train, valid and test
regions separated by buffers (:func:`map_regions`; the test region given, or the stretch
with the most opposite-direction driving, :func:`densest_stretch` of
:func:`opposite_driving`), and every scan of every traversal takes the region of its
nearest map place (:func:`assign_regions`).
A seeded random choice of queries tunes R and W and is left out of the final numbers.
Optionally the test rows are thinned to a minimum spacing along the path
(:func:`spaced_rows`), which drops the scans of stops.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence

import numba
import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy.spatial import cKDTree

from lookaround.core.errors import InputError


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


class Region(enum.IntEnum):
    """The region of a scan in the place split (stored as int8 labels)."""

    NONE = -1  # a buffer, off the map route, or an unknown position
    TRAIN = 0
    VALID = 1
    TEST = 2


def opposite_driving(xy: np.ndarray, heading: np.ndarray, radius: float) -> np.ndarray:
    """``(N,)`` bool: rows whose place the path also drives the other way, i.e. another row
    lies within ``radius`` metres and its heading differs by more than 90 degrees.

    Args:
        xy: ``(N, 2)`` finite positions, metres; ``heading``: ``(N,)`` travel directions,
            radians (:func:`lookaround.core.geometry.travel_headings`; NaN never counts).
    """
    xy = _finite_xy(xy, "xy")
    heading = np.asarray(heading, dtype=np.float64)
    if heading.shape != (len(xy),):
        raise InputError(f"heading must be ({len(xy)},), got shape {heading.shape}")
    pairs = cKDTree(xy).query_pairs(radius, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    against = np.cos(heading[i] - heading[j]) < 0  # NaN compares False
    out = np.zeros(len(xy), dtype=bool)
    out[i[against]] = out[j[against]] = True
    return out


def densest_stretch(along: np.ndarray, weight: np.ndarray, length: float) -> tuple[float, float]:
    """The arc-length window ``[s0, s0 + length]`` of a path holding the most ``weight``
    rows, the earliest one among ties.

    Args:
        along: ``(N,)`` non-decreasing finite arc length of the rows, metres.
        weight: ``(N,)`` bool, the rows to count (e.g. :func:`opposite_driving`).
        length: metres, ``> 0`` and at most the path's length.
    Returns ``(s0, s0 + length)`` metres.
    """
    along = np.asarray(along, dtype=np.float64)
    weight = np.asarray(weight, dtype=bool)
    if along.ndim != 1 or along.shape != weight.shape or len(along) == 0:
        raise InputError(
            f"along and weight must be equal (N,) arrays, got {along.shape} and {weight.shape}"
        )
    total = along[-1] - along[0]
    if not 0 < length <= total:
        raise InputError(f"a test stretch of {length:g} m does not fit the map's {total:g} m")
    # a best window can start at a row, or end at the path's end
    starts = np.append(along[along + length <= along[-1]], along[-1] - length)
    counts = np.concatenate([[0], np.cumsum(weight)])
    inside = (
        counts[np.searchsorted(along, starts + length, side="right")]
        - counts[np.searchsorted(along, starts, side="left")]
    )
    s0 = float(starts[inside == inside.max()].min())
    return s0, s0 + length


def in_polygon(xy: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: positions ``(N, 2)`` inside the polygon ``(M, 2)`` (vertices, metres,
    the same frame; closed implicitly; NaN positions are outside)."""
    xy = np.asarray(xy, dtype=np.float64)
    inside = PolygonPath(np.asarray(polygon, dtype=np.float64)).contains_points(
        np.nan_to_num(xy, nan=np.inf)
    )
    return inside & np.isfinite(xy).all(axis=1)


def map_regions(
    along: np.ndarray, test: np.ndarray, buffer: float, valid_length: float
) -> np.ndarray:
    """``(N,)`` int8 :class:`Region` of the map's rows along its route.

    The ``test`` rows are the test region. The valid region is the stretch of
    ``valid_length`` metres that starts ``buffer`` metres after the last test row (or, where
    the route ends before it, ends ``buffer`` metres before the first test row); 0 = none.
    Every other row is train, except those closer than ``buffer`` metres of arc length to a
    test or valid row (:attr:`Region.NONE`).

    Args:
        along: ``(N,)`` non-decreasing finite arc length of the map's rows, metres.
        test: ``(N,)`` bool, the test rows (at least one).
        buffer, valid_length: metres, ``>= 0``.
    """
    along = np.asarray(along, dtype=np.float64)
    test = np.asarray(test, dtype=bool)
    if along.shape != test.shape or along.ndim != 1:
        raise InputError(
            f"along and test must be equal (N,) arrays, got {along.shape} and {test.shape}"
        )
    if not test.any():
        raise InputError("the test region holds no map scan")
    labels = np.full(len(along), Region.TRAIN, dtype=np.int8)
    labels[test] = Region.TEST
    first, last = along[test].min(), along[test].max()
    reserved = test.copy()
    if valid_length > 0:
        if last + buffer + valid_length <= along[-1]:
            v0 = last + buffer
        elif first - buffer - valid_length >= along[0]:
            v0 = first - buffer - valid_length
        else:
            raise InputError(
                f"split.valid_length = {valid_length:g} m does not fit beside the test region "
                f"({first:g}-{last:g} m of the map's {along[-1]:g} m) and its {buffer:g} m buffer"
            )
        valid = (along >= v0) & (along <= v0 + valid_length) & ~test
        labels[valid] = Region.VALID
        reserved |= valid
    near = _arc_distance(along, along[reserved]) < buffer
    labels[near & (labels == Region.TRAIN)] = Region.NONE
    near_test = _arc_distance(along, along[test]) < buffer
    labels[near_test & (labels == Region.VALID)] = Region.NONE
    return labels


def _arc_distance(along: np.ndarray, marks: np.ndarray) -> np.ndarray:
    """``(N,)`` metres from each of ``along`` to the nearest of the (non-empty) ``marks``."""
    marks = np.sort(marks)
    at = np.searchsorted(marks, along)
    before = marks[np.maximum(at - 1, 0)]
    after = marks[np.minimum(at, len(marks) - 1)]
    return np.minimum(np.abs(along - before), np.abs(after - along))


def assign_regions(
    map_xy: np.ndarray,
    map_labels: np.ndarray,
    xy: np.ndarray,
    buffer: float,
    max_distance: float,
    test_places: np.ndarray | None = None,
) -> np.ndarray:
    """``(N,)`` int8 :class:`Region` of a traversal's scans: that of the nearest map place.

    A scan farther than ``max_distance`` from every map place, or with an unknown (NaN)
    position, is :attr:`Region.NONE`. The buffers hold by distance, not only by label: a
    train or valid scan within ``buffer`` metres of a test map place, and a train scan
    within ``buffer`` of a valid map place, is :attr:`Region.NONE` (where the route
    drives a test place again outside the test stretch, e.g. the other way round).

    Args:
        map_xy: ``(n_map, 2)`` finite map positions, metres; ``map_labels``: their
            ``(n_map,)`` regions (:func:`map_regions`).
        xy: ``(N, 2)`` positions in the same frame, NaN where unknown.
        buffer, max_distance: metres.
        test_places: ``(n, 2)`` positions the train and valid scans keep clear of; by
            default the test map places (e.g. also every traversal's test scans, which
            can lie up to ``max_distance`` off the map route).
    """
    map_xy = _finite_xy(map_xy, "map_xy")
    map_labels = np.asarray(map_labels, dtype=np.int8)
    xy = np.asarray(xy, dtype=np.float64)
    if map_labels.shape != (len(map_xy),) or xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError(
            f"map_labels must be ({len(map_xy)},) and xy (N, 2), got "
            f"{map_labels.shape} and {xy.shape}"
        )
    labels = np.full(len(xy), Region.NONE, dtype=np.int8)
    known = np.flatnonzero(np.isfinite(xy).all(axis=1))
    distance, nearest = cKDTree(map_xy).query(xy[known])
    near = distance <= max_distance
    labels[known[near]] = map_labels[nearest[near]]
    tests = map_xy[map_labels == Region.TEST] if test_places is None else test_places
    valid = map_xy[map_labels == Region.VALID]
    for places, closer_than in ((tests, (Region.TRAIN, Region.VALID)), (valid, (Region.TRAIN,))):
        candidates = np.flatnonzero(np.isin(labels, closer_than))
        if len(places) and len(candidates):
            gap, _ = cKDTree(places).query(xy[candidates])
            labels[candidates[gap <= buffer]] = Region.NONE
    return labels


def _finite_xy(xy: np.ndarray, name: str) -> np.ndarray:
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise InputError(f"{name} must be non-empty (N, 2) positions, got shape {xy.shape}")
    if not np.isfinite(xy).all():
        raise InputError(f"{name} must be finite positions")
    return xy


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
