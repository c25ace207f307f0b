"""The experiment's traversals: opening them, their positions, and their test portions.

Test rows are stored as ``[first, last)`` runs of consecutive scan indices
(:func:`rows_to_runs`), which is how ``config.json`` and the evaluation tasks record them.
The place split's regions of the map are :class:`Places` (:func:`map_places`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length, travel_headings
from lookaround.core.io import load_positions
from lookaround.data import DataError, open_sequence
from lookaround.data.align import read_aligned_poses
from lookaround.experiment.config import ExperimentConfig, RealDataset, SimulatedDataset
from lookaround.experiment.protocol import (
    Region,
    assign_regions,
    choose_map,
    cut_test_portion,
    densest_stretch,
    in_polygon,
    map_regions,
    opposite_driving,
    query_traversals,
    spaced_rows,
    time_portion,
)
from lookaround.represent.interface import ScanSequence
from lookaround.sim import simulate

Runs = tuple[tuple[int, int], ...]
"""Increasing scan indices as ``[first, last)`` runs of consecutive ones."""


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
    """

    name: str
    runs: Runs
    xy: np.ndarray
    heading: np.ndarray
    segments: tuple[int, ...] = (0,)

    @property
    def rows(self) -> np.ndarray:
        """``(n_test,)`` int64 test rows, increasing."""
        return runs_to_rows(self.runs)


def open_traversal(dataset: SimulatedDataset | RealDataset, index: int) -> ScanSequence:
    """Traversal ``index`` as a lazy sequence, opening nothing else of a real dataset.

    A simulated day is taken from :func:`lookaround.sim.simulate`, which plans the city and
    every day's drive but forms no scan (about 0.1 s for 8 days of 1000 scans).
    """
    if isinstance(dataset, SimulatedDataset):
        return simulate(dataset.simulation)[index]
    return open_sequence(dataset.sequences[index])


def open_traversals(dataset: SimulatedDataset | RealDataset) -> list[ScanSequence]:
    """Every traversal of the dataset as a lazy sequence (simulated days or opened folders)."""
    if isinstance(dataset, SimulatedDataset):
        return list(simulate(dataset.simulation))
    return [open_traversal(dataset, index) for index in range(dataset.n_traversals)]


def traversal_positions(
    dataset: SimulatedDataset | RealDataset, index: int, sequence: ScanSequence
) -> np.ndarray:
    """``(N, 2)`` positions (metres, the dataset's common frame) of every scan of traversal
    ``index``: from ``dataset.poses``, ``dataset.alignment`` or the sequence; NaN where
    unknown (e.g. before the common point of an alignment)."""
    if isinstance(dataset, RealDataset) and dataset.poses is not None:
        xy = load_positions(dataset.poses[index])
        if len(xy) != len(sequence):
            raise InputError(
                f"dataset.poses[{index}]: {len(xy)} poses for {len(sequence)} scans of "
                f"{sequence.name}"
            )
        return xy
    if isinstance(dataset, RealDataset) and dataset.alignment is not None:
        try:
            poses = read_aligned_poses(
                dataset.alignment, sequence.name, len(sequence), dataset.sequences[index]
            )
        except DataError as error:
            raise InputError(
                f"dataset.alignment, for dataset.sequences[{index}]: {error}"
            ) from None
        return poses[:, :2]
    return np.asarray(sequence.poses, dtype=np.float64)[:, :2]


ASSIGN_RADII = 2.0
"""A scan farther than this many ground-truth radii from every map place is in no region."""


@dataclass(frozen=True)
class Places:
    """The regions of the place split (``split.by = "place"``) on the map.

    Attributes:
        xy: ``(n, 2)`` positions of the map's scans with known poses, metres.
        labels: ``(n,)`` int8 :class:`~lookaround.experiment.protocol.Region` of each, along
            the map's route (:func:`~lookaround.experiment.protocol.map_regions`).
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
        ``test_places`` (:func:`~lookaround.experiment.protocol.assign_regions`)."""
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
    they came from.
    """
    split = config.split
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
        portions[index] = TraversalPortion(
            sequences[index].name,
            rows_to_runs(rows),
            xy[rows],
            heading,
            segment_starts(contiguous, rows),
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


def rows_to_runs(rows: np.ndarray) -> Runs:
    """Increasing row indices as ``[first, last)`` runs of consecutive rows."""
    breaks = np.flatnonzero(np.diff(rows) != 1) + 1
    return tuple((int(r[0]), int(r[-1]) + 1) for r in np.split(rows, breaks) if len(r))


def runs_to_rows(runs: Sequence[Sequence[int]]) -> np.ndarray:
    """The int64 rows of ``[first, last)`` runs (the inverse of :func:`rows_to_runs`)."""
    return np.concatenate([np.arange(first, last, dtype=np.int64) for first, last in runs])


def load_rows(path: str | os.PathLike, runs: Runs) -> np.ndarray:
    """``(n_rows, d)`` rows ``runs`` of a ``(N, d)`` descriptor file (``.npy``), read alone;
    InputError if one of them was never embedded (NaN,
    :func:`lookaround.represent.embed.embed_rows`)."""
    rows = np.asarray(np.load(path, mmap_mode="r", allow_pickle=False)[runs_to_rows(runs)])
    if np.isnan(rows).any():
        raise InputError(f"{path}: rows {runs} were not all embedded")
    return rows
