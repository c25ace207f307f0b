"""The split: which scans of each traversal are test, validation and training rows.

``split.by = "time"``: the last fraction of each traversal's duration is its test portion
(:func:`cut_test_portion`). ``"place"`` (the paper's split): the map is cut by arc length
into train, valid and test regions separated by buffers (:func:`map_regions`; the test
region given, or the stretch with the most opposite-direction driving,
:func:`densest_stretch` of :func:`opposite_driving`), and every scan of every traversal
takes the region of its nearest map place (:func:`assign_regions`, :class:`Places`).
:func:`select_portions` gives each traversal's test rows (optionally thinned to a minimum
spacing along the path, :func:`spaced_rows`, which drops the scans of stops), and
:func:`training_portions` the train and valid rows of the training traversals.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy.spatial import cKDTree

from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length, travel_headings
from lookaround.experiment.config import ExperimentConfig
from lookaround.experiment.protocol import choose_map, query_traversals
from lookaround.experiment.traversals import (
    Runs,
    rows_to_runs,
    runs_to_rows,
    traversal_positions,
    traversal_travelled,
)
from lookaround.match.registry import is_spaced_search
from lookaround.represent.interface import ScanSequence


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


@dataclass(frozen=True)
class TraversalPortion:
    """The test portion of one traversal.

    Attributes:
        name: the traversal's (sequence's) name.
        runs: its test rows as ``[first, last)`` runs.
        xy: ``(n_test, 2)`` positions of those rows, metres, the dataset's common frame.
        heading: ``(n_test,)`` direction of travel at those rows, radians, the same frame
            (:func:`lookaround.core.geometry.travel_headings` of the whole traversal).
        segments: increasing start offsets into the test rows (the first 0) of each
            contiguous run of scans the test rows were taken from, before ``min_spacing``
            and ``stride`` thinned them: each is searched as its own sequence
            (:func:`segment_starts`).
        travelled: ``(n_test,)`` metres travelled by the traversal's own odometry at
            those rows (:func:`~lookaround.experiment.traversals.traversal_travelled`), for
            the spaced searches; None when the experiment lists none.
    """

    name: str
    runs: Runs
    xy: np.ndarray
    heading: np.ndarray
    segments: tuple[int, ...] = (0,)
    travelled: np.ndarray | None = None

    @property
    def rows(self) -> np.ndarray:
        """``(n_test,)`` int64 test rows, increasing."""
        return runs_to_rows(self.runs)


ASSIGN_RADII = 2.0
"""A scan farther than this many ground-truth radii from every map place is in no region."""


@dataclass(frozen=True)
class Places:
    """The regions of the place split (``split.by = "place"``) on the map.

    Attributes:
        xy: ``(n, 2)`` positions of the map's scans with known poses, metres.
        labels: ``(n,)`` int8 :class:`~lookaround.experiment.split.Region` of each, along
            the map's route (:func:`~lookaround.experiment.split.map_regions`).
        along: ``(n,)`` their arc length along the map, metres.
        buffer: metres kept between regions; ``max_distance``: metres from the map route
            beyond which a scan is in no region.
        stretch: the test region's ``(s0, s1)`` arc length, metres, when it is a stretch
            (``test_range`` or ``test_length``); None for a polygon.
    """

    xy: np.ndarray
    labels: np.ndarray
    along: np.ndarray
    buffer: float
    max_distance: float
    stretch: tuple[float, float] | None

    def regions(self, xy: np.ndarray, test_places: np.ndarray | None = None) -> np.ndarray:
        """``(N,)`` int8 region of each of a traversal's ``(N, 2)`` positions (NaN unknown),
        by its nearest map place, the buffers held by distance from the test map places or
        ``test_places`` (:func:`~lookaround.experiment.split.assign_regions`)."""
        return assign_regions(
            self.xy, self.labels, xy, self.buffer, self.max_distance, test_places
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-ready record: the test stretch, the map's length and its scans (with known
        poses) per region, as :meth:`regions` assigns them."""
        labels = self.regions(self.xy)
        counts = {region.name.lower(): int(np.sum(labels == region)) for region in Region}
        return {
            "test_stretch": None if self.stretch is None else list(self.stretch),
            "map_length": float(self.along[-1]),
            "buffer": self.buffer,
            "map_scans": counts,
        }


def map_places(
    config: ExperimentConfig, sequences: Sequence[ScanSequence], map_index: int
) -> Places:
    """The place split's regions on the map traversal ``map_index`` (``config.split``)."""
    split = config.split
    if split.by != "place":
        raise InputError(f"map_places needs split.by = 'place', got {split.by!r}")
    buffer = config.radius if split.buffer is None else split.buffer
    if buffer < config.radius:
        raise InputError(
            f"split.buffer = {buffer:g} m must be at least the radius ({config.radius:g} m)"
        )
    xy, known = known_positions(config, sequences, map_index)
    xy = xy[known]
    along = arc_length(xy)
    stretch = None
    if split.test_polygon is not None:
        test = in_polygon(xy, np.asarray(split.test_polygon))
        if not test.any():
            raise InputError(
                "split.test_polygon holds no scan of the map traversal "
                f"{map_index} ({sequences[map_index].name})"
            )
    else:
        if split.test_range is not None:
            stretch = split.test_range
        elif split.test_length is not None:
            heading = travel_headings(xy)
            opposite = opposite_driving(xy, heading, config.radius)
            try:
                stretch = densest_stretch(along, opposite, split.test_length)
            except InputError as error:
                raise InputError(f"split.test_length: {error}") from None
        else:
            raise InputError(
                "split.by = 'place' needs one of test_range, test_polygon, test_length"
            )
        test = (along >= stretch[0]) & (along <= stretch[1])
        if not test.any():
            raise InputError(
                f"split.test_range {list(stretch)} m holds no scan of the map's {along[-1]:g} m"
            )
    labels = map_regions(along, test, buffer, split.valid_length)
    return Places(xy, labels, along, buffer, ASSIGN_RADII * config.radius, stretch)


def known_positions(
    config: ExperimentConfig, sequences: Sequence[ScanSequence], index: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(N, 2)`` positions of traversal ``index`` and the increasing rows where they are
    finite; InputError when none is."""
    xy = traversal_positions(config.dataset, index, sequences[index])
    known = np.flatnonzero(np.isfinite(xy).all(axis=1))
    if len(known) == 0:
        raise InputError(f"traversal {index} ({sequences[index].name}) has no known poses")
    return xy, known


def select_portions(
    config: ExperimentConfig,
    sequences: Sequence[ScanSequence],
    map_index: int,
    queries: Sequence[int],
    places: Places | None = None,
) -> dict[int, TraversalPortion]:
    """The test portions of the map and of every query traversal, by traversal index.

    ``split.by = "time"``: the last fraction of the time span of each traversal's known
    poses. ``"place"``: the scans of the test region (``places``, by default
    :func:`map_places`). Scans with unknown positions are never test rows. The test rows
    are thinned by ``split.min_spacing`` and then by ``config.stride`` (every k-th one kept,
    the first included); :attr:`TraversalPortion.segments` records the contiguous runs
    they came from. With a spaced search listed, :attr:`TraversalPortion.travelled` holds
    each test row's odometry distance (an error for a traversal without odometry).
    """
    split = config.split
    spaced = [search for search in config.searches if is_spaced_search(search)]
    if split.by == "place" and places is None:
        places = map_places(config, sequences, map_index)
    portions = {}
    for index in (map_index, *queries):
        xy, known = known_positions(config, sequences, index)
        if places is not None:
            rows = np.flatnonzero(places.regions(xy) == Region.TEST)
        else:
            times = sequences[index].timestamps[known]
            rows = known[slice(*cut_test_portion(times, split.train, split.valid))]
        contiguous = rows
        if split.min_spacing > 0:
            rows = rows[spaced_rows(xy[rows], split.min_spacing)]
        rows = rows[:: config.stride]
        if len(rows) == 0:
            raise InputError(f"traversal {index} ({sequences[index].name}) has no test scans")
        heading = travel_headings(xy)[rows]
        odometry = None
        if spaced:
            argument = f"searches ({', '.join(spaced)})"
            odometry = traversal_travelled(index, sequences[index], argument)[rows]
        portions[index] = TraversalPortion(
            sequences[index].name,
            rows_to_runs(rows),
            xy[rows],
            heading,
            segment_starts(contiguous, rows),
            odometry,
        )
    return portions


@dataclass(frozen=True)
class TrainingPortion:
    """What a network may learn from in one training traversal.

    Attributes:
        name: the traversal's name.
        train, valid: its training and validation rows as ``[first, last)`` runs; no scan
            of either lies in the test portion.
        xy: ``(N, 2)`` positions of every scan of the traversal, metres (NaN unknown).
    """

    name: str
    train: Runs
    valid: Runs
    xy: np.ndarray


def training_portions(
    config: ExperimentConfig, sequences: Sequence[ScanSequence]
) -> dict[int, TrainingPortion]:
    """The train and valid portions of every training traversal (``config.training``), by
    traversal index (scans with unknown positions left out; empty runs where a portion is
    empty). ``split.by = "time"``: the first ``split.train`` and the next ``split.valid`` of
    each one's duration. ``"place"``: its scans in the train and valid regions of the map
    (:func:`map_places`), none within ``split.buffer`` of a test place: of the map's, or of
    any scan of the map or a query in the test region (before any thinning)."""
    split = config.split
    places = test_places = None
    if split.by == "place":
        map_index = choose_map(len(sequences), config.training, config.map)
        places = map_places(config, sequences, map_index)
        evaluated = (map_index, *query_traversals(len(sequences), config.training, map_index))
        tests = []
        for index in evaluated:
            xy = known_positions(config, sequences, index)[0]
            tests.append(xy[places.regions(xy) == Region.TEST])
        test_places = np.concatenate(tests)
    portions = {}
    for index in config.training:
        xy, known = known_positions(config, sequences, index)
        if places is not None:
            labels = places.regions(xy, test_places)
            parts = [
                rows_to_runs(np.flatnonzero(labels == region))
                for region in (Region.TRAIN, Region.VALID)
            ]
        else:
            times = sequences[index].timestamps[known]
            parts = [
                rows_to_runs(
                    known[slice(*time_portion(times, start, stop))] if stop > start else known[:0]
                )
                for start, stop in ((0.0, split.train), (split.train, split.train + split.valid))
            ]
        train, valid = parts
        portions[index] = TrainingPortion(sequences[index].name, train, valid, xy)
    return portions


def segment_starts(contiguous: np.ndarray, kept: np.ndarray) -> tuple[int, ...]:
    """Start offsets into ``kept`` of its runs: ``kept`` is a subsequence of the increasing
    rows ``contiguous``, and a run is the kept rows of one run of consecutive rows there.

    E.g. ``contiguous = [0..9, 20..29]``, ``kept`` every 3rd: ``(0, 4)``.
    """
    run = np.cumsum(np.r_[0, np.diff(contiguous) != 1])
    kept_run = run[np.searchsorted(contiguous, kept)]
    return tuple(int(i) for i in np.flatnonzero(np.r_[True, np.diff(kept_run) != 0]))
