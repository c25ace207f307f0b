"""Routes of the simulator: the Oxford-like default route and recorded trajectories driven
exactly."""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import tomllib

from lookaround.app import cli
from lookaround.core.errors import InputError
from lookaround.data import Trajectory, open_sequence, write_kitti_poses
from lookaround.data.align import align_traversals
from lookaround.experiment.config import parse_experiment
from lookaround.sim import (
    CityConfig,
    RouteConfig,
    SimulationConfig,
    build_city_around,
    config_digest,
    simulate,
)
from lookaround.sim.route import expand_routes
from lookaround.sim.statistics import (
    OXFORD_ROUTES,
    relative_errors,
    reverse_revisit_fraction,
    route_statistics,
)
from lookaround.sim.traversal import write_simulated

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("LOOKAROUND_SHARED_DATA", ROOT.parent / "shared" / "data"))
ROUTES = SHARED / "oxford-routes" / "poses"
needs_routes = pytest.mark.skipif(not ROUTES.is_dir(), reason="no shared Oxford routes")


def curvy_poses(n: int = 400, shift: float = 0.0) -> np.ndarray:
    """``(n, 3)`` a 4 Hz drive along an S-shaped street, ``shift`` metres to the left."""
    t = np.linspace(0.0, 1.0, n)
    xy = np.column_stack([400 * t, 40 * np.sin(2 * np.pi * t)])
    tangent = np.gradient(xy, axis=0)
    yaw = np.arctan2(tangent[:, 1], tangent[:, 0])
    xy = xy + shift * np.column_stack([-np.sin(yaw), np.cos(yaw)])
    return np.column_stack([xy, yaw])


def test_a_kitti_route_is_driven_exactly(tmp_path):
    poses = curvy_poses()
    path = write_kitti_poses(tmp_path / "a_gt.txt", poses)
    (day,) = simulate(SimulationConfig(n_days=1, routes=(str(path),)))
    np.testing.assert_allclose(day.poses[:, :2], poses[:, :2], atol=1e-9)
    np.testing.assert_allclose(
        np.angle(np.exp(1j * (day.poses[:, 2] - poses[:, 2]))), 0, atol=1e-9
    )
    np.testing.assert_array_equal(day.timestamps, np.arange(len(poses)) * 250_000)
    assert not day.reversed_route and day.name.endswith("-a")


def test_a_sequence_folder_route_keeps_its_timestamps(tmp_path):
    small = SimulationConfig(seed=1, n_days=1, city=CityConfig(blocks_x=3, blocks_y=3),
                             route=RouteConfig(n_edges=4, retrace_edges=1))  # fmt: skip
    recorded = simulate(small)[0]
    folder = write_simulated(recorded, tmp_path / "recorded")
    (day,) = simulate(SimulationConfig(n_days=1, routes=(str(folder),)))
    seq = open_sequence(folder)
    np.testing.assert_array_equal(day.timestamps, recorded.timestamps)
    np.testing.assert_array_equal(day.poses, seq.poses)


def test_routes_are_aligned_to_the_first_rigidly(tmp_path):
    poses = curvy_poses()
    moved = poses.copy()
    c, s = np.cos(0.3), np.sin(0.3)
    moved[:, :2] = poses[:, :2] @ np.array([[c, s], [-s, c]]) + [25.0, -40.0]
    moved[:, 2] += 0.3
    a = write_kitti_poses(tmp_path / "a.txt", poses)
    b = write_kitti_poses(tmp_path / "b.txt", moved)
    days = simulate(SimulationConfig(n_days=2, routes=(str(a), str(b))))
    np.testing.assert_allclose(days[1].poses[:, :2], poses[:, :2], atol=0.05)
    kept = simulate(SimulationConfig(n_days=2, routes=(str(a), str(b)), align_routes=False))
    np.testing.assert_allclose(kept[1].poses[:, :2], moved[:, :2], atol=1e-9)


def test_traversals_of_one_road_see_the_same_buildings(tmp_path):
    a = write_kitti_poses(tmp_path / "a.txt", curvy_poses(400))
    b = write_kitti_poses(tmp_path / "b.txt", curvy_poses(300, shift=0.8))  # other speed
    config = SimulationConfig(n_days=2, routes=(str(a), str(b)), align_routes=False)
    one, two = simulate(config)
    alone = build_city_around([one.poses[:, :2]])
    walls = {tuple(w.ravel()) for w in alone.segments}
    assert all(tuple(w.ravel()) in walls for w in one.city.segments)  # b added none
    i = 200
    j = int(np.argmin(np.linalg.norm(two.poses[:, :2] - one.poses[i, :2], axis=1)))
    far = int(np.argmin(np.linalg.norm(two.poses[:, :2] - one.poses[40, :2], axis=1)))

    def structure(scan: np.ndarray) -> np.ndarray:  # less the range profile all scans share
        return (scan - scan.mean(axis=0)).ravel()

    def corr(other: np.ndarray) -> float:
        return float(np.corrcoef(structure(one.scan(i)), structure(other))[0, 1])

    same, different = corr(two.scan(j)), corr(two.scan(far))
    assert same > 0.1 and same > 3 * abs(different), (same, different)


def test_the_city_grows_along_new_roads_only():
    a = curvy_poses(400)[:, :2]
    crossing = np.column_stack([np.full(200, 200.0), np.linspace(-200, 200, 200)])
    both = build_city_around([a, crossing], seed=4)
    alone = build_city_around([a], seed=4)
    assert len(both.segments) > len(alone.segments) + 50
    middles = both.segments.mean(axis=1)
    road = np.concatenate([a, crossing])
    gap = np.min(np.linalg.norm(middles[:, None] - road[None], axis=2), axis=1)
    assert gap.min() > both.config.road_width / 2
    with pytest.raises(InputError, match="at least one route"):
        build_city_around([])


def test_a_traversal_a_lane_aside_keeps_the_facades_of_its_road():
    a = np.column_stack([np.linspace(0.0, 300.0, 151), np.zeros(151)])
    b = a + [0.0, 3.0]  # the same road driven a lane to the left (or a GPS error aside)
    alone = build_city_around([a], seed=2)
    both = build_city_around([a, b], seed=2)

    def walls(city):
        return {tuple(np.round(w.ravel(), 6)) for w in city.segments}

    assert walls(both) == walls(alone)
    side = both.segments.mean(axis=1)[:, 1]
    assert (side > 0).sum() > 20 and (side < 0).sum() > 20  # facades on both sides
    assert np.abs(side).min() > 2.5  # and none in either traversal's way


def write_text(path: Path, rows: np.ndarray) -> str:
    np.savetxt(path, rows)
    return str(path)


def kitti_rows(poses: np.ndarray) -> np.ndarray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    z, o = np.zeros(len(poses)), np.ones(len(poses))
    return np.column_stack([c, -s, z, poses[:, 0], s, c, z, poses[:, 1], z, z, o, z])


def test_bad_route_files_are_named(tmp_path):
    rows = kitti_rows(curvy_poses())
    short = write_text(tmp_path / "short.txt", rows[:3])
    nan_rows = rows.copy()
    nan_rows[17, 3] = np.nan
    with_nan = write_text(tmp_path / "nan.txt", nan_rows)
    unknown = tmp_path / "route.csv"
    unknown.write_text("x,y\n0,0\n1,1\n")
    small = SimulationConfig(seed=1, n_days=1, city=CityConfig(blocks_x=3, blocks_y=3),
                             route=RouteConfig(n_edges=4, retrace_edges=1))  # fmt: skip
    folder = write_simulated(simulate(small)[0], tmp_path / "backwards")
    stamps = (folder / "radar.timestamps").read_text().splitlines()
    stamps[5], stamps[6] = stamps[6], stamps[5]
    (folder / "radar.timestamps").write_text("\n".join(stamps) + "\n")
    shutil.rmtree(folder / "radar")
    for path, message in [
        (short, "too short"),
        (with_nan, "NaN|finite"),
        (str(unknown), "KITTI"),
        (str(folder), "increasing"),
    ]:
        with pytest.raises(InputError, match=message) as error:
            simulate(SimulationConfig(n_days=1, routes=(path,)))
        assert str(path) in str(error.value)


def test_one_day_per_route(tmp_path):
    a = write_kitti_poses(tmp_path / "a.txt", curvy_poses())
    with pytest.raises(InputError, match="n_days=8 but 1 routes"):
        simulate(SimulationConfig(routes=(str(a),)))
    assert SimulationConfig(n_days=1, routes=[a]).routes == (str(a),)  # paths, a list


def test_the_default_route_is_driven_the_same_way_round_with_reverse_stretches():
    days = simulate(SimulationConfig(n_days=4))
    assert not any(d.reversed_route for d in days)
    for day in days:
        assert reverse_revisit_fraction(day.trajectory) > 0.1
    map_xy, map_yaw = days[0].poses[:, :2], days[0].poses[:, 2]
    for day in days[1:]:
        d = np.linalg.norm(day.poses[:, None, :2] - map_xy[None], axis=2)
        same_way = np.abs(np.angle(np.exp(1j * (day.poses[:, None, 2] - map_yaw[None])))) < 1
        assert ((d < 5) & same_way).any(axis=1).mean() > 0.95  # it follows the map's way


@pytest.mark.parametrize("seed", [0, 1, 4])  # the default seed and two others
def test_default_route_statistics_are_oxford_like(seed):
    days = simulate(SimulationConfig(seed=seed))
    errors = relative_errors(route_statistics([d.trajectory for d in days]))
    assert max(abs(e) for e in errors.values()) <= 0.25, errors


def test_the_turn_rate_of_a_circle_is_its_speed_over_its_radius():
    """Round a 10 m circle at 5 m/s, sampled at 4 Hz: 0.5 rad/s, 28.6 degrees a second,
    on every moving step; the scans standing still at the start do not count."""
    t = np.arange(300) * 0.25
    angle = np.where(t < 5.0, 0.0, (t - 5.0) * 0.5)
    poses = np.column_stack([10 * np.sin(angle), 10 - 10 * np.cos(angle), angle])
    laps = Trajectory("circle", (t * 1e6).astype(np.int64), poses)
    stats = route_statistics([laps, laps])
    assert stats.yaw_rate_p99 == pytest.approx(np.rad2deg(0.5), rel=1e-6)
    assert stats.stationary == pytest.approx(21 / 300)  # the 21 scans of the first 5 s


@needs_routes
def test_the_reference_statistics_are_those_of_the_real_routes():
    trajectories = [open_sequence(p).trajectory for p in expand_routes([ROUTES])]
    aligned = align_traversals(trajectories[0], trajectories[1:])
    real = route_statistics([aligned.map, *(a.aligned for a in aligned.alignments)])
    errors = relative_errors(real)
    assert max(abs(e) for e in errors.values()) < 0.01, errors
    assert real.length_km == pytest.approx(OXFORD_ROUTES.length_km, abs=0.01)
    assert real.yaw_rate_p99 == pytest.approx(OXFORD_ROUTES.yaw_rate_p99, rel=0.01)


@needs_routes
def test_the_oxford_routes_experiment_file():
    path = ROOT / "experiments" / "oxford-routes.toml"
    data = tomllib.loads(path.read_text())
    data["dataset"]["routes"] = [str(ROUTES)]
    config = parse_experiment(data, base=path.parent)
    assert config.dataset.n_traversals == 27
    assert Path(config.dataset.simulation.routes[0]).name.startswith("2019-01-10-11-46-21")
    names = [Path(r).name.removesuffix("_gt.txt.gz") for r in config.dataset.simulation.routes]
    data["dataset"] = {"kind": "real", "sequences": [f"data/{n}" for n in names],
                       "alignment": "aligned/alignment.json"}  # fmt: skip
    real = parse_experiment(data, base=path.parent)  # only the dataset section changes
    assert real.dataset.n_traversals == 27
    assert (real.training, real.map) == (config.training, config.map) == ((25, 26), 0)


def test_cli_simulates_recorded_routes(tmp_path, capsys):
    poses = curvy_poses(400)[:30]  # ~30 m of road
    folder = tmp_path / "poses"
    folder.mkdir()
    write_kitti_poses(folder / "a_gt.txt", poses)
    write_kitti_poses(folder / "b_gt.txt", poses[::-1].copy())
    out = tmp_path / "out"
    assert (
        cli.run(["simulate", str(out), "--routes", str(folder), "--no-align", "--workers", "1"])
        == 0
    )
    written = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert written == ["sim-seed0-day00-a", "sim-seed0-day01-b"]
    truth = open_sequence(out / written[1] / "gt" / "ground_truth_kitti.txt")
    np.testing.assert_allclose(truth.poses[:, :2], poses[::-1, :2], atol=1e-9)
    assert len(open_sequence(out / written[0])) == len(poses)
    bad = tmp_path / "route.csv"
    bad.write_text("0,0\n")
    assert cli.run(["simulate", str(tmp_path / "bad"), "--routes", str(bad)]) == 1
    assert str(bad) in capsys.readouterr().err


def test_the_day_record_follows_the_route_files_content(tmp_path):
    path = write_kitti_poses(tmp_path / "a.txt", curvy_poses())
    config = SimulationConfig(n_days=1, routes=(str(path),))
    before = config_digest(config)
    assert config_digest(config) == before
    write_kitti_poses(path, curvy_poses(shift=1.0))  # same file name, other poses
    after = config_digest(config)
    assert after != before
    np.testing.assert_allclose(simulate(config)[0].poses, curvy_poses(shift=1.0), atol=1e-9)


def test_the_day_record_follows_the_simulators_version(monkeypatch):
    # days written by another version of the simulator are rewritten, not kept
    from lookaround.sim import radar

    before = config_digest(SimulationConfig(n_days=1))
    monkeypatch.setattr(radar, "SCAN_MODEL", radar.SCAN_MODEL + 1)
    assert config_digest(SimulationConfig(n_days=1)) != before
