"""Alignment of traversals: stops, synthetic known offsets, real Oxford ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from lookaround.core.geometry import compose, inverse, wrap_angle
from lookaround.data import DataError, Trajectory, align_traversals, open_sequence
from lookaround.data import stationary_segments as stops

PERIOD = 250_000


def route(lead_in: int = 0, seed: int = 0) -> Trajectory:
    """A closed 2 km loop at 10 m/s with a 5 s stop at its start, after ``lead_in`` scans
    of manoeuvring (15 m away) before reaching that start."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 2 * np.pi, 800, endpoint=False)
    xy = np.column_stack([300 * np.cos(s) + 40 * np.cos(3 * s), 250 * np.sin(s)])
    xy = np.concatenate([np.repeat(xy[:1], 20, axis=0), xy])  # 20 scans stopped
    if lead_in:
        approach = xy[0] + np.linspace(15, 0, lead_in, endpoint=False)[:, None] * [1, 1]
        xy = np.concatenate([approach, xy])
    xy = xy + rng.normal(0, 0.01, xy.shape)
    heading = np.arctan2(*np.gradient(xy, axis=0)[:, ::-1].T)
    ts = np.arange(len(xy), dtype=np.int64) * PERIOD
    return Trajectory(f"route-{seed}", ts, np.column_stack([xy, heading]), "synthetic")


def test_stationary_segments_known_answer():
    x = np.r_[np.arange(10.0), np.full(12, 10.0), 10 + np.arange(1, 6.0), np.full(3, 15.0)]
    traj = Trajectory("t", np.arange(len(x)) * PERIOD, np.column_stack([x, 0 * x, 0 * x]))
    # scans 10..21 stand still (11 steps = 2.75 s); the last 3 scans only 0.5 s: too short
    np.testing.assert_array_equal(stops(traj, stop_speed=0.2, stop_duration_s=2.0), [[10, 22]])


def test_align_recovers_a_known_offset_and_trims_to_the_common_stop():
    map_traj = route(seed=1)
    T_map_query = np.array([40.0, -25.0, 0.35])
    truth = route(lead_in=30, seed=2)
    query = truth.transformed(inverse(T_map_query))  # what the query's own odometry says
    result = align_traversals(map_traj, [query])
    (a,) = result.alignments
    np.testing.assert_allclose(a.T_map_query[:2], T_map_query[:2], atol=0.3)
    assert wrap_angle(a.T_map_query[2] - T_map_query[2]) == pytest.approx(0, abs=2e-3)
    assert a.common_point and result.map_start == 20 and a.query_start == 30 + 20
    assert np.median(a.residuals) < 0.2 and a.residuals.max() < 1.0
    np.testing.assert_allclose(a.aligned.poses[0, :2], result.map.poses[0, :2], atol=0.5)
    np.testing.assert_allclose(
        compose(a.T_map_query, query.poses[50])[:2], truth.poses[50, :2], atol=0.3
    )


def test_align_needs_positions():
    empty = Trajectory("e", np.array([0, 1]), np.full((2, 3), np.nan))
    with pytest.raises(DataError, match="e: fewer than two known positions"):
        align_traversals(route(), [empty])


def test_real_traversals_align_within_a_few_metres(shared_data):
    poses = shared_data / "oxford-routes" / "poses"
    map_traj = open_sequence(poses / "2019-01-10-11-46-21-radar-oxford-10k_gt.txt.gz").trajectory
    query = open_sequence(poses / "2019-01-10-12-32-52-radar-oxford-10k_gt.txt.gz").trajectory
    from scipy.spatial import cKDTree

    before, _ = cKDTree(map_traj.xy).query(query.xy[::20])
    result = align_traversals(map_traj, [query])
    (a,) = result.alignments
    assert a.common_point and result.map_start < 300 and a.query_start < 200
    assert np.median(before) > 10  # unaligned, the two days disagree by tens of metres
    assert np.median(a.residuals) < 1.0
    assert np.percentile(a.residuals, 90) < 2.0 and a.residuals.max() < 5.0
    assert a.aligned.distance_driven() > 8500  # over the whole route
