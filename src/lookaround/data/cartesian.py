"""Polar to Cartesian conversion of a scan, as seen from above with x forward pointing up."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates

from lookaround.core.errors import DataError


def polar_to_cartesian(
    scan: np.ndarray,
    range_resolution: float,
    azimuths: np.ndarray | None = None,
    size: int = 512,
    metres_per_pixel: float = 0.5,
) -> np.ndarray:
    """Resample a polar scan onto a square Cartesian grid centred on the sensor (bilinear).

    Row 0 is the farthest point ahead (x forward points up the image) and columns grow to
    the vehicle's right, so a target at azimuth ``a`` (clockwise from forward) and range
    ``r`` lands at ``x = r cos a`` ahead, ``r sin a`` to the right. Bin ``k`` covers ranges
    ``[k, k + 1) * range_resolution`` and is sampled at its centre. Pixels beyond the last
    bin are 0.

    Args:
        scan: ``(n_azimuths, n_bins)`` power.
        range_resolution: metres per bin.
        azimuths: ``(n_azimuths,)`` radians in increasing order over one turn; uniform
            from 0 when None.
        size: output is ``(size, size)`` pixels.
        metres_per_pixel: pixel pitch, metres.

    Returns:
        ``(size, size)`` float32.
    """
    polar = np.asarray(scan, dtype=np.float32)
    if polar.ndim != 2 or polar.size == 0:
        raise DataError(f"scan must be a non-empty (n_azimuths, n_bins) array, got {polar.shape}")
    if not (range_resolution > 0 and metres_per_pixel > 0 and size >= 1):
        raise DataError("range_resolution, metres_per_pixel and size must be positive")
    n_az = len(polar)
    centre = (size - 1) / 2.0
    offsets = (np.arange(size) - centre) * metres_per_pixel
    forward = -offsets[:, None]  # row 0 ahead
    right = offsets[None, :]
    rng = np.hypot(forward, right)
    angle = np.mod(np.arctan2(right, forward), 2 * np.pi)
    if azimuths is None:
        az_index = angle * (n_az / (2 * np.pi))
    else:
        az = np.asarray(azimuths, dtype=np.float64)
        if az.shape != (n_az,):
            raise DataError(f"azimuths must be ({n_az},), got {az.shape}")
        # fractional row index over one turn starting at the first row's azimuth
        turn = np.append(np.unwrap(az) - az[0], 2 * np.pi)
        az_index = np.interp(np.mod(angle - az[0], 2 * np.pi), turn, np.arange(n_az + 1.0))
    # wrap rows: pad one row each side so bilinear interpolation crosses azimuth 0 / 2 pi
    padded = np.concatenate([polar[-1:], polar, polar[:1]], axis=0)
    coords = np.stack([az_index + 1.0, rng / range_resolution - 0.5])
    out = map_coordinates(padded, coords, order=1, mode="nearest")
    out[rng >= polar.shape[1] * range_resolution] = 0.0
    return out.astype(np.float32)
