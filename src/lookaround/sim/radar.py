"""Scan formation of a Navtech-like spinning FMCW radar.

A scan is ``(n_azimuths, n_bins)`` float32 power in [0, 1], azimuth first; as in the
Oxford data, azimuth ``i`` is ``2 pi i / n_azimuths`` clockwise from the vehicle's x axis
(forward), i.e. row ``i`` looks along world heading ``yaw - 2 pi i / n_azimuths``. A
rotation of the vehicle by one azimuth step counter-clockwise rolls the scan by one row.

Expected received power, in units of the receiver noise power:

- per azimuth the first wall along the beam returns power (stronger at normal incidence,
  smeared in range when the beam grazes it, varying along the wall with its facade
  detail) and shadows what lies behind: walls and point targets behind it return only
  the share that passes it (over it, through gaps and windows: its ``transmission``); the
  rough ground's scatterers return the less the lower they are seen (the grazing angle
  from the antenna's height), and the nearest ground lies below the fan beam's main lobe
  (``ground_beam_edge``); a multipath ghost appears at twice the nearest wall's range;
- powers fall with range (spreading, the day's attenuation) and pass the receiver's
  high-pass filter, which suppresses the nearest metres;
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
that expected power (:func:`pooled_output_table`): a steady return (walls, point
targets: Rician) over fully developed speckle of the diffuse power and receiver noise
(the mean of ``diffuse_looks`` looks), correlated over the range cell, quantised to
integer power counts, 0.5 dB steps of 8 bits, and mean-pooled from the native bins into
the output bin, as the benchmark pools the real scans. Neighbouring bins along range
share the range cell across their boundary: their draws are rank correlated as their
pooled native fields are (:func:`adjacent_bin_correlation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numba
import numpy as np
from scipy import stats

from lookaround.core.errors import InputError
from lookaround.sim.world import Scene

SCAN_MODEL = 14
"""Version of the simulator's output: raise it whenever the same configuration gives other
scans (scan formation, the city, the driving). Written days and cached descriptors of
simulated scans are keyed by it, with the configuration."""
TRAFFIC_TRANSMISSION = 0.3  # two-way power passing over / under a moving car
_MAX_HITS = 4  # walls along a beam that are seen (each behind the ones in front)
_R_REF = 10.0  # metres: range at which a unit-strength target has ``target_gain``
_TABLE_QUANTILES = 64  # quantiles per expected power in the output table
_TABLE_STEP = 0.05  # log10 steps of expected power in the output table
_TABLE_FLOOR = -1.0  # log10 of the lowest expected power in the table (gain below 1)
_COHERENT_STEPS = 8  # diffuse shares 1, 1/2, ..., 1/128 in the output table
# the compiler's fast-math licences that keep inf and nan meaning what they mean
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


@dataclass(frozen=True)
class RadarConfig:
    """Sensor and scan-formation parameters (defaults tuned against real Oxford scans).

    Powers are linear, in units of the mean receiver noise power of a range cell.
    """

    n_azimuths: int = 400
    n_bins: int = 512
    range_resolution: float = 0.3024  # metres per output bin (7 native bins of 0.0432 m)
    native_resolution: float = 0.0432  # metres per bin of the sensor itself (CTS350-X)
    rotation_hz: float = 4.0
    beam_width: float = np.deg2rad(1.8)  # -3 dB width of the one-way main lobe, radians
    azimuth_sidelobe_db: float = -28.0  # antenna sidelobes next to the main lobe
    azimuth_sidelobe_width: float = np.deg2rad(2.0)  # their decay scale, radians
    range_lobe: float = 0.14  # metres: sd of the range main lobe (power): speckle_cell / sqrt 2
    range_sidelobe_db: float = -42.0  # range sidelobes (window, phase noise) next to a peak
    range_sidelobe_width: float = 0.6  # their decay scale, metres
    target_gain: float = 2.1e5  # power of a unit target at 10 m
    range_exponent: float = 1.3  # power falls as range ** -exponent
    highpass_range: float = 7.0  # metres: corner of the receiver's 2nd-order high-pass
    wall_glint_sigma: float = 1.8  # log-spread of a wall's return from cell to cell
    wall_glint_cell: float = 0.8  # metres along a wall over which its return is constant
    wall_coherence: float = 0.5  # specular (steady) share of a wall's return, the rest speckles
    point_coherence: float = 0.5  # steady share of point targets' return, the rest speckles
    ghost_gain: float = 0.03  # multipath ghost power relative to the direct return
    mirror_gain: float = 0.1  # two-way specular share of a facade: what it shows mirrored
    mirror_reach: float = 60.0  # metres: farthest facade that mirrors, and reach behind it
    clutter_gain: float = 0.3  # near-range ground clutter at 0 m, decaying over 20 m
    antenna_height: float = 2.0  # metres above the ground: the ground's grazing angle
    # depression angle of the fan beam's lower half-power edge (two-way): the ground at
    # range r is seen at 1 / (1 + (r0 / r)^4) of its power, r0 = antenna_height / tan(this)
    ground_beam_edge: float = np.deg2rad(4.6)
    # the sensor's own returns (leakage, radome) in the vehicle's frame: their mean profile
    # as (metres, dB above the noise) knots, interpolated in dB, none beyond the last knot
    # (an empty tuple: none at all), and the sd (dB) and correlation length (azimuths) of
    # their fixed azimuth pattern out to / beyond SELF_RETURN_SPLIT metres
    self_return_profile: tuple[tuple[float, float], ...] = (
        (0.0, 11.5), (0.22, 11.5), (0.45, 16.5), (0.7, 20.0), (1.1, 19.0), (1.3, 16.0),
        (1.5, 7.5), (1.6, 6.5), (2.1, 7.0), (2.4, 3.5), (2.7, 0.0), (3.0, -6.0))  # fmt: skip
    self_return_pattern_db: tuple[float, float] = (3.4, 2.8)
    self_return_pattern_azimuths: tuple[float, float] = (6.0, 1.0)
    phase_noise_gain: float = 0.5  # the leakage's phase-noise skirt, past the high-pass
    phase_noise_range: float = 40.0  # metres beyond which the skirt falls as range ** -2
    saturation_power: float = 1.2e6  # summed power of a chirp that clips with probability 1/e
    streak_fraction: float = 2.0e-6  # power per bin of a clipped chirp's streak per unit power
    interference_rate: float = 1.0  # interfering chirps per scan, on average
    interference_power: float = 30.0  # median power per bin of an interfering chirp
    gain_jitter_db: float = 0.45  # sd of each azimuth's receiver gain, dB
    gain_jitter_azimuths: float = 0.7  # correlation length of that gain, azimuths
    speckle_cell: float = 0.2  # metres: amplitude correlation length along range
    noise_counts: float = 2.05  # mean noise power in the sensor's integer power counts
    diffuse_looks: int = 2  # independent looks averaged into a bin's diffuse power
    db_per_unit: float = 129.4  # output 1.0 = this many dB above one power count

    def check(self) -> None:
        if self.n_azimuths < 8 or self.n_bins < 8:
            raise InputError(
                f"need at least 8 azimuths and 8 range bins, got {self.n_azimuths} x {self.n_bins}"
            )
        positive = ("range_resolution", "native_resolution", "rotation_hz", "beam_width",
                    "azimuth_sidelobe_width", "range_lobe", "range_sidelobe_width", "target_gain",
                    "highpass_range", "phase_noise_range", "wall_glint_cell",
                    "saturation_power", "speckle_cell", "noise_counts", "db_per_unit",
                    "mirror_reach", "antenna_height")  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"{name} must be > 0, got {getattr(self, name)}")
        non_negative = ("wall_glint_sigma", "ghost_gain", "mirror_gain", "clutter_gain",
                        "phase_noise_gain", "streak_fraction",
                        "interference_rate", "interference_power", "gain_jitter_db",
                        "gain_jitter_azimuths")  # fmt: skip
        for name in non_negative:
            if not getattr(self, name) >= 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0 < self.ground_beam_edge <= np.pi / 2:
            raise InputError(
                f"ground_beam_edge must be in (0, pi/2] radians, got {self.ground_beam_edge}"
            )
        if not (isinstance(self.diffuse_looks, int) and self.diffuse_looks >= 1):
            raise InputError(f"diffuse_looks must be an integer >= 1, got {self.diffuse_looks}")
        if self.gain_jitter_db > 3.0:
            raise InputError(f"gain_jitter_db must be at most 3 dB, got {self.gain_jitter_db}")
        knots = np.asarray(self.self_return_profile, dtype=float)
        if knots.size and not (knots.ndim == 2 and knots.shape[1] == 2
                               and np.all(np.isfinite(knots)) and np.all(np.diff(knots[:, 0]) > 0)
                               and knots[0, 0] >= 0):  # fmt: skip
            raise InputError(
                "self_return_profile must be (metres, dB) knots at increasing ranges from "
                f">= 0 m, got {self.self_return_profile}"
            )
        for name in ("self_return_pattern_db", "self_return_pattern_azimuths"):
            values = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if values.shape != (2,) or not np.all(values >= 0):
                raise InputError(f"{name} must be two values >= 0, got {getattr(self, name)}")
        for name in ("wall_coherence", "point_coherence"):
            if not 0 <= getattr(self, name) <= 1:
                raise InputError(f"{name} must be in [0, 1], got {getattr(self, name)}")

    @property
    def two_way_beam_width(self) -> float:
        """-3 dB width (radians) of the two-way pattern, which a return's azimuth profile
        shows (it passes the antenna twice): ``beam_width / sqrt 2`` for a Gaussian lobe."""
        return self.beam_width / np.sqrt(2.0)

    @property
    def ground_edge_range(self) -> float:
        """Metres: the ground nearer than this lies below the fan beam's lower half-power
        edge, ``antenna_height / tan(ground_beam_edge)``."""
        return self.antenna_height / np.tan(self.ground_beam_edge)

    @property
    def max_range(self) -> float:
        return self.n_bins * self.range_resolution

    @property
    def azimuths(self) -> np.ndarray:
        """``(n_azimuths,)`` radians clockwise from the vehicle's heading."""
        return 2 * np.pi * np.arange(self.n_azimuths) / self.n_azimuths

    @property
    def native_per_bin(self) -> int:
        """Native sensor bins mean-pooled into one output bin (at least 1)."""
        return max(1, round(self.range_resolution / self.native_resolution))


@dataclass(frozen=True)
class Weather:
    """Conditions of one day: extra receiver noise and two-way attenuation."""

    noise_db: float = 0.0
    attenuation_db_per_km: float = 0.0


def form_scan(
    scene: Scene,
    pose: np.ndarray,
    config: RadarConfig,
    rng: np.random.Generator | None = None,
    weather: Weather = Weather(),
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
            reflectivity 0.8, transmission ``TRAFFIC_TRANSMISSION``.

    Returns:
        ``(n_azimuths, n_bins)`` float32 in [0, 1], multiples of ``1 / (255 n)``: the
        mean of the ``n`` (:attr:`RadarConfig.native_per_bin`) 8-bit native bins it pools.
    """
    config.check()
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
        row_diffuse += interference(config, rng)
        row_gain = azimuth_gain(config, rng)
        draws = np.frombuffer(rng.bytes(2 * shape[0] * (shape[1] + 1)), dtype=np.uint16)
        mixing = copula_mixing(config.native_per_bin, cell)
        quantiles = _correlated_quantiles(draws.reshape(shape[0], shape[1] + 1), mixing,
                                          _TABLE_QUANTILES)  # fmt: skip
    else:
        quantiles = np.full(shape, _TABLE_QUANTILES // 2, dtype=np.uint8)
    bin_diffuse = parts.bin_diffuse + np.float32(10 ** (weather.noise_db / 10))  # + noise
    table = pooled_output_table(config.native_per_bin, cell, config.noise_counts,
                                config.db_per_unit, config.diffuse_looks)  # fmt: skip
    shares = np.array([config.point_coherence, config.wall_coherence], dtype=np.float32)
    return _draw_output(parts.points, parts.walls, shares, parts.self_coherent, bin_diffuse,
                        row_diffuse, row_gain, quantiles, table,
                        255 * config.native_per_bin)  # fmt: skip


class PowerParts(NamedTuple):
    """Expected received power of a scan without receiver noise, in noise units, by
    source: ``points`` and ``walls`` ``(n_azimuths, n_bins)`` (with their sidelobes; a
    share ``wall_coherence`` of the walls' power is steady, the rest speckles), the
    sensor's own steady returns ``self_coherent`` in the first bins (:func:`self_return`,
    ``(n_azimuths, n_near)``), per-bin ``bin_diffuse`` (ground clutter, phase noise)
    ``(n_bins,)``, and per-azimuth ``row_total`` ``(n_azimuths,)``: the summed power each
    azimuth's chirp receives (:func:`clipping`)."""

    points: np.ndarray
    walls: np.ndarray
    self_coherent: np.ndarray
    bin_diffuse: np.ndarray
    row_total: np.ndarray


def expected_power(
    scene: Scene,
    poses: np.ndarray,
    config: RadarConfig,
    weather: Weather = Weather(),
    transient: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Expected received power without receiver noise, in units of the noise power, for
    ``(n_azimuths, 3)`` poses, in two ``(n_azimuths, n_bins)`` float32 parts: coherent
    (a steady amplitude in each bin: point targets and the specular share
    ``wall_coherence`` of the walls, with their antenna and range sidelobes, the sensor's own
    returns) and diffuse (a random amplitude: the rest of the walls' return, rough at a few
    millimetres' wavelength, ground clutter, phase noise, the expected streaks of a
    clipping ADC)."""
    parts = power_parts(scene, poses, config, weather, transient)
    ps, ws = np.float32(config.point_coherence), np.float32(config.wall_coherence)
    coherent = ps * parts.points + ws * parts.walls + _padded(parts.self_coherent, config.n_bins)
    diffuse = ((1 - ps) * parts.points + (1 - ws) * parts.walls + parts.bin_diffuse[None, :]
               + clipping(config, parts.row_total)[:, None])  # fmt: skip
    return coherent, diffuse


def power_parts(
    scene: Scene,
    poses: np.ndarray,
    config: RadarConfig,
    weather: Weather = Weather(),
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
    transmission = (np.zeros(len(seg_ids)) if scene.transmission is None
                    else scene.transmission[seg_ids])  # fmt: skip
    keys = seg_ids.astype(np.int64)
    if transient is not None and len(transient):
        segments = np.concatenate([segments, transient])
        reflectivity = np.concatenate([reflectivity, np.full(len(transient), 0.8)])
        transmission = np.concatenate(
            [transmission, np.full(len(transient), TRAFFIC_TRANSMISSION)]
        )
        keys = np.concatenate([keys, -1 - np.arange(len(transient), dtype=np.int64)])
    ranges, strength, smear, which = _wall_hits(
        origins, directions, segments, reflectivity, transmission, keys, config
    )
    nearest = which[:, 0]
    _add_wall_returns(power, ranges, strength, smear, config.range_resolution, config.ghost_gain)
    if config.mirror_gain > 0 and len(segments):
        mirrored = _mirror_hits(origins, directions, segments, reflectivity, keys, ranges[:, 0],
                                nearest, config)  # fmt: skip
        _add_wall_returns(power, *mirrored, config.range_resolution, 0.0)
    points = np.zeros_like(power)
    if len(point_ids):
        yaw = float(poses[config.n_azimuths // 2, 2])
        _splat_points(points, np.ascontiguousarray(origins), yaw, point_ids, scene.points,
                      scene.point_rcs, len(scene.points) - scene.n_ground, ranges, which,
                      np.ascontiguousarray(segments, dtype=np.float64),
                      np.ascontiguousarray(transmission, dtype=np.float64),
                      config.range_resolution, config.antenna_height,
                      config.ground_edge_range)  # fmt: skip
    gain = _range_gain(bins, config, weather).astype(np.float32)
    taps = _psf_taps(config)
    walls = _spread(power, gain, *taps)
    points = _spread(points, gain, *taps)
    own = self_return(config)
    diffuse = config.clutter_gain * np.exp(-bins / 20.0) * _highpass(bins, config)
    diffuse += (
        config.phase_noise_gain
        * _highpass(bins, config)
        / (1.0 + (bins / config.phase_noise_range) ** 2)
    )
    total = points.sum(axis=1) + walls.sum(axis=1) + own.sum(axis=1)
    f32 = np.float32
    return PowerParts(points, walls, own, diffuse.astype(f32), total.astype(f32))


def _padded(near: np.ndarray, n_bins: int) -> np.ndarray:
    """``(n_azimuths, n_near)`` padded with zeros to ``(n_azimuths, n_bins)``."""
    return np.pad(near, ((0, 0), (0, n_bins - near.shape[1])))


def clipping(
    config: RadarConfig, row_total: np.ndarray, rng: np.random.Generator | None = None
) -> np.ndarray:
    """``(n_azimuths,)`` float32 diffuse power per bin that a clipping ADC adds to each
    azimuth: the clipped chirp's harmonics, a streak across all ranges of
    ``streak_fraction`` times the chirp's summed power ``row_total``. Whether a chirp clips
    depends on how its returns add up in phase: its peak amplitude exceeds the ADC's range
    with probability ``exp(-saturation_power / row_total)`` (a Rayleigh envelope), drawn
    per chirp, so strong scenes streak now and then, one chirp at a time. Without ``rng``
    the expected streak."""
    total = np.maximum(np.asarray(row_total, dtype=np.float64), 1e-30)
    chance = np.exp(-config.saturation_power / total)
    level = config.streak_fraction * total
    if rng is None:
        return (chance * level).astype(np.float32)
    return np.where(rng.random(len(total)) < chance, level, 0.0).astype(np.float32)


def interference(config: RadarConfig, rng: np.random.Generator) -> np.ndarray:
    """``(n_azimuths,)`` float32 diffuse power per bin that other radars' chirps add to
    each azimuth: a Poisson number (mean ``interference_rate``) per scan, each over 1-3
    neighbouring azimuths and all ranges, log-normal (median ``interference_power``)."""
    out = np.zeros(config.n_azimuths, dtype=np.float32)
    n = rng.poisson(config.interference_rate)
    rows = rng.integers(0, config.n_azimuths, n)
    widths = rng.integers(1, 4, n)
    levels = config.interference_power * np.exp(rng.normal(0.0, 1.0, n))
    for row, width, level in zip(rows, widths, levels, strict=True):
        out[np.arange(row, row + width) % config.n_azimuths] += np.float32(level)
    return out


def azimuth_gain(config: RadarConfig, rng: np.random.Generator) -> np.ndarray:
    """``(n_azimuths,)`` float32 receiver gain of each azimuth's chirp, mean 1: log-normal
    with sd ``gain_jitter_db`` (dB), correlated over ``gain_jitter_azimuths`` neighbouring
    azimuths (a Gaussian kernel, circular). It scales everything the azimuth receives,
    the receiver noise included, so quiet azimuths look brighter or darker across all
    ranges, as in the real scans' far range."""
    n = config.n_azimuths
    white = rng.standard_normal(n)  # drawn either way: the scan's later draws stay the same
    if config.gain_jitter_db == 0:
        return np.ones(n, dtype=np.float32)
    smooth = _circular_smooth(white, config.gain_jitter_azimuths)
    sigma = config.gain_jitter_db * np.log(10) / 10  # natural-log sd of the power gain
    return np.exp(sigma * smooth - 0.5 * sigma**2).astype(np.float32)


def _circular_smooth(white: np.ndarray, width: float) -> np.ndarray:
    """Unit-variance white noise ``(n,)`` under a circular Gaussian kernel of ``width``
    samples (sd), scaled back to unit variance (``width`` 0: unchanged)."""
    if width == 0:
        return white
    half = int(np.ceil(3 * width))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) / width) ** 2)
    kernel /= np.sqrt(np.sum(kernel**2))
    wrapped = np.take(white, np.arange(-half, len(white) + half), mode="wrap")
    return np.convolve(wrapped, kernel, "valid")


SELF_RETURN_SPLIT = 1.45
"""Metres: the sensor's own returns out to here (leakage and radome, at their brightest)
follow the first azimuth pattern of ``RadarConfig.self_return_pattern_db``, those beyond
the second; they blend over 0.3 m."""


@lru_cache(maxsize=8)
def self_return(config: RadarConfig) -> np.ndarray:
    """``(n_azimuths, n_near)`` float32 steady power (noise units) of the sensor's own
    returns in the first ``n_near`` bins (those out to the profile's last knot; none
    beyond), the same in every scan: transmitter-to-receiver leakage and the radome's
    reflection as the receiver's high-pass leaves them, rising to their brightest at
    0.5-1.1 m and ringing out by 3 m (``self_return_profile``, per native bin). They vary
    from azimuth to azimuth by a fixed log-normal pattern (the real sensor's vary by
    3.4 dB, correlated over ~6 azimuths, out to 1.45 m and by 2.8 dB from one azimuth to
    the next beyond, the same from scan to scan: their per-azimuth means in consecutive
    Oxford scans correlate at 0.81-0.86). Each output bin takes the power of the mean dB
    of its native bins, as the benchmark pools the sensor's dB output."""
    n = config.n_azimuths
    knots = np.asarray(config.self_return_profile, dtype=float).reshape(-1, 2)
    if len(knots) == 0:
        return np.zeros((n, 0), dtype=np.float32)
    k = config.native_per_bin
    n_out = min(config.n_bins, int(np.ceil(knots[-1, 0] / config.native_resolution / k)) + 1)
    r = (np.arange(n_out * k) + 0.5) * config.native_resolution
    profile = np.interp(r, knots[:, 0], knots[:, 1], right=-np.inf)
    rng = np.random.default_rng(20200607)  # the sensor's own pattern, one for every scan
    widths = zip(config.self_return_pattern_db, config.self_return_pattern_azimuths, strict=True)
    near, far = (sd * _circular_smooth(rng.standard_normal(n), width) for sd, width in widths)
    blend = np.clip((r - SELF_RETURN_SPLIT + 0.15) / 0.3, 0.0, 1.0)
    field = profile + (1 - blend) * near[:, None] + blend * far[:, None]  # dB
    field = np.where(np.isfinite(field), field, -60.0).reshape(n, n_out, k).mean(axis=2)
    out = (10 ** (field / 10)).astype(np.float32)
    out.flags.writeable = False  # cached: shared by every scan
    return out


def _wall_hits(origins, directions, segments, reflectivity, transmission, keys, config):
    """Per azimuth the ``_MAX_HITS`` nearest walls along the beam, nearest first.

    Returns:
        ``ranges`` ``(n, K)`` metres (inf where fewer walls), ``strength`` ``(n, K)`` of
        each wall's return as seen (after the walls in front of it), ``smear`` ``(n, K)``
        range extent of the beam's footprint on it (metres), and ``which`` ``(n, K)`` the
        indices of those walls into ``segments`` (-1 where fewer).
    """
    n = len(origins)
    if len(segments) == 0:
        return (np.full((n, _MAX_HITS), np.inf), np.zeros((n, _MAX_HITS)),
                np.zeros((n, _MAX_HITS)), np.full((n, _MAX_HITS), -1, dtype=np.int64))  # fmt: skip
    first, count = _candidate_rays(origins, directions, segments)
    return _cast_rays(origins, directions, segments, reflectivity, transmission, keys,
                      first, count, config.beam_width, config.wall_glint_cell,
                      config.wall_glint_sigma, _MAX_HITS)  # fmt: skip


def _mirror_hits(origins, directions, segments, reflectivity, keys, first_range, nearest, config):
    """Returns seen in the mirror of each azimuth's nearest wall (facades reflect part of
    the beam specularly): the reflected beam's first wall within ``mirror_reach``, seen
    at the range of the whole path (``(n, 1)`` ranges, strengths, smears as
    :func:`_wall_hits`), ``mirror_gain`` times the mirror's reflectivity weaker than if
    seen directly. Only walls within ``2 mirror_reach`` of the sweep are searched."""
    centre = origins.mean(axis=0)
    reach = config.mirror_reach
    near = np.linalg.norm(segments.mean(axis=1) - centre, axis=1) < 2 * reach + 10.0
    subset = np.flatnonzero(near)
    local = np.full(len(segments), -1, dtype=np.int64)
    local[subset] = np.arange(len(subset))
    mirror = np.where(nearest >= 0, local[np.maximum(nearest, 0)], -1)
    mirror[~(first_range < reach)] = -1
    return _cast_mirrored(origins, directions, np.ascontiguousarray(segments[subset]),
                          reflectivity[subset], keys[subset], first_range, mirror,
                          config.mirror_gain, reach, config.beam_width, config.wall_glint_cell,
                          config.wall_glint_sigma)  # fmt: skip


@numba.njit(cache=True)
def _cast_mirrored(
    origins,
    directions,
    segments,
    reflectivity,
    keys,
    first_range,
    mirror,
    gain,
    reach,
    beam_width,
    glint_cell,
    glint_sigma,
):  # pragma: no cover
    n = origins.shape[0]
    ranges = np.full((n, 1), np.inf)
    strength = np.zeros((n, 1))
    smear = np.zeros((n, 1))
    for i in range(n):
        m = mirror[i]
        if m < 0:
            continue
        dx, dy = directions[i, 0], directions[i, 1]
        px = origins[i, 0] + first_range[i] * dx
        py = origins[i, 1] + first_range[i] * dy
        ex, ey = segments[m, 1, 0] - segments[m, 0, 0], segments[m, 1, 1] - segments[m, 0, 1]
        length = np.sqrt(ex * ex + ey * ey)
        nx, ny = -ey / length, ex / length
        dot = dx * nx + dy * ny
        rx, ry = dx - 2 * dot * nx, dy - 2 * dot * ny  # the reflected beam
        best, hit, where = reach, -1, 0.0
        for s in range(segments.shape[0]):
            if s == m:
                continue
            ax, ay = segments[s, 0, 0], segments[s, 0, 1]
            fx, fy = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
            t, u = _crossing(px, py, rx, ry, ax, ay, fx, fy)
            if 0.3 < t < best and 0.0 <= u <= 1.0:
                best, hit, where = t, s, u
        if hit < 0:
            continue
        ranges[i, 0] = first_range[i] + best
        seen, smear[i, 0] = _wall_seen(
            segments,
            reflectivity,
            keys,
            hit,
            where,
            rx,
            ry,
            ranges[i, 0],
            beam_width,
            glint_cell,
            glint_sigma,
        )
        strength[i, 0] = gain * reflectivity[m] * seen
    return ranges, strength, smear


def _candidate_rays(origins, directions, segments):
    """The azimuths whose beam can meet each of the ``(S, 2, 2)`` segments: the
    ``count`` ``(S,)`` rows from ``first`` ``(S,)`` on (modulo ``n_azimuths``).

    Seen from the poses' centre, a segment at distance ``rho`` spans an arc of directions;
    a beam from a pose at most ``spread`` from the centre meets it only within
    ``arcsin(spread / rho)`` of that arc. Beam directions fall by one azimuth step per row
    (plus the sweep's turn), so the arc maps to a run of rows. Segments within ``spread``
    (+ 0.5 m) of the centre may be met by any beam."""
    n = len(origins)
    step = 2 * np.pi / n
    centre = origins.mean(axis=0)
    spread = float(np.linalg.norm(origins - centre, axis=1).max())
    heading = np.arctan2(directions[:, 1], directions[:, 0])  # beam direction of each row
    # each row's direction against the ideal sweep heading[0] - i * step (the sweep's turn)
    drift = np.angle(np.exp(1j * (heading - heading[0] + step * np.arange(n))))
    a, b = segments[:, 0] - centre, segments[:, 1] - centre
    theta_a, theta_b = np.arctan2(a[:, 1], a[:, 0]), np.arctan2(b[:, 1], b[:, 0])
    arc = np.angle(np.exp(1j * (theta_b - theta_a)))  # signed, |arc| < pi
    low = theta_a + np.minimum(arc, 0.0)
    e = b - a
    u = np.clip(-np.sum(a * e, axis=1) / np.maximum(np.sum(e * e, axis=1), 1e-12), 0.0, 1.0)
    rho = np.linalg.norm(a + u[:, None] * e, axis=1)
    margin = np.arcsin(np.minimum(spread / np.maximum(rho, 1e-9), 1.0))
    margin += np.abs(drift).max() + step
    # rows i with heading[0] - i * step in [low - margin, low + |arc| + margin]
    start = np.floor((heading[0] - (low + np.abs(arc) + margin)) / step).astype(np.int64)
    stop = np.ceil((heading[0] - (low - margin)) / step).astype(np.int64)
    count = np.minimum(stop - start + 1, n)
    count[rho <= spread + 0.5] = n
    return np.mod(start, n), count


@numba.njit(cache=True, inline="always")
def _crossing(ox, oy, dx, dy, ax, ay, ex, ey):  # pragma: no cover
    """Where the line ``(ox, oy) + t (dx, dy)`` meets the segment ``(ax, ay) + u (ex, ey)``:
    ``(t, u)``, or ``(inf, -1)`` when they are parallel."""
    denom = dx * ey - dy * ex
    if abs(denom) < 1e-12:
        return np.inf, -1.0
    wx, wy = ax - ox, ay - oy
    return (wx * ey - wy * ex) / denom, (wx * dy - wy * dx) / denom


@numba.njit(cache=True)
def _glint(key, cell, sigma):  # pragma: no cover
    """Log-normal factor (mean 1, log-spread ``sigma``) fixed to wall ``key``'s ``cell``:
    a wall's facade detail is the same whenever it is seen."""
    z = np.uint64(key) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(cell + 0x632BE59BD9B4E019)
    normals = np.empty(2)
    for k in range(2):
        z = z + np.uint64(0x9E3779B97F4A7C15)
        x = z
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
        normals[k] = (float(x >> np.uint64(11)) + 0.5) / 9007199254740992.0
    gauss = np.sqrt(-2.0 * np.log(normals[0])) * np.cos(2 * np.pi * normals[1])
    return np.exp(sigma * gauss - 0.5 * sigma * sigma)


@numba.njit(cache=True)
def _cast_rays(origins, directions, segments, reflectivity, transmission, keys, first, count,
               beam_width, glint_cell, glint_sigma, max_hits):  # pragma: no cover  # fmt: skip
    n = origins.shape[0]
    ranges = np.full((n, max_hits), np.inf)
    strength = np.zeros((n, max_hits))
    smear = np.zeros((n, max_hits))
    which = np.zeros((n, max_hits), dtype=np.int64)
    where = np.zeros((n, max_hits))
    hits = np.zeros(n, dtype=np.int64)
    for s in range(segments.shape[0]):
        ax, ay = segments[s, 0, 0], segments[s, 0, 1]
        ex, ey = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
        for c in range(count[s]):
            i = (first[s] + c) % n
            dx, dy = directions[i, 0], directions[i, 1]
            t, u = _crossing(origins[i, 0], origins[i, 1], dx, dy, ax, ay, ex, ey)
            if not (0.5 < t and 0.0 <= u <= 1.0):
                continue
            found = hits[i]
            if found == max_hits and t >= ranges[i, max_hits - 1]:
                continue
            # insertion into the sorted list of the nearest hits
            k = min(found, max_hits - 1)
            while k > 0 and ranges[i, k - 1] > t:
                ranges[i, k] = ranges[i, k - 1]
                which[i, k] = which[i, k - 1]
                where[i, k] = where[i, k - 1]
                k -= 1
            ranges[i, k] = t
            which[i, k] = s
            where[i, k] = u
            hits[i] = min(found + 1, max_hits)
    for i in range(n):
        dx, dy = directions[i, 0], directions[i, 1]
        found = hits[i]
        through = 1.0  # two-way share of the power that gets past the walls in front
        for k in range(found):
            seg = which[i, k]
            seen, smear[i, k] = _wall_seen(
                segments,
                reflectivity,
                keys,
                seg,
                where[i, k],
                dx,
                dy,
                ranges[i, k],
                beam_width,
                glint_cell,
                glint_sigma,
            )
            strength[i, k] = through * seen
            through *= transmission[seg]
        which[i, found:] = -1
    return ranges, strength, smear, which


@numba.njit(cache=True, inline="always")
def _wall_seen(segments, reflectivity, keys, seg, where, dx, dy, r, beam_width, glint_cell,
               glint_sigma):  # pragma: no cover  # fmt: skip
    """What wall ``seg`` returns to a beam along ``(dx, dy)`` (unit) that meets it at
    fraction ``where`` of its length, ``r`` metres away: its strength (reflectivity,
    incidence ``0.3 + 0.7 cos^2`` and the glint of that cell) and the range smear of the
    beam's footprint on it (metres, at most 10)."""
    ex = segments[seg, 1, 0] - segments[seg, 0, 0]
    ey = segments[seg, 1, 1] - segments[seg, 0, 1]
    length = np.sqrt(ex * ex + ey * ey)
    cos_inc = abs(dx * ey - dy * ex) / length
    glint = _glint(keys[seg], int(where * length / glint_cell), glint_sigma)
    incidence = 0.3 + 0.7 * cos_inc * cos_inc
    grazing = np.sqrt(max(1.0 - cos_inc * cos_inc, 0.0)) / max(cos_inc, 0.05)
    return reflectivity[seg] * incidence * glint, min(r * beam_width * grazing, 10.0)


@numba.njit(cache=True)
def _add_wall_returns(power, ranges, strength, smear, resolution, ghost_gain):  # pragma: no cover
    """Wall returns (spread behind the hit over the footprint's range extent, the same
    energy however far) and the nearest wall's multipath ghost, evaluated only on the bins
    they reach."""
    n_az, n_bins = power.shape
    sigma = 0.7 * resolution
    for i in range(n_az):
        for k in range(ranges.shape[1]):
            r = ranges[i, k]
            if not r < n_bins * resolution or strength[i, k] <= 0:
                continue
            tail = max(smear[i, k], sigma)
            first = max(0, int((r - 3 * sigma) / resolution))
            last = min(n_bins, int((r + 3 * tail) / resolution) + 1)
            for b in range(first, last):
                delta = (b + 0.5) * resolution - r
                spread = sigma if delta < 0 else tail
                power[i, b] += strength[i, k] * sigma / tail * np.exp(-0.5 * (delta / spread) ** 2)
        r = ranges[i, 0]
        g = 2 * r
        if not g < n_bins * resolution:
            continue
        first = max(0, int((g - 3 * sigma) / resolution))
        last = min(n_bins, int((g + 3 * sigma) / resolution) + 1)
        for b in range(first, last):
            delta = (b + 0.5) * resolution - g
            power[i, b] += ghost_gain * 4 * strength[i, 0] * np.exp(-0.5 * (delta / sigma) ** 2)


# atan(z) = z P(z ** 2) on 0 <= z <= 1, least squares at Chebyshev nodes: within 7e-9 rad
_ATAN_COEFFICIENTS = (0.9999998712, -0.33332524, 0.1998488469, -0.1415480604, 0.104775392,
                      -0.07194384542, 0.03934541314, -0.01415234803, 0.002398139012)  # fmt: skip


@numba.njit(cache=True, inline="always")
def _atan2(y, x):  # pragma: no cover
    """``np.arctan2(y, x)`` within 7e-9 rad (radians, in [-pi, pi]): a polynomial on the
    octant, then the octant's symmetry; cheaper than numba's ``arctan2`` and vectorisable."""
    ax, ay = abs(x), abs(y)
    big, small = max(ax, ay), min(ax, ay)
    z = small / big if big > 0 else 0.0
    z2 = z * z
    c = _ATAN_COEFFICIENTS
    a = z * (c[0] + z2 * (c[1] + z2 * (c[2] + z2 * (c[3] + z2 * (c[4] + z2 * (c[5] + z2 * (
        c[6] + z2 * (c[7] + z2 * c[8]))))))))  # fmt: skip
    if ay > ax:
        a = np.pi / 2 - a
    if x < 0:
        a = np.pi - a
    return -a if y < 0 else a


@numba.njit(cache=True, fastmath=_FAST)
def _splat_points(power, origins, yaw, ids, points, rcs, first_ground, ranges, which, segments,
                  transmission, resolution, height, edge_range):  # pragma: no cover  # fmt: skip
    """Point targets ``points[ids]``, weakened by the walls in front of them. Each point's
    power goes to the bin of its range, in the row of its azimuth seen from the middle
    pose (heading ``yaw``), its range from that row's pose; it is weakened by
    ``transmission`` of each of that row's walls (``which`` ``(n_az, K)`` indices into
    ``segments``, at ``ranges``, from :func:`_wall_hits`) in front of it. Whether a wall
    lies in front of a point is decided on the line of sight to the point, not on the
    row's beam axis: at grazing incidence the axis meets a wall metres nearer or farther
    than the point's own bearing does, half an azimuth step away. Points from
    ``first_ground`` on lie on the ground, spread thin and weak: for them the beam axis
    decides, and they return ``rcs`` times the sine of their grazing angle,
    ``height / sqrt(height ** 2 + r ** 2)`` (rough ground: constant gamma), times the
    elevation pattern's ``1 / (1 + (edge_range / r) ** 4)``: the ground nearer than
    ``edge_range`` metres lies below the fan beam's lower half-power edge."""
    n_az, n_bins = power.shape
    mid = n_az // 2
    cx, cy = origins[mid, 0], origins[mid, 1]
    # no row's pose lies farther than `moved` from the middle one: points beyond `reach`
    # of it lie beyond the last bin of every row
    moved = 0.0
    for i in range(n_az):
        moved = max(moved, np.hypot(origins[i, 0] - cx, origins[i, 1] - cy))
    reach = n_bins * resolution + moved
    # the share of the power that gets past a row's first k walls, for the ground
    n_walls = which.shape[1]
    through = np.ones((n_az, n_walls + 1))
    for i in range(n_az):
        for k in range(n_walls):
            s = which[i, k]
            through[i, k + 1] = through[i, k] * (transmission[s] if s >= 0 else 1.0)
    turn = 2 * np.pi
    m = len(ids)
    xs, ys = np.empty(m), np.empty(m)
    for n in range(m):  # gathered first, so that the bearings' loop vectorises
        xs[n] = points[ids[n], 0] - cx
        ys[n] = points[ids[n], 1] - cy
    bearing = np.empty(m)
    for n in range(m):
        bearing[n] = _atan2(ys[n], xs[n])
    for n in range(m):
        p = ids[n]
        if xs[n] * xs[n] + ys[n] * ys[n] > reach * reach:
            continue
        azimuth = yaw - bearing[n]
        azimuth -= turn * np.floor(azimuth / turn)
        i = int(np.floor(azimuth / turn * n_az + 0.5))
        if i == n_az:
            i = 0
        dx, dy = points[p, 0] - origins[i, 0], points[p, 1] - origins[i, 1]
        r = np.sqrt(dx * dx + dy * dy)
        b = int(r / resolution)
        if b >= n_bins or r <= 0.5:
            continue
        if p >= first_ground:
            in_front = 0  # the walls nearer than the point along the row (ranges ascend)
            for k in range(n_walls):
                in_front += ranges[i, k] < r
            below = edge_range / r
            below *= below
            seen = (through[i, in_front] * (height / np.sqrt(height * height + r * r))
                    / (1.0 + below * below))  # fmt: skip
        else:
            seen = 1.0
            for k in range(n_walls):
                s = which[i, k]
                if s < 0:
                    break
                ax, ay = segments[s, 0, 0], segments[s, 0, 1]
                ex, ey = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
                # t along the line of sight (1 at the point), u along the wall
                t, u = _crossing(origins[i, 0], origins[i, 1], dx, dy, ax, ay, ex, ey)
                if 0.0 <= u <= 1.0 and 0.0 < t * r < r - 0.02:  # > 2 cm in front of it
                    seen *= transmission[s]
        power[i, b] += rcs[p] * seen


def _psf_taps(config):
    """Azimuth main-lobe taps (Gaussian, the two-way pattern, summing to 1), azimuth
    sidelobe taps (0 inside the main lobe; levels relative to its peak), range main-lobe
    and sidelobe taps (the same way) and the power below which a contribution is not
    spread (3 % of the noise)."""

    def lobe(sigma):  # to 2.5 sigma, beyond which the lobe is below -13 dB of its peak
        half = max(1, int(np.ceil(2.5 * sigma)))
        taps = np.exp(-0.5 * (np.arange(-half, half + 1) / max(sigma, 1e-3)) ** 2)
        return taps / taps.sum(), half

    step = 2 * np.pi / config.n_azimuths
    main, half = lobe(config.two_way_beam_width / 2.355 / step)
    range_main, range_half = lobe(config.range_lobe / config.range_resolution)

    def sidelobes(db, width, spacing, inner, peak):
        level = 10 ** (db / 10)
        reach = inner + int(np.ceil(width / spacing * np.log(max(level, 1e-12) / 1e-5))) + 1
        k = np.arange(-reach, reach + 1)
        taps = peak * level * np.exp(-(np.abs(k) - inner) * spacing / width)
        taps[np.abs(k) <= inner] = 0.0
        return taps if reach > inner else np.zeros(1)

    azimuth = sidelobes(config.azimuth_sidelobe_db, config.azimuth_sidelobe_width, step,
                        half, main[half])  # fmt: skip
    range_ = sidelobes(config.range_sidelobe_db, config.range_sidelobe_width,
                       config.range_resolution, range_half, range_main[range_half])  # fmt: skip
    taps = (main, azimuth, range_main, range_)
    return (*(t.astype(np.float32) for t in taps), 0.1)


@numba.njit(cache=True, fastmath=True)
def _spread(power, gain, az_main, az_side, rg_main, rg_side, threshold):  # pragma: no cover
    """Apply the range ``gain`` ``(n_bins,)``, then spread every return along azimuth by
    the main lobe (circularly) and along range by the range main lobe, and by the azimuth
    and range sidelobes as far as they exceed ``threshold`` (sidelobe taps fall away from
    the peak). The main lobes are dense separable convolutions; the sidelobes are added
    only around the few returns strong enough to raise them above ``threshold``."""
    n_az, n_bins = power.shape
    h, hs = len(az_main) // 2, len(az_side) // 2
    hm, hr = len(rg_main) // 2, len(rg_side) // 2
    # (the loops run over contiguous row views, which the compiler vectorises)
    gained = np.empty_like(power)
    for i in range(n_az):
        src, dst = power[i], gained[i]
        for b in range(n_bins):
            dst[b] = src[b] * gain[b]
    out = np.zeros_like(power)
    for i in range(n_az):
        src = gained[i]
        for k in range(-h, h + 1):
            dst, tap = out[(i + k) % n_az], az_main[k + h]
            for b in range(n_bins):
                dst[b] += src[b] * tap
    if hs > h:
        strong = threshold / az_side[hs + h + 1]
        for i in range(n_az):
            for b in range(n_bins):
                p = gained[i, b]
                if p <= strong:
                    continue
                for k in range(h + 1, hs + 1):
                    v = p * az_side[hs + k]
                    if v <= threshold:
                        break
                    out[(i + k) % n_az, b] += v
                    out[(i - k) % n_az, b] += v
    result = np.zeros_like(power)
    for i in range(n_az):
        for d in range(-hm, hm + 1):
            tap, lo, hi = rg_main[d + hm], max(0, -d), min(n_bins, n_bins - d)
            src, dst = out[i, lo:hi], result[i, lo + d : hi + d]
            for b in range(hi - lo):
                dst[b] += src[b] * tap
    if hr > hm:
        strong = threshold / rg_side[hr + hm + 1]
        for i in range(n_az):
            for b in range(n_bins):
                q = out[i, b]
                if q <= strong:
                    continue
                for d in range(hm + 1, hr + 1):
                    v = q * rg_side[hr + d]
                    if v <= threshold:
                        break
                    if b + d < n_bins:
                        result[i, b + d] += v
                    if b - d >= 0:
                        result[i, b - d] += v
    return result


def _highpass(bins, config):
    """Power response of the receiver's second-order high-pass in beat frequency (range)."""
    x = (bins / config.highpass_range) ** 4
    return x / (1.0 + x)


def _range_gain(bins, config, weather):
    r = np.maximum(bins, 1.0)
    spreading = config.target_gain * (_R_REF / r) ** config.range_exponent
    attenuation = 10 ** (-2 * weather.attenuation_db_per_km * r / 1000 / 10)
    return spreading * attenuation * _highpass(bins, config)


@lru_cache(maxsize=8)
def adjacent_bin_correlation(n_native: int, cell_bins: float) -> float:
    """Rank (Spearman) correlation of the diffuse power of neighbouring output bins: each
    is the mean of ``n_native`` native bins of one complex Gaussian field correlated over
    ``cell_bins`` native bins along range (the range impulse response), so the bins share
    the field across their boundary. Deterministic."""
    samples = 20000
    field = _range_field(np.random.default_rng(20200601), samples * n_native, cell_bins)
    pooled = (np.abs(field) ** 2).reshape(samples, n_native).mean(axis=1)
    return float(stats.spearmanr(pooled[:-1], pooled[1:]).statistic)


@lru_cache(maxsize=8)
def copula_mixing(n_native: int, cell_bins: float) -> float:
    """The weight ``a`` in [0, 1] of :func:`_correlated_quantiles` that gives neighbouring
    bins' quantiles the rank correlation :func:`adjacent_bin_correlation` (at most ~0.5,
    that of ``a = 1``: a one-bin moving average cannot give more)."""
    draws = np.random.default_rng(20200602).integers(0, 65536, (50, 1001), dtype=np.uint16)
    weights = np.linspace(0.0, 1.0, 51)
    achieved = []
    for a in weights:
        q = _correlated_quantiles(draws, a, _TABLE_QUANTILES).astype(float)
        achieved.append(float(np.corrcoef(q[:, :-1].ravel(), q[:, 1:].ravel())[0, 1]))
    target = adjacent_bin_correlation(n_native, cell_bins)
    return float(np.interp(target, np.maximum.accumulate(achieved), weights))


@numba.njit(cache=True, fastmath=True)
def _correlated_quantiles(draws, a, n_q):  # pragma: no cover
    """``(n_az, n_bins)`` uint8 table quantiles, each uniform on ``0 .. n_q - 1``, that
    neighbouring bins along range share in part (a Gaussian-free copula): bin ``b`` takes
    the CDF of ``u[b + 1] + a u[b]``, ``u`` the ``(n_az, n_bins + 1)`` uint16 ``draws``
    as uniforms; the rank correlation of neighbours grows with ``a``, bins two apart are
    independent."""
    n_az, n_bins = draws.shape[0], draws.shape[1] - 1
    out = np.empty((n_az, n_bins), dtype=np.uint8)
    scale = 1.0 / 65536.0
    for i in range(n_az):
        row, o = draws[i], out[i]
        for b in range(n_bins):
            s = (row[b + 1] + 0.5) * scale + a * (row[b] + 0.5) * scale
            if a == 0:
                f = s
            elif s < a:
                f = s * s / (2 * a)
            elif s < 1:
                f = s - a / 2
            else:
                f = 1 - (1 + a - s) ** 2 / (2 * a)
            o[b] = min(int(f * n_q), n_q - 1)
    return out


@lru_cache(maxsize=8)
def pooled_output_table(
    n_native: int, cell_bins: float, noise_counts: float, db_per_unit: float, looks: int = 1
) -> np.ndarray:
    """What the sensor reports for an expected power, as quantiles.

    A bin of expected power ``T`` (in noise units: the receiver noise alone is 1, or its
    azimuth's gain :func:`azimuth_gain`)
    holds a steady (coherent) share ``f`` and a random (diffuse: speckle of distributed
    scatterers plus receiver noise) share ``1 - f``: each native bin holds
    ``T * noise_counts * mean_l |sqrt(f) + sqrt(1 - f) a_l|^2`` power counts, the mean over
    ``looks`` independent ``a_l``, each a unit-power complex Gaussian correlated along range
    over ``cell_bins`` native bins (the range impulse response's amplitude spread). The
    sensor reports ``round(2550 / db_per_unit * log10(count))`` of the integer count (0
    below 1 count), clipped to 255, and ``n_native`` such bins are mean-pooled.

    Returns:
        ``(8, n_levels, 64)`` float32 output in [0, 1]: ``[j, k]`` holds the 64
        quantiles (at ``(q + 0.5) / 64``) for a diffuse share ``1 - f = 2 ** -j`` and
        ``log10 T = -1 + k * 0.05`` (:func:`table_level`). Deterministic.
    """
    if looks < 1:
        raise InputError(f"looks must be >= 1, got {looks}")
    rng = np.random.default_rng(20200531)
    per_decade = 2550.0 / db_per_unit
    saturated = db_per_unit / 10 - np.log10(noise_counts) + 1.0
    log_t = np.arange(_TABLE_FLOOR, saturated + _TABLE_STEP / 2, _TABLE_STEP)
    samples = 2048
    # each sample's n_native bins from the field, samples far enough apart to be independent
    stride = n_native + int(np.ceil(4 * cell_bins))
    fields = [_range_field(rng, samples * stride, cell_bins).reshape(samples, stride)[:, :n_native]
              .ravel() for _ in range(looks)]  # fmt: skip
    phase = np.repeat(np.exp(2j * np.pi * rng.random(samples)), n_native)  # one per return
    picks = ((np.arange(_TABLE_QUANTILES) + 0.5) / _TABLE_QUANTILES * samples).astype(int)
    table = np.empty((_COHERENT_STEPS, len(log_t), _TABLE_QUANTILES), dtype=np.float32)
    for j in range(_COHERENT_STEPS):
        share = 2.0**-j
        unit = np.mean([np.abs(np.sqrt(1 - share) * phase + np.sqrt(share) * f) ** 2
                        for f in fields], axis=0)  # fmt: skip
        counts = np.floor(10 ** log_t[:, None] * noise_counts * unit[None, :])
        level = np.minimum(np.round(per_decade * np.log10(np.maximum(counts, 1.0))), 255)
        pooled = level.reshape(len(log_t), samples, n_native).mean(axis=2) / 255
        table[j] = np.sort(pooled, axis=1)[:, picks]
    return table


def table_level(log10_power: float) -> int:
    """Index along :func:`pooled_output_table`'s power axis of the level
    ``10 ** log10_power`` (a multiple of the table's 0.05 step)."""
    return int(round((log10_power - _TABLE_FLOOR) / _TABLE_STEP))


def _range_field(rng: np.random.Generator, n: int, cell_bins: float) -> np.ndarray:
    """``(n,)`` unit-power complex Gaussian along range, its amplitude correlated over
    ``cell_bins`` native bins (white noise through a Gaussian range impulse response)."""
    pad = int(np.ceil(4 * cell_bins)) + 1
    noise = rng.standard_normal((2, n + 2 * pad))
    kernel = np.exp(-0.5 * (np.arange(-pad, pad + 1) / max(cell_bins, 1e-3)) ** 2)
    field = np.convolve(noise[0] + 1j * noise[1], kernel, mode="valid")[:n]
    return field / np.sqrt(2 * np.sum(kernel**2))


def _draw_output(points, walls, shares, self_coherent, bin_diffuse, row_diffuse, row_gain,
                 quantiles, table, out_steps):  # fmt: skip
    """Output of each bin (its power assembled from :class:`PowerParts`, the receiver noise
    included in ``bin_diffuse``, times its azimuth's ``row_gain``): its quantile
    ``quantiles`` ``(n_azimuths, n_bins)`` of the table at its diffuse share and expected
    power, rounded to a multiple of ``1 / out_steps`` (a mean of 8-bit native bins)."""
    coherent, diffuse = _assemble(points, walls, shares, self_coherent, bin_diffuse, row_diffuse,
                                  row_gain)  # fmt: skip
    total = coherent + diffuse
    return _look_up(total, diffuse, np.log(total), quantiles, table, _TABLE_FLOOR, _TABLE_STEP,
                    out_steps)  # fmt: skip


@numba.njit(cache=True, fastmath=True)
def _assemble(points, walls, shares, self_coherent, bin_diffuse, row_diffuse,
              row_gain):  # pragma: no cover  # fmt: skip
    """Coherent and diffuse (at least the receiver noise, 1) power of each bin, times its
    azimuth's gain; ``shares``: the steady shares of the points' and the walls' power."""
    n_az, n_bins = walls.shape
    n_near = self_coherent.shape[1]
    coherent = np.empty_like(walls)
    diffuse = np.empty_like(walls)
    ps, ws = shares[0], shares[1]
    for i in range(n_az):
        g = row_gain[i]
        for b in range(n_bins):
            p, w = points[i, b], walls[i, b]
            own = self_coherent[i, b] if b < n_near else 0.0
            coherent[i, b] = g * (ps * p + ws * w + own)
            rest = (1 - ps) * p + (1 - ws) * w + bin_diffuse[b] + row_diffuse[i]
            diffuse[i, b] = g * max(rest, 1.0)
    return coherent, diffuse


@numba.njit(cache=True, fastmath=True)
def _look_up(total, diffuse, log_total, quantiles, table, log_floor, log_step,
             out_steps):  # pragma: no cover  # fmt: skip
    """Table quantile of each bin of ``total`` power with ``diffuse`` power: at the
    diffuse share's step (the nearest power of 1/2) and the power level (the table's first
    level is ``10 ** log_floor``; ``log_total`` is the natural log of ``total``),
    interpolated to the next level in log power, rounded to a multiple of
    ``1 / out_steps``. Per row, the table positions first (a loop the
    compiler vectorises), then the look-ups."""
    n_az, n_bins = total.shape
    steps, top, n_q = table.shape[0] - 1, table.shape[1] - 1, table.shape[2]
    flat = table.ravel()
    floor = np.float32(log_floor * np.log(10.0))  # natural logs (numpy's log is the faster)
    step = np.float32(log_step * np.log(10.0))
    halves = (2.0 ** (np.arange(1, steps + 1) - 0.5)).astype(np.float32)  # j's boundaries
    out = np.empty_like(total)
    index = np.empty(n_bins, dtype=np.int64)
    weight = np.empty(n_bins, dtype=np.float32)
    for i in range(n_az):
        t_row, d_row, log_row, q_row = total[i], diffuse[i], log_total[i], quantiles[i]
        for b in range(n_bins):
            ratio = t_row[b] / d_row[b]
            j = 0
            for m in range(steps):
                j += ratio >= halves[m]
            f = max((log_row[b] - floor) / step, np.float32(0.0))
            k = min(int(f), top - 1)
            w = min(f - k, np.float32(1.0))
            index[b] = (j * (top + 1) + k) * n_q + q_row[b]
            weight[b] = w
        o = out[i]
        for b in range(n_bins):
            v = flat[index[b]] * (1 - weight[b]) + flat[index[b] + n_q] * weight[b]
            o[b] = np.floor(v * out_steps + 0.5) / out_steps
    return out
