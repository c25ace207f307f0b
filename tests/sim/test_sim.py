import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.data import open_sequence
from lookaround.sim import (
    CityConfig,
    DriveConfig,
    RadarConfig,
    RouteConfig,
    SimulationConfig,
    build_city,
    build_city_along,
    form_scan,
    simulate,
)
from lookaround.sim.output import TABLE_QUANTILES, pooled_output_table
from lookaround.sim.radar import power_parts
from lookaround.sim.receiver import clipping
from lookaround.sim.traversal import write_simulated
from lookaround.sim.world import LIMB_SWAY, TRAFFIC_GAP, Scene, moving_traffic

SMALL = SimulationConfig(
    seed=1,
    n_days=2,
    city=CityConfig(blocks_x=3, blocks_y=3),
    route=RouteConfig(n_edges=4, retrace_edges=1),
)


def empty_scene(points=(), rcs=(), segments=()):
    return Scene(
        segments=np.array(segments, dtype=float).reshape(-1, 2, 2),
        reflectivity=np.full(len(segments), 1.0),
        points=np.array(points, dtype=float).reshape(-1, 2),
        point_rcs=np.array(rcs, dtype=float),
    )


def test_deterministic_per_seed():
    a, b = simulate(SMALL), simulate(SMALL)
    np.testing.assert_array_equal(a[1].poses, b[1].poses)
    np.testing.assert_array_equal(a[1].scan(7), b[1].scan(7))
    other = simulate(SimulationConfig(seed=2, n_days=1, city=SMALL.city, route=SMALL.route))
    assert not np.array_equal(other[0].scan(7), a[0].scan(7))


def test_rotation_of_the_vehicle_rolls_the_scan():
    city = build_city(CityConfig(blocks_x=3, blocks_y=3), seed=0)
    scene = city.day(0)
    config = RadarConfig()
    pose = np.array([*(city.nodes[1, 1] + city.nodes[2, 1]) / 2, 0.3])
    base = form_scan(scene, pose, config)
    # the rows whose expected clipping streak (which follows the world's returns) adds
    # more than a tenth of the noise power
    poses = np.broadcast_to(pose, (config.n_azimuths, 3))
    streaked = clipping(config, power_parts(scene, poses, config).row_total) > 0.1
    # the world rolls with the vehicle; the sensor's own returns, fixed in its frame and
    # gone by 3 m, do not
    own = int(np.ceil(3.0 / config.range_resolution)) + 1
    cell = config.speckle_cell / config.native_resolution
    table = pooled_output_table(config.native_per_bin, cell, config.noise_counts,
                                config.db_per_unit, config.diffuse_looks,
                                config.uncorrelated_share)  # fmt: skip
    level_step = float(np.diff(table[:, :, TABLE_QUANTILES // 2], axis=1).max())
    for k in (1, 37, 200):
        turned = pose + np.array([0, 0, 2 * np.pi * k / config.n_azimuths])
        scan = form_scan(scene, turned, config)
        # the same output but where rounding moves a bin's power across the boundary of
        # two table levels (a few bins at most, by one level's step)
        moved = np.abs(scan[:, own:] - np.roll(base, k, axis=0)[:, own:])
        assert np.mean(moved > 1.5 / 255) < 1e-4
        assert moved.max() <= level_step + 1e-6
        calm = ~(streaked | np.roll(streaked, k))
        assert calm.mean() > 0.6  # most rows: the comparison below is not vacuous
        np.testing.assert_allclose(scan[calm, :2], base[calm, :2], atol=1.5 / 255)
        if k > 10:  # the pattern is smooth over ~6 azimuths
            assert np.corrcoef(scan[:, 2], np.roll(base, k, axis=0)[:, 2])[0, 1] < 0.5


def test_point_target_appears_at_its_range_and_azimuth():
    config = RadarConfig()
    # 30 m ahead and 30 m to the right (azimuth 90 degrees clockwise)
    scene = empty_scene(points=[[30.0, 0.0], [0.0, -45.0]], rcs=[1.0, 1.0])
    scan = form_scan(scene, np.zeros(3), config)
    background = np.median(scan)
    for azimuth, rng in ((0, 30.0), (100, 45.0)):
        row = scan[azimuth]
        assert int(np.argmax(row)) == int(rng / config.range_resolution)
        assert row.max() > background + 0.1


def test_wall_occludes_what_stands_behind_it():
    config = RadarConfig()
    pole = [[33.0, 0.0]]  # not at 40 m, where the wall's multipath ghost lies
    wall = [[[20.0, -5.0], [20.0, 5.0]]]
    seen = form_scan(empty_scene(pole, [1.0]), np.zeros(3), config)
    hidden = form_scan(empty_scene(pole, [1.0], wall), np.zeros(3), config)
    b_pole, b_wall = int(33 / config.range_resolution), int(20 / config.range_resolution)
    assert seen[0, b_pole] > seen[0, b_pole + 20] + 0.1
    assert hidden[0, b_pole] <= hidden[0, b_pole + 20] + 2 / 255
    assert hidden[0, b_wall] > hidden[0, b_wall + 20] + 0.1


def test_route_drives_a_stretch_both_ways():
    day = simulate(SMALL)[0]
    xy, yaw = day.poses[:, :2], day.poses[:, 2]
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    opposite = np.abs(np.angle(np.exp(1j * (yaw[:, None] - yaw[None])))) > 2.5
    assert ((d < 8) & opposite).any()


def test_oxford_layout_round_trip(tmp_path):
    day = simulate(SMALL)[0]
    seq = open_sequence(write_simulated(day, tmp_path / day.name))
    assert len(seq) == len(day) and seq.range_resolution == pytest.approx(0.3024)
    np.testing.assert_array_equal(seq.timestamps, day.timestamps)
    # the layout stores 8 bits a bin: the pooled scan rounded to whole counts
    np.testing.assert_allclose(seq.scan(3), np.rint(day.scan(3) * 255) / 255, atol=1e-6)
    np.testing.assert_allclose(seq.azimuths(3), day.azimuths(3), atol=1e-9)
    truth = open_sequence(tmp_path / day.name / "gt" / "ground_truth_kitti.txt")
    np.testing.assert_allclose(truth.poses[:, :2], day.poses[:, :2], atol=1e-9)
    np.testing.assert_allclose(
        np.angle(np.exp(1j * (truth.poses[:, 2] - day.poses[:, 2]))), 0, atol=1e-9
    )


@pytest.mark.parametrize(
    "config, message",
    [
        (SimulationConfig(drive=DriveConfig(cruise_speed=-1.0)), "cruise_speed"),
        (SimulationConfig(city=CityConfig(blocks_x=0)), "city blocks_x must be >= 1"),
        (SimulationConfig(radar=RadarConfig(n_bins=0)), "radar n_bins must be >= 8"),
        # what sets the amount of work is bounded before any work
        (SimulationConfig(city=CityConfig(blocks_x=1_000_000)), "city blocks_x must be <= 64"),
        (SimulationConfig(city=CityConfig(blocks_y=1.5)), "city blocks_y must be an integer"),
        (SimulationConfig(city=CityConfig(block_size=1e9)), "city block_size must be <= 1000"),
        (SimulationConfig(city=CityConfig(scatterer_density=1e9)), "scatterer_density"),
        (SimulationConfig(city=CityConfig(tree_density=50.0)), "tree_density must be <= 1"),
        (SimulationConfig(city=CityConfig(pole_spacing=1e-9)), "pole_spacing must be >= 1 m"),
        (SimulationConfig(route=RouteConfig(n_edges=10**9)), "n_edges must be <= 10000"),
        (SimulationConfig(drive=DriveConfig(cruise_speed=1e-9)), "cruise_speed must be >= 0.5"),
        (SimulationConfig(radar=RadarConfig(n_azimuths=10**7)), "n_azimuths must be <= 8192"),
        (SimulationConfig(radar=RadarConfig(n_bins=10**7)), "n_bins must be <= 16384"),
        (SimulationConfig(n_days=10**6), "n_days must be <= 1000"),
        (SimulationConfig(n_days=0), "n_days"),
        (SimulationConfig(route=RouteConfig(n_edges=4, retrace_edges=4)), "retrace_edges"),
        (SimulationConfig(city=CityConfig(resident_presence=0.0)), "resident_presence"),
        (SimulationConfig(city=CityConfig(resident_share=1.5)), "resident_share"),
        (SimulationConfig(city=CityConfig(street_setback=-1.0)), "street_setback"),
    ],
)
def test_bad_parameters(config, message):
    with pytest.raises(InputError, match=message):
        simulate(config)


def test_bad_pose():
    with pytest.raises(InputError, match="pose must be finite"):
        form_scan(empty_scene(), np.array([0.0, np.nan, 0.0]), RadarConfig())


def test_city_around_a_given_path_keeps_the_road_clear(tmp_path):
    t = np.linspace(0, 2 * np.pi, 400)
    loop = np.stack([150 * np.cos(t), 90 * np.sin(2 * t)], axis=1)  # a figure of eight
    city = build_city_along(loop, seed=3)
    assert len(city.segments) > 100 and len(city.poles) > 10
    middles = city.segments.mean(axis=1)
    gap = np.min(np.linalg.norm(middles[:, None] - loop[None], axis=2), axis=1)
    assert gap.min() > city.config.road_width / 2
    np.savetxt(tmp_path / "route.txt", loop)
    no_lane_change = DriveConfig(lane_changes_per_km=0.0)
    config = SimulationConfig(
        seed=3, n_days=1, drive=no_lane_change, route_file=str(tmp_path / "route.txt")
    )
    day = simulate(config)[0]
    along = np.min(np.linalg.norm(day.poses[:, None, :2] - loop[None], axis=2), axis=1)
    assert along.max() < 4.5  # drives the given path, drifting and swerving within its lane
    assert day.scan(10).shape == (400, 512)


def test_facades_along_a_given_path_run_straight_with_the_street():
    # a straight street driven with a 0.5 m drift within the lane every 20 m: every wall
    # runs along the street (not across the drift), at least the 2 m footway behind the
    # kerb, and a side's setback steps only between ~50 m pieces
    x = np.arange(0.0, 600.0, 1.0)
    driven = np.stack([x, 0.5 * np.sin(2 * np.pi * x / 20.0)], axis=1)
    city = build_city_along(driven, seed=5)
    ends = city.segments[:, :, 1]
    inner = (city.segments[:, :, 0].min(axis=1) > 20) & (city.segments[:, :, 0].max(axis=1) < 580)
    for side in (1.0, -1.0):
        walls = inner & (np.sign(ends[:, 0]) == side)
        setback = np.abs(ends[walls]) - city.config.road_width / 2
        assert setback.min() > 0.9  # (the drift, smoothed: +-0.1 m)
        assert np.abs(setback[:, 1] - setback[:, 0]).max() < 0.15  # parallel to the street
        order = np.argsort(city.segments[walls, 0, 0])
        steps = np.abs(np.diff(setback[order].mean(axis=1))) > 0.3
        assert 3 <= steps.sum() <= 560 / 45 + 1  # several pieces, each one line


@pytest.mark.parametrize("seed", [1, 2])
def test_street_setback_scales_the_depth_behind_the_footway(seed):
    # on an undrifted street a wall's distance from the road's middle is half the road
    # width (the kerb lies 1 m inside it), the footway's remaining 1 m and the piece's
    # exponential depth: with no setback every facade stands on the footway's back edge,
    # and doubling the mean doubles each depth (the same draws, scaled), while the trees
    # stay where they were
    x = np.arange(0.0, 600.0, 1.0)
    street = np.stack([x, np.zeros_like(x)], axis=1)
    depth = {}
    for mean in (0.0, 3.0, 6.0):
        city = build_city_along(street, CityConfig(street_setback=mean), seed=seed)
        depth[mean] = np.abs(city.segments[:, :, 1]) - city.config.road_width / 2 - 1.0
        trees = city.trees
    np.testing.assert_allclose(depth[0.0], 0.0, atol=1e-9)
    np.testing.assert_allclose(depth[6.0], 2 * depth[3.0], atol=1e-9)
    assert depth[3.0].max() > 3.0  # some piece deeper than the mean
    np.testing.assert_array_equal(trees, build_city_along(street, seed=seed).trees)


def test_city_along_rejects_a_degenerate_path():
    with pytest.raises(InputError, match="path_xy"):
        build_city_along(np.zeros((1, 2)))


def car_sides(city, scene):
    """The day's parked cars' sides, ``(C, 4, 2, 2)``: the scene's walls past the city's."""
    return scene.segments[len(city.segments) :].reshape(-1, 4, 2, 2)


def shared_cars(a, b):
    """How many of the cars ``a`` ``(C, 4, 2, 2)`` stand exactly as one of ``b``."""
    keys = {side.tobytes() for side in b}
    return sum(side.tobytes() in keys for side in a)


@pytest.mark.parametrize("fraction", [0.35, 0.9])
def test_parked_cars_are_mostly_residents_who_stay(fraction):
    # a slot is taken with chance parked_car_fraction on any day; a resident's car is the
    # same car in the same place whenever it is there, so two days share a share
    # resident_share * resident_presence of their cars (0.72 by default); the rest change
    config = CityConfig(blocks_x=4, blocks_y=4, parked_car_fraction=fraction)
    city = build_city(config, seed=2)
    n_slots = len(city.kerb_slots)
    days = [car_sides(city, city.day(d)) for d in range(12)]
    occupancy = np.mean([len(cars) for cars in days]) / n_slots
    assert occupancy == pytest.approx(fraction, abs=0.03)
    shared = np.mean([shared_cars(days[d], days[d + 1]) / len(days[d]) for d in range(11)])
    residents = min(1.0, fraction * config.resident_share / config.resident_presence)
    expected = residents * config.resident_presence**2 / fraction  # both days at home
    assert shared == pytest.approx(expected, abs=0.04)
    if fraction == 0.35:
        assert shared == pytest.approx(0.72, abs=0.04)
    # every car of a day either is a resident's (as the city has it) or a visitor's
    home = city.residents.cars.take(city.residents.home).sides
    assert shared_cars(days[0], home) == pytest.approx(
        residents * config.resident_presence * n_slots, rel=0.15
    )


def test_parked_cars_all_change_without_residents():
    config = CityConfig(blocks_x=4, blocks_y=4, resident_share=0.0)
    city = build_city(config, seed=2)
    a, b = car_sides(city, city.day(0)), car_sides(city, city.day(1))
    assert len(a) == pytest.approx(0.35 * len(city.kerb_slots), rel=0.15)
    assert shared_cars(a, b) == 0


def test_moving_traffic_keeps_clear_of_the_vehicle():
    # cars drawn where they would stand in the vehicle's way (within TRAFFIC_GAP of its
    # centre along and across its heading) are left out; the others stay, the oncoming
    # lane's alongside among them
    city = build_city(CityConfig(blocks_x=3, blocks_y=3), seed=0)
    a, b = city.roads[5]
    heading = np.arctan2(*(b - a)[::-1])
    right = np.array([np.sin(heading), -np.cos(heading)])
    pose = np.array([*((a + b) / 2 + 1.75 * right), heading])  # in the right-hand lane
    sides = moving_traffic(city, pose, np.random.default_rng(0), 2000)
    centres = sides.reshape(4, -1, 2, 2)[:, :, 0].mean(axis=0)  # the mean of the corners
    offset = centres - pose[:2]
    forward = np.array([np.cos(heading), np.sin(heading)])
    along, across = np.abs(offset @ forward), np.abs(offset @ -right)
    assert np.all((along >= TRAFFIC_GAP[0]) | (across >= TRAFFIC_GAP[1]))
    assert 1000 < len(centres) < 2000  # most cars are elsewhere on the roads within 60 m
    assert np.any((along < TRAFFIC_GAP[0]) & (across > 3.5))  # passing in the other lane
    assert not len(moving_traffic(city, pose, np.random.default_rng(0), 0))


def test_tree_limbs_stay_where_they_grew():
    # a bare winter tree returns from its trunk and limbs, which keep their place from day
    # to day and only sway (LIMB_SWAY); their strength varies
    city = build_city(CityConfig(blocks_x=3, blocks_y=3, open_fraction=0.5), seed=4)
    limbs, rcs = city.limbs
    assert len(limbs) == 3 * len(city.trees) > 100
    first = len(city.poles) + len(city.facade_points)
    days = [city.day(d) for d in (0, 1)]
    seen = [day.points[first : first + len(limbs)] for day in days]
    moved = np.concatenate([s - limbs for s in seen])
    assert np.std(moved) == pytest.approx(LIMB_SWAY, rel=0.1)
    assert np.std(seen[0] - seen[1]) == pytest.approx(np.sqrt(2) * LIMB_SWAY, rel=0.1)
    strength = [day.point_rcs[first : first + len(limbs)] for day in days]
    assert 0.3 < np.std(np.log(strength[0] / rcs)) < 0.7
    np.testing.assert_array_equal(city.limbs[0], limbs)  # the city's own, drawn once
