"""Files: atomic writes, descriptors, positions and matches on disk.

Every writer goes through :func:`atomic_path`: the file is written under a temporary name
in the destination folder and renamed into place, so an interrupted job never leaves a
half-written output behind.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from lookaround.checks import finite_matrix
from lookaround.errors import InputError
from lookaround.match.search import Matches

MATCHES_HEADER = "query,map_index,score,direction"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; outputs are ordinary
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def save_json(data: Any, path: str | os.PathLike) -> Path:
    """Write ``data`` as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
    return Path(path)


def _require_file(path: str | os.PathLike, what: str) -> Path:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} file not found: {path}")
    return path


def load_descriptors(path: str | os.PathLike) -> np.ndarray:
    """Load ``(N, d)`` descriptors from a ``.npy`` file (memory-mapped, never unpickled)."""
    path = _require_file(path, "descriptor")
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError) as error:
        raise InputError(f"{path} is not a readable .npy array: {error}") from None
    return finite_matrix(arr, str(path), "(N, d) descriptor")


def load_positions(path: str | os.PathLike) -> np.ndarray:
    """Load ``(N, 2)`` positions in metres from a pose file.

    Accepted: ``.npy`` with 2 or 3 columns (x, y[, yaw]); text (optionally ``.gz``,
    whitespace or comma separated, ``#`` comments) with 2 or 3 columns, or with 12
    columns as a KITTI 3x4 row-major pose per line (x = column 4, y = column 8).
    """
    path = _require_file(path, "poses")
    try:
        if path.suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        else:
            opener = gzip.open if path.suffix == ".gz" else open
            with opener(path, "rt") as f:
                lines = [ln.replace(",", " ") for ln in f if ln.strip() and ln[0] != "#"]
            arr = np.loadtxt(lines, ndmin=2) if lines else np.zeros((0, 2))
    except (ValueError, OSError, EOFError) as error:
        raise InputError(f"{path} is not a readable pose file: {error}") from None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3, 12):
        raise InputError(
            f"{path}: expected 2 (x y), 3 (x y yaw) or 12 (KITTI 3x4) columns, got shape "
            f"{arr.shape}"
        )
    if len(arr) == 0:
        raise InputError(f"{path} holds no poses")
    xy = arr[:, [3, 7]] if arr.shape[1] == 12 else arr[:, :2]
    if not np.isfinite(xy).all():
        raise InputError(f"{path} has NaN or inf positions")
    return np.ascontiguousarray(xy, dtype=np.float64)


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
    path = _require_file(path, "matches")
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
