"""Pose files of each format, converted to SE(2) ``(x, y, yaw)``, and how poses meet scans.

Every reader returns poses in lookaround's convention (x forward, y left, yaw
counter-clockwise seen from above; world frames: the odometry's first scan, or UTM /
ENU easting-northing with yaw counter-clockwise from east). What each converts from:

- Oxford ``gt/radar_odometry.csv``: relative motions with y right and yaw clockwise
  (z down); y and yaw change sign. Source is the later scan, destination the earlier, so
  a row is ``T_destination_source``.
- Oxford ``gps/ins.csv``: UTM northing/easting and NED yaw (clockwise from north):
  ``x = easting, y = northing, yaw = pi/2 - yaw_ned``. ``gps/gps.csv`` has no heading:
  yaw is NaN.
- KITTI 3x4 row-major pose matrices, MulRan ``global_pose.csv``: ``x = m[0, 3]``,
  ``y = m[1, 3]``, ``yaw = atan2(m[1, 0], m[0, 0])``, no sign change (the Oxford ground
  truth in KITTI form is already y left).
- Boreas ``applanix/radar_poses.csv``: ENU ``x = easting, y = northing, yaw = heading``.

Coverage policy: a scan whose time the pose source does not reach gets a NaN pose. A
source that reaches no scan, or that skips scans between two it reaches (a broken
odometry chain), raises DataError naming the file. So does one that leaves more than the
format's ``pose_end_slack`` scans unreached at either end, unless ``strict=False``.
"""

from __future__ import annotations

import csv
import gzip
import logging
import os
from pathlib import Path

import numpy as np

from lookaround.core.errors import DataError
from lookaround.core.geometry import chain_odometry, wrap_angle

logger = logging.getLogger(__name__)


def read_csv_columns(path: str | os.PathLike, columns: dict[str, type]) -> dict[str, np.ndarray]:
    """Named columns of a CSV with a header line, as arrays of the given types.

    Raises DataError naming the file (and the line, where one is to blame) when a column
    is missing, a value is not a number, or a float value is NaN or infinite.
    """
    path = Path(path)
    try:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            header = [h.strip() for h in next(reader, [])]
            missing = [c for c in columns if c not in header]
            if missing:
                raise DataError(f"{path}: missing column(s) {missing} in header {header}")
            where = [header.index(c) for c in columns]
            rows, lines = [], []
            for row in reader:
                if row:
                    rows.append([row[k] for k in where])
                    lines.append(reader.line_num)
    except FileNotFoundError:
        raise DataError(f"pose file not found: {path}") from None
    except IndexError:
        raise DataError(
            f"{path}, line {reader.line_num}: fewer fields than the header's {len(header)}"
        ) from None
    except (UnicodeDecodeError, csv.Error) as error:
        raise DataError(f"{path} is not a readable CSV file: {error}") from None
    if not rows:
        raise DataError(f"{path} has a header but no rows")
    table = np.array(rows, dtype=str).T
    out = {}
    for (name, kind), values in zip(columns.items(), table, strict=True):
        try:
            out[name] = values.astype(np.float64 if kind is float else np.int64)
        except (ValueError, OverflowError):
            k = _first_unparsable(values, kind)
            raise DataError(
                f"{path}, line {lines[k]}: column {name!r} has a non-numeric value "
                f"{str(values[k])!r}"
            ) from None
        if kind is float:
            check_finite_rows(out[name][:, None], path, lines, name)
    return out


def _first_unparsable(values: np.ndarray, kind: type) -> int:
    for k, v in enumerate(values.tolist()):
        try:
            kind(v)
        except (ValueError, OverflowError):
            return k
    return 0  # pragma: no cover - only called after numpy failed to parse one


def check_finite_rows(
    values: np.ndarray, path: Path, lines: list[int], what: str = "a value"
) -> None:
    """DataError naming ``path`` and the line of the first row of ``values`` ``(M, k)``
    holding NaN or inf (``lines[i]``: the file line of row ``i``)."""
    bad = ~np.isfinite(values)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        label = what if values.shape[1] == 1 else f"{what} (column {j + 1})"
        raise DataError(
            f"{path}, line {lines[k]}: {label} is {values[k, j]}: pose and odometry values "
            "must be finite"
        )


def read_oxford_odometry(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Chain an Oxford ``radar_odometry.csv`` into poses at the radar timestamps it links.

    Returns ``(timestamps (M + 1,) int64 us, poses (M + 1, 3))``: the first row's
    destination scan is the identity, then each row's source scan.
    """
    path = Path(path)
    cols = read_csv_columns(
        path,
        {
            "x": float,
            "y": float,
            "yaw": float,
            "source_radar_timestamp": int,
            "destination_radar_timestamp": int,
        },
    )
    source, dest = cols["source_radar_timestamp"], cols["destination_radar_timestamp"]
    broken = np.flatnonzero(dest[1:] != source[:-1])
    if len(broken):
        k = int(broken[0]) + 1
        raise DataError(
            f"{path}: odometry chain broken at row {k + 1}: its destination {dest[k]} is not "
            f"the previous row's source {source[k - 1]}"
        )
    # Oxford: y right, yaw clockwise -> lookaround: y left, yaw counter-clockwise.
    T_dest_source = np.column_stack([cols["x"], -cols["y"], -cols["yaw"]])
    timestamps = np.concatenate([dest[:1], source])
    if np.any(np.diff(timestamps) <= 0):
        raise DataError(f"{path}: odometry radar timestamps are not increasing")
    return timestamps, chain_odometry(T_dest_source)


def read_oxford_ins(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Oxford ``gps/ins.csv``: ``(timestamps (M,) us, poses (M, 3))`` in UTM (x east)."""
    cols = read_csv_columns(
        path, {"timestamp": int, "northing": float, "easting": float, "yaw": float}
    )
    yaw = wrap_angle(np.pi / 2 - cols["yaw"])
    return cols["timestamp"], np.column_stack([cols["easting"], cols["northing"], yaw])


def read_oxford_gps(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Oxford ``gps/gps.csv``: ``(timestamps (M,) us, poses (M, 3))``, UTM, yaw NaN."""
    cols = read_csv_columns(path, {"timestamp": int, "northing": float, "easting": float})
    nan = np.full(len(cols["timestamp"]), np.nan)
    return cols["timestamp"], np.column_stack([cols["easting"], cols["northing"], nan])


def _numbered_lines(path: Path) -> list[tuple[int, str]]:
    """``(line number, text)`` of a text file's data lines (blank and ``#`` lines skipped)."""
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt") as f:
            numbered = [
                (k, ln) for k, ln in enumerate(f, 1) if ln.strip() and ln.lstrip()[0] != "#"
            ]
    except FileNotFoundError:
        raise DataError(f"pose file not found: {path}") from None
    except (OSError, EOFError, UnicodeDecodeError) as error:
        raise DataError(f"{path} is not a readable pose file: {error}") from None
    if not numbered:
        raise DataError(f"{path} holds no poses")
    return numbered


def _parse_rows(
    numbered: list[tuple[int, str]], path: Path, n_columns: int, delimiter: str | None
) -> np.ndarray:
    """``(M, n_columns)`` finite float64 rows, or DataError naming the line to blame."""
    try:
        table = np.loadtxt([ln for _, ln in numbered], delimiter=delimiter, ndmin=2)
        if table.shape[1] != n_columns:
            raise ValueError
    except ValueError:  # find the line: parse one at a time
        for k, line in numbered:
            try:
                row = np.array(line.split(delimiter), dtype=np.float64)
            except ValueError:
                raise DataError(f"{path}, line {k}: not numbers: {line.strip()[:80]!r}") from None
            if len(row) != n_columns:
                raise DataError(
                    f"{path}, line {k}: expected {n_columns} values, got {len(row)}"
                ) from None
        raise DataError(f"{path} is not a readable pose file") from None
    check_finite_rows(table, path, [k for k, _ in numbered])
    return table


def se2_from_3x4(rows: np.ndarray) -> np.ndarray:
    """``(N, 3)`` SE(2) poses from ``(N, 12)`` row-major 3x4 pose matrices."""
    return np.column_stack([rows[:, 3], rows[:, 7], np.arctan2(rows[:, 4], rows[:, 0])])


def read_kitti_poses(path: str | os.PathLike) -> np.ndarray:
    """``(N, 3)`` poses from a KITTI pose file (``.txt`` or ``.txt.gz``, 12 values a line)."""
    path = Path(path)
    return se2_from_3x4(_parse_rows(_numbered_lines(path), path, 12, None))


def read_mulran_poses(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """MulRan ``global_pose.csv``: ``(timestamps (M,) us, poses (M, 3))``."""
    path = Path(path)
    numbered = _numbered_lines(path)
    rows = _parse_rows(numbered, path, 13, ",")
    # nanoseconds exceed float64's integer precision: re-read the first column exactly
    try:
        ns = np.array([line.split(",", 1)[0].strip() for _, line in numbered], dtype=np.int64)
    except (ValueError, OverflowError):
        raise DataError(f"{path}: the first column must be integer nanoseconds") from None
    return ns // 1000, se2_from_3x4(rows[:, 1:])


def read_boreas_poses(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Boreas ``applanix/radar_poses.csv``: ``(timestamps (M,) us, poses (M, 3))`` in ENU.

    The first column is the radar scan's timestamp (its file name), whatever its header.
    """
    try:
        with open(path) as f:
            time_column = f.readline().split(",", 1)[0].strip()
    except FileNotFoundError:
        raise DataError(f"pose file not found: {path}") from None
    cols = read_csv_columns(
        path, {time_column: int, "easting": float, "northing": float, "heading": float}
    )
    xy_yaw = np.column_stack([cols["easting"], cols["northing"], cols["heading"]])
    return cols[time_column], xy_yaw


def interpolate_poses(
    times: np.ndarray, source_times: np.ndarray, source_poses: np.ndarray
) -> np.ndarray:
    """Poses ``(N, 3)`` at ``times`` by linear interpolation (yaw unwrapped); NaN outside."""
    t = np.asarray(times, dtype=np.float64)
    s = np.asarray(source_times, dtype=np.float64)
    out = np.full((len(t), 3), np.nan)
    inside = (t >= s[0]) & (t <= s[-1])
    for k in range(2):
        out[inside, k] = np.interp(t[inside], s, source_poses[:, k])
    yaw = source_poses[:, 2]
    if np.isfinite(yaw).all():
        out[inside, 2] = wrap_angle(np.interp(t[inside], s, np.unwrap(yaw)))
    return out


def attach_poses(
    scan_times: np.ndarray,
    source_times: np.ndarray,
    source_poses: np.ndarray,
    *,
    path: Path,
    end_slack: int,
    strict: bool,
    exact: bool,
) -> np.ndarray:
    """``(N, 3)`` poses of the scans under the coverage policy (module docstring).

    ``exact``: a scan's pose is the source pose with the same timestamp (odometry);
    otherwise poses are interpolated in time.
    """
    if np.any(np.diff(source_times) <= 0):
        raise DataError(f"{path}: pose timestamps are not increasing")
    n = len(scan_times)
    if exact:
        at = np.clip(np.searchsorted(source_times, scan_times), 0, len(source_times) - 1)
        found = source_times[at] == scan_times
        poses = np.where(found[:, None], source_poses[at], np.nan)
    else:
        poses = interpolate_poses(scan_times, source_times, source_poses)
        found = np.isfinite(poses[:, :2]).all(axis=1)
    covered = np.flatnonzero(found)
    if len(covered) == 0:
        raise DataError(
            f"{path} does not cover the scans: its times {source_times[0]}..{source_times[-1]}"
            f" reach none of the {n} scans ({scan_times[0]}..{scan_times[-1]})"
        )
    first, last = int(covered[0]), int(covered[-1])
    if last - first + 1 != len(covered):
        gap = first + int(np.flatnonzero(np.diff(covered) > 1)[0]) + 1
        raise DataError(
            f"{path} does not cover the scans: it skips scan {gap} (time {scan_times[gap]}) "
            f"between scans it reaches"
        )
    left_out = max(first, n - 1 - last)
    if left_out:
        message = (
            f"{path} covers scans {first}..{last} of {n}; the other {n - len(covered)} get "
            "NaN poses"
        )
        if left_out > end_slack:
            if strict:
                raise DataError(
                    f"{path} does not cover the scans: it reaches scans {first}..{last} of "
                    f"{n} (at most {end_slack} may be left out at each end; strict_poses=False"
                    " keeps the rest with NaN poses)"
                )
            logger.warning(message)
        else:
            logger.debug(message)
    return poses
