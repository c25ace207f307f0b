"""Scan formation effects of the simulator, each against its specified behaviour."""

import dataclasses

import numba
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy import stats

from lookaround.core.errors import InputError
from lookaround.sim import (
    RAIN_RATES,
    CityConfig,
    RadarConfig,
    SimulationConfig,
    Weather,
    form_scan,
    simulate,
)
from lookaround.sim.output import (
    _LOG_SLACK,
    _TABLE_FLOOR,
    _TABLE_STEP,
    _look_up,
    adjacent_bin_correlation,
    copula_mixing,
    correlated_quantiles,
    draw_output,
    pooled_output_table,
    pooling_lattice,
    table_level,
)
from lookaround.sim.radar import expected_power, power_parts
from lookaround.sim.radar_config import RAIN_ATTENUATION, WET_RADOME_LOSS
from lookaround.sim.rays import candidate_rays, cast_rays, facade_glint, passing, wall_hits
from lookaround.sim.realism import (
    patch_features,
    point_falloff,
    quiet_azimuth_gain,
    scan_statistics,
    streaks,
    travel_correlation,
)
from lookaround.sim.receiver import (
    azimuth_gain,
    clipping,
    interference,
    point_range_gain,
    range_gain,
    self_return,
)
from lookaround.sim.returns import atan2
from lookaround.sim.scatterers import (
    GROUND_CONTINUUM,
    city_scatterers,
    day_scatterers,
    ground_clutter,
    inside_any,
)
from lookaround.sim.world import CAR_HEIGHT, CAR_LOBES, Scene, build_city, car_panel_lobes

QUIET = RadarConfig(self_return_profile=(), clutter_gain=0.0, phase_noise_gain=0.0,
                    interference_rate=0.0, gain_jitter_db=0.0, mirror_gain=0.0)  # fmt: skip


def scene(
    points=(),
    rcs=(),
    segments=(),
    transmission=None,
    n_ground=0,
    heights=None,
    point_heights=None,
    ground_continuum=0.0,
):
    segments = np.array(segments, dtype=float).reshape(-1, 2, 2)
    return Scene(
        segments=segments,
        reflectivity=np.full(len(segments), 1.0),
        points=np.array(points, dtype=float).reshape(-1, 2),
        point_rcs=np.array(rcs, dtype=float),
        transmission=None if transmission is None else np.asarray(transmission, dtype=float),
        n_ground=n_ground,
        heights=None if heights is None else np.asarray(heights, dtype=float),
        point_heights=None if point_heights is None else np.asarray(point_heights, dtype=float),
        ground_continuum=ground_continuum,
    )


def parts(s, config=QUIET, pose=(0.0, 0.0, 0.0)):
    return power_parts(s, np.broadcast_to(np.asarray(pose, float), (config.n_azimuths, 3)), config)


def db(x):
    return 10 * np.log10(x)


def output_table(config):
    """The output table scans of ``config`` are drawn from."""
    cell = config.speckle_cell / config.native_resolution
    return pooled_output_table(config.native_per_bin, cell, config.noise_counts,
                               config.db_per_unit, config.diffuse_looks,
                               config.uncorrelated_share)  # fmt: skip


def test_point_target_main_lobe_and_azimuth_sidelobes():
    config = QUIET
    p = parts(scene([[30.0, 0.0]], [1.0]), config).points
    b = int(30.0 / config.range_resolution)
    row = p[:, b].astype(float)
    assert int(np.argmax(row)) == 0
    step = 2 * np.pi / config.n_azimuths
    # Gaussian main lobe whose -3 dB width is that of the two-way pattern, smeared by the
    # turn while an azimuth is measured
    sigma = np.sqrt(-0.5 / np.log(row[1] / row[0]))  # azimuth steps
    assert 2.355 * sigma * step == pytest.approx(config.two_way_beam_width, rel=0.02)
    assert row[2] / row[0] == pytest.approx(np.exp(-2 / sigma**2), rel=0.02)
    # beyond the main lobe (2.5 sigma), sidelobes at the specified level relative to the
    # peak, decaying over the specified angle
    edge = int(np.ceil(2.5 * sigma))
    for k in (edge + 1, edge + 4):
        angle = (k - edge) * step
        expected = config.azimuth_sidelobe_db - db(np.e) * angle / config.azimuth_sidelobe_width
        assert db(row[k] / row[0]) == pytest.approx(expected, abs=0.5)
        assert row[k] == pytest.approx(row[-k], rel=1e-5)  # symmetric
    assert row[config.n_azimuths // 2] == 0  # nothing at the far side


def test_point_target_falls_as_the_real_ones_one_azimuth_off_its_peak():
    # the return passes the antenna twice: a 1.8 degree beam (one way) gives a point
    # target's azimuth profile a 1.27 degree -3 dB width, and the turn of one azimuth
    # while it is measured 1.41 degrees: 4.9 dB down one azimuth (0.9 degrees) off the
    # peak in expected power (the one-way pattern alone would give 3.0 dB, the two-way
    # unsmeared 6.0); the output's peaks, off the azimuth grid and quantised, measure
    # more (point_falloff: real Oxford 6.8 dB)
    row = parts(scene([[30.0, 0.0]], [1.0])).points[:, int(30.0 / QUIET.range_resolution)]
    assert db(row[0] / row[1]) == pytest.approx(4.9, abs=0.2)
    assert db(row[0] / row[-1]) == pytest.approx(4.9, abs=0.2)


def test_point_target_range_lobe_and_sidelobes():
    config = QUIET
    p = parts(scene([[30.0, 0.0]], [1.0]), config).points
    b = int(30.0 / config.range_resolution)
    col = p[0].astype(float)
    assert int(np.argmax(col)) == b
    ratio = config.range_resolution / config.range_lobe
    assert col[b + 1] / col[b] == pytest.approx(np.exp(-0.5 * ratio**2), rel=0.02)
    assert col[b + 1] == pytest.approx(col[b - 1], rel=1e-5)
    # beyond the main lobe (2.5 sigma), sidelobes at the specified level relative to the
    # peak, falling over the specified distance
    edge = int(np.ceil(2.5 / ratio))
    for d in (edge + 1, edge + 3):
        fall = (d - edge) * config.range_resolution / config.range_sidelobe_width
        expected = config.range_sidelobe_db - db(np.e) * fall
        assert db(col[b + d] / col[b]) == pytest.approx(expected, abs=0.5)
        assert col[b + d] == pytest.approx(col[b - d], rel=1e-5)
    assert col[b + 40] == 0


def test_weak_returns_get_no_sidelobes():
    # a weak return keeps its main lobes (to 2.5 sigma along each axis) and nothing beyond
    p = parts(scene([[30.0, 0.0]], [1e-6])).points
    b = int(30.0 / QUIET.range_resolution)
    step = 2 * np.pi / QUIET.n_azimuths
    along_azimuth = 2 * int(np.ceil(2.5 * QUIET.two_way_beam_width / 2.355 / step)) + 1
    along_range = 2 * int(np.ceil(2.5 * QUIET.range_lobe / QUIET.range_resolution)) + 1
    assert np.count_nonzero(p[:, b]) == along_azimuth
    assert np.count_nonzero(p[0]) == along_range
    assert np.count_nonzero(p) == along_azimuth * along_range
    strong = parts(scene([[30.0, 0.0]], [1.0])).points
    assert np.count_nonzero(strong) > along_azimuth * along_range


def test_beams_meet_the_walls_a_brute_force_search_finds():
    # the per-segment run of candidate azimuths loses no hit, also when the poses move
    # and turn during the sweep (motion distortion) and walls pass close by
    rng = np.random.default_rng(5)
    n = QUIET.n_azimuths
    for trial in range(20):
        segments = rng.uniform(-60, 60, (40, 2, 2))
        segments[:5] = rng.uniform(-3, 3, (5, 2, 2))  # some right next to the vehicle
        sweep = np.linspace(0, 1, n)[:, None]
        poses = rng.normal(0, 1, 3) + sweep * rng.normal(0, [2.0, 2.0, 0.3], 3) * (trial % 2)
        angles = poses[:, 2] - QUIET.azimuths
        directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        ones, keys = np.ones(40), np.arange(40, dtype=np.int64)
        # half the walls opaque buildings, half cars (0.5 m below the antenna)
        clearance = np.where(np.arange(40) % 2, 0.5, -np.inf)
        lobes = np.where(np.arange(40) % 4 == 1, 0.07, 0.0)  # some smooth panels
        args = (poses[:, :2], directions, segments, ones, lobes, 0.5 * ones, clearance, keys)
        first, count = candidate_rays(poses[:, :2], directions, segments)
        assert count.sum() < 0.5 * n * len(segments) or trial % 2  # culling culls
        culled = cast_rays(*args, first, count, 0.08, 0.03, 0.4, 1.0, 4)
        every = cast_rays(*args, np.zeros(40, np.int64), np.full(40, n), 0.08, 0.03, 0.4, 1.0, 4)
        for a, b in zip(culled, every, strict=True):
            np.testing.assert_array_equal(a, b)


def test_clipping_streaks_whole_chirps_with_the_chance_of_their_summed_power():
    config = QUIET
    weak = parts(scene([[20.0, 0.0]], [1.0]), config)
    assert clipping(config, weak.row_total).max() < 1e-3  # negligible next to the noise
    target = scene([[20.0, 0.0]], [28.0])
    strong = parts(target, config)
    total = strong.points.sum(axis=1) + strong.walls.sum(axis=1) + strong.self_coherent.sum(axis=1)
    np.testing.assert_allclose(strong.row_total, total, rtol=1e-5)
    chance = np.exp(-config.saturation_power / np.maximum(total, 1e-30))
    assert 0.2 < chance[0] < 0.8 and chance[200] < 1e-6  # the target's azimuth, and opposite
    expected = clipping(config, strong.row_total)
    np.testing.assert_allclose(
        expected, chance * config.streak_fraction * total, rtol=1e-4, atol=1e-30
    )
    # drawn per chirp: clipped with that chance, and then by the whole streak
    draws = np.stack([clipping(config, strong.row_total, np.random.default_rng(k))
                      for k in range(2000)])  # fmt: skip
    hit = draws[:, 0] > 0
    assert hit.mean() == pytest.approx(chance[0], abs=float(4 * np.sqrt(chance[0] / 2000)))
    np.testing.assert_allclose(draws[hit, 0], config.streak_fraction * total[0], rtol=1e-5)
    assert not draws[:, 200].any()
    # a clipped chirp streaks across all ranges
    far = slice(300, 500)
    lifted = [s[0, far].mean() - s[200, far].mean()
              for s in (form_scan(target, np.zeros(3), config, np.random.default_rng(k))
                        for k in range(12))]  # fmt: skip
    assert min(lifted) < 0.005 < 0.012 < max(lifted)  # some chirps clip, some do not
    huge = form_scan(scene([[20.0, 0.0]], [1e12]), np.zeros(3), config)
    assert huge.max() == 1.0  # the 8-bit output clips


def test_azimuth_gain_is_log_normal_correlated_along_azimuth_and_shared_by_all_ranges():
    config = dataclasses.replace(QUIET, gain_jitter_db=1.0, gain_jitter_azimuths=1.5)
    gains = np.stack([azimuth_gain(config, np.random.default_rng(k)) for k in range(300)])
    sigma = np.log(10) / 10  # 1 dB as a natural-log spread of power
    assert gains.mean() == pytest.approx(1.0, abs=0.005)
    assert np.log(gains).std() == pytest.approx(sigma, rel=0.03)
    z = np.log(gains) - np.log(gains).mean()
    for lag in (1, 2, 4):  # a Gaussian kernel of sd w correlates lag k by exp(-k^2 / 4w^2)
        measured = np.mean(z * np.roll(z, lag, axis=1)) / np.mean(z * z)
        assert measured == pytest.approx(np.exp(-(lag**2) / (4 * 1.5**2)), abs=0.03)
    assert not (azimuth_gain(QUIET, np.random.default_rng(0)) != 1).any()
    # in a scan: uniform clutter brighter or darker by azimuth, alike at every range
    clutter = Weather(noise_db=20.0)
    scan = form_scan(scene(), np.zeros(3), config, np.random.default_rng(1), clutter)
    near, far = scan[:, 50:250].mean(axis=1), scan[:, 250:450].mean(axis=1)
    assert np.corrcoef(near, far)[0, 1] > 0.5
    flat = form_scan(scene(), np.zeros(3), QUIET, np.random.default_rng(1), clutter)
    near, far = flat[:, 50:250].mean(axis=1), flat[:, 250:450].mean(axis=1)
    assert abs(np.corrcoef(near, far)[0, 1]) < 0.2


def test_a_facade_mirrors_the_walls_across_the_street():
    # the radar 10 m from a facade (x = 10) and 5 m from the opposite one (x = -5): the beam
    # reflected by the facade reaches the opposite wall, seen at the range of the whole path
    walls = [[[10.0, -60.0], [10.0, 60.0]], [[-5.0, -60.0], [-5.0, 60.0]]]
    plain = dataclasses.replace(QUIET, wall_glint_sigma=0.0, ghost_gain=0.0)
    mirrored = dataclasses.replace(plain, mirror_gain=0.1)
    doubled = dataclasses.replace(plain, mirror_gain=0.2)
    base = parts(scene(segments=walls), plain).walls
    once = parts(scene(segments=walls), mirrored).walls - base
    twice = parts(scene(segments=walls), doubled).walls - base
    step = 2 * np.pi / plain.n_azimuths
    for row in (0, 25, 40):  # straight at the facade, 22.5 and 36 degrees clockwise of it
        path = 25.0 / np.cos(row * step)
        peak = (int(np.argmax(once[row])) + 0.5) * plain.range_resolution
        assert peak == pytest.approx(path, abs=0.5)
        assert twice[row].max() == pytest.approx(2 * once[row].max(), rel=1e-3)  # its share
    assert np.abs(once[100]).max() < 1e-6 * base.max()  # parallel to the walls: no facade
    near = dataclasses.replace(mirrored, mirror_reach=8.0)  # the facade is out of reach
    assert np.abs(parts(scene(segments=walls), near).walls - base).max() < 1e-6 * base.max()


def test_point_targets_keep_a_steady_share_and_speckle_the_rest():
    config = dataclasses.replace(QUIET, point_coherence=0.25, streak_fraction=0.0)
    s = scene([[30.0, 0.0]], [1.0])
    p = parts(s, config)
    coherent, diffuse = expected_power(s, np.zeros((config.n_azimuths, 3)), config)
    np.testing.assert_allclose(coherent, 0.25 * p.points, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(diffuse, 0.75 * p.points, rtol=1e-5, atol=1e-6)
    b = int(30.0 / config.range_resolution)

    def spread(coherence):
        c = dataclasses.replace(QUIET, point_coherence=coherence)
        peak = [form_scan(s, np.zeros(3), c, np.random.default_rng(k))[0, b] for k in range(200)]
        return np.std(peak)

    assert spread(0.0) > 3 * spread(1.0)  # speckled vs steady (Rician, nearly constant)


@pytest.mark.parametrize("looks", [1, 2])
def test_speckle_of_uniform_diffuse_power_follows_the_gamma_law(looks):
    # one native bin per output bin: counts are floor(T * noise_counts * E), E the mean of
    # `looks` unit exponentials (looks = 1: the exponential law of fully developed speckle)
    config = dataclasses.replace(QUIET, range_resolution=QUIET.native_resolution,
                                 diffuse_looks=looks)  # fmt: skip
    t = 100.0
    scan = form_scan(scene(), np.zeros(3), config, np.random.default_rng(0),
                     Weather(noise_db=db(t)))  # fmt: skip
    mean_counts = t * config.noise_counts
    per_decade = 2550 / config.db_per_unit
    counts = np.arange(1, 10 * int(mean_counts))
    levels = np.round(per_decade * np.log10(counts))  # 0.5 dB steps of the integer count
    for factor in (0.1, np.log(2), 2.0, 3.0):  # a heavy tail in dB
        level = levels[int(factor * mean_counts) - 1]
        least = counts[np.argmax(levels >= level)]  # the fewest counts reported as `level`
        measured = np.mean(scan >= level / 255 - 1e-6)
        x = looks * least / mean_counts  # P(E >= f) for E ~ Gamma(looks, 1 / looks)
        expected = np.exp(-x) * (1 + x) if looks == 2 else np.exp(-x)
        # the table holds 64 quantiles of 2048 draws: 1/64 of steps, ~0.01 of sampling
        assert measured == pytest.approx(expected, abs=1 / 64 + 0.015)


def test_neighbouring_bins_share_the_speckle_of_their_range_cell():
    # uniform clutter 20 dB over the noise: the output of neighbouring bins is rank
    # correlated as their pooled native fields are; two bins apart and across azimuths
    # it is independent; the marginal is that of independent draws
    config = QUIET
    weather = Weather(noise_db=20.0)
    scan = form_scan(scene(), np.zeros(3), config, np.random.default_rng(1), weather)
    cell = config.speckle_cell / config.native_resolution
    expected = adjacent_bin_correlation(config.native_per_bin, cell)
    assert 0.2 < expected < 0.6
    x = scan[:, 20:]
    lag1 = stats.spearmanr(x[:, :-1].ravel(), x[:, 1:].ravel()).statistic
    assert lag1 == pytest.approx(expected, abs=0.05)
    assert abs(stats.spearmanr(x[:, :-2].ravel(), x[:, 2:].ravel()).statistic) < 0.03
    assert abs(stats.spearmanr(x[:-1].ravel(), x[1:].ravel()).statistic) < 0.03
    table = output_table(config)
    k = table_level(2.0)  # 100 noise powers
    assert np.median(x) == pytest.approx(np.median(np.round(table[0, k] * 255) / 255), abs=2 / 255)


def test_correlated_quantiles_are_uniform_and_correlate_with_the_weight():
    draws = np.random.default_rng(2).integers(0, 65536, (200, 1001), dtype=np.uint16)
    previous = -1.0
    for a in (0.0, 0.3, 0.6, 1.0):
        q = correlated_quantiles(draws, a, 64)
        counts = np.bincount(q.ravel(), minlength=64)
        assert counts.min() > 0.85 * q.size / 64 and counts.max() < 1.15 * q.size / 64
        lag1 = np.corrcoef(q[:, :-1].ravel(), q[:, 1:].ravel())[0, 1]
        lag2 = np.corrcoef(q[:, :-2].ravel(), q[:, 2:].ravel())[0, 1]
        assert lag1 > previous + 0.05 and abs(lag2) < 0.02
        previous = lag1
    assert abs(np.corrcoef(q[:, :-1].ravel(), q[:, 1:].ravel())[0, 1] - 0.5) < 0.03
    assert copula_mixing(7, 1e-3) < 0.05  # no correlation along range: no mixing
    assert copula_mixing(1, 5.0) == 1.0  # more than a one-bin average can give: capped


def test_pooling_narrows_the_speckle_and_steady_returns_barely_vary():
    table = pooled_output_table(7, 0.5, 2.3, 129.4)  # 7 nearly independent looks
    single = pooled_output_table(1, 0.5, 2.3, 129.4)
    k = table_level(3.0)
    spread = lambda row: np.percentile(row, 90) - np.percentile(row, 10)  # noqa: E731
    assert spread(table[0, k]) < 0.6 * spread(single[0, k])
    assert spread(table[-1, k]) < 0.3 * spread(table[0, k])  # coherent: Rician, nearly steady
    assert np.all(np.diff(table[0, :, 32]) >= 0)  # more power, more output


@pytest.mark.parametrize("n_native", [1, 7])
def test_the_output_table_holds_the_nearest_float32_to_pooled_levels(n_native):
    # scans take its entries as they are: each a mean of n_native 8-bit levels, exactly
    # the float32 nearest to k / (255 n_native)
    table = pooled_output_table(n_native, 0.5, 2.3, 129.4)
    steps = np.rint(table.astype(np.float64) * 255 * n_native)
    assert np.array_equal(table, (steps / (255 * n_native)).astype(np.float32))
    assert len(np.unique(steps)) > 20  # not a few levels only


def test_wall_transmission_weakens_what_lies_behind():
    pole = [[33.0, 0.0]]
    wall = [[[20.0, -5.0], [20.0, 5.0]]]
    b = int(33.0 / QUIET.range_resolution)
    alone = parts(scene(pole, [1.0])).points[0, b]
    for tau in (0.0, 0.1, 0.5):
        behind = parts(scene(pole, [1.0], wall, transmission=[tau])).points[0, b]
        assert behind == pytest.approx(tau * alone, rel=1e-5)
    # a second wall behind a transparent first one is seen, weakened the same way (away
    # from the first wall's multipath ghost at twice its range; glints off to compare)
    plain = dataclasses.replace(QUIET, wall_glint_sigma=0.0)
    second = [[[45.0, -5.0], [45.0, 5.0]]]
    b2 = int(45.0 / QUIET.range_resolution)
    one = parts(scene(segments=second, transmission=[0.3]), plain).walls[0, b2]
    two = parts(scene(segments=wall + second, transmission=[0.3, 0.3]), plain).walls[0, b2]
    assert two == pytest.approx(0.3 * one, rel=1e-4)


def test_passing_over_a_car_is_the_beams_share_above_its_roof_line():
    # the two-way elevation pattern 1 / (1 + (e / e0)^4), symmetric about the horizon:
    # the share of it above the roof line's depression, by quadrature
    tan_edge = np.tan(QUIET.ground_beam_edge)
    x = np.linspace(-400.0, 400.0, 800001)
    pattern = 1 / (1 + x**4)
    below = np.concatenate([[0.0], np.cumsum((pattern[1:] + pattern[:-1]) / 2 * np.diff(x))])
    for clearance, distance in ((0.5, 3.0), (0.5, 10.0), (0.3, 25.0), (1.0, 60.0)):
        u = clearance / (distance * tan_edge)
        share = np.interp(u, x, below) / below[-1]
        assert passing(0.0, clearance, distance, tan_edge) == pytest.approx(share, abs=1e-4)
    far = [passing(0.0, 0.5, d, tan_edge) for d in (1.0, 5.0, 20.0, 100.0, 1e7)]
    assert np.all(np.diff(far) < 0) and far[0] > 0.99 and far[-1] == pytest.approx(0.5, abs=1e-5)
    assert passing(0.7, 0.5, 1e7, tan_edge) == 0.7  # its own transmission, where more
    assert passing(1e-4, -np.inf, 5.0, tan_edge) == 1e-4  # a building: nothing passes over


def test_a_car_hides_what_stands_behind_it_by_how_far_it_is():
    clearance = QUIET.antenna_height - CAR_HEIGHT
    tan_edge = np.tan(QUIET.ground_beam_edge)
    for d in (4.0, 12.0, 30.0):
        car = [[[d, -1.0], [d, 1.0]]]
        pole = [[d + 10.0, 0.0]]
        b = int((d + 10.0) / QUIET.range_resolution)
        alone = parts(scene(pole, [1.0])).points[0, b]
        behind = parts(scene(pole, [1.0], car, [0.0], heights=[CAR_HEIGHT])).points[0, b]
        assert behind == pytest.approx(passing(0.0, clearance, d, tan_edge) * alone, rel=1e-5)
        # a building there hides it (its transmission only)
        wall = parts(scene(pole, [1.0], car, [1e-3])).points[0, b]
        assert wall == pytest.approx(1e-3 * alone, rel=1e-5)
    # the one ray to a bollard 1 m tall at 20 m clears a car's roof (0.5 m below the
    # antenna) only where the car stands nearer than 20 * 0.5 / (2 - 1) = 10 m
    bollard = [[20.0, 0.0]]
    b = int(20.0 / QUIET.range_resolution)
    alone = parts(scene(bollard, [1.0], point_heights=[1.0])).points[0, b]
    for d, expected in ((8.0, 1.0), (12.0, 0.0)):
        car = [[[d, -1.0], [d, 1.0]]]
        seen = parts(scene(bollard, [1.0], car, [0.0], heights=[CAR_HEIGHT], point_heights=[1.0]))
        assert seen.points[0, b] == pytest.approx(expected * alone, rel=1e-5, abs=1e-12)
    # the ray down to a ground scatterer at 40 m clears a car's roof only nearer than
    # 40 * clearance / antenna_height = 10 m
    ground = [[40.0, 0.0]]
    b = int(40.0 / QUIET.range_resolution)
    alone = parts(scene(ground, [1.0], n_ground=1)).points[0, b]
    for d, expected in ((8.0, 1.0), (12.0, 0.0)):
        car = [[[d, -1.0], [d, 1.0]]]
        seen = parts(scene(ground, [1.0], car, [0.0], n_ground=1, heights=[CAR_HEIGHT]))
        assert seen.points[0, b] == pytest.approx(expected * alone, rel=1e-5, abs=1e-12)


def test_a_wall_seen_at_grazing_incidence_hides_only_what_lies_behind_it():
    # a facade 3 m to the side, seen at 2-9 degrees, with a point 0.1 m in front of it
    # (facade detail, a sign) or 0.1 m behind it: whether the wall is in front is decided
    # on the line of sight to the point, wherever its bearing falls within its azimuth
    # row (the row's beam axis meets the wall up to ~6 m nearer or farther here)
    tau = 0.1
    wall = [[[10.0, 3.0], [100.0, 3.0]]]
    rng = np.random.default_rng(3)
    for x in rng.uniform(20.0, 80.0, 12):
        for side, expected in ((2.9, 1.0), (3.1, tau)):
            point = [[x, side]]
            alone = parts(scene(point, [1.0])).points
            row, b = np.unravel_index(np.argmax(alone), alone.shape)
            seen = parts(scene(point, [1.0], wall, transmission=[tau])).points[row, b]
            assert seen == pytest.approx(expected * alone[row, b], rel=1e-5), (x, side)


def ground_share(r, config=QUIET):
    """What a ground scatterer at ``r`` metres returns of what it returns standing up:
    sin(grazing) = h / sqrt(h^2 + r^2) times the elevation pattern 1 / (1 + (r0 / r)^4),
    r0 = h / tan(ground_beam_edge)."""
    h = config.antenna_height
    return h / np.hypot(h, r) / (1 + (config.ground_edge_range / r) ** 4)


def test_ground_returns_fall_with_the_grazing_angle():
    # without the elevation pattern (the beam's lower edge straight down), a ground
    # scatterer returns its cross-section times sin(grazing) of what it returns standing up
    flat = dataclasses.replace(QUIET, ground_beam_edge=np.pi / 2)
    h = QUIET.antenna_height
    for r in (4.0, 15.0, 60.0, 140.0):
        b = int(r / QUIET.range_resolution)
        standing = parts(scene([[r, 0.0]], [1.0]), flat).points[0, b]
        lying = parts(scene([[r, 0.0]], [1.0], n_ground=1), flat).points[0, b]
        assert lying == pytest.approx(standing * h / np.hypot(h, r), rel=1e-5)
        assert parts(scene([[r, 0.0]], [1.0], n_ground=1)).points[0, b] == pytest.approx(
            standing * ground_share(r), rel=1e-5
        )
    # only the last n_ground points lie on the ground
    both = parts(scene([[30.0, 0.0], [0.0, -30.0]], [1.0, 1.0], n_ground=1)).points
    b = int(30.0 / QUIET.range_resolution)
    assert both[0, b] == pytest.approx(parts(scene([[30.0, 0.0]], [1.0])).points[0, b])
    assert both[100, b] == pytest.approx(both[0, b] * ground_share(30.0), rel=1e-5)


def test_the_near_ground_lies_below_the_fan_beam():
    # the ground at r0 = h / tan(edge) is seen at half the power it would be without the
    # elevation pattern, and it falls as (r / r0)^4 nearer in; far out it barely matters
    r0 = QUIET.antenna_height / np.tan(QUIET.ground_beam_edge)
    assert QUIET.ground_edge_range == pytest.approx(r0)
    flat = dataclasses.replace(QUIET, ground_beam_edge=np.pi / 2)
    ratio = {}
    for r in (r0 / 4, r0, 3 * r0):
        b = int(r / QUIET.range_resolution)
        ground = scene([[r, 0.0]], [1.0], n_ground=1)
        ratio[r] = parts(ground).points[0, b] / parts(ground, flat).points[0, b]
    assert ratio[r0] == pytest.approx(0.5, rel=1e-4)
    assert ratio[r0 / 4] == pytest.approx(1 / 257, rel=1e-3)
    assert ratio[3 * r0] == pytest.approx(81 / 82, rel=1e-4)
    # a standing target at the same place is not affected
    b = int(r0 / 4 / QUIET.range_resolution)
    pole = scene([[r0 / 4, 0.0]], [1.0])
    assert parts(pole).points[0, b] == pytest.approx(parts(pole, flat).points[0, b], rel=1e-6)


def test_ground_behind_a_wall_is_weakened_by_its_transmission():
    wall = [[[20.0, -5.0], [20.0, 5.0]]]
    for r, expected in ((15.0, 1.0), (33.0, 0.1)):
        b = int(r / QUIET.range_resolution)
        alone = parts(scene([[r, 0.0]], [1.0], n_ground=1)).points[0, b]
        behind = parts(scene([[r, 0.0]], [1.0], wall, [0.1], n_ground=1)).points[0, b]
        assert behind == pytest.approx(expected * alone, rel=1e-5)


def test_ground_behind_two_walls_is_weakened_by_both():
    walls = [[[20.0, -5.0], [20.0, 5.0]], [[30.0, -5.0], [30.0, 5.0]]]
    for r, expected in ((25.0, 0.1), (45.0, 0.05)):
        b = int(r / QUIET.range_resolution)
        alone = parts(scene([[r, 0.0]], [1.0], n_ground=1)).points[0, b]
        behind = parts(scene([[r, 0.0]], [1.0], walls, [0.1, 0.5], n_ground=1)).points[0, b]
        assert behind == pytest.approx(expected * alone, rel=1e-5)


def test_the_ground_continuum_is_its_cross_section_over_each_cells_area_seen_as_the_ground():
    # no walls: every row gets sigma0 times its cell's area r dphi dr, seen as a ground
    # scatterer at r is (sin grazing times the elevation pattern), with the point gain
    sigma0 = 0.004
    got = parts(scene(ground_continuum=sigma0)).ground
    r = (np.arange(QUIET.n_bins) + 0.5) * QUIET.range_resolution
    area = r * 2 * np.pi / QUIET.n_azimuths * QUIET.range_resolution
    gain = range_gain(r, QUIET, Weather()) * point_range_gain(r, QUIET)
    expected = sigma0 * area * ground_share(r) * gain
    np.testing.assert_allclose(got, np.broadcast_to(expected, got.shape), rtol=1e-5)
    # in expectation, the ground's scatterers at one per square metre of cross-section
    # sigma0 give the same: one in the middle of a cell at 50 m carries that cell's share
    b = int(50.0 / QUIET.range_resolution)
    point = parts(scene([[r[b], 0.0]], [sigma0 * area[b]], n_ground=1)).points
    assert point.sum() == pytest.approx(got[0, b], rel=0.02)  # its lobes spread it
    assert not parts(scene()).ground.any()


def test_the_ground_continuum_is_hidden_as_the_grounds_scatterers_are():
    sigma0 = 1.0
    alone = parts(scene(ground_continuum=sigma0)).ground[0]
    bins = lambda r: int(r / QUIET.range_resolution)  # noqa: E731
    # behind a building's wall its transmission passes, in front of it everything
    wall = parts(scene(segments=[[[20.0, -5.0], [20.0, 5.0]]], transmission=[1e-3],
                       ground_continuum=sigma0)).ground[0]  # fmt: skip
    np.testing.assert_allclose(wall[: bins(19.5)], alone[: bins(19.5)], rtol=1e-6)
    np.testing.assert_allclose(wall[bins(20.5) :], 1e-3 * alone[bins(20.5) :], rtol=1e-6)
    # a car 10 m away hides the ground from just behind it out to 10 * h / clearance
    # = 40 m, where the ray down clears its roof again (test_a_car_hides_...)
    car = parts(scene(segments=[[[10.0, -1.0], [10.0, 1.0]]], transmission=[0.0],
                      heights=[CAR_HEIGHT], ground_continuum=sigma0)).ground[0]  # fmt: skip
    reach = 10.0 * QUIET.antenna_height / (QUIET.antenna_height - CAR_HEIGHT)
    assert not car[bins(10.5) : bins(reach - 0.5)].any()
    np.testing.assert_allclose(car[: bins(9.5)], alone[: bins(9.5)], rtol=1e-6)
    np.testing.assert_allclose(car[bins(reach + 0.5) :], alone[bins(reach + 0.5) :], rtol=1e-6)
    # rows the wall does not cross see all of it
    np.testing.assert_allclose(parts(scene(segments=[[[20.0, -5.0], [20.0, 5.0]]],
                                           transmission=[1e-3], ground_continuum=sigma0)
                                     ).ground[100], alone, rtol=1e-6)  # fmt: skip


def test_the_ground_continuum_speckles_it_is_not_steady():
    # (an ADC that never clips, whose expected streaks would grow with the ground's power)
    config = dataclasses.replace(QUIET, saturation_power=1e30)
    walls = [[[25.0, -30.0], [25.0, 30.0]]]
    poses = np.zeros((config.n_azimuths, 3))
    bare = expected_power(scene(segments=walls, transmission=[0.0]), poses, config)
    rough = scene(segments=walls, transmission=[0.0], ground_continuum=0.01)
    coherent, diffuse = expected_power(rough, poses, config)
    np.testing.assert_array_equal(coherent, bare[0])
    ground = power_parts(rough, poses, config).ground
    assert ground.max() > 0
    np.testing.assert_allclose(diffuse, bare[1] + ground, rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("value", [-1e-3, np.nan, np.inf])
def test_a_scene_refuses_a_ground_continuum_that_is_not_a_cross_section(value):
    with pytest.raises(InputError, match="ground_continuum"):
        scene(ground_continuum=value)


def test_a_citys_day_carries_the_ground_continuum_at_its_scatterer_density():
    config = CityConfig(blocks_x=2, blocks_y=2, scatterer_density=0.5)
    assert build_city(config, seed=0).day(0).ground_continuum == pytest.approx(
        0.5 * GROUND_CONTINUUM
    )


def test_a_point_in_range_of_its_own_row_is_kept_however_far_from_the_middle_pose():
    # the sweep moves 2 m along x; the point lies beyond the last bin seen from the
    # middle pose but within it from row 0's pose, which looks at it
    config = QUIET
    poses = np.zeros((config.n_azimuths, 3))
    poses[:, 0] = 1.0 - 2.0 * np.arange(config.n_azimuths) / config.n_azimuths
    x = config.max_range + 0.5
    got = power_parts(scene([[x, 0.0]], [1.0]), poses, config).points
    b = int((x - 1.0) / config.range_resolution)
    assert got[0, b - 2 : b + 3].sum() > 0.5 * got.sum() > 0


@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4))
@settings(max_examples=300, deadline=None)
def test_fast_atan2_agrees_with_numpy(y, x):
    assume(x != 0 or y != 0)  # the origin has no direction
    difference = (atan2(y, x) - np.arctan2(y, x) + np.pi) % (2 * np.pi) - np.pi
    assert abs(difference) < 1e-8


def test_ground_clutter_covers_the_land_near_the_roads_evenly():
    rng = np.random.default_rng(4)
    roads = np.array([[[0.0, 0.0], [10.0, 0.0]], [[10.0, 0.0], [20.0, 0.0]]])
    ground = ground_clutter(roads, 30.0, 0.5, rng)
    middles = roads.mean(axis=1)
    nearest = np.min(np.linalg.norm(ground[:, None] - middles[None], axis=2), axis=1)
    assert nearest.max() < 30.0 + 20.0 * np.sqrt(0.5) + 1e-9  # squares of 20 m within reach
    assert nearest.min() < 1.0
    # Poisson per square: the count is near density x covered area, evenly spread
    cells = np.unique(np.floor(ground / 20.0), axis=0)
    expected = 0.5 * 400.0 * len(cells)
    assert abs(len(ground) - expected) < 4 * np.sqrt(expected)
    per_cell = np.unique(np.floor(ground / 20.0), axis=0, return_counts=True)[1]
    assert per_cell.std() < 3 * np.sqrt(0.5 * 400.0)
    # overlapping roads draw each square once; none without roads or density
    doubled = ground_clutter(np.concatenate([roads, roads]), 30.0, 0.5, np.random.default_rng(4))
    assert len(doubled) == pytest.approx(len(ground), rel=0.1)
    assert ground_clutter(np.zeros((0, 2, 2)), 30.0, 0.5, rng).shape == (0, 2)
    assert ground_clutter(roads, 30.0, 0.0, rng).shape == (0, 2)


def test_no_ground_is_drawn_inside_closed_buildings():
    quads = np.array([[[0, 0], [10, 0], [10, 5], [0, 5]], [[20, 0], [24, 4], [20, 8], [16, 4]]])
    points = np.array([[5, 2], [11, 2], [-1, 1], [9.9, 4.9], [5, 6], [20, 4], [23.5, 0.5]])
    expected = [True, False, False, True, False, True, False]
    np.testing.assert_array_equal(inside_any(points, quads.astype(float)), expected)
    np.testing.assert_array_equal(inside_any(points, quads[:, ::-1].astype(float)), expected)
    city = simulate(SimulationConfig(seed=3, n_days=1, rainy_probability=0.0))[0].city
    assert len(city.footprints) > 0
    ground = city.scatterers.ground
    assert len(ground) > 0 and not inside_any(ground, city.footprints).any()
    # each closed building is the loop of its walls: every footprint corner starts a wall
    starts = {tuple(np.round(a, 6)) for a in city.segments[:, 0]}
    corners = {tuple(np.round(c, 6)) for c in city.footprints.reshape(-1, 2)}
    assert len(corners & starts) >= 0.9 * len(corners)


def test_scans_are_means_of_eight_bit_native_bins():
    # the output pools native_per_bin 8-bit bins, as the benchmark pools the real scans:
    # multiples of 1 / (255 n), not only of 1 / 255
    config = QUIET
    rng = np.random.default_rng(0)
    scan = form_scan(scene(), np.zeros(3), config, rng, Weather(noise_db=10.0))
    steps = scan.astype(np.float64) * 255 * config.native_per_bin
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-3)
    assert np.mean(np.abs(scan * 255 - np.round(scan * 255)) > 1e-3) > 0.5


def test_high_pass_suppresses_the_nearest_metres():
    near = parts(scene([[3.0, 0.0]], [1.0]), QUIET).points[0].max()
    far = parts(scene([[30.0, 0.0]], [1.0]), QUIET).points[0].max()
    spreading = (30.0 / 3.0) ** (QUIET.range_exponent + 1)  # a point's law
    assert near < 0.1 * spreading * far


def test_a_point_target_falls_one_power_of_range_faster_than_a_surface():
    # the radar equation: a point target's return falls as r^-4, a surface filling the
    # beam's width as r^-3; the simulator's wall law is r^-range_exponent, so a lone point
    # twice as far returns 2^(range_exponent + 1) times less, and at the reference range
    # it returns what the wall law gives
    bins = np.array([15.0, 30.0, 60.0])
    np.testing.assert_allclose(point_range_gain(bins, QUIET), [2.0, 1.0, 0.5])
    near = parts(scene([[40.0, 0.0]], [1.0]), QUIET).points[0].max()
    far = parts(scene([[80.0, 0.0]], [1.0]), QUIET).points[0].max()
    assert near / far == pytest.approx(2 ** (QUIET.range_exponent + 1), rel=0.05)
    moved = dataclasses.replace(QUIET, point_reference_range=60.0)
    again = parts(scene([[40.0, 0.0]], [1.0]), moved).points[0].max()
    assert again / near == pytest.approx(2.0, rel=1e-4)
    with pytest.raises(InputError, match="point_reference_range"):
        dataclasses.replace(QUIET, point_reference_range=0.0).check()


def test_self_return_follows_its_profile_and_fixed_azimuth_pattern():
    config = RadarConfig()
    own = self_return(config)
    n_near = int(np.ceil(3.0 / config.range_resolution)) + 1  # nothing past the last knot
    assert own.shape == (config.n_azimuths, n_near) and not own.flags.writeable
    step = config.range_resolution
    mean_db = db(own).mean(axis=0)  # the pattern is zero-mean in dB
    brightest = int(np.argmax(mean_db))
    assert 0.45 <= (brightest + 0.5) * step <= 1.1  # leakage and radome after the high-pass
    # the bin holding 0.6-0.9 m: 20 dB at 0.7 m, pooled over native bins from 0.6 to 0.9 m
    assert mean_db[2] == pytest.approx(19.4, abs=0.6)
    assert (db(own[:, -1]) < -20).all()  # faded out by the last knot
    # the azimuth pattern: its sd in dB, and its correlation along azimuth (smooth out to
    # 1.45 m, nearly independent from one azimuth to the next beyond)
    inner, outer = db(own[:, 2]), db(own[:, 6])  # 0.6-0.9 m and 1.8-2.1 m
    assert inner.std() == pytest.approx(3.4, rel=0.2)
    assert outer.std() == pytest.approx(2.8, rel=0.2)

    def lag_one(x):
        c = x - x.mean()
        return np.mean(c * np.roll(c, 1)) / np.mean(c * c)

    assert lag_one(inner) > 0.95 and lag_one(outer) < 0.8
    # the same pattern in every scan, wherever the vehicle points: it does not rotate
    empty = scene()
    a = form_scan(empty, np.zeros(3), config, rng=np.random.default_rng(1))
    b = form_scan(empty, np.array([5.0, 2.0, 1.0]), config, rng=np.random.default_rng(2))
    assert np.corrcoef(a[:, 2], b[:, 2])[0, 1] > 0.8
    assert abs(np.corrcoef(a[:, 2], np.roll(b[:, 2], 100))[0, 1]) < 0.3
    # fewer azimuths than the pattern's kernel spans: still one value per azimuth
    assert self_return(dataclasses.replace(config, n_azimuths=8)).shape == (8, n_near)
    none = dataclasses.replace(config, self_return_profile=())
    assert self_return(none).shape == (config.n_azimuths, 0)
    assert np.array_equal(form_scan(empty, np.zeros(3), none)[:, 20:],
                          form_scan(empty, np.zeros(3), config)[:, 20:])  # fmt: skip
    for bad in (((1.0, 3.0), (0.5, 2.0)), ((1.0,), (2.0,)), ((0.0, float("nan")),)):
        with pytest.raises(InputError, match="self_return_profile"):
            dataclasses.replace(config, self_return_profile=bad).check()
    with pytest.raises(InputError, match="self_return_pattern_db"):
        dataclasses.replace(config, self_return_pattern_db=(1.0,)).check()


def test_interference_raises_whole_azimuths_at_the_specified_rate():
    config = RadarConfig(interference_rate=2.0)
    rows = [interference(config, np.random.default_rng(i)) for i in range(400)]
    raised = np.mean([np.count_nonzero(r) for r in rows])
    assert raised == pytest.approx(2.0 * 2.0, rel=0.15)  # 1-3 azimuths each, 2 on average
    assert not interference(RadarConfig(interference_rate=0.0), np.random.default_rng(0)).any()


def test_wall_glints_are_fixed_to_the_wall():
    values = np.array([facade_glint(7, cell, 1.0) for cell in range(4000)])
    assert facade_glint(7, 12, 1.0) == facade_glint(7, 12, 1.0)
    assert values.mean() == pytest.approx(1.0, abs=0.08)
    assert np.log(values).std() == pytest.approx(1.0, abs=0.05)
    # the same wall seen from two places keeps its glints; a different wall has others
    wall = [[[15.0, -30.0], [15.0, 30.0]]]
    a = parts(scene(segments=wall), QUIET, (0.0, 0.0, 0.0)).walls
    b = parts(scene(segments=wall), QUIET, (0.0, 0.0, 0.0)).walls
    np.testing.assert_array_equal(a, b)
    assert np.std(np.log(a[a.max(axis=1) > 0].max(axis=1))) > 0.3


def test_a_facade_seen_along_the_street_returns_more_than_one_met_head_on():
    # a facade's return is mostly its diffuse detail, so the beam receives more from a
    # facade it meets obliquely (a longer stretch of it in the beam) than from one it
    # meets head-on at the same range; a specular wall would return less
    rng = np.random.default_rng(0)
    along = np.array([[[-20.0, 7.0], [120.0, 7.0]]])  # 7 m to the left: 37-45 m at 8-10 deg
    across = np.array([[[41.0, -20.0], [41.0, 20.0]]])  # 41 m ahead, within 10 deg of it
    cases = (
        (along, np.arange(388, 391), (35.0, 50.0)),
        (across, np.arange(-11, 12), (39.5, 43.5)),
    )
    ratios, dominance = [], []
    for _ in range(12):
        received = []
        for walls, rows, (near, far) in cases:
            pop = city_scatterers(walls, np.zeros((0, 2)), np.zeros((0, 2, 2)), 14.0, 1.0, rng)
            facade = Scene(walls, np.array([0.85]), pop.fixed, pop.fixed_rcs, np.array([0.002]))
            p = parts(facade)
            window = slice(int(near / QUIET.range_resolution), int(far / QUIET.range_resolution))
            walls_in, points_in = p.walls[rows, window].sum(), p.points[rows, window].sum()
            received.append((walls_in + points_in) / len(rows))
            dominance.append(points_in / walls_in)
        ratios.append(received[0] / received[1])
    assert min(ratios) > 1.0 and np.mean(ratios) > 2.0
    assert min(dominance[0::2]) > 30  # along the street the detail outshines the wall


def test_dense_scatterers_fixed_across_days_and_foliage_changes():
    rng = np.random.default_rng(0)
    segments = np.array([[[0.0, 20.0], [100.0, 20.0]]])
    roads = np.array([[[0.0, 0.0], [100.0, 0.0]]])
    trees = np.array([[50.0, 30.0]])
    pop = city_scatterers(segments, trees, roads, 14.0, 1.0, rng)
    dense = city_scatterers(segments, trees, roads, 14.0, 2.0, np.random.default_rng(0))
    assert 1.6 < len(dense.fixed) / len(pop.fixed) < 2.4
    cars, car_rcs = np.array([[5.0, 1.0], [6.0, 1.0]]), np.array([0.4, 0.1])
    d1 = day_scatterers(pop, cars, car_rcs, 0.3, np.random.default_rng(1))
    d2 = day_scatterers(pop, cars, car_rcs, 0.3, np.random.default_rng(2))
    # the day's cars come last, as given
    np.testing.assert_array_equal(d1[0][-2:], cars)
    np.testing.assert_array_equal(d1[1][-2:], car_rcs)
    n = len(pop.fixed)
    np.testing.assert_array_equal(d1[0][:n], d2[0][:n])
    assert not np.array_equal(d1[0][n:], d2[0][n:])
    assert np.all(np.abs(pop.fixed[:, 1]) < 25)


def test_simulated_days_differ_by_what_changes():
    # the same pose on two days: same walls and fixed scatterers, other cars and foliage
    days = simulate(SimulationConfig(seed=3, n_days=2, rainy_probability=0.0))
    a, b = days[0].scene, days[1].scene
    assert len(a.segments) != len(b.segments) or not np.array_equal(a.segments, b.segments)
    city = days[0].city
    np.testing.assert_array_equal(a.segments[: len(city.segments)], city.segments)


def test_travel_correlation_known_answers():
    rng = np.random.default_rng(0)
    scans = np.repeat(rng.random((1, 20, 30)), 6, axis=0)
    travelled = np.arange(6) * 2.0
    np.testing.assert_allclose(travel_correlation(scans, travelled, (2.0, 4.0)), 1.0)
    noise = rng.random((6, 20, 30))
    assert abs(travel_correlation(noise, travelled, (2.0,))[0]) < 0.1
    assert np.isnan(travel_correlation(noise, travelled, (50.0,))[0])
    with pytest.raises(InputError, match="travelled"):
        travel_correlation(noise, travelled[:3])


def test_bright_regions_and_patch_features():
    scan = np.zeros((100, 100))
    for r, c in ((10, 10), (50, 50), (80, 20)):
        scan[r : r + 3, c : c + 3] = 0.5  # 27 of 10,000 bins, under 1 %
    assert scan_statistics(scan)["bright_regions"] == 3
    features = patch_features(np.random.default_rng(0).random((400, 512)))
    assert features.shape == (8 * 8, 24) and np.isfinite(features).all()
    with pytest.raises(InputError, match="smaller than one patch"):
        patch_features(np.zeros((10, 10)))


def test_bad_radar_parameters():
    with pytest.raises(InputError, match="wall_coherence"):
        form_scan(scene(), np.zeros(3), RadarConfig(wall_coherence=1.5))
    with pytest.raises(InputError, match="interference_rate"):
        form_scan(scene(), np.zeros(3), RadarConfig(interference_rate=-1.0))
    with pytest.raises(InputError, match="diffuse_looks"):
        form_scan(scene(), np.zeros(3), RadarConfig(diffuse_looks=0))
    with pytest.raises(InputError, match="antenna_height"):
        form_scan(scene(), np.zeros(3), RadarConfig(antenna_height=0.0))
    for edge in (0.0, -0.1, 2.0):
        with pytest.raises(InputError, match="ground_beam_edge"):
            form_scan(scene(), np.zeros(3), RadarConfig(ground_beam_edge=edge))
    with pytest.raises(InputError, match="n_ground"):
        scene([[1.0, 0.0]], [1.0], n_ground=2)


def test_streaks_are_found_with_their_width_and_strength():
    rng = np.random.default_rng(0)
    scan = rng.uniform(0.0, 10 / 255, (400, 512)).astype(np.float32)
    scan[10] *= 3.0  # one azimuth, three times its neighbours
    scan[100:102] *= 2.5  # two azimuths
    scan[300, :60] = 1.0  # a strong return near the radar is not a streak
    found = streaks(scan)
    assert [(a, w) for a, w, _ in found] == [(10, 1), (100, 2)]
    assert found[0][2] == pytest.approx(3.0, rel=0.1)
    assert found[1][2] == pytest.approx(2.5, rel=0.1)
    with pytest.raises(InputError, match="first_bin"):
        streaks(scan, first_bin=512)


def test_quiet_azimuth_gain_sees_a_gain_shared_by_all_ranges():
    rng = np.random.default_rng(1)
    noise = rng.exponential(0.01, (400, 512))
    gain = np.exp(rng.normal(0.0, 0.3, (400, 1)))
    cv_flat, corr_flat = quiet_azimuth_gain(noise)
    cv, corr = quiet_azimuth_gain(noise * gain)
    assert abs(corr_flat) < 0.15 and corr > 0.7
    assert cv > 2 * cv_flat
    with pytest.raises(InputError, match="quiet"):
        quiet_azimuth_gain(noise + 0.5)


def test_point_falloff_measures_the_drop_one_azimuth_off_bright_peaks():
    scan = np.full((400, 512), 0.02)
    scan[100, 200], scan[99, 200], scan[101, 200] = 0.5, 0.45, 0.43  # 0.06 down on average
    scan[0, 300], scan[399, 300], scan[1, 300] = 0.4, 0.38, 0.38  # across the wrap
    scan[50, 10] = 0.9  # too near
    scan[250, 400] = 0.25  # too faint
    drops = np.sort(point_falloff(scan))
    np.testing.assert_allclose(drops, [0.02 * 129.4, 0.06 * 129.4], rtol=1e-6)
    with pytest.raises(InputError, match="first_bin"):
        point_falloff(scan, first_bin=512)


def test_the_azimuth_profile_is_the_two_way_beam_smeared_by_one_azimuth_step():
    # 1.8 degrees one way: 1.273 two way, sd 0.540; one step of 0.9 degrees turned while
    # measuring adds 0.9^2 / 12 to the variance: sd 0.600, -3 dB width 1.412 degrees
    config = RadarConfig(beam_width=np.deg2rad(1.8), n_azimuths=400)
    assert np.rad2deg(config.two_way_beam_width) == pytest.approx(1.412, abs=0.001)
    fine = dataclasses.replace(config, n_azimuths=8000)  # the smear vanishes with the step
    assert np.rad2deg(fine.two_way_beam_width) == pytest.approx(1.8 / np.sqrt(2), abs=0.001)


def test_a_simulated_point_target_falls_as_the_two_way_beam_predicts():
    # through the whole output chain (speckle-free median output, no noise floor in the
    # way): a strong point's drop one azimuth off its peak, in the sensor's dB output
    config = dataclasses.replace(QUIET, point_coherence=1.0)
    scan = form_scan(scene([[40.0, 0.0]], [1.0]), np.zeros(3), config)
    step = 2 * np.pi / config.n_azimuths
    expected = 12.04 * (step / config.two_way_beam_width) ** 2
    (drop,) = point_falloff(scan)
    assert drop == pytest.approx(expected, abs=0.6)  # 0.5 dB output steps, 7 bins pooled


def test_rain_at_77_ghz_attenuates_the_air_and_wets_the_radome():
    k, alpha = RAIN_ATTENUATION
    light, heavy = Weather.rain(1.0), Weather.rain(WET_RADOME_LOSS[1], noise_db=0.3)
    assert light.attenuation_db_per_km == pytest.approx(k) and 0.9 < k < 1.0
    assert Weather.rain(4.0).attenuation_db_per_km == pytest.approx(k * 4.0**alpha)
    assert heavy.radome_loss_db == pytest.approx(WET_RADOME_LOSS[0])
    # a film's loss grows as the cube root of the rain rate
    assert Weather.rain(15.1 / 8).radome_loss_db == pytest.approx(WET_RADOME_LOSS[0] / 2)
    # rain adds no receiver noise
    assert light.noise_db == 0.0 and heavy.noise_db == 0.3
    assert light.wet and heavy.wet and not Weather(noise_db=0.4).wet
    for bad in (lambda: Weather.rain(-1.0), lambda: Weather(radome_loss_db=-0.5),
                lambda: Weather(noise_db=float("nan"))):  # fmt: skip
        with pytest.raises(InputError):
            bad()


def test_a_wet_radome_weakens_the_scene_not_the_noise():
    # the scene's returns (points, walls, ground clutter) lose the two-way loss; the
    # sensor's own returns and the leakage's phase noise arise behind the radome
    config = RadarConfig()
    target = scene([[40.0, 0.0]], [5.0], segments=[[[20.0, -30.0], [20.0, -10.0]]])
    poses = np.zeros((config.n_azimuths, 3))
    wet = Weather(radome_loss_db=3.0)
    dry_parts = power_parts(target, poses, config)
    wet_parts = power_parts(target, poses, config, wet)
    share = 10**-0.3
    for name in ("points", "walls"):  # (sidelobes below 3 % of the noise are not spread)
        dry_power, wet_power = getattr(dry_parts, name), getattr(wet_parts, name)
        assert wet_power.max() == pytest.approx(dry_power.max() * share, rel=1e-5)
        assert wet_power.sum() == pytest.approx(dry_power.sum() * share, rel=0.01)
    np.testing.assert_array_equal(wet_parts.self_coherent, dry_parts.self_coherent)
    bins = (np.arange(config.n_bins) + 0.5) * config.range_resolution
    clutter = config.clutter_gain * np.exp(-bins / 20.0) * (1 - share)
    highpass = (bins / config.highpass_range) ** 4 / (1 + (bins / config.highpass_range) ** 4)
    np.testing.assert_allclose(dry_parts.bin_diffuse - wet_parts.bin_diffuse,
                               clutter * highpass, rtol=1e-4, atol=1e-7)  # fmt: skip
    # in the output: the target's peak falls by ~3 dB (6 of the 0.5 dB steps of the
    # native bins), the noise far out (no ground clutter there) stays where it was
    config = dataclasses.replace(config, clutter_gain=0.0)
    dry_scan = form_scan(target, np.zeros(3), config, None)
    wet_scan = form_scan(target, np.zeros(3), config, None, wet)
    b = int(40.0 / config.range_resolution)
    steps = (dry_scan[0, b] - wet_scan[0, b]) * 255 * config.db_per_unit / 255 / 0.5
    assert steps == pytest.approx(6.0, abs=1.5)
    np.testing.assert_array_equal(wet_scan[100:300, 400:], dry_scan[100:300, 400:])


def test_rainy_days_draw_a_rain_rate_and_dry_days_only_the_receivers_noise():
    days = simulate(SimulationConfig(seed=0, n_days=12, rainy_probability=0.5,
                                     city=CityConfig(blocks_x=2, blocks_y=2)))  # fmt: skip
    wet = [d.weather for d in days if d.weather.wet]
    dry = [d.weather for d in days if not d.weather.wet]
    assert wet and dry
    for w in wet + dry:
        assert 0.0 <= w.noise_db <= 0.5
    k, alpha = RAIN_ATTENUATION
    for w in wet:
        rate = (w.attenuation_db_per_km / k) ** (1 / alpha)
        assert RAIN_RATES[0] <= rate <= RAIN_RATES[1]
        assert w.radome_loss_db == pytest.approx(Weather.rain(rate).radome_loss_db)
    assert all(w.attenuation_db_per_km == 0 and w.radome_loss_db == 0 for w in dry)


def test_pooling_lattice_holds_the_sums_of_native_levels():
    lattice = np.flatnonzero(pooling_lattice(7, 129.4))
    # native levels of 1, 2, 3, 4, 5, 6 power counts: 0, 6, 9, 12, 14, 15; their sums of 7
    assert lattice[:8].tolist() == [0, 6, 9, 12, 14, 15, 17, 18]
    assert lattice[-1] == 255 * 7 and np.all(np.diff(lattice[10:]) == 1)
    native = np.flatnonzero(pooling_lattice(1, 129.4))
    assert native[:6].tolist() == [0, 6, 9, 12, 14, 15] and native[-1] == 255


def test_outputs_lie_on_the_pooling_lattice_at_every_power():
    # a scan's output is the mean of 7 native 8-bit bins, as the real pooled scans are:
    # never one of the sums no native levels add up to (1-5, 7, 8, 10 ... output steps),
    # at any power between the table's levels
    config = dataclasses.replace(QUIET, gain_jitter_db=0.45, interference_rate=2.0)
    s = scene([[x, y] for x in (20.0, 47.3, 81.1) for y in (-9.0, 3.3)], [0.7] * 6)
    steps = 255 * config.native_per_bin
    lattice = pooling_lattice(config.native_per_bin, config.db_per_unit)
    for seed, noise_db in ((0, 0.0), (1, 0.37), (2, 1.9)):
        scan = form_scan(s, np.zeros(3), config, np.random.default_rng(seed), Weather(noise_db))
        k = np.rint(scan * steps).astype(int)
        assert np.allclose(scan * steps, k, atol=1e-3)
        assert lattice[k].all()
        assert np.mean(k == 0) > 0.05 and np.mean((k > 0) & (k <= 18)) > 0.05


def test_a_power_between_table_levels_mixes_the_two_levels():
    # a bin of diffuse power a share x of the way (in log power) from one table level to
    # the next is drawn from the upper level with chance x, so its mean output lies the
    # same share of the way between theirs, and each output is one of theirs
    table = output_table(QUIET)
    k = table_level(0.5)
    lo, hi = float(table[0, k].mean()), float(table[0, k + 1].mean())
    n_az, n_bins = 400, 512
    rng = np.random.default_rng(3)
    quantiles = rng.integers(0, 64, (n_az, n_bins), dtype=np.uint8)
    dither = rng.integers(0, 256, (n_az, n_bins), dtype=np.uint8)
    zeros, f32 = np.zeros((n_az, n_bins), dtype=np.float32), np.float32
    near, rows, gain = np.zeros((n_az, 0), f32), np.zeros(n_az, f32), np.ones(n_az, f32)
    for x in (0.0, 0.25, 0.7):
        bins = np.full(n_bins, 10 ** (0.5 + 0.05 * x), f32)
        out = draw_output(zeros, zeros, np.zeros(2, f32), near, zeros, bins, rows, gain,
                          quantiles, dither, table)  # fmt: skip
        assert out.mean() == pytest.approx(lo + x * (hi - lo), abs=0.02 * (hi - lo) + 1e-4)
        # every output is one the two levels hold, not a value between them
        held = np.rint(table[0, k : k + 2] * 255 * 7)
        assert np.isin(np.rint(out * 255 * 7), held).all()


@numba.njit(fastmath=True)
def scalar_log(x):  # pragma: no cover
    """Natural log of each element of a 2-d float32 array, one scalar ``logf`` at a time."""
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        for b in range(x.shape[1]):
            out[i, b] = np.log(x[i, b])
    return out


def test_numpys_log_lies_well_within_the_slack_of_the_scalar_log():
    # the look-up trusts the vectorised log only where a bin lies more than the slack
    # from where its table level changes: its error must be far below that
    x = (10.0 ** np.random.default_rng(5).uniform(-1, 14, (100, 10000))).astype(np.float32)
    step = np.float32(_TABLE_STEP * np.log(10.0))
    error = np.abs(np.log(x).astype(np.float64) - scalar_log(x)) / step
    assert error.max() < _LOG_SLACK / 4


def table_edges(n_az, n_bins, rng):
    """Total powers (float32) at and within a few units in the last place of where a bin's
    table level changes: whole table positions, or a dither's threshold between them; and
    the dither that goes with them."""
    floor, step = np.log(10.0) * _TABLE_FLOOR, np.log(10.0) * _TABLE_STEP
    dither = rng.integers(0, 256, (n_az, n_bins), dtype=np.uint8)
    whole = rng.integers(1, 200, (n_az, n_bins))
    at_threshold = rng.random((n_az, n_bins)) < 0.5
    position = whole + np.where(at_threshold, (dither + 0.5) / 256, 0.0)
    total = np.exp(floor + position * step).astype(np.float32)
    ulps = rng.integers(-3, 4, (n_az, n_bins)).astype(np.int32)
    return (total.view(np.int32) + ulps).view(np.float32), dither


def test_the_vectorised_log_places_every_bin_as_the_scalar_log_does():
    # bins at their table levels' edges, with a log off by up to 40 % of the slack: the
    # output is the one the scalar log gives, bit for bit
    table = output_table(QUIET)
    rng = np.random.default_rng(11)
    n_az, n_bins = 300, 509  # not a multiple of the eight flags looked at a time
    total, dither = table_edges(n_az, n_bins, rng)
    diffuse = (total / rng.uniform(1, 300, (n_az, n_bins))).astype(np.float32)
    quantiles = rng.integers(0, 64, (n_az, n_bins), dtype=np.uint8)
    exact = scalar_log(total)
    step = np.log(10.0) * _TABLE_STEP
    off = (exact + rng.uniform(-0.4, 0.4, exact.shape) * _LOG_SLACK * step).astype(np.float32)
    args = (quantiles, dither, table, _TABLE_FLOOR, _TABLE_STEP)
    want = _look_up(total, diffuse, exact, *args)
    for log_total in (np.log(total), off):
        got = _look_up(total, diffuse, log_total, *args)
        assert np.array_equal(got.view(np.uint32), want.view(np.uint32))
    # the test bites: the log that is off moves many bins across a whole position
    floor = np.log(10.0) * _TABLE_FLOOR
    moved = np.floor((off - floor) / step) != np.floor((exact.astype(np.float64) - floor) / step)
    assert moved.mean() > 0.05


def test_a_car_panel_returns_within_its_specular_lobe_a_brick_wall_at_every_incidence():
    # the same 4.5 m wall 20 m ahead, once rough (brick) and once a car's long side
    config = QUIET
    n = config.n_azimuths
    angles = -config.azimuths
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    origins = np.zeros((n, 2))
    wall = np.array([[[20.0, -2.25], [20.0, 2.25]]])
    one, keys = np.ones(1), np.zeros(1, dtype=np.int64)
    lobe = CAR_LOBES[0]
    out = {}
    for name, lobes in (("rough", np.zeros(1)), ("smooth", np.full(1, lobe))):
        ranges, strength, _, which = wall_hits(
            origins, directions, wall, 0.7 * one, lobes, one, np.full(1, -np.inf), keys, config
        )
        out[name] = np.where(which[:, 0] == 0, strength[:, 0], 0.0)
    hit = out["rough"] > 0
    assert hit.sum() >= 10 and np.array_equal(hit, out["smooth"] > 0)
    theta = np.abs(np.angle(np.exp(1j * config.azimuths[hit])))  # from the panel's normal
    np.testing.assert_allclose(out["smooth"][hit], 0.7 * np.exp(-0.5 * (theta / lobe) ** 2))
    oblique = theta > 1.5 * lobe
    assert oblique.any() and np.all(out["smooth"][hit][oblique] < 0.33 * 0.7)
    # the rough wall: its incidence law 0.3 + 0.7 cos^2 times the glint of the cell hit
    along = (20.0 * np.tan(angles[hit]) + 2.25) / config.wall_glint_cell
    glint = [facade_glint(0, int(c), config.wall_glint_sigma) for c in along]
    law = 0.7 * (0.3 + 0.7 * np.cos(theta) ** 2) * np.array(glint)
    np.testing.assert_allclose(out["rough"][hit], law, rtol=1e-6)


def test_car_panel_lobes_of_the_long_sides_and_the_ends():
    car = np.array([[[0.0, 0.0], [4.5, 0.0]], [[4.5, 0.0], [4.5, 1.8]]])
    lobes, peaks = car_panel_lobes(car)
    np.testing.assert_allclose(lobes, CAR_LOBES)
    # an end: 0.4 of the length, its power spread over a lobe 5 times as wide
    np.testing.assert_allclose(peaks, [1.0, 0.4 * CAR_LOBES[0] / CAR_LOBES[1]])
    assert peaks[1] == pytest.approx(0.08)


@settings(max_examples=30, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.lists(st.tuples(st.floats(-300, 300), st.floats(-300, 300)), min_size=1, max_size=6),
)
def test_a_scenes_index_finds_every_target_in_reach_and_answers_a_repeated_box_alike(seed, path):
    # consecutive queries along a path (each repeated, and a step of 1 m on) answer as a
    # fresh index does, and hold every segment and point within the radius
    rng = np.random.default_rng(seed)
    starts = rng.uniform(-400, 400, (60, 2))
    segments = np.stack([starts, starts + rng.uniform(-30, 30, (60, 2))], axis=1)
    points = rng.uniform(-400, 400, (2000, 2))
    scene = Scene(segments, np.full(60, 0.5), points, np.ones(2000))
    for x, y in path:
        for xy in (np.array([x, y]), np.array([x, y]), np.array([x + 1.0, y])):
            seg_ids, point_ids = scene.near(xy, 150.0)
            fresh = Scene(segments, np.full(60, 0.5), points, np.ones(2000)).near(xy, 150.0)
            assert np.array_equal(seg_ids, fresh[0]) and np.array_equal(point_ids, fresh[1])
            within = np.flatnonzero(np.hypot(*(points - xy).T) <= 150.0)
            assert np.isin(within, point_ids).all()
            ends = np.hypot(*(segments - xy).transpose(2, 0, 1)).min(axis=1) <= 150.0
            assert np.isin(np.flatnonzero(ends), seg_ids).all()
