"""Stored maps: a teach run's descriptors, poses and timestamps, and how they were made.

A map is a folder:

- ``descriptors.npy``: ``(n_map, d)`` float32 or float16 (memory-mapped on load);
- ``poses.npy``: ``(n_map, 3)`` float64 x, y, yaw; ``timestamps.npy``: ``(n_map,)`` int64 us;
- ``pca.npz`` (optional): ``mean`` ``(D,)`` and ``components`` ``(d, D)`` projecting the
  representation's ``D``-dimensional descriptors to the stored ``d``;
- ``vocabulary.npy`` (a representation fitted on the teach run, ``vlad`` and
  ``fft-vlad``): its vocabulary, with which the live scans are embedded;
- ``travelled.npy`` (optional): ``(n_map,)`` float64 metres travelled by the teach run's
  own odometry at each scan, which the spaced localiser cuts the map into keyframes by
  (:class:`~lookaround.online.SpacedLocaliser`);
- ``candidates.<kind>.faiss`` (optional, any of ``ivf``, ``hnsw``, ``flat``): a candidate
  index over the stored descriptors (:mod:`lookaround.online.candidates`);
- ``map.json``: the format version; the recipe: the scan options the teach run was read
  with (max range, downsample, pooling) and the scans' range resolution and shape
  (:class:`ScanRecipe`), the representation
  (:class:`~lookaround.represent.registry.RepresentationSpec` fields) and its key (a
  network's weight hash, a vocabulary's hash) and the distance its descriptors are
  compared with; descriptor size, dtype, sequence name;
  the SHA-256 of every file above; per stored candidate index its file, build parameters
  and SHA-256.

Loading refuses a map of another format version, or whose files are missing, truncated or
altered (checksum). A candidate index is read, and its checksum verified, only when asked
for (:meth:`StoredMap.candidate_index`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import zipfile
from collections.abc import Iterable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from lookaround.core.checks import positive_int
from lookaround.core.errors import InputError
from lookaround.core.io import NPY_ERRORS, atomic_path, load_npy, save_json
from lookaround.data.odometry import has_odometry, sequence_travelled
from lookaround.data.outputs import claim_output_folder
from lookaround.data.scan import ScanConfig
from lookaround.data.sequence import Sequence
from lookaround.match.difference import Distance
from lookaround.match.spacing import check_travelled
from lookaround.online.candidates import IndexKind, index_kind, index_parameters, make_index
from lookaround.represent.registry import RepresentationSpec

FORMAT_VERSION = 2
DTYPES = ("float32", "float16")
_FILES = ("descriptors.npy", "poses.npy", "timestamps.npy")  # required, each checksummed
_PCA_FILE = "pca.npz"
_VOCABULARY_FILE = "vocabulary.npy"
_TRAVELLED_FILE = "travelled.npy"
_OPTIONAL = (_PCA_FILE, _VOCABULARY_FILE, _TRAVELLED_FILE)


@dataclass(frozen=True)
class ScanRecipe:
    """How a map's scans were read, and their shape as embedded: live scans must agree.

    Attributes:
        options: the crop and pooling applied as the scans loaded.
        range_resolution: metres per range bin of the scans as embedded (after pooling).
        n_azimuths: azimuths per scan.
        n_bins: range bins per azimuth as embedded (after crop and pooling).
    """

    options: ScanConfig
    range_resolution: float
    n_azimuths: int
    n_bins: int

    @classmethod
    def of(cls, sequence: Sequence) -> ScanRecipe:
        """The recipe of a loaded :class:`lookaround.data.Sequence`."""
        return cls(
            sequence.options,
            float(sequence.range_resolution),
            int(sequence.n_azimuths),
            int(sequence.n_bins),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields; :meth:`from_dict` reads them back."""
        o = self.options
        return {
            "max_range": o.max_range,
            "downsample": o.downsample,
            "pooling": o.pooling.value,
            "range_resolution": self.range_resolution,
            "n_azimuths": self.n_azimuths,
            "n_bins": self.n_bins,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ScanRecipe:
        """The recipe of a :meth:`to_dict` dict."""
        options = ScanConfig(data["max_range"], data["downsample"], data["pooling"])
        return cls(
            options,
            float(data["range_resolution"]),
            int(data["n_azimuths"]),
            int(data["n_bins"]),
        )

    def check(self, sequence: Sequence, map_name: str) -> None:
        """InputError naming both values where the scans of ``sequence`` (a loaded
        :class:`lookaround.data.Sequence`) differ from this recipe of the map ``map_name``."""
        live = ScanRecipe.of(sequence)
        differ = [
            (name, getattr(live.options, name), getattr(self.options, name))
            for name in ("max_range", "downsample", "pooling")
            if getattr(live.options, name) != getattr(self.options, name)
        ]
        if not math.isclose(live.range_resolution, self.range_resolution, rel_tol=1e-9):
            differ.append(("range resolution (m)", live.range_resolution, self.range_resolution))
        for name in ("n_azimuths", "n_bins"):
            if getattr(live, name) != getattr(self, name):
                differ.append((name, getattr(live, name), getattr(self, name)))
        if differ:
            found = "; ".join(f"{name} {a!r} (the map: {b!r})" for name, a, b in differ)
            raise InputError(
                f"the scans of {sequence.name} do not match those the map {map_name} was built "
                f"from: {found}"
            )


@dataclass(frozen=True)
class StoredMap:
    """A loaded map.

    Attributes:
        descriptors: ``(n_map, d)`` stored descriptors (memory-mapped, read-only).
        poses: ``(n_map, 3)`` float64.
        timestamps: ``(n_map,)`` int64 UNIX microseconds.
        metadata: the contents of ``map.json``.
        root: the map folder.
        representation: what the map was embedded with (a checkpoint path is absolute).
        representation_key: its key (a network's includes its weight hash).
        scans: how the teach run's scans were read.
        pca_mean, pca_components: ``(D,)`` and ``(d, D)``, or None without PCA.
        vocabulary: the fitted representation's vocabulary, or None.
        distance: the representation's declared distance (a
            :class:`~lookaround.match.Distance` name).
        travelled: ``(n_map,)`` metres the teach run's odometry travelled at each scan,
            or None when the map stores none.
    """

    descriptors: np.ndarray
    poses: np.ndarray
    timestamps: np.ndarray
    metadata: dict[str, Any]
    root: Path
    representation: RepresentationSpec
    representation_key: str
    scans: ScanRecipe
    pca_mean: np.ndarray | None = None
    pca_components: np.ndarray | None = None
    vocabulary: np.ndarray | None = None
    distance: str = "euclidean"
    travelled: np.ndarray | None = None

    def project(self, descriptors: np.ndarray) -> np.ndarray:
        """Live ``(N, D)`` (or ``(D,)``) descriptors in the stored space ``(N, d)``."""
        x = np.asarray(descriptors, dtype=np.float64)
        if self.pca_components is None:
            return x
        assert self.pca_mean is not None  # stored together with pca_components
        return (x - self.pca_mean) @ self.pca_components.T

    def candidate_index(self, kind: IndexKind | str) -> Any | None:
        """The stored faiss index of ``kind`` over :attr:`descriptors`, or None when the map
        has none built with today's :func:`~lookaround.online.candidates.index_parameters`.

        Raises InputError if its file is missing or fails its checksum.
        """
        kind = index_kind(kind)
        entry = self.metadata["candidate_indices"].get(kind.value)
        if entry is None or entry["parameters"] != index_parameters(kind, len(self.descriptors)):
            return None
        path = self.root / entry["file"]
        if not path.is_file():
            raise InputError(f"{path} is missing")
        if _sha256(path) != entry["sha256"]:
            raise InputError(
                f"{path} fails its checksum: the candidate index is corrupt or was altered; "
                f"rebuild it with lookaround map build --candidate-index {kind.value}"
            )
        import faiss

        return faiss.read_index(str(path))


def save_map(
    out: str | os.PathLike,
    descriptors: np.ndarray,
    poses: np.ndarray,
    timestamps: np.ndarray,
    *,
    representation: RepresentationSpec,
    representation_key: str,
    scans: ScanRecipe,
    sequence: str,
    dtype: str = "float32",
    pca_dim: int | None = None,
    candidate_indices: Iterable[IndexKind | str] = (),
    vocabulary: np.ndarray | None = None,
    distance: str = "euclidean",
    travelled: np.ndarray | None = None,
) -> Path:
    """Write a map folder (every file atomically, ``map.json`` last).

    Args:
        out: the folder.
        descriptors: ``(n_map, D)`` finite descriptors, in driving order.
        poses: ``(n_map, 3)`` x, y (metres), yaw (radians); timestamps: ``(n_map,)`` us.
        representation, representation_key: what embedded the scans, and its key.
        scans: how the scans were read (:meth:`ScanRecipe.of` the teach sequence).
        sequence: the teach run's name.
        dtype: ``"float32"`` or ``"float16"`` storage.
        pca_dim: store the descriptors PCA-reduced to this size (None: as they are).
        candidate_indices: the candidate index kinds to build and store with the map.
        vocabulary: the representation's fitted vocabulary, stored for the live scans.
        distance: the representation's declared distance; other than ``"euclidean"`` it
            takes neither ``pca_dim`` nor ``candidate_indices`` (both are Euclidean).
        travelled: ``(n_map,)`` metres the teach run's odometry travelled at each scan
            (finite, non-decreasing), stored for the spaced localiser; None: none stored.
    """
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
    check_storage(dtype, pca_dim, *x.shape)
    if travelled is not None:
        travelled = check_travelled(travelled, "travelled", len(x))
    kinds = sorted({index_kind(k) for k in candidate_indices}, key=lambda k: k.value)
    distance = str(Distance.parse(distance))
    if distance != "euclidean" and (kinds or pca_dim is not None):
        raise InputError(
            f"the representation's distance is {distance}: candidate indexes and PCA are "
            f"Euclidean; build this map without them"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "representation": {
            **{k: v for k, v in asdict(representation).items() if k != "options" or v},
            "key": representation_key,
        },
        "scans": scans.to_dict(),
        "input_dim": int(x.shape[1]),
        "sequence": sequence,
        "n_map": int(len(x)),
        "dtype": dtype,
        "distance": distance,
    }
    files = list(_FILES)
    if vocabulary is not None:
        vocab = np.asarray(vocabulary, dtype=np.float32)
        _save(out / _VOCABULARY_FILE, lambda f: np.save(f, vocab))
        files.append(_VOCABULARY_FILE)
    if travelled is not None:
        along = travelled
        _save(out / _TRAVELLED_FILE, lambda f: np.save(f, along))
        files.append(_TRAVELLED_FILE)
    if pca_dim is not None:
        mean = x.mean(axis=0)
        _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
        components = vt[:pca_dim]
        x = (x - mean) @ components.T
        _save(out / _PCA_FILE, lambda f: np.savez(f, mean=mean, components=components))
        files.append(_PCA_FILE)
    meta["dim"] = int(x.shape[1])
    stored = x.astype(dtype)
    _save(out / "descriptors.npy", lambda f: np.save(f, stored))
    _save(out / "poses.npy", lambda f: np.save(f, np.asarray(poses, dtype=np.float64)))
    _save(out / "timestamps.npy", lambda f: np.save(f, np.asarray(timestamps, dtype=np.int64)))
    meta["sha256"] = {name: _sha256(out / name) for name in files}
    indices = {}
    for kind in kinds:
        import faiss

        name = f"candidates.{kind.value}.faiss"
        with atomic_path(out / name) as tmp:
            faiss.write_index(make_index(stored, kind), str(tmp))
        indices[kind.value] = {
            "file": name,
            "parameters": index_parameters(kind, len(stored)),
            "sha256": _sha256(out / name),
        }
    meta["candidate_indices"] = indices
    save_json(meta, out / "map.json")
    return out


def check_storage(dtype: str, pca_dim: int | None, n_map: int, dim: int) -> None:
    """InputError naming ``dtype`` or ``pca_dim`` unless a map of ``n_map`` descriptors of
    size ``dim`` can be stored so (checked before anything is embedded)."""
    if dtype not in DTYPES:
        raise InputError(f"dtype must be one of {DTYPES}, got {dtype!r}")
    if pca_dim is not None:
        positive_int(pca_dim, "pca_dim")
        if pca_dim > min(n_map, dim):
            raise InputError(
                f"pca_dim must be in [1, {min(n_map, dim)}] (at most the {n_map} scans and "
                f"the descriptor size {dim}), got {pca_dim}"
            )


def load_map(path: str | os.PathLike, verify: bool = True) -> StoredMap:
    """Open a map folder; refuse it if it has another format version, or if a file is
    missing, truncated or fails its checksum (``verify``)."""
    root = Path(path)
    meta_path = root / "map.json"
    if not meta_path.is_file():
        raise InputError(f"{root} is not a map: {meta_path.name} not found")
    try:
        meta = json.loads(meta_path.read_text())
        version = meta["format_version"]
    except (ValueError, KeyError, TypeError, OverflowError) as error:
        raise InputError(f"{meta_path} is not a valid map description: {error}") from None
    if version != FORMAT_VERSION:
        raise InputError(
            f"{meta_path}: map format version {version}, this lookaround reads version "
            f"{FORMAT_VERSION}: rebuild it with lookaround map build"
        )
    try:
        checksums = dict(meta["sha256"])
        n, d, input_dim = int(meta["n_map"]), int(meta["dim"]), int(meta["input_dim"])
        r = dict(meta["representation"])
        options = tuple((str(k), v) for k, v in dict(r.get("options", {})).items())
        spec = RepresentationSpec(r["name"], r["checkpoint"], r["seed"], options)
        key = str(r["key"])
        scans = ScanRecipe.from_dict(meta["scans"])
        dict(meta["candidate_indices"])
    except (ValueError, KeyError, TypeError, OverflowError) as error:
        raise InputError(f"{meta_path} is not a valid map description: {error}") from None
    unsummed = [name for name in _FILES if name not in checksums]
    if unsummed:
        raise InputError(f"{meta_path}: no checksum for the required file(s) {unsummed}")
    foreign = sorted(set(checksums) - {*_FILES, *_OPTIONAL})
    if foreign:
        raise InputError(f"{meta_path}: checksums of files a map does not have: {foreign}")
    for name, digest in checksums.items():
        file = root / name
        if not file.is_file():
            raise InputError(f"{file} is missing")
        if verify and _sha256(file) != digest:
            raise InputError(f"{file} fails its checksum: the map is corrupt or was altered")
    descriptors = load_npy(root / "descriptors.npy")
    poses = load_npy(root / "poses.npy", mmap=False)
    timestamps = load_npy(root / "timestamps.npy", mmap=False)
    mean = components = vocabulary = travelled = None
    if _VOCABULARY_FILE in checksums:
        vocabulary = load_npy(root / _VOCABULARY_FILE, mmap=False)
    if _TRAVELLED_FILE in checksums:
        travelled = load_npy(root / _TRAVELLED_FILE, mmap=False)
    if _PCA_FILE in checksums:
        try:
            with np.load(root / _PCA_FILE, allow_pickle=False) as pca:
                mean, components = pca["mean"], pca["components"]
        except (*NPY_ERRORS, zipfile.BadZipFile) as error:
            raise InputError(f"{root / _PCA_FILE} is not a readable .npz file: {error}") from None
    arrays = {
        "descriptors": descriptors,
        "poses": poses,
        "timestamps": timestamps,
        "pca mean": mean,
        "pca components": components,
        "vocabulary": vocabulary,
        "odometry distances": travelled,
    }
    for name, arr in arrays.items():
        if arr is not None and not np.issubdtype(arr.dtype, np.number):
            raise InputError(f"{root}: the {name} are not numbers (dtype {arr.dtype})")
    if components is None and input_dim != d:
        raise InputError(f"{meta_path}: input_dim {input_dim} and dim {d} differ, without PCA")
    if components is not None and (
        components.shape != (d, input_dim) or mean is None or mean.shape != (input_dim,)
    ):
        raise InputError(
            f"{root}: {_PCA_FILE} does not project {input_dim} to the map's {d} dimensions: "
            f"mean {getattr(mean, 'shape', None)}, components {components.shape}"
        )
    if descriptors.shape != (n, d) or poses.shape != (n, 3) or timestamps.shape != (n,):
        raise InputError(
            f"{root}: files disagree with map.json ({n} x {d}): descriptors "
            f"{descriptors.shape}, poses {poses.shape}, timestamps {timestamps.shape}"
        )
    if travelled is not None:
        travelled = check_travelled(travelled, str(root / _TRAVELLED_FILE), n)
    return StoredMap(
        descriptors,
        poses,
        timestamps,
        meta,
        root,
        spec,
        key,
        scans,
        mean,
        components,
        vocabulary,
        str(meta.get("distance", "euclidean")),
        travelled,
    )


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
    sequence: Sequence,
    representation: RepresentationSpec,
    out: str | os.PathLike,
    *,
    cache_dir: str | os.PathLike | None = None,
    dtype: str = "float32",
    pca_dim: int | None = None,
    candidate_indices: Iterable[IndexKind | str] = (),
    workers: int = 1,
    force: bool = False,
    travelled: np.ndarray | None = None,
) -> StoredMap:
    """Embed a teach run and store it as a map, with its recipe.

    Args:
        sequence: the teach run, a loaded :class:`lookaround.data.Sequence` (its scan
            options and shape are recorded).
        representation: what embeds the scans (built with the sequence's range
            resolution; fitted on the sequence itself, seeded by its ``seed``, when it
            needs fitting); a checkpoint path is recorded absolute.
        out: the map folder.
        cache_dir: where :func:`lookaround.represent.embed.embed_sequence` caches the descriptors
            (default ``<out>/cache``).
        dtype, pca_dim, candidate_indices: as :func:`save_map`.
        workers: processes reading scans.
        force: write into a non-empty ``out`` that is not a map folder of ``map build``
            (:func:`lookaround.data.outputs.claim_output_folder`); never into the teach run.
        travelled: ``(n_map,)`` metres travelled by the teach run's odometry, stored for
            the spaced localiser; None: the sequence's own odometry when its format
            records one (:func:`lookaround.data.odometry.sequence_travelled`), else none.

    Returns:
        The written map, loaded.
    """
    from lookaround.represent.embed import embed_sequence
    from lookaround.represent.interface import declared_distance
    from lookaround.represent.registry import REPRESENTATIONS, build_representation

    if representation.checkpoint is not None:
        checkpoint = Path(representation.checkpoint).resolve()
        representation = replace(representation, checkpoint=str(checkpoint))
    built = build_representation(representation, range_resolution=sequence.range_resolution)
    if built.name != representation.name:
        raise InputError(
            f"representation {representation.name!r} asked for, but the checkpoint "
            f"{representation.checkpoint} is a {built.name!r} network"
        )
    check_storage(dtype, pca_dim, len(sequence), built.dim)
    if travelled is None and has_odometry(sequence):
        travelled = sequence_travelled(sequence)
    if travelled is not None:
        travelled = check_travelled(travelled, "travelled", len(sequence))
    claim_output_folder(
        out,
        "map build",
        [sequence.root, representation.checkpoint],
        force=force,
        writes="stored map",
    )
    if REPRESENTATIONS[representation.name].needs_fitting:
        built = built.fit(sequence, seed=representation.seed)
    cache = Path(out) / "cache" if cache_dir is None else Path(cache_dir)
    embedded = embed_sequence(sequence, built, cache, workers=workers)
    path = save_map(
        out,
        embedded.descriptors,
        sequence.poses,
        sequence.timestamps,
        representation=representation,
        representation_key=built.key,
        scans=ScanRecipe.of(sequence),
        sequence=sequence.name,
        dtype=dtype,
        pca_dim=pca_dim,
        candidate_indices=candidate_indices,
        vocabulary=getattr(built, "vocabulary", None),
        distance=declared_distance(built),
        travelled=travelled,
    )
    return load_map(path, verify=False)
