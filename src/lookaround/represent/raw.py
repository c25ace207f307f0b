"""Training-free representations: thumbnails of the scan itself (numpy only, no PyTorch).

- ``raw-polar`` (:class:`RawPolar`): the scan area-downsampled to a thumbnail (default
  64 x 64, so d = 4096 like the networks), patch-normalised (:func:`patch_normalise`, on by
  default), flattened, mean-subtracted and L2-normalised: the paper's "radar scans
  directly", prepared as SeqSLAM prepares images.
- ``raw-cartesian`` (:class:`RawCartesian`): the scan resampled onto a Cartesian grid
  (x forward up), averaged down to a thumbnail (default 64 x 64), patch-normalised,
  flattened and normalised likewise.

Both follow :class:`lookaround.represent.interface.Representation`; their names are
registered in :data:`lookaround.represent.registry.REPRESENTATIONS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lookaround.core.errors import InputError
from lookaround.data.cartesian import polar_to_cartesian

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


FLAT_STD = 1e-6
"""A patch whose standard deviation is at most this is flat (:func:`patch_normalise`):
thumbnails of power in [0, 1] are float32, whose rounding is below 1e-7 there."""


def patch_normalise(images: np.ndarray, size: int) -> np.ndarray:
    """Each ``size`` x ``size`` patch of each image at zero mean and unit standard deviation.

    SeqSLAM's patch normalisation (Milford and Wyeth, ICRA 2012, section III-A: the
    down-sampled image is "patch normalized"; OpenSeqSLAM, Suenderhauf 2013,
    ``patchNormalize.m`` with ``sideLength = 8``: the image cut into non-overlapping square
    patches, each replaced by ``(p - mean(p)) / std(p)``). Here the values stay real (no
    rounding and +127 offset to 8-bit grey) and the standard deviation is the population
    one (OpenSeqSLAM's MATLAB ``std`` is the sample one: a common factor for patches of
    one size, which the final L2 normalisation of the raw representations removes).

    The patches tile the image from its first row and column; where ``size`` does not
    divide the height (width), the last row (column) of patches is the remainder, narrower,
    and normalised on its own (OpenSeqSLAM leaves those pixels unnormalised). A flat patch
    (standard deviation at most :data:`FLAT_STD`), a single pixel included, becomes zero.

    Args:
        images: ``(N, H, W)`` real values.
        size: the patch side P in pixels, >= 1.
    Returns ``(N, H, W)`` float32.
    """
    x = np.asarray(images, dtype=np.float64)
    _, height, width = x.shape
    rows, cols = np.arange(0, height, size), np.arange(0, width, size)
    heights, widths = np.diff(rows, append=height), np.diff(cols, append=width)
    count = heights[:, None] * widths[None, :]

    def patch_mean(a: np.ndarray) -> np.ndarray:  # (N, H, W) -> (N, H, W), per patch
        sums = np.add.reduceat(np.add.reduceat(a, rows, axis=1), cols, axis=2)
        return np.repeat(np.repeat(sums / count, heights, axis=1), widths, axis=2)

    centred = x - patch_mean(x)
    std = np.sqrt(patch_mean(centred * centred))
    out = np.zeros_like(centred)
    np.divide(centred, std, out=out, where=std > FLAT_STD)
    return out.astype(np.float32)


def check_patches(patch_normalise: Any, patch_size: Any) -> tuple[bool, int]:
    """The patch options as ``(bool, int)``; InputError naming the bad one."""
    if not isinstance(patch_normalise, bool | np.bool_):
        raise InputError(f"patch_normalise must be true or false, got {patch_normalise!r}")
    if isinstance(patch_size, bool) or not isinstance(patch_size, int | np.integer):
        raise InputError(f"patch_size must be a whole number of pixels, got {patch_size!r}")
    if patch_size < 1:
        raise InputError(f"patch_size must be >= 1 pixel, got {patch_size}")
    return bool(patch_normalise), int(patch_size)


def prepare_thumbnails(thumbs: np.ndarray, patch_size: int | None) -> np.ndarray:
    """``(N, H, W)`` thumbnails -> ``(N, H * W)`` rows: patch-normalised (unless
    ``patch_size`` is None), flattened, minus their mean, unit L2 norm (zero rows stay
    zero)."""
    if patch_size is not None:
        thumbs = patch_normalise(thumbs, patch_size)
    return centre_and_normalise(thumbs.reshape(len(thumbs), -1))


class RawPolar:
    """Raw polar thumbnail: area-downsample, patch-normalise, flatten, subtract the mean,
    L2-normalise.

    Args:
        thumbnail: ``(azimuth rows, range columns)`` of the thumbnail.
        patch_normalise: normalise each ``patch_size`` x ``patch_size`` patch of the
            thumbnail to zero mean and unit standard deviation (:func:`patch_normalise`).
        patch_size: the patch side P, thumbnail pixels.

    Rotation: turning the vehicle by ``k`` azimuths circularly shifts the scan's rows by
    ``k``. When ``n_az`` is a multiple of the thumbnail's height ``H`` and ``k`` of
    ``n_az / H``, the thumbnail's rows shift circularly by ``s = k H / n_az``. Patch
    normalisation commutes with that shift when P divides ``H`` and ``s`` is a multiple of
    P (patches move whole); other shifts cut the image into other patches. Either way the
    descriptor is at best a circular shift of the unturned scan's (its rows of ``W_t``
    values shifted by ``s``), not the same vector: raw scans are not rotation-invariant.
    """

    name = "raw-polar"

    def __init__(
        self,
        thumbnail: tuple[int, int] = (64, 64),
        patch_normalise: bool = True,
        patch_size: int = 8,
    ) -> None:
        if len(thumbnail) != 2 or min(thumbnail) < 1:
            raise InputError(f"thumbnail must be (n_azimuths, n_range_bins) >= 1, got {thumbnail}")
        self.thumbnail = (int(thumbnail[0]), int(thumbnail[1]))
        self.patch_normalise, self.patch_size = check_patches(patch_normalise, patch_size)
        self.dim = self.thumbnail[0] * self.thumbnail[1]
        self.key = f"{self.name}-{self.thumbnail[0]}x{self.thumbnail[1]}" + patch_key(self)

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` in [0, 1] -> ``(N, H_t * W_t)`` unit (or zero) rows."""
        thumbs = area_resize(check_scans(scans), self.thumbnail)
        return prepare_thumbnails(thumbs, self.patch_size if self.patch_normalise else None)


def patch_key(representation: RawPolar | RawCartesian) -> str:
    """The part of a raw representation's key for its patches: ``"-pn<P>"``, or nothing
    when it does not patch-normalise (the key it had before patches existed)."""
    return f"-pn{representation.patch_size}" if representation.patch_normalise else ""


def centre_and_normalise(x: np.ndarray) -> np.ndarray:
    """Rows minus their mean, scaled to unit L2 norm (zero rows stay zero)."""
    x = x - x.mean(axis=1, keepdims=True)
    norm = np.linalg.norm(x, axis=1, keepdims=True)
    return np.divide(x, norm, out=np.zeros_like(x), where=norm > 0)


class RawCartesian:
    """Raw Cartesian thumbnail: the scan resampled onto a square grid around the sensor
    (x forward up), area-downsampled, patch-normalised, flattened, mean-subtracted and
    L2-normalised.

    Args:
        range_resolution: metres per range bin.
        max_range: half the grid's side, metres; None = the scan's full range.
        thumbnail: the thumbnail's side, pixels.
        patch_normalise, patch_size: as :class:`RawPolar`'s (the corners beyond the range
            are flat patches, zero).
    """

    name = "raw-cartesian"

    def __init__(
        self,
        range_resolution: float,
        max_range: float | None = None,
        thumbnail: int = 64,
        patch_normalise: bool = True,
        patch_size: int = 8,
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
        self.patch_normalise, self.patch_size = check_patches(patch_normalise, patch_size)
        self.dim = self.thumbnail**2
        self.key = (
            f"{self.name}-{self.thumbnail}-{self.range_resolution:g}m-{max_range}"
            + patch_key(self)
        )

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` in [0, 1] -> ``(N, thumbnail**2)`` unit (or zero) rows."""
        thumbs = self.thumbnails(scans)
        return prepare_thumbnails(thumbs, self.patch_size if self.patch_normalise else None)

    def thumbnails(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` in [0, 1] -> ``(N, thumbnail, thumbnail)`` float32 mean
        power per Cartesian pixel (x forward up), before any normalisation."""
        x = check_scans(scans)
        reach = self.max_range or x.shape[2] * self.range_resolution
        size = 4 * self.thumbnail  # resample finely, then average down (anti-aliasing)
        pitch = 2 * reach / size
        grids = np.stack(
            [
                polar_to_cartesian(s, self.range_resolution, size=size, metres_per_pixel=pitch)
                for s in x
            ]
        )
        return area_resize(grids, (self.thumbnail, self.thumbnail))
