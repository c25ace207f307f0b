"""The Boreas layout: ``radar/<us>.png`` (Oxford row header) and ``applanix/radar_poses.csv``.

The range resolution depends on the date (see :func:`lookaround.data.specs.boreas_resolution`).
Poses are matched to scans by time (interpolated; the file has one pose per scan).
"""

from __future__ import annotations

import os

from lookaround.data.pngfolder import load_png_folder
from lookaround.data.poses import read_boreas_poses
from lookaround.data.sequence import Sequence
from lookaround.data.specs import BOREAS, boreas_resolution


def load_boreas(root: str | os.PathLike, strict_poses: bool = True) -> Sequence:
    """Open a Boreas sequence folder (the one holding ``radar/`` and ``applanix/``)."""
    return load_png_folder(
        root,
        BOREAS,
        read_boreas_poses,
        "applanix",
        strict_poses=strict_poses,
        range_resolution=boreas_resolution,
    )
