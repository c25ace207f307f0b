"""KITTI-style pose files: one 3x4 row-major pose per line, ``.txt`` or ``.txt.gz``.

They carry no time: timestamps are ``index * 250 ms`` (a Navtech sensor's 4 Hz) unless
given. The sequence's name is the file name without ``.txt[.gz]`` and a trailing ``_gt``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lookaround.core.geometry import check_poses
from lookaround.core.io import atomic_path
from lookaround.data.poses import read_kitti_poses
from lookaround.data.sequence import DatasetFormat, Sequence, Trajectory
from lookaround.data.specs import KITTI_PERIOD_US


def kitti_name(path: Path) -> str:
    """``2019-01-10-11-46-21-radar-oxford-10k`` from ``..._gt.txt.gz``."""
    name = path.name
    for suffix in (".gz", ".txt"):
        name = name.removesuffix(suffix)
    return name.removesuffix("_gt")


def load_kitti(path: str | os.PathLike, timestamps: np.ndarray | None = None) -> Sequence:
    """Open a KITTI pose file as a pose-only sequence (``pose_source == "kitti"``)."""
    path = Path(path)
    poses = read_kitti_poses(path)
    if timestamps is None:
        timestamps = np.arange(len(poses), dtype=np.int64) * KITTI_PERIOD_US
    return Sequence(
        Trajectory(kitti_name(path), timestamps, poses, "kitti"),
        format="kitti",
        sensor="unknown",
        root=path,
        scan_paths=None,
        reader=None,
    )


def write_kitti_poses(path: str | os.PathLike, poses: np.ndarray) -> Path:
    """Write ``(N, 3)`` SE(2) poses as KITTI 3x4 row-major matrices (``.gz`` compresses)."""
    p = check_poses(poses, "poses").reshape(-1, 3)
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    zero, one = np.zeros(len(p)), np.ones(len(p))
    rows = np.column_stack([c, -s, zero, p[:, 0], s, c, zero, p[:, 1], zero, zero, one, zero])
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savetxt(tmp, rows, fmt="%.17g")
    return path


FORMAT = DatasetFormat(
    name="kitti",
    display="KITTI poses",
    detect=lambda path: Path(path).name.endswith((".txt", ".txt.gz")),
    open=lambda path, strict_poses=True: load_kitti(path),
    folder=False,
    hint="a .txt or .txt.gz file of 3x4 poses",
)
"""KITTI pose files (:mod:`lookaround.data.formats`); ``strict_poses`` does not apply."""
