"""The MulRan layout: ``sensor_data/radar/polar/<ns>.png`` and ``global_pose.csv``.

Scans are stored range x azimuth without a row header; they are transposed to azimuth
first. Azimuths are uniform, clockwise from forward. File names are nanoseconds and are
truncated to microseconds. Poses are interpolated in time from ``global_pose.csv``.
"""

from __future__ import annotations

import os
from pathlib import Path

from lookaround.data.pngfolder import load_png_folder
from lookaround.data.poses import read_mulran_poses
from lookaround.data.sequence import DatasetFormat, Sequence
from lookaround.data.specs import MULRAN


def load_mulran(root: str | os.PathLike, strict_poses: bool = True) -> Sequence:
    """Open a MulRan sequence folder (the one holding ``sensor_data/``)."""
    return load_png_folder(
        root, MULRAN, read_mulran_poses, "global_pose", strict_poses=strict_poses
    )


FORMAT = DatasetFormat(
    name=MULRAN.name,
    display="MulRan",
    detect=lambda path: (Path(path) / MULRAN.scan_dir).is_dir(),
    open=load_mulran,
    hint=f"a folder with {MULRAN.scan_dir}/",
)
"""The MulRan format (:mod:`lookaround.data.formats`)."""
