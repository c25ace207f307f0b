"""The Boreas layout: ``radar/<us>.png`` (Oxford row header) and ``applanix/radar_poses.csv``.

The range resolution depends on the date (see :func:`lookaround.data.specs.boreas_resolution`).
Poses are matched to scans by time (interpolated; the file has one pose per scan).
"""

from __future__ import annotations

import os
from pathlib import Path

from lookaround.data.pngfolder import load_png_folder
from lookaround.data.poses import read_boreas_poses
from lookaround.data.sequence import DatasetFormat, Sequence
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


def is_boreas_folder(path: str | os.PathLike) -> bool:
    """A folder with ``applanix/`` and ``radar/``."""
    return (Path(path) / "applanix").is_dir() and (Path(path) / BOREAS.scan_dir).is_dir()


FORMAT = DatasetFormat(
    name=BOREAS.name,
    display="Boreas",
    detect=is_boreas_folder,
    open=load_boreas,
    hint=f"a folder with applanix/ and {BOREAS.scan_dir}/",
)
"""The Boreas format (:mod:`lookaround.data.formats`)."""
