"""MulRan, Boreas and KITTI layouts (synthetic fixtures), detection, scan options, Cartesian."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from lookaround.data import (
    DataError,
    ScanConfig,
    detect_format,
    open_sequence,
    polar_to_cartesian,
    read_kitti_poses,
    write_kitti_poses,
    write_oxford,
)
from lookaround.data.oxford import encode_scan
from lookaround.data.png import read_gray_png, write_gray_png
from lookaround.data.scan import reduce_bins
from lookaround.data.specs import BOREAS_FIRMWARE_CHANGE_US

T0_NS = 1_566_000_000_000_000_000


def pose_rows(times, poses):
    """``ns,r00,...,r23`` lines of 3x4 row-major poses from (x, y, yaw)."""
    out = []
    for t, (x, y, yaw) in zip(times, poses, strict=True):
        c, s = np.cos(yaw), np.sin(yaw)
        m = [c, -s, 0, x, s, c, 0, y, 0, 0, 1, 0.5]
        out.append(",".join([str(t)] + [repr(float(v)) for v in m]))
    return "\n".join(out) + "\n"


@pytest.fixture
def mulran(tmp_path):
    root = tmp_path / "KAIST01"
    polar = root / "sensor_data" / "radar" / "polar"
    rng = np.random.default_rng(3)
    ns = T0_NS + np.arange(5, dtype=np.int64) * 250_000_123
    images = rng.integers(0, 256, (5, 120, 30), dtype=np.uint8)  # range x azimuth
    for t, image in zip(ns, images, strict=True):
        write_gray_png(image, polar / f"{t}.png")
    # poses at 10 Hz covering the scans: x = 2 m/s * t, yaw = 0.1 rad/s * t
    pose_ns = T0_NS - 100_000_000 + np.arange(15, dtype=np.int64) * 100_000_000
    sec = (pose_ns - T0_NS) * 1e-9
    (root / "global_pose.csv").write_text(
        pose_rows(pose_ns, np.column_stack([2 * sec, 0 * sec, 0.1 * sec]))
    )
    return root, ns, images


def test_mulran_layout(mulran):
    root, ns, images = mulran
    seq = open_sequence(root)
    assert seq.format == "mulran" and seq.pose_source == "global_pose"
    np.testing.assert_array_equal(seq.timestamps, ns // 1000)
    assert (seq.n_azimuths, seq.n_bins, seq.range_resolution) == (30, 120, 0.0596)
    np.testing.assert_array_equal(np.rint(seq.scan(2) * 255), images[2].T)
    np.testing.assert_allclose(np.diff(seq.azimuths(0)), 2 * np.pi / 30)
    pooled = seq.with_options(downsample=2)
    parallel = list(pooled.iter_scans(workers=2))
    np.testing.assert_allclose(
        parallel[2], images[2].T.reshape(30, 60, 2).mean(axis=2) / 255, rtol=1e-6
    )
    order = [3, 0, 2, 2, 1, 3, 0]  # any order, repeats, chunks shared between processes
    for workers, chunksize in ((2, 1), (3, 2)):
        got = list(pooled.iter_scans(order, workers=workers, chunksize=chunksize))
        for scan, i in zip(got, order, strict=True):
            np.testing.assert_array_equal(scan, pooled.scan(i))
    sec = (ns // 1000 - T0_NS // 1000) * 1e-6
    np.testing.assert_allclose(
        seq.poses, np.column_stack([2 * sec, 0 * sec, 0.1 * sec]), atol=1e-9
    )


def test_mulran_poses_that_do_not_cover_the_scans(mulran):
    root, _, _ = mulran
    lines = (root / "global_pose.csv").read_text().splitlines()
    (root / "global_pose.csv").write_text("\n".join(lines[:8]) + "\n")
    with pytest.raises(DataError, match=r"global_pose\.csv does not cover the scans"):
        open_sequence(root)


def test_mulran_wrong_size_names_the_file(mulran):
    root, ns, _ = mulran
    bad = root / "sensor_data" / "radar" / "polar" / f"{ns[3]}.png"
    write_gray_png(np.zeros((120, 31), np.uint8), bad)
    with pytest.raises(DataError, match=rf"{bad.name}: wrong size"):
        open_sequence(root).scan(3)


def boreas_sequence(root, t0_us, n=3):
    rng = np.random.default_rng(4)
    ts = t0_us + np.arange(n, dtype=np.int64) * 250_000
    scans = rng.integers(0, 256, (n, 40, 64), dtype=np.uint8)
    for t, scan in zip(ts, scans, strict=True):
        write_gray_png(encode_scan(scan, int(t), 250_000), root / "radar" / f"{t}.png")
    header = "GPSTime,easting,northing,altitude,vel_east,vel_north,vel_up,roll,pitch,heading"
    rows = [f"{t},{100 + k},{-50 - 2 * k},0,0,0,0,0,0,{0.3 * k}" for k, t in enumerate(ts)]
    (root / "applanix").mkdir(parents=True)
    (root / "applanix" / "radar_poses.csv").write_text("\n".join([header, *rows]) + "\n")
    return ts, scans


@pytest.mark.parametrize(
    ("t0", "resolution"),
    [(BOREAS_FIRMWARE_CHANGE_US - 10_000_000, 0.0596), (BOREAS_FIRMWARE_CHANGE_US, 0.04381)],
)
def test_boreas_layout_and_resolution_by_date(tmp_path, t0, resolution):
    root = tmp_path / "boreas-2021-09-07"
    ts, scans = boreas_sequence(root, t0)
    seq = open_sequence(root)
    assert seq.format == "boreas" and seq.pose_source == "applanix"
    assert seq.range_resolution == resolution
    np.testing.assert_array_equal(seq.timestamps, ts)
    np.testing.assert_array_equal(np.rint(seq.scan(1) * 255), scans[1])
    np.testing.assert_allclose(seq.poses[2], [102, -54, 0.6], atol=1e-12)


def doppler_frames(root, t0_us, n=2, drop=()):
    """A Boreas-RT recording as the Navtech RAS6 writes it in Doppler mode: 400 rows, one
    encoder sweep in steps of 14 of 5600, byte 10 the chirp type (255 up, 0 down) on
    alternate rows; rows ``drop`` are lost."""
    rng = np.random.default_rng(5)
    ts = t0_us + np.arange(n, dtype=np.int64) * 250_000
    keep = np.setdiff1d(np.arange(400), drop)
    for t in ts:
        image = encode_scan(rng.integers(0, 256, (400, 30), dtype=np.uint8), int(t), 250_000)
        image[:, 10] = np.where(np.arange(400) % 2 == 0, 255, 0)
        assert np.array_equal(np.diff(image[:, 8:10].copy().view("<u2")[:, 0]), [14] * 399)
        write_gray_png(image[keep], root / "radar" / f"{t}.png")
    (root / "applanix").mkdir(parents=True)
    return ts


def test_a_doppler_mode_boreas_frame_reads_with_its_chirps(tmp_path):
    doppler_frames(tmp_path / "boreas-rt", BOREAS_FIRMWARE_CHANGE_US)
    scan = open_sequence(tmp_path / "boreas-rt").read(1)
    assert scan.valid.all() and scan.power.shape == (400, 30)
    np.testing.assert_array_equal(scan.chirp, np.arange(400) % 2 == 0)


def test_a_doppler_frame_with_lost_rows_keeps_the_alternation(tmp_path):
    doppler_frames(tmp_path / "boreas-rt", BOREAS_FIRMWARE_CHANGE_US, drop=(7, 8, 200))
    scan = open_sequence(tmp_path / "boreas-rt").read(0)
    np.testing.assert_array_equal(np.flatnonzero(~scan.valid), [7, 8, 200])
    np.testing.assert_array_equal(scan.chirp, np.arange(400) % 2 == 0)


def test_byte_10_off_the_alternation_stays_the_valid_flag(tmp_path):
    root = tmp_path / "boreas"
    doppler_frames(root, BOREAS_FIRMWARE_CHANGE_US)
    image = read_gray_png(root / "radar" / f"{BOREAS_FIRMWARE_CHANGE_US}.png").copy()
    image[:, 10] = np.where(np.arange(400) % 4 < 2, 255, 0)  # pairs: not chirps
    write_gray_png(image, root / "radar" / f"{BOREAS_FIRMWARE_CHANGE_US}.png")
    with pytest.raises(DataError, match="only 200 of the 400 azimuths are valid"):
        open_sequence(root).read(0)
    assert open_sequence(root).read(1).chirp is not None


def test_an_oxford_frame_has_no_chirps_and_its_byte_10_is_the_valid_flag(tmp_path):
    image = encode_scan(np.zeros((400, 30), np.uint8), 1_000_000, 250_000)
    assert (
        open_sequence(write_oxford(tmp_path / "ox", [1_000_000], [image[:, 11:]])).read(0).chirp
        is None
    )
    image[:, 10] = np.where(np.arange(400) % 2 == 0, 255, 0)
    write_gray_png(image, tmp_path / "ox" / "radar" / "1000000.png")
    with pytest.raises(DataError, match="only 200 of the 400"):
        open_sequence(tmp_path / "ox").read(0)


def test_kitti_round_trip_and_pose_only(tmp_path):
    poses = np.array([[0, 0, 0], [1.5, -2, 0.3], [3, 1, -3.0]])
    path = write_kitti_poses(tmp_path / "run_gt.txt", poses)
    np.testing.assert_allclose(read_kitti_poses(path), poses, atol=1e-12)
    gz = tmp_path / "run_gt.txt.gz"
    gz.write_bytes(gzip.compress(path.read_bytes()))
    seq = open_sequence(gz)
    assert seq.name == "run" and seq.format == "kitti" and not seq.has_scans
    np.testing.assert_array_equal(seq.timestamps, [0, 250_000, 500_000])
    with pytest.raises(DataError, match="poses only"):
        seq.scan(0)


def test_kitti_bad_file(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n")
    with pytest.raises(DataError, match=r"bad\.txt, line 1: expected 12 values, got 3"):
        open_sequence(bad)
    identity = "1 0 0 0 0 1 0 0 0 0 1 0\n"
    bad.write_text(f"# a comment\n{identity}\n{identity.replace(' 0 0 1 0', ' 0 0 1 x')}")
    with pytest.raises(DataError, match=r"bad\.txt, line 4: not numbers"):
        open_sequence(bad)


@pytest.mark.parametrize("value", ["inf", "nan", "-inf", "1e999"])
def test_a_non_finite_kitti_pose_names_the_file_and_line(tmp_path, value):
    path = tmp_path / "poses.txt"
    rows = ["1 0 0 0 0 1 0 0 0 0 1 0"] * 4
    rows[2] = f"1 0 0 {value} 0 1 0 0 0 0 1 0"
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(DataError, match=r"poses\.txt, line 3: a value \(column 4\) is "
                       r"-?(inf|nan): pose and odometry values must be finite"):  # fmt: skip
        open_sequence(path)


def test_detection(tmp_path):
    with pytest.raises(DataError, match="not a recognised sequence"):
        detect_format(tmp_path)
    with pytest.raises(DataError, match="sequence not found"):
        open_sequence(tmp_path / "nowhere")
    with pytest.raises(DataError, match="Oxford sequences only"):
        boreas_sequence(tmp_path / "b", BOREAS_FIRMWARE_CHANGE_US)
        open_sequence(tmp_path / "b", poses="gps")


# --- scan options ---------------------------------------------------------------------


def test_pooling_matches_a_plain_loop():
    rng = np.random.default_rng(5)
    power = rng.integers(0, 256, (7, 103), dtype=np.uint8)
    for pooling in ("mean", "max"):
        got = reduce_bins(power, ScanConfig(max_range=3.0, downsample=4, pooling=pooling), 0.05)
        # 3.0 m / 0.05 m = 60 bins kept, pooled by 4 -> 15
        expected = np.empty((7, 15))
        for r in range(7):
            for b in range(15):
                group = power[r, 4 * b : 4 * b + 4].astype(float)
                expected[r, b] = group.mean() if pooling == "mean" else group.max()
        np.testing.assert_allclose(got, expected / 255, rtol=1e-6)


def test_sequence_options_change_shape_and_resolution(tmp_path):
    ts = np.array([1, 2], dtype=np.int64)
    write_oxford(tmp_path / "s", ts, np.full((2, 16, 100), 128, np.uint8))
    seq = open_sequence(tmp_path / "s", max_range=2.0, downsample=3)
    # 2.0 m / 0.0432 m -> 46 bins, pooled by 3 -> 15 bins of 0.1296 m
    assert seq.scan(0).shape == (16, 15) == (seq.n_azimuths, seq.n_bins)
    assert seq.range_resolution == pytest.approx(0.1296)
    np.testing.assert_allclose(seq.scan(0), 128 / 255, rtol=1e-6)
    with pytest.raises(DataError, match="downsample must be an integer >= 1"):
        seq.with_options(downsample=0)
    with pytest.raises(DataError, match="leaves no range bin"):
        seq.with_options(max_range=0.01).scan(0)


def test_frames_are_light_handles(tmp_path):
    ts = np.array([5, 9], dtype=np.int64)
    write_oxford(tmp_path / "h", ts, np.arange(2 * 8 * 10, dtype=np.uint8).reshape(2, 8, 10))
    seq = open_sequence(tmp_path / "h")
    frames = list(seq)
    assert [f.timestamp for f in frames] == [5, 9] and frames[1].path.name == "9.png"
    np.testing.assert_array_equal(frames[1].load().power, seq.scan(1))
    with pytest.raises(IndexError):
        seq.scan(2)
    with pytest.raises(DataError, match="scan index -3 out of range for 2 scans"):
        seq.scan(-3)


# --- polar to Cartesian -----------------------------------------------------------------


def one_target(n_az, n_bins, row, bin_):
    scan = np.zeros((n_az, n_bins), np.float32)
    scan[row, bin_] = 1.0
    return scan


@pytest.mark.parametrize(
    ("row", "where"),
    [(0, (-1, 0)), (25, (0, 1)), (50, (1, 0)), (75, (0, -1))],  # ahead, right, behind, left
)
def test_cartesian_puts_targets_where_they_are(row, where):
    # 100 azimuths, a target 40 m away (bin 79 of 0.5 m: centre 39.75 m)
    cart = polar_to_cartesian(one_target(100, 100, row, 79), 0.5, size=201, metres_per_pixel=0.5)
    peak = np.unravel_index(np.argmax(cart), cart.shape)
    expected = (100 + where[0] * 79.5, 100 + where[1] * 79.5)
    assert abs(peak[0] - expected[0]) <= 1 and abs(peak[1] - expected[1]) <= 1


def test_cartesian_rotation_is_a_circular_shift():
    rng = np.random.default_rng(6)
    polar = rng.random((64, 40)).astype(np.float32)
    a = polar_to_cartesian(polar, 1.0, size=81, metres_per_pixel=1.0)
    b = polar_to_cartesian(np.roll(polar, 16, axis=0), 1.0, size=81, metres_per_pixel=1.0)
    # rolling by a quarter turn (clockwise) turns the picture a quarter turn clockwise;
    # the centre pixel (range 0, no defined azimuth) is left out
    off_centre = np.ones((81, 81), bool)
    off_centre[40, 40] = False
    np.testing.assert_allclose(b[off_centre], np.rot90(a, k=-1)[off_centre], atol=1e-5)
    assert a[40, 41] > 0 and a[0, 0] == 0  # sampled near the centre, corners beyond range


def test_cartesian_explicit_azimuths_match_uniform():
    rng = np.random.default_rng(7)
    polar = rng.random((50, 30)).astype(np.float32)
    az = np.arange(50) * 2 * np.pi / 50
    np.testing.assert_allclose(
        polar_to_cartesian(polar, 1.0, az, size=41, metres_per_pixel=1.0),
        polar_to_cartesian(polar, 1.0, None, size=41, metres_per_pixel=1.0),
        atol=1e-5,
    )


def test_a_trajectory_refuses_infinite_poses():
    from lookaround.data import Trajectory

    poses = np.zeros((3, 3))
    poses[1, 2] = np.nan  # unknown: fine
    Trajectory("t", np.arange(3), poses)
    poses[2, 0] = np.inf
    with pytest.raises(DataError, match=r"t: pose 2 is \[inf, 0\.0, 0\.0\]: infinite"):
        Trajectory("t", np.arange(3), poses)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda root: open_sequence(root, format="velodyne"), "unknown dataset format 'velodyne'"),
        (lambda root: open_sequence(root, poses="lidar"), "poses must be one of .* got 'lidar'"),
        (lambda root: open_sequence(root, pooling="median"), "pooling must be one of"),
        (lambda root: open_sequence(3), "path must be a folder or file path, got int 3"),
        (lambda root: open_sequence(None), "path must be a folder or file path"),
        (lambda root: open_sequence(root).scan(1.5), "a scan index must be an integer, got 1.5"),
        (lambda root: open_sequence(root).scan(True), "must be an integer, got True"),
        (lambda root: open_sequence(root).scan("3"), "must be an integer, got '3'"),
        (lambda root: open_sequence(root).read(np.float64(0)), "must be an integer"),
    ],
)
def test_api_arguments_of_the_wrong_kind_are_refused_naming_them(tmp_path, call, message):
    root = tmp_path / "boreas"
    boreas_sequence(root, BOREAS_FIRMWARE_CHANGE_US)
    with pytest.raises(DataError, match=message):
        call(root)
    assert open_sequence(root).scan(np.int64(1)).shape == (40, 64)


def test_a_scan_folder_that_is_a_loop_of_links_is_an_error_not_an_empty_sequence(tmp_path):
    ox = write_oxford(tmp_path / "ox", [1_000_000, 1_250_000], np.zeros((2, 8, 4), np.uint8))
    boreas_sequence(tmp_path / "boreas", BOREAS_FIRMWARE_CHANGE_US)
    for root in (ox, tmp_path / "boreas"):
        for f in (root / "radar").iterdir():
            f.unlink()
        (root / "radar").rmdir()
        (root / "radar").symlink_to(root / "radar")
    with pytest.raises(DataError, match="ox/radar is not a readable folder of scans: Too many"):
        open_sequence(ox)
    with pytest.raises(DataError, match="cannot read the scan folder .*boreas/radar: Too many"):
        open_sequence(tmp_path / "boreas", format="boreas")
    with pytest.raises(DataError, match="boreas: not a recognised sequence"):
        open_sequence(tmp_path / "boreas")
