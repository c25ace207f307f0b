"""The PNG-folder loader that MulRan and Boreas share: files, timestamps, poses, resolution."""

from __future__ import annotations

import numpy as np
import pytest

from lookaround.data import DataError
from lookaround.data.png import write_gray_png
from lookaround.data.pngfolder import load_png_folder
from lookaround.data.specs import MULRAN

T0_US = 1_566_000_000_000_000


def write_scans(root, names):
    """MulRan-style scans (range x azimuth, 20 bins x 8 azimuths) named ``names``."""
    for k, name in enumerate(names):
        write_gray_png(np.full((20, 8), 10 * k, np.uint8), root / MULRAN.scan_dir / name)


def read_line(path):
    """A pose reader: x = 1 m per second from ``T0_US`` on, y = 0, yaw = 0."""
    times = T0_US + np.arange(0, 3_000_000, 500_000, dtype=np.int64)
    x = (times - T0_US) * 1e-6
    return times, np.column_stack([x, 0 * x, 0 * x])


def test_scans_in_time_order_with_interpolated_poses(tmp_path):
    root = tmp_path / "run"
    ns = [T0_US * 1000 + k * 250_000_000 for k in (2, 0, 1)]  # listed out of order
    write_scans(root, [f"{t}.png" for t in ns])
    (root / MULRAN.pose_file).write_text("the reader below ignores this\n")
    seen = []

    def resolution(first_us):
        seen.append(first_us)
        return 0.5

    seq = load_png_folder(root, MULRAN, read_line, "line", range_resolution=resolution)
    assert (seq.name, seq.format, seq.pose_source) == ("run", "mulran", "line")
    np.testing.assert_array_equal(seq.timestamps, T0_US + np.arange(3) * 250_000)
    np.testing.assert_allclose(seq.poses[:, 0], [0.0, 0.25, 0.5])
    assert seen == [T0_US] and seq.range_resolution == 0.5
    assert [p.name for p in (seq.path(0), seq.path(2))] == [f"{ns[1]}.png", f"{ns[0]}.png"]
    np.testing.assert_array_equal(np.rint(seq.scan(0) * 255), np.full((8, 20), 10))


def test_without_a_pose_file_the_poses_are_nan(tmp_path):
    write_scans(tmp_path, [f"{T0_US * 1000}.png", f"{T0_US * 1000 + 10**8}.png"])
    seq = load_png_folder(tmp_path, MULRAN, read_line, "line")
    assert seq.pose_source == "none" and np.isnan(seq.poses).all()
    assert seq.range_resolution == MULRAN.range_resolution and len(seq) == 2


def test_poses_that_end_early_raise_unless_not_strict(tmp_path):
    write_scans(tmp_path, [f"{(T0_US + k * 1_000_000) * 1000}.png" for k in range(5)])
    (tmp_path / MULRAN.pose_file).touch()
    with pytest.raises(DataError, match="does not cover the scans"):
        load_png_folder(tmp_path, MULRAN, read_line, "line")
    seq = load_png_folder(tmp_path, MULRAN, read_line, "line", strict_poses=False)
    np.testing.assert_allclose(seq.poses[:3, 0], [0.0, 1.0, 2.0])
    assert np.isnan(seq.poses[3:]).all()


@pytest.mark.parametrize(
    ("names", "message"),
    [
        ([], "missing timestamps: no <timestamp>.png scans"),
        (["1566000000000000123.png", "1566000000000000456.png"], "share one microsecond"),
        (["1566000000000000000.png", "first.png"], "names must be integer timestamps"),
    ],
)
def test_bad_scan_folders_are_named(tmp_path, names, message):
    (tmp_path / MULRAN.scan_dir).mkdir(parents=True)
    write_scans(tmp_path, names)
    with pytest.raises(DataError, match=message):
        load_png_folder(tmp_path, MULRAN, read_line, "line")
    with pytest.raises(DataError, match="scan folder not found"):
        load_png_folder(tmp_path / "elsewhere", MULRAN, read_line, "line")
