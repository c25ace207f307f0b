"""One match per query scan, and its file format (a CSV ``query,map_index,score,direction``)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path, require_file

MATCHES_HEADER = "query,map_index,score,direction"


@dataclass(frozen=True)
class Matches:
    """One match per query scan.

    Attributes:
        index: ``(n_query,)`` int64 map row matched to each query, -1 where undefined.
        score: ``(n_query,)`` float64, lower is better, NaN where undefined.
        direction: ``(n_query,)`` int8, +1 forward, -1 backward, 0 undefined.
    """

    index: np.ndarray
    score: np.ndarray
    direction: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.index)
        if len(self.score) != n or len(self.direction) != n:
            raise InputError(
                f"Matches arrays differ in length: index {n}, score {len(self.score)}, "
                f"direction {len(self.direction)}"
            )

    def __len__(self) -> int:
        return len(self.index)

    @property
    def defined(self) -> np.ndarray:
        """``(n_query,)`` bool: queries that received a match."""
        return self.index >= 0


def save_matches(matches: Matches, path: str | os.PathLike) -> Path:
    """Write matches as CSV ``query,map_index,score,direction`` (score ``nan`` if undefined)."""
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(MATCHES_HEADER + "\n")
        for q, (i, s, d) in enumerate(
            zip(matches.index, matches.score, matches.direction, strict=True)
        ):
            f.write(f"{q},{int(i)},{float(s)!r},{int(d)}\n")
    return Path(path)


def load_matches(path: str | os.PathLike) -> Matches:
    """Read a CSV written by :func:`save_matches`."""
    path = require_file(path, "matches")
    with open(path) as f:
        header = f.readline().strip()
        if header != MATCHES_HEADER:
            raise InputError(f"{path}: expected header {MATCHES_HEADER!r}, got {header!r}")
        try:
            rows = np.loadtxt(f, delimiter=",", ndmin=2)
        except ValueError as error:
            raise InputError(f"{path}: malformed matches row: {error}") from None
    if rows.size == 0:
        rows = np.zeros((0, 4))
    if rows.shape[1] != 4:
        raise InputError(f"{path}: expected 4 columns, got {rows.shape[1]}")
    if not np.array_equal(rows[:, 0], np.arange(len(rows))):
        raise InputError(f"{path}: query column must count 0, 1, 2, ... in order")
    if (rows[:, 1] < -1).any() or (rows[:, 1] != np.round(rows[:, 1])).any():
        raise InputError(f"{path}: map_index must be an integer >= -1 (-1 = no match)")
    if not np.isin(rows[:, 3], (-1, 0, 1)).all():
        raise InputError(f"{path}: direction must be -1, 0 or 1")
    return Matches(
        index=rows[:, 1].astype(np.int64),
        score=rows[:, 2].astype(np.float64),
        direction=rows[:, 3].astype(np.int8),
    )
