"""The MulRan layout: ``sensor_data/radar/polar/<ns>.png`` and ``global_pose.csv``.

Scans are stored range x azimuth without a row header; they are transposed to azimuth
first. Azimuths are uniform, clockwise from forward. File names are nanoseconds and are
truncated to microseconds. Poses are interpolated in time from ``global_pose.csv``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lookaround.data.errors import DataError
from lookaround.data.poses import attach_poses, read_mulran_poses
from lookaround.data.sequence import Sequence, Trajectory, make_reader, scan_files
from lookaround.data.specs import MULRAN


def load_mulran(root: str | os.PathLike, strict_poses: bool = True) -> Sequence:
    """Open a MulRan sequence folder (the one holding ``sensor_data/``)."""
    root = Path(root)
    paths, timestamps = scan_files(root / MULRAN.scan_dir, MULRAN.time_divisor)
    if not paths:
        raise DataError(
            f"missing timestamps: no <timestamp>.png scans in {root / MULRAN.scan_dir}"
        )
    if np.any(np.diff(timestamps) <= 0):
        raise DataError(f"{root / MULRAN.scan_dir}: two scan files share one microsecond")
    pose_file = root / MULRAN.pose_file
    if pose_file.is_file():
        times, values = read_mulran_poses(pose_file)
        poses = attach_poses(
            timestamps,
            times,
            values,
            path=pose_file,
            end_slack=MULRAN.pose_end_slack,
            strict=strict_poses,
            exact=False,
        )
        source = "global_pose"
    else:
        poses, source = np.full((len(timestamps), 3), np.nan), "none"
    return Sequence(
        Trajectory(root.name, timestamps, poses, source),
        format=MULRAN.name,
        sensor=MULRAN.sensor,
        root=root,
        scan_paths=paths,
        reader=make_reader(MULRAN, paths[0], MULRAN.range_resolution),
    )
