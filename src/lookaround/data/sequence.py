"""The Trajectory and Sequence types: timestamps, poses and lazily loaded scans."""

from __future__ import annotations

import copy
import logging
import os
from collections.abc import Callable, Iterator
from collections.abc import Sequence as SequenceABC
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from lookaround.core.errors import DataError, ScanIndexError
from lookaround.core.geometry import check_poses, compose, path_length
from lookaround.core.io import files_fingerprint
from lookaround.data.png import read_gray_png
from lookaround.data.scan import (
    Pooling,
    RadarScan,
    ScanConfig,
    ScanReader,
    check_min_valid,
    check_sweep,
    decode_header,
    infer_azimuth_count,
    to_power,
)
from lookaround.data.specs import FormatSpec

logger = logging.getLogger(__name__)


def check_timestamps(timestamps: np.ndarray, where: str) -> np.ndarray:
    """Return ``(N,)`` int64 microseconds, strictly increasing, or raise naming ``where``."""
    ts = np.asarray(timestamps)
    if ts.ndim != 1 or (len(ts) and not np.issubdtype(ts.dtype, np.integer)):
        raise DataError(f"{where}: timestamps must be (N,) integers, got {ts.dtype} {ts.shape}")
    ts = ts.astype(np.int64)
    back = np.flatnonzero(np.diff(ts) <= 0)
    if len(back):
        k = int(back[0])
        raise DataError(
            f"{where}: timestamps are not increasing: entry {k + 1} ({ts[k + 1]}) does not "
            f"follow entry {k} ({ts[k]})"
        )
    return ts


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Timestamped SE(2) poses of one traversal.

    Attributes:
        name: the traversal's name (usually its folder name).
        timestamps: ``(N,)`` int64 UNIX microseconds, strictly increasing.
        poses: ``(N, 3)`` float64 ``(x, y, yaw)`` in one world frame, metres and radians,
            x forward, y left, yaw counter-clockwise; NaN where unknown.
        pose_source: where the poses come from (e.g. ``"odometry"``, ``"ins"``).
    """

    name: str
    timestamps: np.ndarray
    poses: np.ndarray
    pose_source: str = "unknown"

    def __post_init__(self) -> None:
        ts = check_timestamps(self.timestamps, self.name)
        poses = check_poses(self.poses, f"{self.name} poses")
        if poses.shape != (len(ts), 3):
            raise DataError(f"{self.name}: {len(ts)} timestamps but poses of shape {poses.shape}")
        if np.isinf(poses).any():
            k = int(np.flatnonzero(np.isinf(poses).any(axis=1))[0])
            raise DataError(
                f"{self.name}: pose {k} is {poses[k].tolist()}: infinite (NaN marks "
                "an unknown pose)"
            )
        object.__setattr__(self, "timestamps", ts)
        object.__setattr__(self, "poses", np.ascontiguousarray(poses))

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def xy(self) -> np.ndarray:
        """``(N, 2)`` positions, metres."""
        return self.poses[:, :2]

    @property
    def duration_s(self) -> float:
        """Seconds from the first to the last timestamp."""
        return float(self.timestamps[-1] - self.timestamps[0]) * 1e-6 if len(self) else 0.0

    def distance_driven(self) -> float:
        """Path length in metres over the known positions."""
        return path_length(self.xy)

    def subset(self, index: slice | np.ndarray) -> Trajectory:
        """The poses at ``index`` (a slice or increasing indices)."""
        return replace(self, timestamps=self.timestamps[index], poses=self.poses[index])

    def transformed(self, T_new_world: np.ndarray) -> Trajectory:
        """The same trajectory expressed in another frame: ``T_new_world * pose``."""
        return replace(self, poses=compose(T_new_world, self.poses))


@dataclass(frozen=True)
class Frame:
    """A light handle on one scan: where it is and when and where it was taken."""

    index: int
    timestamp: int
    pose: np.ndarray
    path: Path
    reader: ScanReader

    def load(self) -> RadarScan:
        """Decode the scan file."""
        return self.reader.read(self.path)


class Sequence:
    """A traversal's trajectory with its polar scans, loaded lazily one at a time.

    Build one with :func:`lookaround.data.open_sequence`. ``scan(i)`` decodes one file;
    ``iter_scans(workers=k)`` decodes many in ``k`` processes.
    """

    def __init__(
        self,
        trajectory: Trajectory,
        *,
        format: str,
        sensor: str,
        root: Path,
        scan_paths: SequenceABC[Path] | None,
        reader: ScanReader | None,
        valid: np.ndarray | None = None,
    ) -> None:
        if scan_paths is not None and len(scan_paths) != len(trajectory):
            raise DataError(
                f"{root}: {len(scan_paths)} scan files for {len(trajectory)} timestamps"
            )
        self.trajectory = trajectory
        self.format = format
        self.sensor = sensor
        self.root = Path(root)
        self._paths = None if scan_paths is None else tuple(scan_paths)
        self._reader = reader
        self.valid = np.ones(len(trajectory), bool) if valid is None else np.asarray(valid)
        self._fingerprint: str | None = None

    def __repr__(self) -> str:
        return (
            f"Sequence({self.name!r}, format={self.format!r}, scans={len(self)}, "
            f"poses={self.pose_source!r})"
        )

    def __len__(self) -> int:
        return len(self.trajectory)

    @property
    def name(self) -> str:
        return self.trajectory.name

    @property
    def timestamps(self) -> np.ndarray:
        """``(N,)`` int64 UNIX microseconds of the scans."""
        return self.trajectory.timestamps

    @property
    def poses(self) -> np.ndarray:
        """``(N, 3)`` float64 ``(x, y, yaw)`` per scan (NaN where unknown)."""
        return self.trajectory.poses

    @property
    def pose_source(self) -> str:
        return self.trajectory.pose_source

    @property
    def has_scans(self) -> bool:
        return self._paths is not None

    @property
    def options(self) -> ScanConfig:
        return self._require_reader().options

    @property
    def range_resolution(self) -> float:
        """Metres per range bin of the scans as returned (after downsampling)."""
        reader = self._require_reader()
        return reader.range_resolution * reader.options.downsample

    @property
    def n_azimuths(self) -> int:
        return self._require_reader().n_azimuths

    @property
    def n_bins(self) -> int:
        """Range bins per row of the scans as returned (after crop and pooling)."""
        reader = self._require_reader()
        return reader.options.output_bins(reader.n_bins, reader.range_resolution)

    @property
    def fingerprint(self) -> str:
        """A content key of the scan files (:func:`lookaround.core.io.files_fingerprint`: names,
        sizes, mtimes and sampled bytes), computed once; caches of what the scans give key
        on it."""
        if self._fingerprint is None:
            _, paths = self._require_files()
            self._fingerprint = files_fingerprint(paths, self.root)
        return self._fingerprint

    def with_options(
        self,
        max_range: float | None = None,
        downsample: int = 1,
        pooling: Pooling | str = Pooling.MEAN,
    ) -> Sequence:
        """The same sequence (a shallow copy: trajectory and files shared), its scans
        cropped to ``max_range`` metres and pooled."""
        options = ScanConfig(max_range=max_range, downsample=downsample, pooling=Pooling(pooling))
        out = copy.copy(self)
        out._reader = self._require_reader().with_options(options)
        return out

    def with_min_valid(self, min_valid: float) -> Sequence:
        """The same sequence (a shallow copy), refusing only scans with fewer than
        ``min_valid`` (a fraction in ``[0, 1]``) of its azimuths valid."""
        out = copy.copy(self)
        out._reader = replace(self._require_reader(), min_valid=check_min_valid(min_valid))
        return out

    def _require_reader(self) -> ScanReader:
        return self._require_files()[0]

    def _require_files(self) -> tuple[ScanReader, tuple[Path, ...]]:
        """The scan reader and the scan files; DataError for a sequence of poses only."""
        if self._reader is None or self._paths is None:
            raise DataError(f"{self.root}: this sequence has poses only, no scan files")
        return self._reader, self._paths

    def _index(self, i: int) -> int:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise DataError(f"{self.root}: a scan index must be an integer, got {i!r}")
        n = len(self)
        if not -n <= i < n:
            raise ScanIndexError(
                f"{self.root}: scan index {i} out of range for {n} scans (0..{n - 1}, or "
                "negative from the end)"
            )
        return int(i) % n

    def path(self, i: int) -> Path:
        """The file of scan ``i``."""
        _, paths = self._require_files()
        return paths[self._index(i)]

    def frame(self, i: int) -> Frame:
        """A light handle on scan ``i``."""
        i = self._index(i)
        reader, _ = self._require_files()
        return Frame(i, int(self.timestamps[i]), self.poses[i], self.path(i), reader)

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(i) for i in range(len(self)))

    def read(self, i: int) -> RadarScan:
        """Decode scan ``i`` with its azimuths, row timestamps and valid flags."""
        return self._require_reader().read(self.path(i))

    def scan(self, i: int) -> np.ndarray:
        """``(n_azimuths, n_bins)`` float32 power in ``[0, 1]`` of scan ``i``."""
        return self.read(i).power

    def azimuths(self, i: int) -> np.ndarray:
        """``(n_azimuths,)`` radians of scan ``i``'s rows, clockwise from x forward."""
        return self.read(i).azimuths

    def iter_scans(
        self, indices: SequenceABC[int] | None = None, workers: int = 1, chunksize: int = 16
    ) -> Iterator[np.ndarray]:
        """Yield the power of each scan in ``indices`` (all by default), in order.

        With ``workers > 1`` the files are decoded by ``workers - 1`` processes and by this
        one, which takes every ``workers``-th chunk itself instead of waiting; the pool
        lives only while the iterator runs.
        """
        reader = self._require_reader()
        order = range(len(self)) if indices is None else indices
        paths = [self.path(i) for i in order]
        if workers <= 1:
            yield from (reader.read(p).power for p in paths)
            return
        size = max(1, chunksize)
        chunks = [paths[k : k + size] for k in range(0, len(paths), size)]
        with ProcessPoolExecutor(max_workers=workers - 1) as pool:
            pending: dict[int, Future] = {}
            ahead = 2 * workers  # chunks submitted ahead of the one being yielded
            for k, chunk in enumerate(chunks):
                for j in range(k, min(k + ahead, len(chunks))):
                    if j % workers and j not in pending:
                        pending[j] = pool.submit(_read_compact_chunk, reader, chunks[j])
                if k % workers == 0:
                    yield from (reader.read(p).power for p in chunk)
                else:
                    yield from (to_power(v, s) for v, s in pending.pop(k).result())


def _read_compact_chunk(reader: ScanReader, paths: list[Path]) -> list[tuple[np.ndarray, float]]:
    return [reader.read_compact(p) for p in paths]


def make_reader(spec: FormatSpec, first_scan: Path, range_resolution: float) -> ScanReader:
    """A reader whose azimuth and bin counts are inferred from a sequence's first scan."""
    image = read_gray_png(first_scan)
    header = spec.header
    if header is None:
        power = image.T if spec.range_major else image
        n_azimuths, n_bins = power.shape
    else:
        if image.shape[1] <= header.size:
            raise DataError(
                f"{first_scan}: wrong width {image.shape[1]} columns: not even the "
                f"{header.size}-byte row header and one range bin"
            )
        _, timestamps, counts, _ = decode_header(image, header)
        n_azimuths = infer_azimuth_count(counts, header.encoder_size, str(first_scan))
        check_sweep(counts, timestamps, n_azimuths, header.encoder_size, str(first_scan))
        n_bins = image.shape[1] - header.size
    return ScanReader(header, spec.range_major, n_azimuths, n_bins, range_resolution)


@dataclass(frozen=True)
class DatasetFormat:
    """A dataset format as :func:`lookaround.data.open_sequence` knows it: how to recognise a
    sequence of it from the files present, and how to open one. Each format's module
    declares one (``FORMAT``); :mod:`lookaround.data.formats` lists them.

    Attributes:
        name: the ``format=`` name (``"oxford"``).
        display: the name in messages (``"Oxford"``).
        detect: ``detect(path) -> bool``: is ``path`` a sequence of this format? Decodes no
            scan; must not raise for a path of another format.
        open: ``open(path, strict_poses=..., **options) -> Sequence``.
        folder: sequences are folders (nothing may be written inside one), not files.
        options: the keyword options of ``open`` besides ``strict_poses`` (Oxford's
            ``poses``).
        hint: what a sequence of this format holds, for the error on an unrecognised path.
        odometry: ``odometry(sequence) -> (N, 3)`` the vehicle's own odometry poses of the
            scans (metres, radians; NaN where it does not reach), for keyframes spaced by
            odometry (:mod:`lookaround.data.odometry`); None: the format records none.
    """

    name: str
    display: str
    detect: Callable[[Path], bool]
    open: Callable[..., Sequence]
    folder: bool = True
    options: tuple[str, ...] = ()
    hint: str = ""
    odometry: Callable[[Sequence], np.ndarray] | None = None

    def opens(
        self, path: str | os.PathLike, strict_poses: bool = True, **options: Any
    ) -> Sequence:
        """Open ``path`` as this format (``options``: :attr:`options` only)."""
        return self.open(Path(path), strict_poses=strict_poses, **options)
