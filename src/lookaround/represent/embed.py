"""The embedding stage: one descriptor per scan of a sequence, cached on disk.

A sequence's descriptors are stored as
``<cache>/<sequence name>.<representation key>.<digest>.npy`` (``(N, d)`` float32, opened
memory-mapped) with a JSON sidecar of what they depend on: the sequence (name, scan count,
first and last timestamps, scan settings and the content fingerprint of its scans,
:attr:`~lookaround.represent.interface.ScanSequence.fingerprint`: for files their names,
sizes, mtimes and sampled bytes, :func:`lookaround.core.io.file_fingerprint`), the
representation and its key (which includes the network's weight hash) and, when the
representation declares a distance other than the Euclidean one (Scan Context's
``shift-cosine``), that distance (:func:`descriptor_distance` reads it back). ``digest``
hashes that record, so a changed scan, setting or representation names another file; a
later call whose record is equal reuses the file. :func:`embed_rows` fills only some rows
(the experiment embeds only the rows it uses), NaN elsewhere, and the sidecar then lists
the filled ones (``"filled"``); a later call computes only the rows it lacks. The array is
always written whole under a temporary name and renamed when complete, so an interrupted
run never leaves a partial cache that looks finished, nor damages the previous one;
temporaries left by a killed run are removed by the next.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path, remove_stale_temporaries, save_json
from lookaround.represent.interface import Representation, ScanSequence, declared_distance

logger = logging.getLogger(__name__)

FORMAT_VERSION = 2
"""2: the record holds the content fingerprint of the scans."""


@dataclass(frozen=True)
class Embeddings:
    """Cached descriptors of one sequence.

    Attributes:
        descriptors: ``(N, d)`` float32, memory-mapped read-only; rows never embedded (a
            partial cache, :func:`embed_rows`) are NaN.
        path: the ``.npy`` file.
        reused: True when the rows asked for were all in the cache already.
        computed: how many rows this call embedded.
    """

    descriptors: np.ndarray
    path: Path
    reused: bool
    computed: int = 0


def embed_sequence(
    sequence: ScanSequence,
    representation: Representation,
    cache_dir: str | os.PathLike,
    *,
    batch_size: int = 32,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> Embeddings:
    """Descriptors of every scan of ``sequence``, from the cache when it is current.

    Args:
        sequence: a :class:`lookaround.data.Sequence` or a simulated sequence.
        representation: any registered representation (``embed`` + ``key``).
        cache_dir: folder of the cache files.
        batch_size: scans embedded together.
        workers: processes reading (or forming) scans.
        progress: called as ``progress(done, total)`` after each batch.
    """
    return embed_rows(
        sequence,
        [representation],
        cache_dir,
        batch_size=batch_size,
        workers=workers,
        progress=progress,
    )[0]


def embed_rows(
    sequence: ScanSequence,
    representations: Sequence[Representation],
    cache_dir: str | os.PathLike,
    rows: Sequence[int] | np.ndarray | None = None,
    *,
    batch_size: int = 32,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[Embeddings]:
    """Descriptors of the scans ``rows`` of ``sequence`` under each representation, each
    scan read (or formed) once for all of them; rows already in a cache are not recomputed.

    Each representation's file is the one :func:`embed_sequence` writes, ``(N, d)`` for the
    whole sequence; its sidecar lists the rows filled so far (``"filled"``, ``[first,
    last)`` runs; absent when every row is), the others are NaN. A call computes, per
    representation, only the rows asked for that are not filled yet, copies the filled ones
    into a temporary file and renames it over the old one (then rewrites the sidecar), so
    an interrupted call leaves the previous cache as it was.

    Args:
        sequence: the scans, with a content fingerprint.
        representations: registered representations (``embed``, ``key``, ``dim``).
        cache_dir: folder of the cache files.
        rows: scan indices to embed (any order, repeats ignored); None = every scan.
        batch_size, workers, progress: as :func:`embed_sequence`'s (``progress`` counts the
            scans read).
    Returns one :class:`Embeddings` per representation, in order.
    """
    n = len(sequence)
    if n == 0:
        raise InputError(f"sequence {sequence.name} has no scans to embed")
    if batch_size < 1:
        raise InputError(f"batch_size must be >= 1, got {batch_size}")
    wanted = _check_rows(rows, n, sequence.name)
    plans = [_plan(sequence, rep, Path(cache_dir)) for rep in representations]
    missing = [wanted[~filled[wanted]] for _, _, _, filled in plans]
    needed = np.unique(np.concatenate([np.zeros(0, np.int64), *missing]))
    writing = [i for i, m in enumerate(missing) if len(m)]
    if writing:
        logger.info(
            "embedding %d scans of %s with %s",
            len(needed),
            sequence.name,
            ", ".join(plans[i][0].key for i in writing),
        )
        _write(sequence, plans, missing, writing, needed, batch_size, workers, progress)
    out = []
    for i, (_, path, _, _) in enumerate(plans):
        if i not in writing:
            logger.info("reusing %s", path)
        descriptors = np.load(path, mmap_mode="r", allow_pickle=False)
        out.append(
            Embeddings(descriptors, path, reused=i not in writing, computed=len(missing[i]))
        )
    return out


Plan = tuple[Representation, Path, dict[str, Any], np.ndarray]
"""A representation, its cache file, the record its sidecar holds and ``(N,)`` bool: the
rows the file holds already."""


def _plan(sequence: ScanSequence, representation: Representation, cache_dir: Path) -> Plan:
    """The representation's cache file, its record and the rows it already holds."""
    content = getattr(sequence, "fingerprint", None)
    if not isinstance(content, str):
        raise InputError(
            f"sequence {sequence.name} has no content fingerprint (ScanSequence.fingerprint): "
            "its descriptors cannot be cached"
        )
    meta = {
        "format_version": FORMAT_VERSION,
        "sequence": sequence.name,
        "n_scans": len(sequence),
        "first_timestamp": int(sequence.timestamps[0]),
        "last_timestamp": int(sequence.timestamps[-1]),
        "scans": _scan_settings(sequence),
        "content": content,
        "representation": representation.name,
        "representation_key": representation.key,
        "dim": int(representation.dim),
    }
    distance = declared_distance(representation)
    if distance != "euclidean":  # Euclidean ones keep the sidecars they always had
        meta["distance"] = distance
    digest = hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:10]
    path = cache_dir / f"{sequence.name}.{representation.key}.{digest}.npy"
    return representation, path, meta, _filled_rows(path, meta)


def _filled_rows(path: Path, meta: dict[str, Any]) -> np.ndarray:
    """``(n_scans,)`` bool: the rows of ``path`` its sidecar says are filled; none when the
    file, or a sidecar of this record, is missing or the array has the wrong shape."""
    filled = np.zeros(meta["n_scans"], bool)
    saved = _read_json(path.with_suffix(".json"))
    if not isinstance(saved, dict) or not path.is_file():
        return filled
    runs = saved.pop("filled", None)
    if saved != meta:
        return filled
    try:
        shape = np.load(path, mmap_mode="r", allow_pickle=False).shape
    except (OSError, ValueError):
        return filled
    if shape != (meta["n_scans"], meta["dim"]):
        return filled
    if runs is None:  # the sidecar of a complete file
        filled[:] = True
        return filled
    try:
        for first, last in runs:
            filled[int(first) : int(last)] = True
    except (TypeError, ValueError):
        filled[:] = False
    return filled


def _write(
    sequence: ScanSequence,
    plans: list[Plan],
    missing: list[np.ndarray],
    writing: list[int],
    needed: np.ndarray,
    batch_size: int,
    workers: int,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Embed ``missing[i]`` for each plan ``i`` of ``writing`` from one pass over the scans
    ``needed``; each file written whole under a temporary name, then its sidecar."""
    with contextlib.ExitStack() as stack:
        outs: dict[int, np.memmap] = {}
        for i in writing:
            rep, path, _, filled = plans[i]
            for stale in remove_stale_temporaries(path):
                logger.info("removed %s, left by a killed run", stale)
            tmp = stack.enter_context(atomic_path(path))
            outs[i] = _copy_filled(tmp, path, filled, int(rep.dim))
        wants = {i: np.isin(needed, missing[i]) for i in writing}
        batch: list[np.ndarray] = []
        done = 0
        for scan in sequence.iter_scans(needed.tolist(), workers=workers):
            batch.append(scan)
            if len(batch) == batch_size or done + len(batch) == len(needed):
                scans, chunk = np.stack(batch), slice(done, done + len(batch))
                for i in writing:
                    take = wants[i][chunk]
                    if take.any():
                        outs[i][needed[chunk][take]] = plans[i][0].embed(scans[take])
                done += len(batch)
                batch.clear()
                if progress is not None:
                    progress(done, len(needed))
        for memmap in outs.values():
            memmap.flush()
        del memmap
        outs.clear()  # closed before each is renamed into place
    for i in writing:
        _, path, meta, filled = plans[i]
        filled[missing[i]] = True
        record = meta if filled.all() else {**meta, "filled": _runs(filled)}
        save_json(record, path.with_suffix(".json"))


def _copy_filled(tmp: Path, path: Path, filled: np.ndarray, dim: int) -> np.memmap:
    """A writable ``(N, dim)`` float32 memmap at ``tmp``: the filled rows of ``path``,
    NaN elsewhere. Every byte is first written with ordinary writes, so the disk space is
    held before the map is written through (a full disk is an OSError here, never a
    SIGBUS on a page of a sparse file)."""
    old = np.load(path, mmap_mode="r", allow_pickle=False) if filled.any() else None
    header = {"descr": np.lib.format.dtype_to_descr(np.dtype(np.float32)), "fortran_order": False}
    with open(tmp, "wb") as f:
        np.lib.format.write_array_header_1_0(f, {**header, "shape": (len(filled), dim)})
        for start in range(0, len(filled), COPY_ROWS):
            block = slice(start, start + COPY_ROWS)
            rows = np.full((len(filled[block]), dim), np.nan, dtype=np.float32)
            if old is not None:
                rows[filled[block]] = old[block][filled[block]]
            f.write(rows.tobytes())
    return np.load(tmp, mmap_mode="r+", allow_pickle=False)


COPY_ROWS = 1024
"""Rows copied at a time from an older cache file (bounds the memory of a copy)."""


def _check_rows(rows: Sequence[int] | np.ndarray | None, n: int, name: str) -> np.ndarray:
    """``rows`` as increasing unique int64 indices in ``[0, n)``, else InputError."""
    if rows is None:
        return np.arange(n, dtype=np.int64)
    arr = np.asarray(rows)
    if arr.ndim != 1 or (len(arr) and not np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"rows of {name} must be a 1-D list of scan indices, got {arr!r}")
    arr = np.unique(arr.astype(np.int64))
    if len(arr) and (arr[0] < 0 or arr[-1] >= n):
        raise InputError(
            f"rows of {name} must be scan indices in [0, {n}), got {arr[0]}..{arr[-1]}"
        )
    return arr


def _runs(mask: np.ndarray) -> list[list[int]]:
    """The True entries of ``mask`` as ``[first, last)`` runs."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [[int(a), int(b)] for a, b in zip(edges[::2], edges[1::2], strict=True)]


def holds_only_caches(folder: str | os.PathLike) -> bool:
    """True when ``folder`` holds nothing but embedding caches: each entry a ``.npy``
    file whose ``.json`` sidecar is an :func:`embed_rows` record (or that sidecar, or a
    temporary of one), as the Python API leaves a cache folder. False for a missing folder."""
    folder = Path(folder)
    if not folder.is_dir():
        return False
    names = {entry.name for entry in folder.iterdir()}
    for name in names:
        if name.startswith("."):  # a temporary of a killed writer
            continue
        stem, suffix = os.path.splitext(name)
        if suffix not in (".npy", ".json") or not (folder / name).is_file():
            return False
        record = _read_json(folder / f"{stem}.json")
        if not isinstance(record, dict) or record.get("format_version") != FORMAT_VERSION:
            return False
    return True


def descriptor_distance(path: str | os.PathLike) -> str:
    """The distance the descriptors of ``path`` (a ``.npy`` file) are compared with: the
    one its :func:`embed_sequence` sidecar records, ``"euclidean"`` when it records none
    or has no sidecar."""
    meta = _read_json(Path(path).with_suffix(".json"))
    return str(meta.get("distance", "euclidean")) if isinstance(meta, dict) else "euclidean"


def _scan_settings(sequence: ScanSequence) -> str:
    """What shapes the scans beyond their files: size, resolution, crop and pooling."""
    parts = [
        f"{getattr(sequence, 'n_azimuths', '?')}x{getattr(sequence, 'n_bins', '?')}",
        f"{getattr(sequence, 'range_resolution', '?')}m",
    ]
    for attribute in ("options", "radar", "weather"):  # loader options; simulator settings
        if hasattr(sequence, attribute):
            parts.append(repr(getattr(sequence, attribute)))
    return " ".join(parts)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None
