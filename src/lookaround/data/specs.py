"""Per-format facts: file layout, per-row header, sensor constants. The only place they live.

The values come from each dataset's documentation and development kit:

- Oxford Radar RobotCar (Navtech CTS350-X): ``radar/<us>.png``, one row per azimuth,
  an 11-byte row header (int64 LE timestamp in microseconds, uint16 LE encoder count with
  5600 counts per turn, a valid byte, 255 = measured) followed by the power bins;
  0.0432 m per bin; odometry in ``gt/radar_odometry.csv`` (x forward, y right, yaw
  clockwise: z points down).
- MulRan (Navtech CIR204-H): ``sensor_data/radar/polar/<ns>.png`` stored range x azimuth,
  no header; about 0.0596 m per bin; ``global_pose.csv`` with a nanosecond timestamp and
  a 3x4 row-major pose per line.
- Boreas (Navtech CIR304-H): ``radar/<us>.png`` with the Oxford row header; 0.0596 m per
  bin before 2021-09-21 (UNIX time 1632182400 s) and 0.04381 m after, when the sensor's
  firmware changed; ``applanix/radar_poses.csv`` (easting, northing, heading in ENU).
  Boreas-RT recordings (Navtech RAS6 in Doppler mode) keep the layout but byte 10 of
  each row is the chirp type, 255 (up) and 0 (down) on alternate azimuths, not a valid
  flag (the utiasASRL spinning-radar-doppler tools read ``up_chirps = raw[:, 10]``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RowHeader:
    """Per-row metadata before the power bins of a Navtech polar PNG (byte offsets)."""

    size: int = 11  # bytes before the first power bin
    timestamp_at: int = 0  # 8 bytes: int64 little-endian UNIX microseconds
    encoder_at: int = 8  # 2 bytes: uint16 little-endian encoder count
    valid: int = 10  # 255 = measured, anything else = not
    valid_value: int = 255
    encoder_size: int = 5600  # encoder counts per full turn
    # byte ``valid`` may instead be the chirp type of a Doppler-mode frame: 255 (up) and 0
    # (down) on alternate azimuths; such a frame's rows are valid by the sweep check alone
    doppler: bool = False

    @property
    def timestamp(self) -> slice:
        return slice(self.timestamp_at, self.timestamp_at + 8)

    @property
    def encoder(self) -> slice:
        return slice(self.encoder_at, self.encoder_at + 2)


NAVTECH_ROW_HEADER = RowHeader()
BOREAS_ROW_HEADER = RowHeader(doppler=True)  # the Oxford header; Boreas-RT frames: chirps


@dataclass(frozen=True)
class FormatSpec:
    """How one dataset lays out a sequence on disk.

    Attributes:
        name: format name used by :func:`lookaround.data.open_sequence`.
        sensor: the radar model.
        range_resolution: metres per range bin.
        scan_dir: folder of the polar PNGs, relative to the sequence root.
        time_divisor: scan file-name units per microsecond (1, or 1000 for nanoseconds).
        header: per-row header, or None when rows are plain power.
        range_major: True when the PNG stores (range, azimuth) and must be transposed.
        pose_file: pose / odometry file relative to the root.
        pose_end_slack: scans at each end of a sequence the pose source may leave out
            before it counts as not covering the scans.
    """

    name: str
    sensor: str
    range_resolution: float
    scan_dir: str
    time_divisor: int
    header: RowHeader | None
    range_major: bool
    pose_file: str
    pose_end_slack: int


OXFORD = FormatSpec(
    name="oxford",
    sensor="Navtech CTS350-X",
    range_resolution=0.0432,
    scan_dir="radar",
    time_divisor=1,
    header=NAVTECH_ROW_HEADER,
    range_major=False,
    pose_file="gt/radar_odometry.csv",
    # The odometry links consecutive scans; the dataset's files leave the last scan out.
    pose_end_slack=1,
)
OXFORD_TIMESTAMPS_FILE = "radar.timestamps"  # "<us> <valid 0/1>" per scan
OXFORD_CONFIG_FILE = "radar_config.json"  # lookaround extension: a non-native range resolution
OXFORD_GPS_FILE = "gps/gps.csv"  # timestamp + ... + northing, easting (UTM), ~5 Hz
OXFORD_INS_FILE = "gps/ins.csv"  # timestamp + ... + northing, easting, ..., yaw (NED)
OXFORD_ODOMETRY_HEADER = (
    "source_timestamp,destination_timestamp,x,y,z,roll,pitch,yaw,"
    "source_radar_timestamp,destination_radar_timestamp"
)

MULRAN = FormatSpec(
    name="mulran",
    sensor="Navtech CIR204-H",
    range_resolution=0.0596,
    scan_dir="sensor_data/radar/polar",
    time_divisor=1000,
    header=None,
    range_major=True,
    pose_file="global_pose.csv",
    pose_end_slack=0,
)

BOREAS = FormatSpec(
    name="boreas",
    sensor="Navtech CIR304-H",
    range_resolution=0.0596,
    scan_dir="radar",
    time_divisor=1,
    header=BOREAS_ROW_HEADER,
    range_major=False,
    pose_file="applanix/radar_poses.csv",
    pose_end_slack=0,
)
BOREAS_FIRMWARE_CHANGE_US = 1_632_182_400 * 1_000_000  # scans from then on: finer bins
BOREAS_RESOLUTION_AFTER_CHANGE = 0.04381

KITTI_PERIOD_US = 250_000  # nominal scan period (4 Hz) for pose files that carry no time


def boreas_resolution(first_timestamp_us: int) -> float:
    """Metres per bin of a Boreas sequence that starts at ``first_timestamp_us``."""
    if first_timestamp_us >= BOREAS_FIRMWARE_CHANGE_US:
        return BOREAS_RESOLUTION_AFTER_CHANGE
    return BOREAS.range_resolution
