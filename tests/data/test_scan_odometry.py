"""Odometry estimated from the radar scans (lookaround.data.scan_odometry): known shifts,
a simulated drive with stops against its true path, the real Oxford scans against
Oxford's radar odometry, and the command."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import fourier_shift

from lookaround.app.cli import run
from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length
from lookaround.data import open_sequence
from lookaround.data.odometry import read_travelled, save_odometry, sequence_travelled, travelled
from lookaround.data.scan_odometry import (
    ScanOdometryConfig,
    estimate_poses,
    phase_correlation,
    sequence_scan_odometry,
)
from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, simulate


@pytest.mark.parametrize("shift", [(3.0, -7.0), (-0.4, 2.3), (10.25, 0.0)])
def test_phase_correlation_finds_a_known_shift(shift):
    rng = np.random.default_rng(0)
    a = rng.normal(size=(64, 96))
    b = np.real(np.fft.ifft2(fourier_shift(np.fft.fft2(a), shift)))
    found, height = phase_correlation(a, b)
    np.testing.assert_allclose(found, shift, atol=0.15)
    assert height > 0.5
    _, low = phase_correlation(a, rng.normal(size=a.shape))
    assert low < 0.2


def test_phase_correlation_searches_only_the_shifts_allowed():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(64, 64))
    b = np.roll(a, (20, 0), axis=(0, 1)) + 0.5 * np.roll(a, (2, 1), axis=(0, 1))
    assert np.allclose(phase_correlation(a, b)[0], (20, 0), atol=0.2)
    assert np.allclose(phase_correlation(a, b, (5, 5))[0], (2, 1), atol=0.3)


@pytest.fixture(scope="module")
def drive():
    """A small simulated day: it stands still at the start and at some turns."""
    config = SimulationConfig(
        seed=6,
        n_days=1,
        city=CityConfig(blocks_x=2, blocks_y=2),
        route=RouteConfig(n_edges=2, retrace_edges=0),
    )
    return next(iter(simulate(config)))


def test_a_simulated_drive_is_measured_within_two_percent_and_stops_add_nothing(drive):
    poses = estimate_poses(
        ((drive.scan(i), drive.azimuths(i)) for i in range(len(drive))),
        float(drive.range_resolution),
    )
    truth = np.maximum.accumulate(arc_length(drive.poses[:, :2]))
    found = travelled(poses)
    assert truth[-1] > 100
    assert abs(found[-1] - truth[-1]) < 0.02 * truth[-1]
    still = np.diff(truth) < 1e-3
    assert still.sum() > 10
    assert np.diff(found)[still].sum() < 0.5  # metres over every stationary scan
    turned = np.unwrap(drive.poses[:, 2])
    assert abs(np.unwrap(poses[:, 2])[-1] - (turned[-1] - turned[0])) < math.radians(3)


def test_a_scan_from_elsewhere_does_not_throw_the_odometry_off(drive):
    """One moving scan replaced by one from the far side of the drive: registered against
    the keyframe it finds a wrong peak metres away; refused, it moves on as the scan
    before it did, and the distance stays within 2 %."""
    n = len(drive)
    truth = np.maximum.accumulate(arc_length(drive.poses[:, :2]))
    moving = np.flatnonzero(np.diff(truth) > 0.5)
    swapped, elsewhere = moving[len(moving) // 4], (moving[len(moving) // 4] + n // 2) % n

    def scans():
        for i in range(n):
            j = elsewhere if i == swapped else i
            yield drive.scan(j), drive.azimuths(j)

    def longest_step(poses):
        return np.hypot(*np.diff(poses[:, :2], axis=0).T).max()

    ungated = ScanOdometryConfig(max_step=1e6, max_step_turn=1e6)
    assert longest_step(estimate_poses(scans(), float(drive.range_resolution), ungated)) > 5.0
    poses = estimate_poses(scans(), float(drive.range_resolution))
    assert longest_step(poses) < ScanOdometryConfig().max_step
    assert abs(travelled(poses)[-1] - truth[-1]) < 0.02 * truth[-1]


def test_the_real_oxford_scans_agree_with_oxford_radar_odometry(shared_data):
    """11 real scans, 19.4 m by Oxford's radar odometry (gt/radar_odometry.csv)."""
    seq = open_sequence(shared_data / "oxford-tiny")
    found = travelled(sequence_scan_odometry(seq))
    oxford = sequence_travelled(seq)
    assert abs(found[-1] - oxford[-1]) < 0.05 * oxford[-1]
    np.testing.assert_allclose(np.diff(found), np.diff(oxford), atol=0.3)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("size", 0, "size must be >= 1"),
        ("deadband", -1.0, "deadband must be a positive number"),
        ("keyframe_distance", math.nan, "keyframe_distance must be a positive number"),
        ("deadband", 5.0, r"deadband \(5.0 m\) must be below keyframe_distance"),
        ("max_step", 0.0, "max_step must be a positive number"),
        ("max_step_turn", math.inf, "max_step_turn must be a positive number"),
    ],
)
def test_bad_settings_are_named(field, value, message):
    with pytest.raises(InputError, match=message):
        ScanOdometryConfig(**{field: value})


def test_no_scans_and_bad_poses_are_refused(tmp_path):
    with pytest.raises(InputError, match="no scans to estimate odometry from"):
        estimate_poses([], 0.3)
    with pytest.raises(InputError, match="range_resolution must be positive"):
        estimate_poses([], 0.0)
    with pytest.raises(InputError, match=r"finite \(N, 3\) x y yaw"):
        save_odometry(np.full((3, 3), np.nan), tmp_path / "o.txt")


def test_the_odometry_command_writes_what_the_spaced_searches_read(drive, tmp_path, capsys):
    """The simulated day written in the Oxford layout: its file round trips through
    read_travelled, and agrees with the simulator's own odometry within 2 %."""
    from lookaround.sim.traversal import write_simulated

    day = write_simulated(drive, tmp_path / "day")
    out = tmp_path / "odometry.txt"
    assert run(["odometry", str(day), "--out", str(out)]) == 0
    assert "m travelled" in capsys.readouterr().err
    found = read_travelled(out, len(drive), "--map-odometry")
    own = sequence_travelled(open_sequence(day))
    assert abs(found[-1] - own[-1]) < 0.02 * own[-1]
    poses = np.loadtxt(out)
    save_odometry(poses, tmp_path / "odometry.npy")  # the same poses, as .npy
    np.testing.assert_array_equal(np.load(tmp_path / "odometry.npy"), poses)
    assert run(["odometry", str(day), "--out", str(day / "radar.timestamps")]) == 1
