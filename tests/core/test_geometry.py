"""SE(2) algebra, odometry chaining, path registration and distance matrices."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lookaround.core.errors import InputError
from lookaround.core.geometry import (
    chain_odometry,
    compose,
    densify_path,
    distance_matrix,
    even_path,
    inverse,
    path_length,
    register_paths,
    relative_motions,
    resample_path,
    transform_points,
    wrap_angle,
)

coord = st.floats(-1e3, 1e3, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
pose = st.tuples(coord, coord, angle).map(np.array)


def as_matrix(p: np.ndarray) -> np.ndarray:
    c, s = np.cos(p[2]), np.sin(p[2])
    return np.array([[c, -s, p[0]], [s, c, p[1]], [0, 0, 1]])


def same_pose(a: np.ndarray, b: np.ndarray, atol: float = 1e-6) -> bool:
    return np.allclose(a[:2], b[:2], atol=atol) and abs(wrap_angle(a[2] - b[2])) < 1e-9


@given(pose, pose)
def test_compose_matches_homogeneous_matrices(a, b):
    expected = as_matrix(a) @ as_matrix(b)
    np.testing.assert_allclose(as_matrix(compose(a, b)), expected, atol=1e-8)


@given(pose, pose, pose)
def test_compose_is_associative(a, b, c):
    assert same_pose(compose(compose(a, b), c), compose(a, compose(b, c)))


@given(pose)
def test_inverse_undoes_compose(a):
    assert same_pose(compose(a, inverse(a)), np.zeros(3))
    assert same_pose(compose(inverse(a), a), np.zeros(3))
    assert same_pose(inverse(inverse(a)), a)


@given(pose, arrays(np.float64, (5, 2), elements=coord))
def test_transform_points_agrees_with_compose(a, xy):
    as_poses = np.column_stack([xy, np.zeros(5)])
    np.testing.assert_allclose(transform_points(a, xy), compose(a, as_poses)[:, :2], atol=1e-8)


@settings(max_examples=50)
@given(arrays(np.float64, (20, 3), elements=st.floats(-5, 5, allow_nan=False)))
def test_chain_and_relative_motions_round_trip(rel):
    rel[:, 2] = wrap_angle(rel[:, 2])
    poses = chain_odometry(rel)
    sequential = [np.zeros(3)]
    for r in rel:
        sequential.append(compose(sequential[-1], r))
    np.testing.assert_allclose(poses[:, :2], np.array(sequential)[:, :2], atol=1e-8)
    back = relative_motions(poses)
    np.testing.assert_allclose(back[:, :2], rel[:, :2], atol=1e-8)
    np.testing.assert_allclose(wrap_angle(back[:, 2] - rel[:, 2]), 0, atol=1e-9)


def test_chain_odometry_known_square():
    # four 10 m legs, each followed by a left turn: back to the start, facing the start way
    rel = np.array([[10.0, 0.0, np.pi / 2]] * 4)
    poses = chain_odometry(rel)
    np.testing.assert_allclose(
        poses[:, :2], [[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]], atol=1e-9
    )
    assert abs(wrap_angle(poses[-1, 2])) < 1e-12
    assert path_length(poses) == pytest.approx(40.0)


def test_chain_odometry_from_a_start_pose():
    start = np.array([5.0, -2.0, np.pi])
    poses = chain_odometry(np.array([[1.0, 0.0, 0.0]]), start)
    np.testing.assert_allclose(poses[1], [4.0, -2.0, -np.pi], atol=1e-12)


def test_resample_path_spacing_and_stops():
    xy = np.column_stack([np.r_[np.zeros(50), np.linspace(0, 100, 1001)], np.zeros(1051)])
    idx = resample_path(xy, 10.0)
    assert idx[0] == 0
    assert len(idx) == 11  # 0, 10, ..., 100 m: the stationary scans collapse to one
    assert np.all(np.diff(xy[idx, 0]) >= 9.9)


def test_register_paths_recovers_a_known_offset_despite_outliers():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 4000)  # a dense target (0.6 m): point-to-point ICP
    target = np.column_stack([300 * np.cos(t) + 50 * np.cos(3 * t), 200 * np.sin(t)])
    T_true = np.array([12.0, -7.0, 0.08])
    source = transform_points(inverse(T_true), target[::30]) + rng.normal(0, 0.3, (134, 2))
    source[:10] += 80.0  # a detour the target never drove
    reg = register_paths(source, target, scale=5.0)
    np.testing.assert_allclose(reg.T_target_source[:2], T_true[:2], atol=0.3)
    assert reg.T_target_source[2] == pytest.approx(T_true[2], abs=2e-3)
    assert np.median(reg.residuals) < 1.0
    assert 0.85 < reg.inlier_fraction < 0.95  # the detour stays out


def test_distance_matrix_float32_matches_float64_in_blocks():
    rng = np.random.default_rng(1)
    a, b = rng.uniform(-500, 500, (5000, 3)), rng.uniform(-500, 500, (70, 2))
    d64 = distance_matrix(a, b)
    d32 = distance_matrix(a, b, dtype=np.float32)
    assert d32.dtype == np.float32 and d32.shape == (5000, 70)
    np.testing.assert_allclose(d32, d64, rtol=1e-6)
    np.testing.assert_allclose(d64[4321, 17], np.hypot(*(a[4321, :2] - b[17])))


def test_bad_poses_are_rejected():
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        compose(np.zeros(2), np.zeros(3))
    with pytest.raises(InputError, match="relative motions"):
        chain_odometry(np.zeros(3))


def test_densify_path_splits_long_steps_and_keeps_vertices():
    xy = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.5], [np.nan, np.nan], [3.0, 2.5]])
    dense = densify_path(xy, 1.0)
    np.testing.assert_allclose(dense[:4], [[0, 0], [1, 0], [2, 0], [3, 0]])
    assert np.hypot(*np.diff(dense, axis=0).T).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(dense[-1], [3.0, 2.5])
    assert {(3.0, 0.5)} <= {tuple(p) for p in dense}


def test_even_path_collapses_stops_and_fills_gaps():
    x = np.r_[np.linspace(0, 20, 81), np.full(50, 20.0), np.linspace(20, 30, 41), 45.0, 50.0]
    xy = np.column_stack([x, np.zeros_like(x), np.ones_like(x)])  # poses: yaw ignored
    even = even_path(xy, 2.0)
    assert even.shape == (27, 2)  # 0, 2, ..., 30 m, then the 15 m and 5 m gaps filled
    np.testing.assert_allclose(even[:16, 0], np.arange(0.0, 31.0, 2.0))
    steps = np.diff(even[:, 0])
    assert steps.min() > 1.5 and steps.max() <= 2.0 + 1e-12  # the stop leaves no repeats
    np.testing.assert_allclose(even[[0, -1]], [[0.0, 0.0], [50.0, 0.0]])
    assert np.all(even[:, 1] == 0.0)


def test_travel_headings_follow_the_path_and_its_stops():
    from lookaround.core.geometry import arc_length, travel_headings

    east = np.stack([np.arange(0.0, 20.0, 0.5), np.zeros(40)], axis=1)
    stop = np.repeat(east[-1:], 10, axis=0)  # standing still at the corner
    north = east[-1] + np.stack([np.zeros(40), np.arange(0.5, 20.5, 0.5)], axis=1)
    path = np.concatenate([east, stop, north, [[np.nan, np.nan]]])
    heading = travel_headings(path, baseline=2.0)
    np.testing.assert_allclose(heading[:30], 0.0, atol=1e-12)  # > 2 m before the corner
    np.testing.assert_allclose(heading[56:89], np.pi / 2, atol=1e-12)
    np.testing.assert_allclose(heading[40:50], np.pi / 4, atol=1e-12)  # the stop: the chord
    assert np.isnan(heading[-1])
    backwards = travel_headings(path[-2::-1], baseline=2.0)[::-1]
    np.testing.assert_allclose(wrap_angle(backwards - heading[:-1] - np.pi), 0, atol=1e-9)
    along = arc_length(path)
    assert along[39] == along[49] == 19.5 and np.isnan(along[-1]) and along[-2] == 39.5
    assert np.isnan(travel_headings(east[:3])).all()  # shorter than the baseline
    with pytest.raises(InputError, match="baseline"):
        travel_headings(east, baseline=0.0)
