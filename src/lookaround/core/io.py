"""Files: atomic writes, JSON, content fingerprints, descriptors and positions on disk
(the matches file is :mod:`lookaround.match.matches`).

Every writer goes through :func:`atomic_path`: the file is written under a temporary name
in the destination folder (``.<name>.<host>-<pid>.<random><suffix>``) and renamed into
place, so an interrupted job never leaves a half-written output behind; a temporary whose
writer died (killed) is removed by :func:`remove_stale_temporaries`.

Caches key on :func:`file_fingerprint`: a file's size, its modification time in
nanoseconds and a hash of three sampled blocks (its first, middle and last
:data:`SAMPLE_BYTES`). A PNG ends with the Adler-32 checksum of all its pixels and the
CRC of its last data chunk, so the sampled tail changes with any pixel even when the size
and time are kept.
"""

from __future__ import annotations

import contextlib
import errno
import gzip
import hashlib
import json
import os
import socket
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from tokenize import TokenError
from typing import Any

import numpy as np

from lookaround.core.checks import finite_matrix
from lookaround.core.errors import InputError, WriteError

NO_SPACE = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
"""The errors of a write the disk or the process's limits cannot hold (no space left,
file too large, quota exceeded): :func:`atomic_path` turns them into a WriteError
naming the file."""


def check_regular_output(path: str | os.PathLike, what: str = "output") -> Path:
    """``path`` as a Path unless something other than a regular file sits there (a folder,
    a symbolic link, a FIFO, a device, a socket): InputError naming it, since renaming an
    output over it would replace it (a link's target would never be written)."""
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return path
    except OSError as error:
        raise InputError(f"{what} {path} cannot be examined: {error.strerror}") from None
    if not stat.S_ISREG(mode):
        kind = _file_kind(mode)
        if stat.S_ISLNK(mode):
            kind += f" to {os.readlink(path)}"
        raise InputError(
            f"{what} {path} exists and is {kind}, not a regular file: outputs are written "
            "only as new or regular files; give another path"
        )
    return path


def _file_kind(mode: int) -> str:
    kinds = (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )
    return next((name for test, name in kinds if test(mode)), "a special file")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds.

    Raises InputError, before anything is written, when ``path`` exists and is not a
    regular file (:func:`check_regular_output`), and WriteError naming ``path`` when the
    disk or a file-size limit cannot hold it (:data:`NO_SPACE`); the temporary is removed.
    """
    path = check_regular_output(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"cannot write {path}: {path.parent} is not a folder") from None
    writer = f"{socket.gethostname()}-{os.getpid()}"  # at the call: forked workers differ
    prefix = f"{_temporary_prefix(path)}{writer}."
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=prefix, suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; outputs are ordinary
        os.replace(tmp, path)
    except OSError as error:
        if error.errno in NO_SPACE:
            raise no_space(path, error) from None
        raise
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def no_space(path: str | os.PathLike, error: OSError) -> WriteError:
    """The WriteError of a :data:`NO_SPACE` error while writing ``path``."""
    reason = os.strerror(error.errno) if error.errno else str(error)
    return WriteError(f"cannot write {path}: {reason} (errno {error.errno})")


def _temporary_prefix(path: Path) -> str:
    return f".{path.name}."


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove the temporaries :func:`atomic_path` left beside ``path`` when their writer
    died: those of this host whose process no longer runs. Returns the removed files."""
    path = Path(path)
    prefix, host = _temporary_prefix(path), socket.gethostname()
    removed: list[Path] = []
    if not path.parent.is_dir():
        return removed
    for candidate in path.parent.glob(f"{prefix}{host}-*"):
        pid = candidate.name[len(prefix) + len(host) + 1 :].split(".", 1)[0]
        if pid.isdigit() and not _running(int(pid)):
            with contextlib.suppress(FileNotFoundError):
                candidate.unlink()
                removed.append(candidate)
    return removed


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


SAMPLE_BYTES = 4096
"""Bytes of each of the three blocks (start, middle, end) :func:`file_fingerprint` hashes."""


def file_fingerprint(path: str | os.PathLike) -> str:
    """A cheap content key of one file: size, mtime (ns) and a BLAKE2 hash of its first,
    middle and last :data:`SAMPLE_BYTES` (the whole file when smaller than three blocks).

    Raises InputError naming the file if it cannot be read.
    """
    path = Path(path)
    try:
        stat = path.stat()
        digest = hashlib.blake2b(f"{stat.st_size} {stat.st_mtime_ns}".encode(), digest_size=16)
        with open(path, "rb") as f:
            if stat.st_size <= 3 * SAMPLE_BYTES:
                digest.update(f.read())
            else:
                for offset in (0, (stat.st_size - SAMPLE_BYTES) // 2, stat.st_size - SAMPLE_BYTES):
                    f.seek(offset)
                    digest.update(f.read(SAMPLE_BYTES))
    except OSError as error:
        raise InputError(f"cannot read {path}: {error}") from None
    return digest.hexdigest()


def files_fingerprint(paths: Iterable[str | os.PathLike], root: str | os.PathLike) -> str:
    """One key of many files: their names relative to ``root`` and
    :func:`file_fingerprint`, in order."""
    digest = hashlib.blake2b(digest_size=16)
    for path in paths:
        digest.update(f"{os.path.relpath(path, root)}\0{file_fingerprint(path)}\n".encode())
    return digest.hexdigest()


def array_fingerprint(*arrays: np.ndarray) -> str:
    """A BLAKE2 hash of arrays' dtypes, shapes and bytes (for values held in memory)."""
    digest = hashlib.blake2b(digest_size=16)
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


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
    """``path`` as a Path if it is a regular file (or a link to one), else InputError
    naming ``what`` and the path: not found, or what it is instead (a folder, a FIFO, a
    device: never opened, since reading a FIFO could wait for ever), or why it cannot be
    examined (a loop of links)."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise InputError(f"{what} file not found: {path}") from None
    except OSError as error:
        raise InputError(f"{what} file {path} cannot be read: {error.strerror}") from None
    if not stat.S_ISREG(mode):
        raise InputError(f"{what} file {path} is {_file_kind(mode)}, not a regular file")
    return path


# what numpy raises on a corrupt .npy: a bad magic or version, a header that is not a
# Python literal (the tokenizer's and parser's errors), a bad dtype or shape, short data
NPY_ERRORS = (
    ValueError,
    TypeError,
    KeyError,
    OverflowError,
    SyntaxError,
    TokenError,
    RecursionError,
    MemoryError,
    OSError,
    EOFError,
)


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
    descriptors = finite_matrix(load_npy(path), str(path), "(N, d) descriptor")
    # the squared distance of two rows sums d squares of differences up to 2 * largest
    largest, limit = float(np.abs(descriptors).max()), _largest_value(descriptors.shape[1])
    if largest > limit:
        raise InputError(
            f"{path}: descriptor values up to {largest:.3g} are too large: the distances "
            f"between them overflow (at most {limit:.3g} for {descriptors.shape[1]} dimensions)"
        )
    return descriptors


def _largest_value(d: int) -> float:
    """The largest descriptor magnitude whose squared distances over ``d`` dimensions stay
    finite in float64 (and their sums over a sequence's window)."""
    return float(np.sqrt(np.finfo(np.float64).max / (4.0 * d * 1e6)))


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
