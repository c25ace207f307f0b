"""Scan formation of a Navtech-like spinning FMCW radar.

A scan is ``(n_azimuths, n_bins)`` float32 power in [0, 1], azimuth first; as in the
Oxford data, azimuth ``i`` is ``2 pi i / n_azimuths`` clockwise from the vehicle's x axis
(forward), i.e. row ``i`` looks along world heading ``yaw - 2 pi i / n_azimuths``. A
rotation of the vehicle by one azimuth step counter-clockwise rolls the scan by one row.

Per azimuth the first wall along the beam returns power (stronger at normal incidence,
smeared in range when the beam grazes it) and shadows what lies behind; point targets in
front of it (poles, foliage) return too. Powers fall with range and weather attenuation,
are blurred by the beam along azimuth, get speckle, multipath ghosts and receiver noise,
and are log-compressed and quantised to 8 bits like the sensor's output, saturating at 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.ndimage import convolve1d
from scipy.special import polygamma

from lookaround.errors import InputError
from lookaround.sim.world import Scene

_R_REF = 10.0  # metres: range at which a unit-strength target has ``target_gain``


@dataclass(frozen=True)
class RadarConfig:
    """Sensor and scan-formation parameters (defaults tuned against a real Oxford scan)."""

    n_azimuths: int = 400
    n_bins: int = 512
    range_resolution: float = 0.3024  # metres per bin (7 native CTS350-X bins of 0.0432 m)
    rotation_hz: float = 4.0
    beam_width: float = np.deg2rad(2.5)  # -3 dB, radians (with the sidelobes' spread)
    target_gain: float = 5.0e3  # linear power of a unit target at 10 m, noise median = 1
    range_exponent: float = 1.5  # power falls as range ** -exponent
    speckle_looks: float = 6.0  # speckle as strong as averaging this many looks
    ghost_gain: float = 0.03  # multipath ghost power relative to the direct return
    clutter_gain: float = 6.0  # near-range ground clutter at 0 m, decaying over 20 m
    noise_spread_db: float = 2.0  # standard deviation of the receiver noise, dB
    db_per_unit: float = 120.0  # output 1.0 = this many dB above the noise median
    noise_output: float = 0.015  # output of the noise median

    def check(self) -> None:
        if self.n_azimuths < 8 or self.n_bins < 8:
            raise InputError(
                f"need at least 8 azimuths and 8 range bins, got {self.n_azimuths} x {self.n_bins}"
            )
        positive = ("range_resolution", "rotation_hz", "beam_width", "target_gain",
                    "speckle_looks", "db_per_unit")  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def max_range(self) -> float:
        return self.n_bins * self.range_resolution

    @property
    def azimuths(self) -> np.ndarray:
        """``(n_azimuths,)`` radians clockwise from the vehicle's heading."""
        return 2 * np.pi * np.arange(self.n_azimuths) / self.n_azimuths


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
        rng: source of speckle and noise; None gives the noise-free expected power.
        weather: the day's conditions.
        transient: ``(K, 2, 2)`` extra wall segments of this moment only (moving traffic),
            reflectivity 0.8.

    Returns:
        ``(n_azimuths, n_bins)`` float32 in [0, 1].
    """
    config.check()
    poses = np.asarray(pose, dtype=np.float64)
    if poses.shape == (3,):
        poses = np.broadcast_to(poses, (config.n_azimuths, 3))
    if poses.shape != (config.n_azimuths, 3) or not np.isfinite(poses).all():
        raise InputError(
            f"pose must be finite (3,) or ({config.n_azimuths}, 3), got shape {poses.shape}"
        )
    origins = poses[:, :2]
    angles = poses[:, 2] - config.azimuths
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    centre = origins.mean(axis=0)
    spread = float(np.linalg.norm(origins - centre, axis=1).max())
    seg_ids, point_ids = scene.near(centre, config.max_range + spread)

    bins = (np.arange(config.n_bins) + 0.5) * config.range_resolution  # bin centres, metres
    power = np.zeros((config.n_azimuths, config.n_bins), dtype=np.float32)
    segments, reflectivity = scene.segments[seg_ids], scene.reflectivity[seg_ids]
    if transient is not None and len(transient):
        segments = np.concatenate([segments, transient])
        reflectivity = np.concatenate([reflectivity, np.full(len(transient), 0.8)])
    hit_range, hit_strength = _first_hits(origins, directions, segments, reflectivity, config)
    _add_wall_returns(power, hit_range, hit_strength, config.range_resolution, config.ghost_gain)
    _add_points(power, origins, poses[:, 2], scene.points[point_ids],
                scene.point_rcs[point_ids], hit_range, config)  # fmt: skip
    power = _beam_blur(power, config)
    power *= _range_gain(bins, config, weather).astype(np.float32)[None, :]
    power += (config.clutter_gain * np.exp(-bins / 20.0)).astype(np.float32)[None, :]
    if rng is not None:
        # speckle: log-normal with the log-variance of a gamma of ``speckle_looks`` looks
        sigma = np.sqrt(polygamma(1, config.speckle_looks))
        log_speckle = rng.standard_normal(power.shape, dtype=np.float32)
        log_speckle *= np.float32(sigma)
        log_speckle -= np.float32(sigma**2 / 2)
        power *= np.exp(log_speckle)
        noise = rng.standard_normal(power.shape, dtype=np.float32)
        noise *= np.float32(config.noise_spread_db * np.log(10) / 10)
        noise = np.exp(noise)  # log-normal, median 1
    else:
        noise = np.ones(power.shape, dtype=np.float32)  # its median
    power += noise * np.float32(10 ** (weather.noise_db / 10))
    return _to_output(power, config)


def _first_hits(origins, directions, segments, reflectivity, config):
    """Per azimuth: range of the first wall hit (inf if none), its strength and the range
    extent of the beam's footprint on the wall (metres)."""
    n = len(origins)
    if len(segments) == 0:
        return np.full(n, np.inf), np.zeros((n, 2))
    return _cast_rays(origins, directions, segments, reflectivity, config.beam_width)


@numba.njit(cache=True)
def _cast_rays(origins, directions, segments, reflectivity, beam_width):  # pragma: no cover
    n = origins.shape[0]
    hit = np.full(n, np.inf)
    out = np.zeros((n, 2))
    for i in range(n):
        ox, oy = origins[i, 0], origins[i, 1]
        dx, dy = directions[i, 0], directions[i, 1]
        best = np.inf
        best_seg = -1
        for s in range(segments.shape[0]):
            ax, ay = segments[s, 0, 0], segments[s, 0, 1]
            ex, ey = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
            denom = dx * ey - dy * ex
            if abs(denom) < 1e-12:
                continue
            wx, wy = ax - ox, ay - oy
            t = (wx * ey - wy * ex) / denom
            u = (wx * dy - wy * dx) / denom
            if 0.5 < t < best and 0.0 <= u <= 1.0:
                best = t
                best_seg = s
        if best_seg < 0:
            continue
        ex = segments[best_seg, 1, 0] - segments[best_seg, 0, 0]
        ey = segments[best_seg, 1, 1] - segments[best_seg, 0, 1]
        length = np.sqrt(ex * ex + ey * ey)
        cos_inc = abs(dx * ey - dy * ex) / length
        hit[i] = best
        out[i, 0] = reflectivity[best_seg] * (0.15 + 0.85 * cos_inc * cos_inc)
        grazing = np.sqrt(max(1.0 - cos_inc * cos_inc, 0.0)) / max(cos_inc, 0.05)
        out[i, 1] = min(best * beam_width * grazing, 8.0)
    return hit, out


@numba.njit(cache=True)
def _add_wall_returns(power, hit_range, hit, resolution, ghost_gain):  # pragma: no cover
    """Direct returns (smeared over the footprint's range extent) and multipath ghosts,
    evaluated only on the bins they reach."""
    n_az, n_bins = power.shape
    sigma = 0.7 * resolution
    for i in range(n_az):
        r = hit_range[i]
        if not r < n_bins * resolution:
            continue
        strength = hit[i, 0]
        smear = max(hit[i, 1], resolution)
        first = max(0, int((r - 3 * sigma) / resolution))
        last = min(n_bins, int((r + 6 * smear) / resolution) + 1)
        for b in range(first, last):
            delta = (b + 0.5) * resolution - r
            if delta < 0:
                power[i, b] += strength * np.exp(-0.5 * (delta / sigma) ** 2)
            else:
                power[i, b] += strength * np.exp(-delta / smear)
        g = 2 * r
        first = max(0, int((g - 3 * sigma) / resolution))
        last = min(n_bins, int((g + 3 * sigma) / resolution) + 1)
        for b in range(first, last):
            delta = (b + 0.5) * resolution - g
            power[i, b] += ghost_gain * 4 * strength * np.exp(-0.5 * (delta / sigma) ** 2)


def _add_points(power, origins, yaws, points, rcs, hit_range, config):
    """Point targets in front of the first wall of their azimuth."""
    if len(points) == 0:
        return
    n_az = config.n_azimuths
    centre_yaw = yaws[n_az // 2]
    rel = points - origins[n_az // 2]
    az = np.mod(centre_yaw - np.arctan2(rel[:, 1], rel[:, 0]), 2 * np.pi)
    idx = np.round(az / (2 * np.pi) * n_az).astype(int) % n_az
    rel = points - origins[idx]  # the pose of the azimuth that sees each point
    r = np.hypot(rel[:, 0], rel[:, 1])
    b = (r / config.range_resolution).astype(int)
    keep = (r < hit_range[idx]) & (b < config.n_bins) & (r > 0.5)
    np.add.at(power, (idx[keep], b[keep]), rcs[keep])


def _beam_blur(power, config):
    """Circular Gaussian blur along azimuth with the beam's width."""
    step = 2 * np.pi / config.n_azimuths
    sigma = config.beam_width / 2.355 / step
    half = max(1, int(np.ceil(3 * sigma)))
    taps = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    return convolve1d(power, (taps / taps.sum()).astype(power.dtype), axis=0, mode="wrap")


def _range_gain(bins, config, weather):
    r = np.maximum(bins, 1.0)
    spreading = config.target_gain * (_R_REF / r) ** config.range_exponent
    attenuation = 10 ** (-2 * weather.attenuation_db_per_km * r / 1000 / 10)
    return spreading * attenuation


def _to_output(power, config):
    """Log compression to [0, 1] with the noise median at ``noise_output``; 8-bit steps."""
    out = np.log10(power)
    out *= np.float32(10 * 255 / config.db_per_unit)
    out += np.float32(config.noise_output * 255)
    np.round(out, out=out)
    np.clip(out, 0, 255, out=out)
    out /= np.float32(255)
    return out
