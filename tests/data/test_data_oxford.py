"""Oxford Radar RobotCar layout: real samples, the writer's round trip, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from lookaround.data import DataError, open_sequence, read_oxford_odometry, write_oxford
from lookaround.data.oxford import encode_scan
from lookaround.data.png import write_gray_png


@pytest.fixture(scope="module")
def tiny(shared_data):
    return open_sequence(shared_data / "oxford-tiny")


def test_real_scans_decode_with_header_facts(tiny, shared_data):
    names = sorted((shared_data / "oxford-tiny" / "radar").glob("*.png"))
    assert len(tiny) == len(names) == 11
    assert tiny.format == "oxford" and tiny.range_resolution == 0.0432
    for i, path in enumerate(names):
        scan = tiny.read(i)
        assert scan.power.shape == (400, 3768) and scan.power.dtype == np.float32
        assert tiny.timestamps[i] == int(path.stem) == scan.row_timestamps[0]
        np.testing.assert_allclose(np.diff(scan.azimuths), 2 * np.pi / 400, atol=1e-12)
        assert scan.valid.all()
        raw = np.asarray(Image.open(path))[:, 11:]
        np.testing.assert_array_equal(np.rint(scan.power * 255).astype(np.uint8), raw)


def test_real_odometry_chain_reproduces_the_kitti_ground_truth(shared_data):
    routes = shared_data / "oxford-routes"
    name = "2019-01-10-11-46-21-radar-oxford-10k"
    seq = open_sequence(routes / name)
    gt = open_sequence(routes / "poses" / f"{name}_gt.txt.gz")
    assert (len(seq), len(gt)) == (8867, 8865)
    # the KITTI file lists the odometry's source scans: scans 1..8865; scan 0 is the
    # origin and the last scan has no odometry (within the format's end slack)
    np.testing.assert_allclose(seq.poses[0], 0.0)
    np.testing.assert_allclose(seq.poses[1:-1, :2], gt.poses[:, :2], atol=1e-6)
    np.testing.assert_allclose(seq.poses[1:-1, 2], gt.poses[:, 2], atol=1e-9)
    assert np.isnan(seq.poses[-1]).all()
    assert seq.trajectory.distance_driven() == pytest.approx(9025, abs=5)


def test_odometry_sign_convention_is_converted(shared_data):
    csv = shared_data / "oxford-routes" / "2019-01-10-11-46-21-radar-oxford-10k" / "gt"
    rows = np.loadtxt(csv / "radar_odometry.csv", delimiter=",", skiprows=1, max_rows=1)
    _, poses = read_oxford_odometry(csv / "radar_odometry.csv")
    # first step: Oxford y right / yaw clockwise -> lookaround y left / yaw counter-clockwise
    np.testing.assert_allclose(poses[1], [rows[2], -rows[3], -rows[7]], atol=1e-15)


def test_real_gps_poses_agree_with_odometry_distance(tiny, shared_data):
    gps = open_sequence(shared_data / "oxford-tiny", poses="gps")
    assert gps.pose_source == "gps" and np.isnan(gps.poses[:, 2]).all()
    assert 5.7e6 < gps.poses[0, 1] < 5.8e6  # UTM northing, zone 30U
    odo = tiny.trajectory.distance_driven()
    assert gps.trajectory.distance_driven() == pytest.approx(odo, rel=0.15)


@pytest.mark.parametrize("pooling", ["mean", "max"])
def test_iterating_in_two_processes_matches_one(tiny, pooling):
    small = tiny.with_options(downsample=8, pooling=pooling)
    serial = list(small.iter_scans(indices=range(4)))
    parallel = list(small.iter_scans(indices=range(4), workers=2, chunksize=1))
    assert len(parallel) == 4
    for a, b in zip(serial, parallel, strict=True):
        np.testing.assert_array_equal(a, b)
    assert serial[0].shape == (400, 471) and small.range_resolution == pytest.approx(0.3456)


# --- the writer ----------------------------------------------------------------------


def make_sequence(root, n=6, n_az=40, n_bins=90, seed=0, poses=True):
    rng = np.random.default_rng(seed)
    ts = 1_547_131_046_000_000 + np.arange(n, dtype=np.int64) * 250_000
    scans = rng.integers(0, 256, (n, n_az, n_bins), dtype=np.uint8)
    xy = np.cumsum(rng.normal(0, 2, (n, 2)), axis=0)
    p = np.column_stack([xy, np.cumsum(rng.normal(0, 0.1, n))]) if poses else None
    write_oxford(root, ts, iter(scans), poses=p)
    return ts, scans, p


def test_writer_round_trip(tmp_path):
    root = tmp_path / "sim-0"
    ts, scans, poses = make_sequence(root)
    seq = open_sequence(root)
    assert seq.name == "sim-0" and seq.format == "oxford" and seq.pose_source == "odometry"
    np.testing.assert_array_equal(seq.timestamps, ts)
    assert (seq.n_azimuths, seq.n_bins) == (40, 90)
    for i in range(len(ts)):
        scan = seq.read(i)
        np.testing.assert_array_equal(np.rint(scan.power * 255).astype(np.uint8), scans[i])
        np.testing.assert_allclose(scan.azimuths, np.arange(40) * 2 * np.pi / 40, atol=2e-3)
        assert scan.row_timestamps[0] == ts[i] and np.all(np.diff(scan.row_timestamps) > 0)
    # poses come back in the frame of the first scan
    from lookaround.core.geometry import compose, inverse

    expected = compose(inverse(poses[0]), poses)
    np.testing.assert_allclose(seq.poses, expected, atol=1e-9)


def test_writer_quantises_float_power(tmp_path):
    ts = np.array([10, 20], dtype=np.int64)
    power = np.linspace(0, 1, 2 * 8 * 16).reshape(2, 8, 16)
    write_oxford(tmp_path / "f", ts, power)
    seq = open_sequence(tmp_path / "f")
    np.testing.assert_allclose(seq.scan(1), power[1], atol=0.5 / 255 + 1e-7)
    assert seq.pose_source == "none" and np.isnan(seq.poses).all()


def test_writer_rejects_a_scan_count_mismatch(tmp_path):
    with pytest.raises(DataError, match="2 scans for 3 timestamps"):
        write_oxford(tmp_path / "x", np.array([1, 2, 3]), np.zeros((2, 4, 5), np.uint8))


def test_dropped_azimuth_is_regridded_and_flagged(tmp_path):
    root = tmp_path / "drop"
    ts, scans, _ = make_sequence(root, n=2, poses=False)
    image = encode_scan(scans[1], int(ts[1]), 250_000)
    write_gray_png(np.delete(image, 17, axis=0), root / "radar" / f"{ts[1]}.png")
    scan = open_sequence(root).read(1)
    assert scan.power.shape == (40, 90)
    assert np.flatnonzero(~scan.valid).tolist() == [17]
    got = np.rint(scan.power * 255)
    keep = np.arange(40) != 17
    np.testing.assert_array_equal(got[keep], scans[1][keep])
    np.testing.assert_allclose(
        got[17], (scans[1][16].astype(float) + scans[1][18]) / 2, atol=0.5 + 1e-9
    )
    np.testing.assert_allclose(np.diff(scan.azimuths), 2 * np.pi / 40, atol=2e-3)
    assert scan.row_timestamps[16] < scan.row_timestamps[17] < scan.row_timestamps[18]


# --- bad input -----------------------------------------------------------------------


def test_truncated_png_names_the_file(tmp_path):
    root = tmp_path / "t"
    ts, _, _ = make_sequence(root, n=3, poses=False)
    path = root / "radar" / f"{ts[2]}.png"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    seq = open_sequence(root)
    with pytest.raises(DataError, match=rf"{path.name}.*truncated or corrupt"):
        seq.scan(2)


def test_non_png_file_names_the_file(tmp_path):
    root = tmp_path / "n"
    ts, _, _ = make_sequence(root, n=3, poses=False)
    path = root / "radar" / f"{ts[1]}.png"
    path.write_text("not an image")
    with pytest.raises(DataError, match=rf"{path.name} is not a PNG"):
        open_sequence(root).scan(1)


def test_wrong_width_names_the_file(tmp_path):
    root = tmp_path / "w"
    ts, scans, _ = make_sequence(root, n=3, poses=False)
    wide = encode_scan(np.zeros((40, 91), np.uint8), int(ts[2]), 250_000)
    write_gray_png(wide, root / "radar" / f"{ts[2]}.png")
    seq = open_sequence(root)
    seq.scan(1)
    with pytest.raises(DataError, match=rf"{ts[2]}.png: wrong width 102 columns, expected 101"):
        seq.scan(2)


def test_missing_timestamps(tmp_path):
    root = tmp_path / "m"
    make_sequence(root, n=2, poses=False)
    (root / "radar.timestamps").unlink()
    with pytest.raises(DataError, match=r"missing timestamps: .*radar\.timestamps not found"):
        open_sequence(root)
    (root / "radar.timestamps").write_text("")
    with pytest.raises(DataError, match="is empty"):
        open_sequence(root)


def test_non_monotonic_timestamps(tmp_path):
    root = tmp_path / "nm"
    ts, _, _ = make_sequence(root, n=4, poses=False)
    lines = [f"{t} 1" for t in ts[[0, 2, 1, 3]]]
    (root / "radar.timestamps").write_text("\n".join(lines) + "\n")
    with pytest.raises(
        DataError,
        match=r"radar\.timestamps: timestamps are not increasing: "
        r"entry 2",
    ):
        open_sequence(root)


def test_listed_scan_without_file(tmp_path):
    root = tmp_path / "lf"
    ts, _, _ = make_sequence(root, n=4, poses=False)
    (root / "radar" / f"{ts[3]}.png").unlink()
    with pytest.raises(DataError, match=rf"1 of the 4 scans .* no file \(first: {ts[3]}.png\)"):
        open_sequence(root)


def test_odometry_that_does_not_cover_the_scans(tmp_path):
    root = tmp_path / "o"
    make_sequence(root, n=8)
    odometry = root / "gt" / "radar_odometry.csv"
    lines = odometry.read_text().splitlines()
    odometry.write_text("\n".join(lines[:4]) + "\n")  # header + 3 links: scans 0..3 of 8
    with pytest.raises(
        DataError,
        match=r"radar_odometry\.csv does not cover the scans: it "
        r"reaches scans 0\.\.3 of 8",
    ):
        open_sequence(root)
    seq = open_sequence(root, strict_poses=False)
    assert np.isfinite(seq.poses[:4]).all() and np.isnan(seq.poses[4:]).all()
    # one missing last link is the dataset's normal case
    odometry.write_text("\n".join(lines[:-1]) + "\n")
    assert np.isnan(open_sequence(root).poses[-1]).all()


def test_odometry_of_another_time_covers_nothing(tmp_path):
    root = tmp_path / "o2"
    make_sequence(root, n=3)
    odometry = root / "gt" / "radar_odometry.csv"
    text = odometry.read_text().replace("15471310", "15471320")
    odometry.write_text(text)
    with pytest.raises(DataError, match="reach none of the 3 scans"):
        open_sequence(root)


def test_broken_odometry_chain(tmp_path):
    root = tmp_path / "b"
    make_sequence(root, n=5)
    odometry = root / "gt" / "radar_odometry.csv"
    lines = odometry.read_text().splitlines()
    del lines[2]
    odometry.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"odometry chain broken at row 2"):
        open_sequence(root)


@pytest.mark.parametrize("value", ["nan", "inf", "-Infinity"])
def test_a_non_finite_odometry_value_names_the_file_and_line(tmp_path, value):
    root = tmp_path / "nf"
    make_sequence(root, n=5)
    odometry = root / "gt" / "radar_odometry.csv"
    lines = odometry.read_text().splitlines()
    fields = lines[3].split(",")
    fields[2] = value  # x of the third link, on line 4 of the file
    lines[3] = ",".join(fields)
    odometry.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"radar_odometry\.csv, line 4: x is -?(nan|inf): pose "
                       "and odometry values must be finite"):  # fmt: skip
        open_sequence(root)
    fields[2] = "0.5e"
    lines[3] = ",".join(fields)
    odometry.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"line 4: column 'x' has a non-numeric value '0.5e'"):
        open_sequence(root)


def test_explicit_pose_source_without_its_file(tmp_path):
    root = tmp_path / "p"
    make_sequence(root, n=2)
    with pytest.raises(DataError, match=r"pose file not found: .*ins\.csv"):
        open_sequence(root, poses="ins")


# --- corrupt scans are refused, not filled in ------------------------------------------


def _rewrite(root, ts, i, image):
    path = root / "radar" / f"{ts[i]}.png"
    write_gray_png(image, path)
    return path


def test_a_one_row_scan_is_refused_naming_the_file(tmp_path):
    root = tmp_path / "one"
    ts, scans, _ = make_sequence(root, n=3, poses=False)
    image = encode_scan(scans[1], int(ts[1]), 250_000)
    path = _rewrite(root, ts, 1, image[:1])
    seq = open_sequence(root)
    seq.scan(0)
    with pytest.raises(DataError, match=rf"{path.name}: only 1 of the 40 azimuths are valid"):
        seq.scan(1)


def test_zeroed_row_headers_are_refused(tmp_path):
    root = tmp_path / "zero"
    ts, scans, _ = make_sequence(root, n=3, poses=False)
    image = encode_scan(scans[2], int(ts[2]), 250_000)
    image[:, :11] = 0
    path = _rewrite(root, ts, 2, image)
    with pytest.raises(DataError, match=rf"{path.name}: row headers are not a sweep: all 40 "
                       "rows have the timestamp 0"):  # fmt: skip
        open_sequence(root).scan(2)
    # the first scan's headers give the sequence its shape: refused as it opens
    _rewrite(root, ts, 0, image)
    with pytest.raises(DataError, match=rf"{ts[0]}.png: cannot infer the azimuth count"):
        open_sequence(root)


def test_rows_out_of_order_or_past_a_turn_are_refused(tmp_path):
    root = tmp_path / "order"
    ts, scans, _ = make_sequence(root, n=2, poses=False)
    image = encode_scan(scans[1], int(ts[1]), 250_000)
    swapped = image.copy()
    swapped[[3, 30], 8:10] = image[[30, 3], 8:10]  # two rows' angles exchanged
    _rewrite(root, ts, 1, swapped)
    with pytest.raises(DataError, match="encoder counts go round 2.* turns"):
        open_sequence(root).scan(1)
    past = image.copy()
    past[5, 8:10] = np.array([6000], "<u2").view(np.uint8)
    _rewrite(root, ts, 1, past)
    with pytest.raises(DataError, match="row 5 has encoder count 6000, past a full turn"):
        open_sequence(root).scan(1)
    late = image.copy()
    late[7, :8] = np.array([ts[1] + 10**9], "<i8").view(np.uint8)  # row 8 is then "before" 7
    _rewrite(root, ts, 1, late)
    with pytest.raises(DataError, match="row 8's timestamp .* is before row 7's"):
        open_sequence(root).scan(1)


def test_every_other_row_missing_is_another_sweep(tmp_path):
    root = tmp_path / "half"
    ts, scans, _ = make_sequence(root, n=2, poses=False)
    image = encode_scan(scans[1], int(ts[1]), 250_000)
    _rewrite(root, ts, 1, image[::2])
    with pytest.raises(DataError, match="encoder steps give 20 azimuths per turn, the "
                       "sequence's first scan 40"):  # fmt: skip
        open_sequence(root, min_valid=0.0).scan(1)


def test_half_the_rows_missing_needs_an_explicit_lower_min_valid(tmp_path):
    root = tmp_path / "half"
    ts, scans, _ = make_sequence(root, n=2, poses=False)
    image = encode_scan(scans[1], int(ts[1]), 250_000)
    _rewrite(root, ts, 1, image[:20])
    with pytest.raises(DataError, match=r"only 20 of the 40 azimuths are valid .* min_valid "
                       r"= 0.9 of them \(36\)"):  # fmt: skip
        open_sequence(root).scan(1)
    scan = open_sequence(root, min_valid=0.5).read(1)
    assert scan.valid.tolist() == [True] * 20 + [False] * 20
    np.testing.assert_array_equal(np.rint(scan.power[:20] * 255), scans[1][:20])
    with pytest.raises(DataError, match="min_valid must be a fraction in"):
        open_sequence(root, min_valid=1.5)


def test_rows_flagged_invalid_count_against_min_valid(tmp_path):
    root = tmp_path / "flag"
    ts, scans, _ = make_sequence(root, n=2, poses=False)
    image = encode_scan(scans[1], int(ts[1]), 250_000)
    image[:5, 10] = 0  # 35 of 40 measured: 87.5 %
    _rewrite(root, ts, 1, image)
    with pytest.raises(DataError, match="only 35 of the 40"):
        open_sequence(root).scan(1)
    assert open_sequence(root, min_valid=0.85).read(1).valid.sum() == 35


@settings(max_examples=40, deadline=None)
@given(drop=st.sets(st.integers(0, 39), max_size=12))
def test_a_scan_loads_exactly_when_enough_azimuths_remain(tmp_path_factory, drop):
    root = tmp_path_factory.mktemp("drop") / "s"
    ts, scans, _ = make_sequence(root, n=2, poses=False)
    image = encode_scan(scans[1], int(ts[1]), 250_000)
    _rewrite(root, ts, 1, np.delete(image, sorted(drop), axis=0))
    seq = open_sequence(root)
    if 40 - len(drop) >= 36:
        scan = seq.read(1)
        assert sorted(np.flatnonzero(~scan.valid)) == sorted(drop)
        keep = np.setdiff1d(np.arange(40), sorted(drop))
        np.testing.assert_array_equal(np.rint(scan.power[keep] * 255), scans[1][keep])
    else:
        with pytest.raises(DataError, match=f"only {40 - len(drop)} of the 40"):
            seq.read(1)


def test_real_scans_pass_the_sweep_checks_with_margin(tiny):
    for i in range(len(tiny)):
        assert tiny.read(i).valid.sum() == 400
