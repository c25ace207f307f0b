"""Training-free representations: thumbnails of the scan itself (numpy only, no PyTorch).

- ``raw-polar`` (:class:`RawPolar`): the scan area-downsampled to a thumbnail (default
  64 x 64, so d = 4096 like the networks), flattened, mean-subtracted and L2-normalised:
  the paper's "radar scans directly".
- ``raw-cartesian`` (:class:`RawCartesian`): the scan resampled onto a Cartesian grid
  (x forward up), averaged down to a thumbnail (default 64 x 64), flattened and
  normalised likewise.

Both follow :class:`lookaround.represent.protocols.Representation`; their names are
registered in :data:`lookaround.registry.REPRESENTATIONS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lookaround.data.cartesian import polar_to_cartesian
from lookaround.errors import InputError

ONE_BITS = np.float32(1.0).view(np.uint32)
"""The bits of float32 1.0 read as an unsigned integer."""


def check_scans(scans: Any, name: str = "scans") -> np.ndarray:
    """Return ``scans`` as a C-contiguous float32 ``(N, n_az, n_bins)`` array in [0, 1]."""
    arr = np.asarray(scans)
    if arr.ndim != 3 or 0 in arr.shape:
        raise InputError(
            f"{name} must be a non-empty (N, n_azimuths, n_range_bins) array, "
            f"got shape {arr.shape}"
        )
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    # one pass: as unsigned integers, exactly the float32 values in [+0, 1] are <= the bits
    # of 1.0 (negatives set the sign bit; NaN and inf have all exponent bits set)
    if arr.view(np.uint32).max() <= ONE_BITS:
        return arr
    lo, hi = float(arr.min()), float(arr.max())  # which check fails (or only -0.0 is there)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError(f"{name} contains NaN or inf")
    if lo < 0.0 or hi > 1.0:
        raise InputError(f"{name} must be power in [0, 1], got values in [{lo:.4g}, {hi:.4g}]")
    return arr


def area_resize(scans: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Average ``(N, H, W)`` over adaptive windows to ``(N, *size)`` (torch's adaptive pool).

    Window ``i`` of ``out`` along an axis of length ``n`` covers
    ``[floor(i n / out), ceil((i + 1) n / out))``; integer factors give plain block means.
    """
    out = scans
    for axis, m in ((1, size[0]), (2, size[1])):
        n = out.shape[axis]
        if n == m:
            continue
        i = np.arange(m)
        start = (i * n) // m
        stop = -((-(i + 1) * n) // m)
        csum = np.cumsum(out, axis=axis, dtype=np.float64)
        csum = np.concatenate([np.zeros_like(np.take(csum, [0], axis=axis)), csum], axis=axis)
        width = (stop - start).reshape([-1 if a == axis else 1 for a in range(3)])
        out = (np.take(csum, stop, axis=axis) - np.take(csum, start, axis=axis)) / width
    return out.astype(np.float32)


class RawPolar:
    """Raw polar thumbnail: area-downsample, flatten, subtract the mean, L2-normalise."""

    name = "raw-polar"

    def __init__(self, thumbnail: tuple[int, int] = (64, 64)) -> None:
        if len(thumbnail) != 2 or min(thumbnail) < 1:
            raise InputError(f"thumbnail must be (n_azimuths, n_range_bins) >= 1, got {thumbnail}")
        self.thumbnail = (int(thumbnail[0]), int(thumbnail[1]))
        self.dim = self.thumbnail[0] * self.thumbnail[1]
        self.key = f"{self.name}-{self.thumbnail[0]}x{self.thumbnail[1]}"

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` in [0, 1] -> ``(N, H_t * W_t)`` unit (or zero) rows."""
        x = area_resize(check_scans(scans), self.thumbnail).reshape(len(scans), -1)
        return centre_and_normalise(x)


def centre_and_normalise(x: np.ndarray) -> np.ndarray:
    """Rows minus their mean, scaled to unit L2 norm (zero rows stay zero)."""
    x = x - x.mean(axis=1, keepdims=True)
    norm = np.linalg.norm(x, axis=1, keepdims=True)
    return np.divide(x, norm, out=np.zeros_like(x), where=norm > 0)


class RawCartesian:
    """Raw Cartesian thumbnail: the scan resampled onto a square grid around the sensor
    (x forward up), area-downsampled, flattened, mean-subtracted and L2-normalised."""

    name = "raw-cartesian"

    def __init__(
        self, range_resolution: float, max_range: float | None = None, thumbnail: int = 64
    ) -> None:
        if not range_resolution > 0:
            raise InputError(f"range_resolution must be > 0 metres, got {range_resolution}")
        if max_range is not None and not max_range > 0:
            raise InputError(f"max_range must be > 0 metres, got {max_range}")
        if thumbnail < 1:
            raise InputError(f"thumbnail must be >= 1 pixel, got {thumbnail}")
        self.range_resolution = float(range_resolution)
        self.max_range = max_range
        self.thumbnail = int(thumbnail)
        self.dim = self.thumbnail**2
        self.key = f"{self.name}-{self.thumbnail}-{self.range_resolution:g}m-{max_range}"

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` in [0, 1] -> ``(N, thumbnail**2)`` unit (or zero) rows."""
        x = check_scans(scans)
        reach = self.max_range or x.shape[2] * self.range_resolution
        size = 4 * self.thumbnail  # resample finely, then average down (anti-aliasing)
        pitch = 2 * reach / size
        grids = np.stack(
            [polar_to_cartesian(s, self.range_resolution, size=size, metres_per_pixel=pitch)
             for s in x]
        )  # fmt: skip
        thumbs = area_resize(grids, (self.thumbnail, self.thumbnail)).reshape(len(x), -1)
        return centre_and_normalise(thumbs)
