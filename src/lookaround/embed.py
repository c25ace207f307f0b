"""The embedding stage: one descriptor per scan of a sequence, cached on disk.

A sequence's descriptors are stored as
``<cache>/<sequence name>.<representation key>.<digest>.npy`` (``(N, d)`` float32, opened
memory-mapped) with a JSON sidecar of what they depend on: the sequence (name, scan count,
first and last timestamps, scan settings and the content fingerprint of its scans,
:attr:`~lookaround.represent.protocols.ScanSequence.fingerprint`: for files their names,
sizes, mtimes and sampled bytes, :func:`lookaround.io.file_fingerprint`), the
representation and its key (which includes the network's weight hash) and, when the
representation declares a distance other than the Euclidean one (Scan Context's
``shift-cosine``), that distance (:func:`descriptor_distance` reads it back). ``digest``
hashes that record, so a changed scan, setting or representation names another file; a
later call whose record is equal reuses the file. The array is written under a temporary
name and renamed when complete, so an interrupted run never leaves a partial cache that
looks finished; temporaries left by a killed run are removed by the next.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lookaround.errors import InputError
from lookaround.io import atomic_path, remove_stale_temporaries, save_json
from lookaround.represent.protocols import Representation, ScanSequence, declared_distance

logger = logging.getLogger(__name__)

FORMAT_VERSION = 2
"""2: the record holds the content fingerprint of the scans."""


@dataclass(frozen=True)
class Embeddings:
    """Cached descriptors of one sequence.

    Attributes:
        descriptors: ``(N, d)`` float32, memory-mapped read-only.
        path: the ``.npy`` file.
        reused: True when the cache was already there.
    """

    descriptors: np.ndarray
    path: Path
    reused: bool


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
    if len(sequence) == 0:
        raise InputError(f"sequence {sequence.name} has no scans to embed")
    if batch_size < 1:
        raise InputError(f"batch_size must be >= 1, got {batch_size}")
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
    path = Path(cache_dir) / f"{sequence.name}.{representation.key}.{digest}.npy"
    meta_path = path.with_suffix(".json")
    if path.is_file() and meta_path.is_file() and _read_json(meta_path) == meta:
        descriptors = np.load(path, mmap_mode="r", allow_pickle=False)
        if descriptors.shape == (len(sequence), representation.dim):
            logger.info("reusing %s", path)
            return Embeddings(descriptors, path, reused=True)
    logger.info("embedding %s with %s -> %s", sequence.name, representation.key, path)
    for stale in remove_stale_temporaries(path):
        logger.info("removed %s, left by a killed run", stale)
    with atomic_path(path) as tmp:
        out = np.lib.format.open_memmap(
            tmp, mode="w+", dtype=np.float32, shape=(len(sequence), representation.dim)
        )
        batch: list[np.ndarray] = []
        done = 0
        for scan in sequence.iter_scans(workers=workers):
            batch.append(scan)
            if len(batch) == batch_size:
                done = _flush(out, done, batch, representation, progress)
        if batch:
            _flush(out, done, batch, representation, progress)
        out.flush()
        del out
    save_json(meta, meta_path)
    return Embeddings(np.load(path, mmap_mode="r", allow_pickle=False), path, reused=False)


def descriptor_distance(path: str | os.PathLike) -> str:
    """The distance the descriptors of ``path`` (a ``.npy`` file) are compared with: the
    one its :func:`embed_sequence` sidecar records, ``"euclidean"`` when it records none
    or has no sidecar."""
    meta = _read_json(Path(path).with_suffix(".json"))
    return str(meta.get("distance", "euclidean")) if isinstance(meta, dict) else "euclidean"


def _flush(
    out: np.ndarray,
    done: int,
    batch: list[np.ndarray],
    representation: Representation,
    progress: Callable[[int, int], None] | None,
) -> int:
    descriptors = representation.embed(np.stack(batch))
    out[done : done + len(batch)] = descriptors
    done += len(batch)
    batch.clear()
    if progress is not None:
        progress(done, len(out))
    return done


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
