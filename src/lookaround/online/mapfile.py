"""Stored maps: a teach run's descriptors, poses and timestamps, for online localisation.

A map is a folder:

- ``descriptors.npy``: ``(n_map, d)`` float32 or float16 (memory-mapped on load);
- ``poses.npy``: ``(n_map, 3)`` float64 x, y, yaw; ``timestamps.npy``: ``(n_map,)`` int64 us;
- ``pca.npz`` (optional): ``mean`` ``(D,)`` and ``components`` ``(d, D)`` projecting the
  representation's ``D``-dimensional descriptors to the stored ``d``;
- ``map.json``: format version, representation name and key (the network's weight hash),
  descriptor size, dtype, sequence name, and the SHA-256 of every file above.

Loading refuses a map whose files are missing, truncated or altered (checksum), or that
was built with another representation than the one the caller expects.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lookaround.errors import InputError
from lookaround.io import atomic_path, save_json

FORMAT_VERSION = 1
DTYPES = ("float32", "float16")
_FILES = ("descriptors.npy", "poses.npy", "timestamps.npy")


@dataclass(frozen=True)
class StoredMap:
    """A loaded map.

    Attributes:
        descriptors: ``(n_map, d)`` stored descriptors (memory-mapped, read-only).
        poses: ``(n_map, 3)`` float64.
        timestamps: ``(n_map,)`` int64 UNIX microseconds.
        metadata: the contents of ``map.json``.
        pca_mean, pca_components: ``(D,)`` and ``(d, D)``, or None without PCA.
    """

    descriptors: np.ndarray
    poses: np.ndarray
    timestamps: np.ndarray
    metadata: dict[str, Any]
    pca_mean: np.ndarray | None = None
    pca_components: np.ndarray | None = None

    @property
    def representation_key(self) -> str:
        return self.metadata["representation_key"]

    def project(self, descriptors: np.ndarray) -> np.ndarray:
        """Live ``(N, D)`` (or ``(D,)``) descriptors in the stored space ``(N, d)``."""
        x = np.asarray(descriptors, dtype=np.float64)
        if self.pca_components is None:
            return x
        return (x - self.pca_mean) @ self.pca_components.T


def save_map(
    out: str | os.PathLike,
    descriptors: np.ndarray,
    poses: np.ndarray,
    timestamps: np.ndarray,
    *,
    representation: str,
    representation_key: str,
    sequence: str,
    dtype: str = "float32",
    pca_dim: int | None = None,
) -> Path:
    """Write a map folder (every file atomically, ``map.json`` last)."""
    x = np.asarray(descriptors, dtype=np.float64)
    if x.ndim != 2 or len(x) == 0 or not np.isfinite(x).all():
        raise InputError(
            f"descriptors must be a finite, non-empty (n_map, d) array, got {x.shape}"
        )
    if np.asarray(poses).shape != (len(x), 3) or np.asarray(timestamps).shape != (len(x),):
        raise InputError(
            f"poses must be ({len(x)}, 3) and timestamps ({len(x)},), got "
            f"{np.asarray(poses).shape} and {np.asarray(timestamps).shape}"
        )
    if dtype not in DTYPES:
        raise InputError(f"dtype must be one of {DTYPES}, got {dtype!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "representation": representation,
        "representation_key": representation_key,
        "input_dim": int(x.shape[1]),
        "sequence": sequence,
        "n_map": int(len(x)),
        "dtype": dtype,
    }
    files = list(_FILES)
    if pca_dim is not None:
        if not 1 <= pca_dim <= min(x.shape):
            raise InputError(f"pca_dim must be in [1, {min(x.shape)}], got {pca_dim}")
        mean = x.mean(axis=0)
        _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
        components = vt[:pca_dim]
        x = (x - mean) @ components.T
        _save(out / "pca.npz", lambda f: np.savez(f, mean=mean, components=components))
        files.append("pca.npz")
    meta["dim"] = int(x.shape[1])
    _save(out / "descriptors.npy", lambda f: np.save(f, x.astype(dtype)))
    _save(out / "poses.npy", lambda f: np.save(f, np.asarray(poses, dtype=np.float64)))
    _save(out / "timestamps.npy", lambda f: np.save(f, np.asarray(timestamps, dtype=np.int64)))
    meta["sha256"] = {name: _sha256(out / name) for name in files}
    save_json(meta, out / "map.json")
    return out


def load_map(
    path: str | os.PathLike, expect_key: str | None = None, verify: bool = True
) -> StoredMap:
    """Open a map folder; refuse it if ``expect_key`` (a representation key) differs, or
    if a file is missing, truncated or fails its checksum (``verify``)."""
    root = Path(path)
    meta_path = root / "map.json"
    if not meta_path.is_file():
        raise InputError(f"{root} is not a map: {meta_path.name} not found")
    try:
        meta = json.loads(meta_path.read_text())
        checksums = meta["sha256"]
        if meta["format_version"] != FORMAT_VERSION:
            raise InputError(
                f"{meta_path}: format version {meta['format_version']}, this lookaround "
                f"reads {FORMAT_VERSION}"
            )
    except (ValueError, KeyError, TypeError) as error:
        raise InputError(f"{meta_path} is not a valid map description: {error}") from None
    if expect_key is not None and meta["representation_key"] != expect_key:
        raise InputError(
            f"{root} was built with representation {meta['representation_key']!r}, not "
            f"{expect_key!r}: rebuild the map with the same model"
        )
    for name, digest in checksums.items():
        file = root / name
        if not file.is_file():
            raise InputError(f"{file} is missing")
        if verify and _sha256(file) != digest:
            raise InputError(f"{file} fails its checksum: the map is corrupt or was altered")
    try:
        descriptors = np.load(root / "descriptors.npy", mmap_mode="r", allow_pickle=False)
        poses = np.load(root / "poses.npy", allow_pickle=False)
        timestamps = np.load(root / "timestamps.npy", allow_pickle=False)
        pca = np.load(root / "pca.npz", allow_pickle=False) if "pca.npz" in checksums else None
    except (ValueError, OSError) as error:
        raise InputError(f"{root}: unreadable map file: {error}") from None
    n, d = meta["n_map"], meta["dim"]
    if descriptors.shape != (n, d) or poses.shape != (n, 3) or timestamps.shape != (n,):
        raise InputError(
            f"{root}: files disagree with map.json ({n} x {d}): descriptors "
            f"{descriptors.shape}, poses {poses.shape}, timestamps {timestamps.shape}"
        )
    return StoredMap(
        descriptors, poses, timestamps, meta,
        None if pca is None else pca["mean"], None if pca is None else pca["components"],
    )  # fmt: skip


def _save(path: Path, write) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write(f)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def build_map(
    sequence: Any,
    representation: Any,
    out: str | os.PathLike,
    *,
    cache_dir: str | os.PathLike | None = None,
    dtype: str = "float32",
    pca_dim: int | None = None,
    workers: int = 1,
) -> Path:
    """Embed a teach run (a loaded or simulated sequence) and store it as a map.

    The descriptors come from :func:`lookaround.embed.embed_sequence` (cached in
    ``cache_dir``, by default ``<out>/cache``).
    """
    from lookaround.embed import embed_sequence

    cache = Path(out) / "cache" if cache_dir is None else Path(cache_dir)
    embedded = embed_sequence(sequence, representation, cache, workers=workers)
    return save_map(
        out, embedded.descriptors, sequence.poses, sequence.timestamps,
        representation=representation.name, representation_key=representation.key,
        sequence=sequence.name, dtype=dtype, pca_dim=pca_dim,
    )  # fmt: skip
