"""The Oxford Radar RobotCar layout: reading a sequence folder, and writing one.

A sequence folder holds ``radar/<us>.png`` (one row per azimuth, the Navtech row header
then the power bins), ``radar.timestamps`` (``<us> <valid 0/1>`` per scan) and optionally
``gt/radar_odometry.csv``, ``gps/ins.csv``, ``gps/gps.csv``. The writer produces the same
layout (the simulator writes its traversals with it), so anything reading Oxford data
reads simulated data too.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from enum import Enum
from pathlib import Path

import numpy as np

from lookaround.core.errors import DataError
from lookaround.core.geometry import check_poses, relative_motions
from lookaround.core.io import atomic_path, save_json
from lookaround.data.png import write_gray_png
from lookaround.data.poses import (
    attach_poses,
    read_oxford_gps,
    read_oxford_ins,
    read_oxford_odometry,
)
from lookaround.data.sequence import (
    DatasetFormat,
    Sequence,
    Trajectory,
    check_timestamps,
    make_reader,
)
from lookaround.data.specs import (
    KITTI_PERIOD_US,
    NAVTECH_ROW_HEADER,
    OXFORD,
    OXFORD_CONFIG_FILE,
    OXFORD_GPS_FILE,
    OXFORD_INS_FILE,
    OXFORD_ODOMETRY_HEADER,
    OXFORD_TIMESTAMPS_FILE,
)


class PoseSource(str, Enum):
    """Where an Oxford sequence's poses come from."""

    AUTO = "auto"  # odometry if present, else INS, else GPS, else none
    ODOMETRY = "odometry"  # gt/radar_odometry.csv chained; frame of its first scan
    INS = "ins"  # gps/ins.csv interpolated; UTM
    GPS = "gps"  # gps/gps.csv interpolated; UTM, yaw NaN
    NONE = "none"  # all NaN


_POSE_FILES = {
    PoseSource.ODOMETRY: OXFORD.pose_file,
    PoseSource.INS: OXFORD_INS_FILE,
    PoseSource.GPS: OXFORD_GPS_FILE,
}


def read_radar_timestamps(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``(timestamps (N,) int64 us, valid (N,) bool)`` from an Oxford ``radar.timestamps``."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"missing timestamps: {path} not found (it lists the scans)")
    try:
        lines = [line for line in path.read_text().splitlines() if line.strip()]
    except UnicodeDecodeError as error:
        raise DataError(f"{path} is not a text file: {error}") from None
    if not lines:
        raise DataError(f"missing timestamps: {path} is empty")
    try:
        table = np.loadtxt(lines, dtype=np.int64, ndmin=2)
    except (ValueError, OverflowError) as error:
        raise DataError(f"{path}: malformed line: {error}") from None
    if table.shape[1] != 2:
        raise DataError(
            f"{path}: expected '<timestamp> <valid>' per line, got {table.shape[1]} values"
        )
    return check_timestamps(table[:, 0], str(path)), table[:, 1] != 0


def load_oxford(
    root: str | os.PathLike,
    poses: PoseSource | str = PoseSource.AUTO,
    strict_poses: bool = True,
) -> Sequence:
    """Open an Oxford Radar RobotCar sequence folder (scans load lazily).

    A folder with ``radar.timestamps`` but no ``radar/`` opens as poses only. The range
    resolution is the CTS350-X's 0.0432 m per bin unless the folder has a
    ``radar_config.json`` (written by lookaround for other resolutions, e.g. simulated
    data) giving ``{"range_resolution": metres}``.
    """
    root = Path(root)
    timestamps, valid = read_radar_timestamps(root / OXFORD_TIMESTAMPS_FILE)
    radar_dir = root / OXFORD.scan_dir
    paths, reader = None, None
    if os.path.lexists(radar_dir) and not radar_dir.is_dir():  # a file, a link loop
        raise DataError(f"{radar_dir} is not a readable folder of scans: {_why(radar_dir)}")
    if radar_dir.is_dir():
        paths = [radar_dir / f"{t}.png" for t in timestamps]
        present = set(os.listdir(radar_dir))
        missing = [p.name for p in paths if p.name not in present]
        if missing:
            raise DataError(
                f"{radar_dir}: {len(missing)} of the {len(paths)} scans listed in "
                f"{OXFORD_TIMESTAMPS_FILE} have no file (first: {missing[0]})"
            )
        reader = make_reader(OXFORD, paths[0], _range_resolution(root))
    xyyaw, source = _oxford_poses(root, timestamps, PoseSource(poses), strict_poses)
    return Sequence(
        Trajectory(root.name, timestamps, xyyaw, source.value),
        format=OXFORD.name,
        sensor=OXFORD.sensor,
        root=root,
        scan_paths=paths,
        reader=reader,
        valid=valid,
    )


def _why(path: Path) -> str:
    """Why ``path``, which exists, is not a folder."""
    try:
        os.stat(path)
    except OSError as error:
        return error.strerror or str(error)
    return "not a folder"


def _range_resolution(root: Path) -> float:
    config = root / OXFORD_CONFIG_FILE
    if not config.is_file():
        return OXFORD.range_resolution
    try:
        value = json.loads(config.read_text())["range_resolution"]
    except (ValueError, KeyError, TypeError) as error:
        raise DataError(f'{config}: expected {{"range_resolution": metres}}: {error}') from None
    if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
        raise DataError(f"{config}: range_resolution must be a number > 0, got {value!r}")
    return float(value)


def _oxford_poses(
    root: Path, timestamps: np.ndarray, source: PoseSource, strict: bool
) -> tuple[np.ndarray, PoseSource]:
    if source is PoseSource.AUTO:
        found = [s for s, f in _POSE_FILES.items() if (root / f).is_file()]
        source = found[0] if found else PoseSource.NONE
    if source is PoseSource.NONE:
        return np.full((len(timestamps), 3), np.nan), source
    path = root / _POSE_FILES[source]
    if not path.is_file():
        raise DataError(f"pose file not found: {path} (poses={source.value!r})")
    reader = {
        PoseSource.ODOMETRY: read_oxford_odometry,
        PoseSource.INS: read_oxford_ins,
        PoseSource.GPS: read_oxford_gps,
    }[source]
    times, values = reader(path)
    xyyaw = attach_poses(
        timestamps,
        times,
        values,
        path=path,
        end_slack=OXFORD.pose_end_slack,
        strict=strict,
        exact=source is PoseSource.ODOMETRY,
    )
    return xyyaw, source


def oxford_odometry(sequence: Sequence) -> np.ndarray:
    """``(N, 3)`` poses of the sequence's scans chained from its ``gt/radar_odometry.csv``
    (the vehicle's radar odometry), whatever pose source it was opened with."""
    if sequence.pose_source == PoseSource.ODOMETRY.value:
        return sequence.poses
    return _oxford_poses(sequence.root, sequence.timestamps, PoseSource.ODOMETRY, True)[0]


def _to_uint8(scan: np.ndarray, index: int) -> np.ndarray:
    arr = np.asarray(scan)
    if arr.ndim != 2:
        raise DataError(f"scan {index}: expected (n_azimuths, n_bins), got shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr
    if not np.isfinite(arr).all():
        raise DataError(f"scan {index} has NaN or inf power")
    return np.clip(np.rint(arr * 255.0), 0, 255).astype(np.uint8)


def encode_scan(
    power: np.ndarray, timestamp: int, period_us: int, azimuths: np.ndarray | None = None
) -> np.ndarray:
    """One Oxford PNG image ``(n_azimuths, 11 + n_bins)`` uint8 from ``(n_azimuths, n_bins)``
    uint8 power: row ``k`` gets timestamp ``timestamp + k * period_us / n_azimuths``, the
    encoder count of ``azimuths[k]`` (radians, uniform from 0 by default), valid 255."""
    header = NAVTECH_ROW_HEADER
    n = len(power)
    if azimuths is None:
        counts = np.rint(np.arange(n) * header.encoder_size / n)
    else:
        counts = np.rint(np.mod(azimuths, 2 * np.pi) / (2 * np.pi) * header.encoder_size)
    counts = counts.astype(np.int64) % header.encoder_size
    rows = timestamp + np.rint(np.arange(n) * period_us / n).astype(np.int64)
    image = np.empty((n, header.size + power.shape[1]), dtype=np.uint8)
    image[:, header.timestamp] = rows.astype("<i8").view(np.uint8).reshape(n, 8)
    image[:, header.encoder] = counts.astype("<u2").view(np.uint8).reshape(n, 2)
    image[:, header.valid] = header.valid_value
    image[:, header.size :] = power
    return image


def write_oxford(
    root: str | os.PathLike,
    timestamps: np.ndarray,
    scans: Iterable[np.ndarray],
    poses: np.ndarray | None = None,
    azimuths: np.ndarray | None = None,
    range_resolution: float | None = None,
) -> Path:
    """Write a sequence in the Oxford layout; return its folder.

    Args:
        root: the sequence folder to create (its name is the sequence's name).
        timestamps: ``(N,)`` int64 UNIX microseconds, increasing.
        scans: N polar scans ``(n_azimuths, n_bins)``, uint8 or float power in ``[0, 1]``
            (rounded to uint8), consumed one at a time.
        poses: optional ``(N, 3)`` poses (x forward, y left, yaw counter-clockwise);
            written as ``gt/radar_odometry.csv`` in Oxford's y-right convention.
        azimuths: optional ``(n_azimuths,)`` radians of the rows (uniform by default).
        range_resolution: metres per bin, recorded in ``radar_config.json`` when it is not
            the CTS350-X's 0.0432 m.

    Each file is written atomically and ``radar.timestamps`` last, so an interrupted run
    leaves no sequence that claims to be complete.
    """
    root = Path(root)
    ts = check_timestamps(timestamps, "timestamps")
    period = int(np.median(np.diff(ts))) if len(ts) > 1 else KITTI_PERIOD_US
    count = 0
    for i, scan in enumerate(scans):
        if i >= len(ts):
            raise DataError(f"more scans than the {len(ts)} timestamps")
        image = encode_scan(_to_uint8(scan, i), int(ts[i]), period, azimuths)
        write_gray_png(image, root / OXFORD.scan_dir / f"{ts[i]}.png")
        count += 1
    if count != len(ts):
        raise DataError(f"{count} scans for {len(ts)} timestamps")
    if poses is not None:
        p = check_poses(poses, "poses")
        if p.shape != (len(ts), 3) or not np.isfinite(p).all():
            raise DataError(f"poses must be finite (N, 3) with N = {len(ts)}, got {p.shape}")
        _write_odometry(root / OXFORD.pose_file, ts, relative_motions(p))
    if range_resolution is not None and range_resolution != OXFORD.range_resolution:
        if not (np.isfinite(range_resolution) and range_resolution > 0):
            raise DataError(f"range_resolution must be > 0 metres, got {range_resolution}")
        save_json({"range_resolution": float(range_resolution)}, root / OXFORD_CONFIG_FILE)
    with atomic_path(root / OXFORD_TIMESTAMPS_FILE) as tmp, open(tmp, "w") as f:
        f.writelines(f"{t} 1\n" for t in ts)
    return root


def _write_odometry(path: Path, timestamps: np.ndarray, T_prev_next: np.ndarray) -> None:
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(OXFORD_ODOMETRY_HEADER + "\n")
        for k, (x, y, yaw) in enumerate(T_prev_next.tolist()):
            src, dst = timestamps[k + 1], timestamps[k]
            # lookaround (y left, yaw ccw) -> Oxford (y right, yaw cw); source = later scan
            f.write(f"{src},{dst},{x!r},{-y!r},0.0,0.0,0.0,{-yaw!r},{src},{dst}\n")


def is_oxford_folder(path: str | os.PathLike) -> bool:
    """A folder with ``radar.timestamps``, ``radar/`` or ``gt/radar_odometry.csv`` (a folder
    missing one of the files a sequence needs still reads as Oxford, so that opening it
    says which file is missing)."""
    return any(
        (Path(path) / p).exists()
        for p in (OXFORD_TIMESTAMPS_FILE, OXFORD.scan_dir, OXFORD.pose_file)
    )


FORMAT = DatasetFormat(
    name=OXFORD.name,
    display="Oxford",
    detect=is_oxford_folder,
    open=load_oxford,
    options=("poses",),
    hint=f"a folder with {OXFORD_TIMESTAMPS_FILE}, {OXFORD.scan_dir}/ or {OXFORD.pose_file}",
    odometry=oxford_odometry,
)
"""The Oxford Radar RobotCar format (:mod:`lookaround.data.formats`)."""
