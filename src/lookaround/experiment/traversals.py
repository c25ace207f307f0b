"""The experiment's traversals: opening them, their positions, and rows as runs.

Rows are stored as ``[first, last)`` runs of consecutive scan indices
(:func:`rows_to_runs`), which is how ``config.json`` and the evaluation tasks record them;
which rows test, validate and train is :mod:`lookaround.experiment.split`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from lookaround.core.errors import InputError
from lookaround.core.io import load_positions
from lookaround.data import DataError, open_sequence
from lookaround.data import Sequence as DataSequence
from lookaround.data.align import read_aligned_poses
from lookaround.data.odometry import sequence_travelled, travelled
from lookaround.experiment.config import RealDataset, SimulatedDataset
from lookaround.represent.interface import ScanSequence
from lookaround.sim import SimulatedSequence, simulate

Runs = tuple[tuple[int, int], ...]
"""Increasing scan indices as ``[first, last)`` runs of consecutive ones."""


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


def traversal_travelled(index: int, sequence: ScanSequence, argument: str) -> np.ndarray:
    """``(N,)`` metres travelled by traversal ``index``'s own odometry from its first scan
    (a simulated day's noisy odometry, a real sequence's format's, never the ground
    truth, :mod:`lookaround.data.odometry`); InputError naming ``argument`` and the
    traversal for a sequence without odometry."""
    if isinstance(sequence, SimulatedSequence):
        return travelled(sequence.odometry_poses())
    if not isinstance(sequence, DataSequence):
        raise InputError(f"{argument}: traversal {index} ({sequence.name}) has no odometry")
    try:
        return sequence_travelled(sequence, argument)
    except InputError as error:
        raise InputError(f"traversal {index}: {error}") from None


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
