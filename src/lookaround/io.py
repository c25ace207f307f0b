"""Files: atomic writes, JSON, descriptors and positions on disk (the matches file is
:mod:`lookaround.match.matches`).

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
from tokenize import TokenError
from typing import Any

import numpy as np

from lookaround.checks import finite_matrix
from lookaround.errors import InputError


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


def require_file(path: str | os.PathLike, what: str) -> Path:
    """``path`` as a Path if it is a file, else InputError naming ``what`` and the path."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} file not found: {path}")
    return path


# what numpy raises on a corrupt .npy: a bad magic or version, a header that is not a
# Python literal (the tokenizer's and parser's errors), a bad dtype or shape, short data
NPY_ERRORS = (ValueError, TypeError, KeyError, OverflowError, SyntaxError, TokenError,
              RecursionError, MemoryError, OSError, EOFError)  # fmt: skip


def load_npy(path: str | os.PathLike, mmap: bool = True) -> np.ndarray:
    """A ``.npy`` array, memory-mapped unless ``mmap`` is False, never unpickled; a corrupt
    file is an InputError naming it. (Memory-mapping also refuses a header that claims
    more data than the file holds before anything is allocated.)"""
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
        return arr if mmap else np.array(arr)
    except NPY_ERRORS as error:
        raise InputError(f"{path} is not a readable .npy array: {error}") from None


def load_descriptors(path: str | os.PathLike) -> np.ndarray:
    """Load ``(N, d)`` descriptors from a ``.npy`` file (memory-mapped, never unpickled)."""
    path = require_file(path, "descriptor")
    return finite_matrix(load_npy(path), str(path), "(N, d) descriptor")


def load_positions(path: str | os.PathLike) -> np.ndarray:
    """Load ``(N, 2)`` positions in metres from a pose file.

    Accepted: ``.npy`` with 2 or 3 columns (x, y[, yaw]); text (optionally ``.gz``,
    whitespace or comma separated, ``#`` comments) with 2 or 3 columns, or with 12
    columns as a KITTI 3x4 row-major pose per line (x = column 4, y = column 8).
    """
    path = require_file(path, "poses")
    numbers = None  # the file line of each row (text files)
    if path.suffix == ".npy":
        arr = load_npy(path, mmap=False)
    else:
        try:
            opener = gzip.open if path.suffix == ".gz" else open
            with opener(path, "rt") as f:
                rows = [(k, ln) for k, ln in enumerate(f, 1) if ln.strip() and ln[0] != "#"]
            numbers = [k for k, _ in rows]
            lines = [ln.replace(",", " ") for _, ln in rows]
            arr = np.loadtxt(lines, ndmin=2) if lines else np.zeros((0, 2))
        except (ValueError, OSError, EOFError, UnicodeDecodeError) as error:
            raise InputError(f"{path} is not a readable pose file: {error}") from None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3, 12):
        raise InputError(
            f"{path}: expected 2 (x y), 3 (x y yaw) or 12 (KITTI 3x4) columns, got shape "
            f"{arr.shape}"
        )
    if len(arr) == 0:
        raise InputError(f"{path} holds no poses")
    xy = arr[:, [3, 7]] if arr.shape[1] == 12 else arr[:, :2]
    if not (np.issubdtype(xy.dtype, np.integer) or np.issubdtype(xy.dtype, np.floating)):
        raise InputError(f"{path}: positions must be numbers, got dtype {xy.dtype}")
    bad = np.flatnonzero(~np.isfinite(xy).all(axis=1))
    if len(bad):
        k = int(bad[0])
        where = f"row {k}" if numbers is None else f"line {numbers[k]}"
        raise InputError(f"{path}, {where}: position {xy[k].tolist()} is not finite")
    return np.ascontiguousarray(xy, dtype=np.float64)
