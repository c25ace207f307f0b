"""Distance travelled by the vehicle's own odometry (lookaround.data.odometry), and the
spaced search from the command line."""

from __future__ import annotations

import numpy as np
import pytest

from lookaround.app.cli import run
from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length
from lookaround.data import open_sequence, write_kitti_poses, write_oxford
from lookaround.data.odometry import read_travelled, sequence_travelled, travelled
from lookaround.experiment.traversals import traversal_travelled
from lookaround.match import SearchConfig, load_matches, match_descriptors
from lookaround.sim import SimulationConfig, simulate


def route(n):
    """``(n, 3)`` poses along a curve, with a stop of 10 scans."""
    s = np.concatenate([np.arange(20) * 2.0, np.full(10, 38.0), 40 + np.arange(n - 30) * 1.5])
    return np.column_stack([s, np.sin(s / 20) * 5, np.zeros(n)])


def test_unknown_odometry_counts_as_no_movement():
    xy = np.array([[np.nan, np.nan], [0, 0], [3, 4], [3, 4], [np.nan, np.nan]])
    np.testing.assert_allclose(travelled(xy), [0, 0, 5, 5, 5])


def test_an_oxford_folder_travels_its_radar_odometry(tmp_path):
    poses = route(60)
    timestamps = 1_500_000_000_000_000 + np.arange(60) * 250_000
    write_oxford(tmp_path / "seq", timestamps, [np.zeros((8, 16))] * 60, poses=poses)
    sequence = open_sequence(tmp_path / "seq")
    found = sequence_travelled(sequence)
    np.testing.assert_allclose(found, arc_length(poses), atol=1e-6)
    ins = open_sequence(tmp_path / "seq", poses="none")  # read from the file all the same
    np.testing.assert_array_equal(sequence_travelled(ins), found)
    np.testing.assert_array_equal(read_travelled(tmp_path / "seq", 60, "--map-odometry"), found)


def test_a_format_without_odometry_is_an_error_naming_the_option(tmp_path):
    write_kitti_poses(tmp_path / "gt.txt", route(40))
    sequence = open_sequence(tmp_path / "gt.txt")
    with pytest.raises(InputError, match="^spacing: gt is a KITTI poses sequence, which records"):
        sequence_travelled(sequence)
    with pytest.raises(InputError, match=r"traversal 3: searches \(lay-spaced\): gt is a KITTI"):
        traversal_travelled(3, sequence, "searches (lay-spaced)")
    with pytest.raises(InputError, match="--query-odometry: .* has odometry for 40 scans, not 41"):
        read_travelled(tmp_path / "gt.txt", 41, "--query-odometry")


def test_a_simulated_day_travels_its_noisy_odometry_not_the_ground_truth():
    day = simulate(SimulationConfig(seed=0, n_days=1))[0]
    found = traversal_travelled(0, day, "searches")
    true = arc_length(day.poses)
    assert not np.array_equal(found, true)
    # per-step noise of 1 %: the distance travelled drifts far less than that
    assert abs(found[-1] / true[-1] - 1) < 0.01


def test_cli_match_with_a_spaced_search(tmp_path, capsys):
    rng = np.random.default_rng(0)
    codes = rng.normal(size=(400, 8))
    map_s = np.arange(0, 380, 2.0)
    query_s = 4 + np.concatenate(
        [np.arange(0, 100, 2.0), np.full(60, 100.0), np.arange(100, 300, 2.0)]
    )
    np.save(
        tmp_path / "map.npy", codes[map_s.astype(int)] + 0.2 * rng.normal(size=(len(map_s), 8))
    )
    np.save(
        tmp_path / "query.npy",
        codes[query_s.astype(int)] + 0.2 * rng.normal(size=(len(query_s), 8)),
    )
    np.savetxt(tmp_path / "map_odometry.txt", np.column_stack([map_s, np.zeros_like(map_s)]))
    np.savetxt(tmp_path / "query_odometry.txt", np.column_stack([query_s, np.zeros_like(query_s)]))
    files = [str(tmp_path / "map.npy"), str(tmp_path / "query.npy"), "-o", str(tmp_path / "m.csv")]
    base = ["match", *files, "--search", "seqslam-spaced", "-W", "10", "-R", "6"]
    assert run(base) == 1
    assert "--map-odometry and --query-odometry" in capsys.readouterr().err
    odometry = ["--map-odometry", str(tmp_path / "map_odometry.txt")]
    odometry += ["--query-odometry", str(tmp_path / "query_odometry.txt"), "--spacing", "3"]
    assert run([*base, *odometry]) == 0
    matches = load_matches(tmp_path / "m.csv")
    direct = match_descriptors(
        np.load(tmp_path / "map.npy"),
        np.load(tmp_path / "query.npy"),
        SearchConfig(W=10, R=6, direction="forward", spacing=3.0),
        search="seqslam-spaced",
        odometry=(map_s - map_s[0], query_s - query_s[0]),  # from the first position
    )
    np.testing.assert_array_equal(matches.index, direct.index)
    stop = np.arange(50, 110)
    assert (np.abs(map_s[matches.index[stop]] - query_s[stop]) <= 3).all()
