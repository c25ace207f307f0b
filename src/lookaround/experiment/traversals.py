"""The experiment's traversals: opening them, their positions, and their test portions.

Test rows are stored as ``[first, last)`` runs of consecutive scan indices
(:func:`rows_to_runs`), which is how ``config.json`` and the evaluation tasks record them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lookaround.data import DataError, open_sequence
from lookaround.data.align import read_aligned_poses
from lookaround.errors import InputError
from lookaround.experiment.config import ExperimentConfig, RealDataset, SimulatedDataset
from lookaround.experiment.protocol import (
    cut_test_portion,
    region_portion,
    spaced_rows,
    time_portion,
)
from lookaround.geometry import travel_headings
from lookaround.io import load_positions
from lookaround.represent.protocols import ScanSequence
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
            (:func:`lookaround.geometry.travel_headings` of the whole traversal).
    """

    name: str
    runs: Runs
    xy: np.ndarray
    heading: np.ndarray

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
        return simulate(dataset.simulation)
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
            poses = read_aligned_poses(dataset.alignment, sequence.name, len(sequence),
                                       dataset.sequences[index])  # fmt: skip
        except DataError as error:
            raise InputError(
                f"dataset.alignment, for dataset.sequences[{index}]: {error}"
            ) from None
        return poses[:, :2]
    return np.asarray(sequence.poses, dtype=np.float64)[:, :2]


def select_portions(
    config: ExperimentConfig,
    sequences: Sequence[ScanSequence],
    map_index: int,
    queries: Sequence[int],
) -> dict[int, TraversalPortion]:
    """The test portions of the map and of every query traversal, by traversal index.

    Scans with unknown positions are left out: the fractions of the split are of the time
    span of the known ones, and none of them is a test row. The test rows are thinned by
    ``split.min_spacing`` and then by ``config.stride`` (every k-th one kept, the first
    included).
    """
    split = config.split

    def known_positions(index: int) -> tuple[np.ndarray, np.ndarray]:
        """``(N, 2)`` positions and the increasing rows where they are finite."""
        xy = traversal_positions(config.dataset, index, sequences[index])
        known = np.flatnonzero(np.isfinite(xy).all(axis=1))
        if len(known) == 0:
            raise InputError(f"traversal {index} ({sequences[index].name}) has no known poses")
        return xy, known

    def by_time(index: int, known: np.ndarray) -> tuple[int, int]:
        """The test portion ``[first, last)`` as positions in ``known``."""
        return cut_test_portion(sequences[index].timestamps[known], split.train, split.valid)

    map_xy, map_known = known_positions(map_index)
    map_test = by_time(map_index, map_known)
    portions = {}
    for index in (map_index, *queries):
        xy, known = (map_xy, map_known) if index == map_index else known_positions(index)
        if split.by == "region" and index != map_index:
            rows = known[region_portion(map_xy[map_known], map_test, xy[known])]
        else:
            rows = known[slice(*by_time(index, known))]
        if split.min_spacing > 0:
            rows = rows[spaced_rows(xy[rows], split.min_spacing)]
        rows = rows[:: config.stride]
        if len(rows) == 0:
            raise InputError(f"traversal {index} ({sequences[index].name}) has no test scans")
        heading = travel_headings(xy)[rows]
        portions[index] = TraversalPortion(sequences[index].name, rows_to_runs(rows), xy[rows],
                                           heading)  # fmt: skip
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
    traversal index: the first ``split.train`` and the next ``split.valid`` of each one's
    duration (scans with unknown positions left out). Empty runs where a fraction is 0."""
    split = config.split
    portions = {}
    for index in config.training:
        xy = traversal_positions(config.dataset, index, sequences[index])
        known = np.flatnonzero(np.isfinite(xy).all(axis=1))
        if len(known) == 0:
            raise InputError(f"traversal {index} ({sequences[index].name}) has no known poses")
        times = sequences[index].timestamps[known]
        parts = []
        for start, stop in ((0.0, split.train), (split.train, split.train + split.valid)):
            rows = known[slice(*time_portion(times, start, stop))] if stop > start else known[:0]
            parts.append(rows_to_runs(rows) if len(rows) else ())
        portions[index] = TrainingPortion(sequences[index].name, *parts, xy)
    return portions


def rows_to_runs(rows: np.ndarray) -> Runs:
    """Increasing row indices as ``[first, last)`` runs of consecutive rows."""
    breaks = np.flatnonzero(np.diff(rows) != 1) + 1
    return tuple((int(r[0]), int(r[-1]) + 1) for r in np.split(rows, breaks) if len(r))


def runs_to_rows(runs: Sequence[Sequence[int]]) -> np.ndarray:
    """The int64 rows of ``[first, last)`` runs (the inverse of :func:`rows_to_runs`)."""
    return np.concatenate([np.arange(first, last, dtype=np.int64) for first, last in runs])


def load_rows(path: str | os.PathLike, runs: Runs) -> np.ndarray:
    """``(n_rows, d)`` rows ``runs`` of a ``(N, d)`` descriptor file (``.npy``), read alone;
    InputError if one of them was never embedded (NaN, :func:`lookaround.embed.embed_rows`)."""
    rows = np.asarray(np.load(path, mmap_mode="r", allow_pickle=False)[runs_to_rows(runs)])
    if np.isnan(rows).any():
        raise InputError(f"{path}: rows {runs} were not all embedded")
    return rows
