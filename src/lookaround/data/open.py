"""``open_sequence``: one entry point that recognises each supported layout."""

from __future__ import annotations

import logging
import os
from enum import Enum
from pathlib import Path

from lookaround.core.errors import DataError
from lookaround.data.boreas import load_boreas
from lookaround.data.kitti import load_kitti
from lookaround.data.mulran import load_mulran
from lookaround.data.oxford import PoseSource, load_oxford
from lookaround.data.scan import DEFAULT_MIN_VALID, Pooling, check_min_valid
from lookaround.data.sequence import Sequence
from lookaround.data.specs import BOREAS, MULRAN, OXFORD, OXFORD_TIMESTAMPS_FILE

logger = logging.getLogger(__name__)


class Format(str, Enum):
    """Supported layouts."""

    OXFORD = "oxford"
    MULRAN = "mulran"
    BOREAS = "boreas"
    KITTI = "kitti"


def detect_format(path: str | os.PathLike) -> Format:
    """Recognise a layout from the files present (no scan is decoded).

    - a ``.txt`` / ``.txt.gz`` file: KITTI poses;
    - a folder with ``sensor_data/radar/polar/``: MulRan;
    - a folder with ``applanix/`` and ``radar/``: Boreas;
    - a folder with ``radar.timestamps``, ``radar/`` or ``gt/radar_odometry.csv``: Oxford.
    """
    path = Path(path)
    if path.is_file():
        if path.name.endswith((".txt", ".txt.gz")):
            return Format.KITTI
        raise DataError(f"{path}: a file opens only as KITTI poses (.txt or .txt.gz)")
    if not path.is_dir():
        raise DataError(f"sequence not found: {path}")
    if (path / MULRAN.scan_dir).is_dir():
        return Format.MULRAN
    if (path / "applanix").is_dir() and (path / BOREAS.scan_dir).is_dir():
        return Format.BOREAS
    if any(
        (path / p).exists() for p in (OXFORD_TIMESTAMPS_FILE, OXFORD.scan_dir, OXFORD.pose_file)
    ):
        return Format.OXFORD
    raise DataError(
        f"{path}: not a recognised sequence (expected an Oxford, MulRan or Boreas folder "
        "or a KITTI pose file)"
    )


def open_sequence(
    path: str | os.PathLike,
    format: Format | str | None = None,
    *,
    poses: PoseSource | str = PoseSource.AUTO,
    strict_poses: bool = True,
    max_range: float | None = None,
    downsample: int = 1,
    pooling: Pooling | str = Pooling.MEAN,
    min_valid: float = DEFAULT_MIN_VALID,
) -> Sequence:
    """Open a radar sequence of any supported layout; scans load lazily.

    Args:
        path: a sequence folder, or a KITTI pose file.
        format: the layout; detected from the files when None.
        poses: Oxford only: ``"auto"``, ``"odometry"``, ``"ins"``, ``"gps"`` or ``"none"``.
        strict_poses: raise when the poses leave more scans out than the format allows;
            False keeps those scans with NaN poses.
        max_range: crop scans to this many metres.
        downsample: pool this many range bins into one.
        pooling: ``"mean"`` or ``"max"``.
        min_valid: a scan with fewer valid azimuths than this fraction of the sequence's
            is refused with DataError (formats with row headers: Oxford, Boreas).
    """
    min_valid = check_min_valid(min_valid)
    fmt = detect_format(path) if format is None else Format(format)
    poses = PoseSource(poses)
    if fmt is not Format.OXFORD and poses not in (PoseSource.AUTO,):
        raise DataError(f"poses={poses.value!r} applies to Oxford sequences only")
    if fmt is Format.OXFORD:
        seq = load_oxford(path, poses=poses, strict_poses=strict_poses)
    elif fmt is Format.MULRAN:
        seq = load_mulran(path, strict_poses=strict_poses)
    elif fmt is Format.BOREAS:
        seq = load_boreas(path, strict_poses=strict_poses)
    else:
        seq = load_kitti(path)
    logger.info("opened %s", seq)
    if seq.has_scans and (max_range is not None or downsample != 1):
        seq = seq.with_options(max_range=max_range, downsample=downsample, pooling=pooling)
    if seq.has_scans and min_valid != DEFAULT_MIN_VALID:
        seq = seq.with_min_valid(min_valid)
    return seq
