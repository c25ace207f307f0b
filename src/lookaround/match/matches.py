"""One match per query scan, and its file format: a CSV ``query,map_index,score,direction``
after a first comment line ``# n_map = N`` recording the rows of the map matched against
(files without it are read too; the size is then unknown)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path, require_file

MATCHES_HEADER = "query,map_index,score,direction"
MAP_SIZE_PREFIX = "# n_map = "  # the first line: the rows of the map matched against


@dataclass(frozen=True)
class Matches:
    """One match per query scan.

    Attributes:
        index: ``(n_query,)`` int64 map row matched to each query, -1 where undefined.
        score: ``(n_query,)`` float64, lower is better, NaN where undefined.
        direction: ``(n_query,)`` int8, +1 forward, -1 backward, 0 undefined.
        n_map: rows of the map matched against, when known (a matches file records it).
    """

    index: np.ndarray
    score: np.ndarray
    direction: np.ndarray
    n_map: int | None = None

    def __post_init__(self) -> None:
        n = len(self.index)
        if len(self.score) != n or len(self.direction) != n:
            raise InputError(
                f"Matches arrays differ in length: index {n}, score {len(self.score)}, "
                f"direction {len(self.direction)}"
            )
        if self.n_map is not None and n and np.max(self.index) >= self.n_map:
            raise InputError(
                f"a match refers to map row {int(np.max(self.index))} of a map of "
                f"{self.n_map} rows"
            )

    def __len__(self) -> int:
        return len(self.index)

    @property
    def defined(self) -> np.ndarray:
        """``(n_query,)`` bool: queries that received a match."""
        return self.index >= 0


def save_matches(matches: Matches, path: str | os.PathLike, n_map: int | None = None) -> Path:
    """Write matches as CSV ``query,map_index,score,direction`` (score ``nan`` if undefined)
    after ``# n_map = N``, the map's rows (``n_map``, else ``matches.n_map``; the line is
    left out when neither is known)."""
    rows = matches.n_map if n_map is None else n_map
    if rows is not None:
        Matches(matches.index, matches.score, matches.direction, int(rows))  # checks the rows
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        if rows is not None:
            f.write(f"{MAP_SIZE_PREFIX}{int(rows)}\n")
        f.write(MATCHES_HEADER + "\n")
        for q, (i, s, d) in enumerate(
            zip(matches.index, matches.score, matches.direction, strict=True)
        ):
            f.write(f"{q},{int(i)},{float(s)!r},{int(d)}\n")
    return Path(path)


def load_matches(path: str | os.PathLike) -> Matches:
    """Read a CSV written by :func:`save_matches`."""
    path = require_file(path, "matches")
    n_map = None
    try:
        with open(path, encoding="utf-8") as f:
            header = f.readline().strip()
            if header.startswith(MAP_SIZE_PREFIX.strip()):
                n_map = _map_size(header, path)
                header = f.readline().strip()
            if header != MATCHES_HEADER:
                raise InputError(f"{path}: expected header {MATCHES_HEADER!r}, got {header!r}")
            rows = np.loadtxt(f, delimiter=",", ndmin=2)
    except UnicodeDecodeError as error:
        raise InputError(f"{path} is not a text matches CSV: {error.reason}") from None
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
    unscored = np.flatnonzero((rows[:, 1] >= 0) & ~np.isfinite(rows[:, 2]))
    if len(unscored):
        k = int(unscored[0])
        raise InputError(
            f"{path}: query {k} is matched to map row {int(rows[k, 1])} with score "
            f"{rows[k, 2]}: a match needs a finite score ({len(unscored)} such rows)"
        )
    if n_map is not None and len(rows) and rows[:, 1].max() >= n_map:
        raise InputError(
            f"{path}: a match refers to map row {int(rows[:, 1].max())} but the file records "
            f"a map of {n_map} rows"
        )
    return Matches(
        index=rows[:, 1].astype(np.int64),
        score=rows[:, 2].astype(np.float64),
        direction=rows[:, 3].astype(np.int8),
        n_map=n_map,
    )


def _map_size(line: str, path: Path) -> int:
    value = line[len(MAP_SIZE_PREFIX.strip()) :].strip()
    if not value.isdigit() or int(value) < 1:
        raise InputError(f"{path}: line 1 must be '{MAP_SIZE_PREFIX}N' (N >= 1), got {line!r}")
    return int(value)
