"""Radar data: the Trajectory / Sequence types, dataset loaders, writer, alignment.

>>> from lookaround.data import open_sequence
>>> seq = open_sequence("2019-01-10-14-36-48-radar-oxford-10k")   # doctest: +SKIP
>>> seq.scan(0).shape, seq.range_resolution                       # doctest: +SKIP
((400, 3768), 0.0432)
"""

from lookaround.core.errors import DataError
from lookaround.data.align import Alignment, AlignmentSet, align_traversals, stationary_segments
from lookaround.data.cartesian import polar_to_cartesian
from lookaround.data.formats import FORMATS, detect_format, register_format
from lookaround.data.kitti import load_kitti, write_kitti_poses
from lookaround.data.open import open_sequence
from lookaround.data.oxford import PoseSource, load_oxford, read_radar_timestamps, write_oxford
from lookaround.data.poses import read_kitti_poses, read_oxford_odometry
from lookaround.data.scan import Pooling, RadarScan, ScanConfig
from lookaround.data.sequence import DatasetFormat, Frame, Sequence, Trajectory

__all__ = [
    "Alignment",
    "AlignmentSet",
    "DataError",
    "FORMATS",
    "DatasetFormat",
    "Frame",
    "Pooling",
    "PoseSource",
    "RadarScan",
    "ScanConfig",
    "Sequence",
    "Trajectory",
    "align_traversals",
    "detect_format",
    "load_kitti",
    "load_oxford",
    "open_sequence",
    "polar_to_cartesian",
    "register_format",
    "read_kitti_poses",
    "read_oxford_odometry",
    "read_radar_timestamps",
    "stationary_segments",
    "write_kitti_poses",
    "write_oxford",
]
