"""What the receiver does to the returns and adds of its own: the range gain (spreading,
the day's attenuation, the high-pass), the sensor's own returns, a clipping ADC's
streaks, other radars' interference and each azimuth's gain jitter."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lookaround.sim.radar_config import RadarConfig, Weather

_R_REF = 10.0  # metres: range at which a unit-strength target has ``target_gain``


def highpass(bins: np.ndarray, config: RadarConfig) -> np.ndarray:
    """Power response of the receiver's second-order high-pass in beat frequency (range)."""
    x = (bins / config.highpass_range) ** 4
    return x / (1.0 + x)


def range_gain(bins: np.ndarray, config: RadarConfig, weather: Weather) -> np.ndarray:
    """Power gain of a unit target at ``bins`` metres ``(n_bins,)``: spreading, the day's
    two-way attenuation of the air and of a wet radome, and the high-pass."""
    r = np.maximum(bins, 1.0)
    spreading = config.target_gain * (_R_REF / r) ** config.range_exponent
    attenuation = 10 ** (-2 * weather.attenuation_db_per_km * r / 1000 / 10)
    return spreading * attenuation * radome_transmission(weather) * highpass(bins, config)


def point_range_gain(bins: np.ndarray, config: RadarConfig) -> np.ndarray:
    """``(n_bins,)`` factor on :func:`range_gain` for point targets at ``bins`` metres:
    ``point_reference_range / r``. A point target's return falls as ``r ** -4`` in the
    radar equation, a surface that fills the beam's width (a wall, the ground) as
    ``r ** -3``, its lit width growing with range; the two laws meet at the reference
    range."""
    return config.point_reference_range / np.maximum(bins, 1.0)


def radome_transmission(weather: Weather) -> float:
    """Two-way share of the power from outside the sensor that passes its radome."""
    return 10 ** (-weather.radome_loss_db / 10)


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
    smooth = circular_smooth(white, config.gain_jitter_azimuths)
    sigma = config.gain_jitter_db * np.log(10) / 10  # natural-log sd of the power gain
    return np.exp(sigma * smooth - 0.5 * sigma**2).astype(np.float32)


def circular_smooth(white: np.ndarray, width: float) -> np.ndarray:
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
    near, far = (sd * circular_smooth(rng.standard_normal(n), width) for sd, width in widths)
    blend = np.clip((r - SELF_RETURN_SPLIT + 0.15) / 0.3, 0.0, 1.0)
    field = profile + (1 - blend) * near[:, None] + blend * far[:, None]  # dB
    field = np.where(np.isfinite(field), field, -60.0).reshape(n, n_out, k).mean(axis=2)
    out = (10 ** (field / 10)).astype(np.float32)
    out.flags.writeable = False  # cached: shared by every scan
    return out
