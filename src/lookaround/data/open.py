"""``open_sequence``: one entry point for every registered dataset format."""

from __future__ import annotations

import logging
import os
from enum import Enum
from typing import TypeVar

from lookaround.core.errors import DataError
from lookaround.data.formats import FORMATS, check_format, detect_format
from lookaround.data.oxford import PoseSource
from lookaround.data.scan import DEFAULT_MIN_VALID, Pooling, check_min_valid
from lookaround.data.sequence import Sequence

logger = logging.getLogger(__name__)
E = TypeVar("E", bound=Enum)


def open_sequence(
    path: str | os.PathLike,
    format: str | None = None,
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
        format: a registered format's name (:data:`lookaround.data.formats.FORMATS`);
            detected from the files when None.
        poses: Oxford only: ``"auto"``, ``"odometry"``, ``"ins"``, ``"gps"`` or ``"none"``.
        strict_poses: raise when the poses leave more scans out than the format allows;
            False keeps those scans with NaN poses.
        max_range: crop scans to this many metres.
        downsample: pool this many range bins into one.
        pooling: ``"mean"`` or ``"max"``.
        min_valid: a scan with fewer valid azimuths than this fraction of the sequence's
            is refused with DataError (formats with row headers: Oxford, Boreas).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise DataError(f"path must be a folder or file path, got {type(path).__name__} {path!r}")
    min_valid = check_min_valid(min_valid)
    fmt = check_format(detect_format(path) if format is None else format)
    poses = _choice(PoseSource, poses, "poses")
    pooling = _choice(Pooling, pooling, "pooling")  # checked even when nothing is pooled
    options = {"poses": poses} if poses is not PoseSource.AUTO else {}
    if options and "poses" not in fmt.options:
        takes = [f.display for f in FORMATS.values() if "poses" in f.options]
        raise DataError(f"poses={poses.value!r} applies to {' and '.join(takes)} sequences only")
    seq = fmt.opens(path, strict_poses=strict_poses, **options)
    logger.info("opened %s", seq)
    if seq.has_scans and (max_range is not None or downsample != 1):
        seq = seq.with_options(max_range=max_range, downsample=downsample, pooling=pooling)
    if seq.has_scans and min_valid != DEFAULT_MIN_VALID:
        seq = seq.with_min_valid(min_valid)
    return seq


def _choice(enum: type[E], value: object, name: str) -> E:
    """``value`` as a member of ``enum``, or DataError naming ``name`` and the choices."""
    try:
        return enum(value)
    except ValueError:
        choices = [member.value for member in enum]
        raise DataError(f"{name} must be one of {choices}, got {value!r}") from None
