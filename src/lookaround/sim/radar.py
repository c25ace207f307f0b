"""Scan formation of a Navtech-like spinning FMCW radar.

A scan is ``(n_azimuths, n_bins)`` float32 power in [0, 1], azimuth first; as in the
Oxford data, azimuth ``i`` is ``2 pi i / n_azimuths`` clockwise from the vehicle's x axis
(forward), i.e. row ``i`` looks along world heading ``yaw - 2 pi i / n_azimuths``. A
rotation of the vehicle by one azimuth step counter-clockwise rolls the scan by one row.

Expected received power, in units of the receiver noise power:

- per azimuth the first wall along the beam returns power (stronger at normal incidence,
  smeared in range when the beam grazes it, varying along the wall with its facade
  detail) and shadows what lies behind: walls and point targets behind it return only
  the share that passes it (through gaps and windows: its ``transmission``; over a car's
  roof, the rays that descend less steeply than its roof line); the
  rough ground's scatterers return the less the lower they are seen (the grazing angle
  from the antenna's height), and the nearest ground lies below the fan beam's main lobe
  (``ground_beam_edge``); a multipath ghost appears at twice the nearest wall's range;
- powers fall with range (spreading, the day's attenuation), lose a wet radome's share
  (:class:`lookaround.sim.radar_config.Weather`), and pass the receiver's high-pass
  filter, which suppresses the nearest metres;
- the antenna pattern spreads each return along azimuth: the two-way pattern (the
  return passes the antenna twice), a Gaussian main lobe ``1 / sqrt 2`` as wide as the
  one-way beam that lights the walls, plus sidelobes; the range FFT's window and phase
  noise spread strong returns along range;
- the sensor's own returns light the first 3 m (transmitter-to-receiver leakage and the
  radome's reflection as the high-pass leaves them), fixed in the vehicle's frame and
  varying from azimuth to azimuth as the real sensor's do; the leakage's phase noise
  raises the floor out to tens of metres (shaped by the high-pass); ground clutter the
  near range;
- the ADC clips when an azimuth's total return is too strong: the clipped chirp's
  harmonics raise the whole azimuth (a streak across all ranges);
- other radars' chirps interfere now and then, raising a few azimuths across all ranges.

The output is then drawn, per bin, from the distribution of what the sensor reports for
that expected power (:func:`lookaround.sim.output.pooled_output_table`): a steady
return (walls, point targets: Rician) over fully developed speckle of the diffuse power
and receiver noise (the mean of ``diffuse_looks`` looks), correlated over the range cell,
quantised to integer power counts, 0.5 dB steps of 8 bits, and mean-pooled from the
native bins into the output bin, as the benchmark pools the real scans. Neighbouring
bins along range share the range cell across their boundary: their draws are rank
correlated as their pooled native fields are
(:func:`lookaround.sim.output.adjacent_bin_correlation`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from lookaround.core.errors import InputError
from lookaround.sim.output import (
    TABLE_QUANTILES,
    copula_mixing,
    correlated_quantiles,
    draw_output,
    pooled_output_table,
)
from lookaround.sim.psf import psf_taps, spread_returns
from lookaround.sim.radar_config import FAIR_WEATHER, RadarConfig, Weather
from lookaround.sim.rays import mirror_hits, wall_hits
from lookaround.sim.receiver import (
    azimuth_gain,
    clipping,
    highpass,
    interference,
    point_range_gain,
    radome_transmission,
    range_gain,
    self_return,
)
from lookaround.sim.returns import add_ground_continuum, add_wall_returns, splat_points
from lookaround.sim.world import CAR_HEIGHT, Scene, car_panel_lobes

SCAN_MODEL = 23
"""Version of the simulator's output: raise it whenever the same configuration gives other
scans (scan formation, the city, the driving). Written days and cached descriptors of
simulated scans are keyed by it, with the configuration."""


@lru_cache(maxsize=8)
def _check(config: RadarConfig) -> None:
    """:meth:`RadarConfig.check`, once per configuration (a failed check is not kept)."""
    config.check()


def form_scan(
    scene: Scene,
    pose: np.ndarray,
    config: RadarConfig,
    rng: np.random.Generator | None = None,
    weather: Weather = FAIR_WEATHER,
    transient: np.ndarray | None = None,
) -> np.ndarray:
    """Simulate one scan.

    Args:
        scene: what the radar can see (walls and point targets).
        pose: ``(3,)`` sensor pose ``(x, y, yaw)`` in metres and radians, or
            ``(n_azimuths, 3)`` one pose per azimuth (motion distortion).
        config: sensor parameters.
        rng: source of speckle, noise and interference; None gives the median output of
            the expected power, without interference.
        weather: the day's conditions.
        transient: ``(K, 2, 2)`` extra wall segments of this moment only (moving traffic),
            cars' sides: reflectivity 0.8 in their specular lobes
            (:func:`lookaround.sim.world.car_panel_lobes`),
            :data:`lookaround.sim.world.CAR_HEIGHT` tall.

    Returns:
        ``(n_azimuths, n_bins)`` float32 in [0, 1], multiples of ``1 / (255 n)``: the
        mean of the ``n`` (:attr:`RadarConfig.native_per_bin`) 8-bit native bins it pools.
    """
    _check(config)
    poses = np.asarray(pose, dtype=np.float64)
    if poses.shape == (3,):
        poses = np.broadcast_to(poses, (config.n_azimuths, 3))
    if poses.shape != (config.n_azimuths, 3) or not np.isfinite(poses).all():
        raise InputError(
            f"pose must be finite (3,) or ({config.n_azimuths}, 3), got shape {poses.shape}"
        )
    parts = power_parts(scene, poses, config, weather, transient)
    shape = parts.walls.shape
    row_diffuse = clipping(config, parts.row_total, rng)
    cell = config.speckle_cell / config.native_resolution
    row_gain = np.ones(shape[0], dtype=np.float32)
    if rng is not None:
        # other radars' chirps come through the radome, as the scene's returns do
        row_diffuse += interference(config, rng) * np.float32(radome_transmission(weather))
        row_gain = azimuth_gain(config, rng)
        # uniform 16-bit draws for the quantiles and 8-bit ones for the dither, straight
        # from the generator's 64-bit words
        n_draws, n_dither = shape[0] * (shape[1] + 1), shape[0] * shape[1]
        words = rng.bit_generator.random_raw(-(-(2 * n_draws + n_dither) // 8))
        raw = words.view(np.uint8)
        draws = raw[: 2 * n_draws].view(np.uint16)
        mixing = copula_mixing(config.native_per_bin, cell)
        quantiles = correlated_quantiles(
            draws.reshape(shape[0], shape[1] + 1), mixing, TABLE_QUANTILES
        )
        dither = raw[2 * n_draws : 2 * n_draws + n_dither].reshape(shape)
    else:
        quantiles = np.full(shape, TABLE_QUANTILES // 2, dtype=np.uint8)
        dither = np.full(shape, 128, dtype=np.uint8)  # the nearer table level
    bin_diffuse = parts.bin_diffuse + np.float32(10 ** (weather.noise_db / 10))  # + noise
    table = pooled_output_table(
        config.native_per_bin,
        cell,
        config.noise_counts,
        config.db_per_unit,
        config.diffuse_looks,
        config.uncorrelated_share,
    )
    shares = np.array([config.point_coherence, config.wall_coherence], dtype=np.float32)
    return draw_output(
        parts.points,
        parts.walls,
        shares,
        parts.self_coherent,
        parts.ground,
        bin_diffuse,
        row_diffuse,
        row_gain,
        quantiles,
        dither,
        table,
    )


class PowerParts(NamedTuple):
    """Expected received power of a scan without receiver noise, in noise units, by
    source: ``points`` and ``walls`` ``(n_azimuths, n_bins)`` (with their sidelobes; a
    share ``wall_coherence`` of the walls' power is steady, the rest speckles), the
    sensor's own steady returns ``self_coherent`` in the first bins (:func:`self_return`,
    ``(n_azimuths, n_near)``), the rough ground's continuum ``ground`` ``(n_azimuths,
    n_bins)`` (diffuse), per-bin ``bin_diffuse`` (near-range clutter, phase noise)
    ``(n_bins,)``, and per-azimuth ``row_total`` ``(n_azimuths,)``: the summed power each
    azimuth's chirp receives (:func:`clipping`)."""

    points: np.ndarray
    walls: np.ndarray
    self_coherent: np.ndarray
    ground: np.ndarray
    bin_diffuse: np.ndarray
    row_total: np.ndarray


def expected_power(
    scene: Scene,
    poses: np.ndarray,
    config: RadarConfig,
    weather: Weather = FAIR_WEATHER,
    transient: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Expected received power without receiver noise, in units of the noise power, for
    ``(n_azimuths, 3)`` poses, in two ``(n_azimuths, n_bins)`` float32 parts: coherent
    (a steady amplitude in each bin: point targets and the specular share
    ``wall_coherence`` of the walls, with their antenna and range sidelobes, the sensor's own
    returns) and diffuse (a random amplitude: the rest of the walls' return, rough at a few
    millimetres' wavelength, the rough ground's continuum, near-range clutter, phase
    noise, the expected streaks of a clipping ADC)."""
    parts = power_parts(scene, poses, config, weather, transient)
    ps, ws = np.float32(config.point_coherence), np.float32(config.wall_coherence)
    coherent = ps * parts.points + ws * parts.walls + _padded(parts.self_coherent, config.n_bins)
    diffuse = (
        (1 - ps) * parts.points
        + (1 - ws) * parts.walls
        + parts.ground
        + parts.bin_diffuse[None, :]
        + clipping(config, parts.row_total)[:, None]
    )
    return coherent, diffuse


def power_parts(
    scene: Scene,
    poses: np.ndarray,
    config: RadarConfig,
    weather: Weather = FAIR_WEATHER,
    transient: np.ndarray | None = None,
) -> PowerParts:
    """The expected power of a scan by source, for ``(n_azimuths, 3)`` poses."""
    origins = poses[:, :2]
    angles = poses[:, 2] - config.azimuths
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    centre = origins.mean(axis=0)
    spread = float(np.linalg.norm(origins - centre, axis=1).max())
    seg_ids, point_ids = scene.near(centre, config.max_range + spread)

    bins = (np.arange(config.n_bins) + 0.5) * config.range_resolution  # bin centres, metres
    power = np.zeros((config.n_azimuths, config.n_bins), dtype=np.float32)
    segments, reflectivity = scene.segments[seg_ids], scene.reflectivity[seg_ids]
    transmission = (
        np.zeros(len(seg_ids)) if scene.transmission is None else scene.transmission[seg_ids]
    )
    heights = np.full(len(seg_ids), np.inf) if scene.heights is None else scene.heights[seg_ids]
    lobes = np.zeros(len(seg_ids)) if scene.lobes is None else scene.lobes[seg_ids]
    keys = seg_ids.astype(np.int64)
    if transient is not None and len(transient):
        car_lobes, car_peaks = car_panel_lobes(transient)
        segments = np.concatenate([segments, transient])
        reflectivity = np.concatenate([reflectivity, 0.8 * car_peaks])
        lobes = np.concatenate([lobes, car_lobes])
        transmission = np.concatenate([transmission, np.zeros(len(transient))])
        heights = np.concatenate([heights, np.full(len(transient), CAR_HEIGHT)])
        keys = np.concatenate([keys, -1 - np.arange(len(transient), dtype=np.int64)])
    clearance = np.ascontiguousarray(config.antenna_height - heights, dtype=np.float64)
    transmission = np.ascontiguousarray(transmission, dtype=np.float64)
    lobes = np.ascontiguousarray(lobes, dtype=np.float64)
    ranges, strength, smear, which = wall_hits(
        origins, directions, segments, reflectivity, lobes, transmission, clearance, keys, config
    )
    nearest = which[:, 0]
    add_wall_returns(power, ranges, strength, smear, config.range_resolution, config.ghost_gain)
    if config.mirror_gain > 0 and len(segments):
        mirrored = mirror_hits(
            origins, directions, segments, reflectivity, lobes, keys, ranges[:, 0], nearest, config
        )
        add_wall_returns(power, *mirrored, config.range_resolution, 0.0)
    points = np.zeros_like(power)
    if len(point_ids):
        yaw = float(poses[config.n_azimuths // 2, 2])
        splat_points(
            points,
            np.ascontiguousarray(origins),
            yaw,
            point_ids,
            scene.points,
            scene.point_rcs,
            len(scene.points) - scene.n_ground,
            ranges,
            which,
            np.ascontiguousarray(segments, dtype=np.float64),
            transmission,
            clearance,
            np.full(len(scene.points), np.inf)
            if scene.point_heights is None
            else np.ascontiguousarray(scene.point_heights, dtype=np.float64),
            config.range_resolution,
            config.antenna_height,
            config.ground_edge_range,
        )
    gain = range_gain(bins, config, weather).astype(np.float32)
    taps = psf_taps(config)
    walls = spread_returns(power, gain, *taps)
    point_gain = (gain * point_range_gain(bins, config)).astype(np.float32)
    points = spread_returns(points, point_gain, *taps)
    ground = np.zeros_like(power)
    if scene.ground_continuum > 0:
        add_ground_continuum(
            ground,
            ranges,
            which,
            transmission,
            clearance,
            scene.ground_continuum,
            config.range_resolution,
            config.antenna_height,
            config.ground_edge_range,
        )
        ground *= point_gain  # as the ground's scatterers fall with range
    own = self_return(config)
    # ground clutter comes through the radome; the leakage's phase noise arises inside it
    clutter = config.clutter_gain * radome_transmission(weather)
    diffuse = clutter * np.exp(-bins / 20.0) * highpass(bins, config)
    diffuse += (
        config.phase_noise_gain
        * highpass(bins, config)
        / (1.0 + (bins / config.phase_noise_range) ** 2)
    )
    total = points.sum(axis=1) + walls.sum(axis=1) + own.sum(axis=1) + ground.sum(axis=1)
    f32 = np.float32
    return PowerParts(points, walls, own, ground, diffuse.astype(f32), total.astype(f32))


def _padded(near: np.ndarray, n_bins: int) -> np.ndarray:
    """``(n_azimuths, n_near)`` padded with zeros to ``(n_azimuths, n_bins)``."""
    return np.pad(near, ((0, 0), (0, n_bins - near.shape[1])))
