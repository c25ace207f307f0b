"""The point-spread function: the antenna pattern along azimuth and the range impulse
response along range, main lobes and sidelobes."""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np

from lookaround.sim.radar_config import FWHM_PER_SIGMA, RadarConfig


@lru_cache(maxsize=8)
def psf_taps(
    config: RadarConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Azimuth main-lobe taps (Gaussian, the two-way pattern, summing to 1), azimuth
    sidelobe taps (0 inside the main lobe; levels relative to its peak), range main-lobe
    and sidelobe taps (the same way) and the power below which a contribution is not
    spread (3 % of the noise); cached per configuration (the arrays are shared: read
    them, do not write them)."""

    def lobe(sigma):  # to 2.5 sigma, beyond which the lobe is below -13 dB of its peak
        half = max(1, int(np.ceil(2.5 * sigma)))
        taps = np.exp(-0.5 * (np.arange(-half, half + 1) / max(sigma, 1e-3)) ** 2)
        return taps / taps.sum(), half

    step = 2 * np.pi / config.n_azimuths
    main, half = lobe(config.two_way_beam_width / FWHM_PER_SIGMA / step)
    range_main, range_half = lobe(config.range_lobe / config.range_resolution)

    def sidelobes(db, width, spacing, inner, peak):
        level = 10 ** (db / 10)
        reach = inner + int(np.ceil(width / spacing * np.log(max(level, 1e-12) / 1e-5))) + 1
        k = np.arange(-reach, reach + 1)
        taps = peak * level * np.exp(-(np.abs(k) - inner) * spacing / width)
        taps[np.abs(k) <= inner] = 0.0
        return taps if reach > inner else np.zeros(1)

    azimuth = sidelobes(
        config.azimuth_sidelobe_db, config.azimuth_sidelobe_width, step, half, main[half]
    )
    range_ = sidelobes(
        config.range_sidelobe_db,
        config.range_sidelobe_width,
        config.range_resolution,
        range_half,
        range_main[range_half],
    )
    f32 = np.float32
    return main.astype(f32), azimuth.astype(f32), range_main.astype(f32), range_.astype(f32), 0.1


@numba.njit(cache=True, fastmath=True)
def spread_returns(power, gain, az_main, az_side, rg_main, rg_side, threshold):  # pragma: no cover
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
