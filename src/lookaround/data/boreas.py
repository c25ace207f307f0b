"""The Boreas layout: ``radar/<us>.png`` (Oxford row header) and ``applanix/radar_poses.csv``.

The range resolution depends on the date (see :func:`lookaround.data.specs.boreas_resolution`).
Poses are matched to scans by time (interpolated; the file has one pose per scan).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lookaround.data.errors import DataError
from lookaround.data.poses import attach_poses, read_boreas_poses
from lookaround.data.sequence import Sequence, Trajectory, make_reader, scan_files
from lookaround.data.specs import BOREAS, boreas_resolution


def load_boreas(root: str | os.PathLike, strict_poses: bool = True) -> Sequence:
    """Open a Boreas sequence folder (the one holding ``radar/`` and ``applanix/``)."""
    root = Path(root)
    paths, timestamps = scan_files(root / BOREAS.scan_dir, BOREAS.time_divisor)
    if not paths:
        raise DataError(
            f"missing timestamps: no <timestamp>.png scans in {root / BOREAS.scan_dir}"
        )
    pose_file = root / BOREAS.pose_file
    if pose_file.is_file():
        times, values = read_boreas_poses(pose_file)
        poses = attach_poses(
            timestamps,
            times,
            values,
            path=pose_file,
            end_slack=BOREAS.pose_end_slack,
            strict=strict_poses,
            exact=False,
        )
        source = "applanix"
    else:
        poses, source = np.full((len(timestamps), 3), np.nan), "none"
    return Sequence(
        Trajectory(root.name, timestamps, poses, source),
        format=BOREAS.name,
        sensor=BOREAS.sensor,
        root=root,
        scan_paths=paths,
        reader=make_reader(BOREAS, paths[0], boreas_resolution(int(timestamps[0]))),
    )
