"""Sequences stored as a folder of ``<timestamp>.png`` polar scans plus one pose file.

MulRan and Boreas both lay a sequence out this way; their loaders differ only in the
:class:`~lookaround.data.specs.FormatSpec`, the pose reader, the name of the pose source
and how the range resolution is known. Poses are interpolated in time to the scans.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lookaround.core.errors import DataError
from lookaround.data.poses import attach_poses
from lookaround.data.sequence import Sequence, Trajectory, make_reader
from lookaround.data.specs import FormatSpec

PoseReader = Callable[[Path], tuple[np.ndarray, np.ndarray]]


def load_png_folder(
    root: str | os.PathLike,
    spec: FormatSpec,
    read_poses: PoseReader,
    pose_source: str,
    strict_poses: bool = True,
    range_resolution: Callable[[int], float] | None = None,
) -> Sequence:
    """Open a sequence folder: scans in ``root / spec.scan_dir``, poses in
    ``root / spec.pose_file`` (without that file every pose is NaN, source ``"none"``).

    Args:
        root: the sequence folder; its name is the sequence's name.
        spec: the format's layout and sensor.
        read_poses: reads the pose file into ``(M,)`` int64 UNIX microseconds and
            ``(M, 3)`` poses ``(x, y, yaw)`` in metres and radians.
        pose_source: the trajectory's pose source when the pose file is there.
        strict_poses: raise, rather than keep NaN poses, when the poses leave more than
            ``spec.pose_end_slack`` scans uncovered at an end.
        range_resolution: metres per range bin given the first scan's timestamp in
            microseconds; ``spec.range_resolution`` by default.
    """
    root = Path(root)
    folder = root / spec.scan_dir
    paths, timestamps = scan_files(folder, spec.time_divisor)
    if not paths:
        raise DataError(f"missing timestamps: no <timestamp>.png scans in {folder}")
    if np.any(np.diff(timestamps) <= 0):
        raise DataError(f"{folder}: two scan files share one microsecond")
    pose_file = root / spec.pose_file
    if pose_file.is_file():
        times, values = read_poses(pose_file)
        poses = attach_poses(
            timestamps,
            times,
            values,
            path=pose_file,
            end_slack=spec.pose_end_slack,
            strict=strict_poses,
            exact=False,
        )
        source = pose_source
    else:
        poses, source = np.full((len(timestamps), 3), np.nan), "none"
    resolution = (
        spec.range_resolution if range_resolution is None else range_resolution(int(timestamps[0]))
    )
    return Sequence(
        Trajectory(root.name, timestamps, poses, source),
        format=spec.name,
        sensor=spec.sensor,
        root=root,
        scan_paths=paths,
        reader=make_reader(spec, paths[0], resolution),
    )


def scan_files(folder: Path, time_divisor: int) -> tuple[list[Path], np.ndarray]:
    """The ``<timestamp>.png`` files of a folder sorted by time, and their ``(N,)`` int64
    timestamps in microseconds (file-name units divided by ``time_divisor``, truncated)."""
    try:
        names = [n for n in os.listdir(folder) if n.endswith(".png")]
    except FileNotFoundError:
        raise DataError(f"scan folder not found: {folder}") from None
    except OSError as error:  # a file, a link loop, no permission
        raise DataError(f"cannot read the scan folder {folder}: {error.strerror}") from None
    stamps = []
    for n in names:
        stem = n[: -len(".png")]
        if not stem.isdigit():
            raise DataError(f"{folder / n}: scan file names must be integer timestamps")
        stamps.append(int(stem))
    order = np.argsort(np.asarray(stamps, dtype=np.int64), kind="stable")
    raw = np.asarray(stamps, dtype=np.int64)[order]
    return [folder / names[k] for k in order], raw // time_divisor
