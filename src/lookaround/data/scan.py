"""Polar scans: decoding the per-row header, the dropped-azimuth policy, range crop and pooling.

A decoded scan is ``(n_azimuths, n_bins)`` float32 power in ``[0, 1]`` (the file's uint8
divided by 255), azimuth first. Azimuths are the sensor's own angles in radians, measured
clockwise from x forward seen from above (Navtech sensors spin clockwise; the Oxford,
MulRan and Boreas SDKs all use this), in ``[0, 2 pi)``.

Dropped azimuths (Oxford scans with 399 of 400 rows, a lost packet): every row is put at
the azimuth its encoder count says, so rows keep their angle and all scans of a sequence
share one shape. A missing row is filled by linear interpolation between its two
neighbouring azimuths (circularly), its angle is the expected one, its row timestamp is
interpolated, and it is flagged ``valid=False``. Duplicate rows (same azimuth twice) keep
the first.

Doppler-mode frames (Boreas-RT, :attr:`RowHeader.doppler` formats): when byte 10 of the
row header is 255 and 0 on alternate azimuths (up and down chirps) it is the chirp type,
kept as :attr:`RadarScan.chirp`, and every row present is valid (measured); the sweep
check below decides the rest. Any other pattern is read as the valid flag.

Corrupt scans are refused, not filled in (:func:`check_sweep`): a scan whose row headers
are not one sweep (an encoder count past a full turn, rows that go round more than once or
backwards, row timestamps that go back or never advance, an azimuth step that gives
another azimuth count than the sequence's first scan), or with fewer valid azimuths
(measured rows at distinct azimuths) than ``min_valid`` of the sequence's azimuths
(default :data:`DEFAULT_MIN_VALID`, 90 %), raises DataError naming the file.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path

import numpy as np

from lookaround.core.errors import DataError
from lookaround.data.png import read_gray_png
from lookaround.data.specs import RowHeader

logger = logging.getLogger(__name__)

_POWER_SCALE = 1.0 / 255.0
DEFAULT_MIN_VALID = 0.9  # fraction of a sequence's azimuths a scan must have measured


def check_min_valid(value: float) -> float:
    """``value`` as a float fraction in ``[0, 1]``, or raise DataError naming ``min_valid``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise DataError(f"min_valid must be a fraction in [0, 1], got {value!r}")
    if not 0.0 <= float(value) <= 1.0:
        raise DataError(f"min_valid must be a fraction in [0, 1], got {value}")
    return float(value)


class Pooling(str, Enum):
    """How range bins are combined when downsampling."""

    MEAN = "mean"
    MAX = "max"


@dataclass(frozen=True)
class ScanConfig:
    """Range crop and downsampling applied to every scan as it loads.

    Attributes:
        max_range: keep bins whose far edge is within this many metres (None: all).
        downsample: combine this many consecutive bins into one (1: none); a trailing
            partial group is dropped.
        pooling: mean or max over each group.
    """

    max_range: float | None = None
    downsample: int = 1
    pooling: Pooling = Pooling.MEAN

    def __post_init__(self) -> None:
        if self.max_range is not None and not (np.isfinite(self.max_range) and self.max_range > 0):
            raise DataError(f"max_range must be > 0 metres, got {self.max_range}")
        if isinstance(self.downsample, bool) or int(self.downsample) != self.downsample:
            raise DataError(f"downsample must be an integer >= 1, got {self.downsample!r}")
        if self.downsample < 1:
            raise DataError(f"downsample must be an integer >= 1, got {self.downsample}")
        object.__setattr__(self, "pooling", Pooling(self.pooling))

    def output_bins(self, n_bins: int, range_resolution: float) -> int:
        """Bins per row after cropping and pooling ``n_bins`` raw bins."""
        keep = n_bins
        if self.max_range is not None:
            keep = min(n_bins, int(np.floor(self.max_range / range_resolution + 1e-9)))
        return keep // self.downsample


def pool_bins(
    power: np.ndarray, options: ScanConfig, range_resolution: float
) -> tuple[np.ndarray, float]:
    """Crop and pool ``(n_azimuths, n_bins)`` uint8 power, staying in integers.

    Returns ``(values, scale)``: uint8 (no pooling, max) or uint16 sums (mean), such that
    ``values * scale`` is the power in ``[0, 1]``. Compact, for sending between processes.
    """
    n_out = options.output_bins(power.shape[1], range_resolution)
    f = options.downsample
    if n_out == 0:
        raise DataError(
            f"max_range {options.max_range} m with downsample {f} leaves no range bin "
            f"({range_resolution} m per bin)"
        )
    kept = power[:, : n_out * f]
    if f == 1:
        return kept, _POWER_SCALE
    # f strided passes over (n_azimuths, n_out) views: much faster than a reduction over a
    # short last axis
    if options.pooling is Pooling.MAX:
        out = kept[:, 0::f].copy()
        for k in range(1, f):
            np.maximum(out, kept[:, k::f], out=out)
        return out, _POWER_SCALE
    dtype = np.uint16 if f <= 257 else np.uint32  # 257 * 255 < 2**16
    out = kept[:, 0::f].astype(dtype)
    for k in range(1, f):
        out += kept[:, k::f]
    return out, _POWER_SCALE / f


def to_power(values: np.ndarray, scale: float) -> np.ndarray:
    """float32 power from :func:`pool_bins` output."""
    return values.astype(np.float32) * np.float32(scale)


def reduce_bins(power: np.ndarray, options: ScanConfig, range_resolution: float) -> np.ndarray:
    """Crop and pool ``(n_azimuths, n_bins)`` uint8 power into float32 in ``[0, 1]``."""
    return to_power(*pool_bins(power, options, range_resolution))


@dataclass(frozen=True)
class RadarScan:
    """One decoded scan.

    Attributes:
        power: ``(n_azimuths, n_bins)`` float32 in ``[0, 1]``, after the scan options.
        azimuths: ``(n_azimuths,)`` radians, clockwise from x forward.
        row_timestamps: ``(n_azimuths,)`` int64 UNIX microseconds, or None if the format
            stores none.
        valid: ``(n_azimuths,)`` bool, False for rows the sensor flagged or that were
            missing and filled in.
        chirp: ``(n_azimuths,)`` bool, True for an up chirp and False for a down chirp,
            of a Doppler-mode frame (rows filled in get the alternation's chirp); None
            for other frames.
    """

    power: np.ndarray
    azimuths: np.ndarray
    row_timestamps: np.ndarray | None
    valid: np.ndarray
    chirp: np.ndarray | None = None


def decode_header(image: np.ndarray, header: RowHeader) -> tuple[np.ndarray, ...]:
    """Split a ``(rows, header.size + bins)`` uint8 image into its parts.

    Returns ``(power (rows, bins) uint8, timestamps (rows,) int64 us, counts (rows,)
    int64, valid (rows,) bool)``.
    """
    meta = np.ascontiguousarray(image[:, : header.size])
    timestamps = meta[:, header.timestamp].view("<i8")[:, 0].astype(np.int64)
    counts = meta[:, header.encoder].view("<u2")[:, 0].astype(np.int64)
    valid = meta[:, header.valid] == header.valid_value
    return image[:, header.size :], timestamps, counts, valid


def infer_azimuth_count(counts: np.ndarray, encoder_size: int, where: str) -> int:
    """Azimuths per turn from one scan's encoder counts (the median step between rows)."""
    steps = np.diff(counts) % encoder_size
    steps = steps[steps > 0]
    if len(steps) == 0:
        raise DataError(f"{where}: cannot infer the azimuth count: encoder counts do not move")
    return int(round(encoder_size / float(np.median(steps))))


def doppler_parity(
    flags: np.ndarray, counts: np.ndarray, n_azimuths: int, encoder_size: int
) -> int | None:
    """The parity of the azimuth slots holding up chirps if ``flags`` (one scan's
    ``(rows,)`` uint8 header byte 10) are the chirp types of a Doppler-mode frame: every
    value 255 (up) or 0 (down), both present, alternating with the azimuth (slot ``k`` at
    encoder count ``counts[0] + k * encoder_size / n_azimuths``, whatever rows are
    missing). None for any other pattern (then the byte is the valid flag)."""
    up = flags == 255
    if not (up.any() and (flags == 0).any()) or not (up | (flags == 0)).all():
        return None
    slot = azimuth_slots(counts, n_azimuths, encoder_size)
    parity = int(slot[up][0] % 2)
    return parity if np.array_equal(up, slot % 2 == parity) else None


def check_sweep(
    counts: np.ndarray, timestamps: np.ndarray, n_azimuths: int, encoder_size: int, where: str
) -> None:
    """Raise DataError naming ``where`` unless one scan's row headers form one sweep.

    Args:
        counts: ``(rows,)`` encoder counts; each below ``encoder_size``, advancing (modulo a
            turn) by less than one turn in all, with the median step of ``n_azimuths``
            azimuths per turn.
        timestamps: ``(rows,)`` row times, us: never going back, advancing over the scan.
        n_azimuths: the sequence's azimuths per turn.
        encoder_size: encoder counts per turn.
    """
    bad = np.flatnonzero((counts < 0) | (counts >= encoder_size))
    if len(bad):
        k = int(bad[0])
        raise DataError(
            f"{where}: row headers are not a sweep: row {k} has encoder count {counts[k]}, "
            f"past a full turn of {encoder_size}"
        )
    if len(counts) < 2:
        return
    back = np.flatnonzero(np.diff(timestamps) < 0)
    if len(back):
        k = int(back[0]) + 1
        raise DataError(
            f"{where}: row headers are not a sweep: row {k}'s timestamp {timestamps[k]} is "
            f"before row {k - 1}'s {timestamps[k - 1]}"
        )
    if timestamps[-1] == timestamps[0]:
        raise DataError(
            f"{where}: row headers are not a sweep: all {len(counts)} rows have the timestamp "
            f"{timestamps[0]}"
        )
    steps = np.diff(counts) % encoder_size
    if steps.sum() > encoder_size:
        raise DataError(
            f"{where}: row headers are not a sweep: the encoder counts go round "
            f"{steps.sum() / encoder_size:.2f} turns (rows out of order or repeated)"
        )
    found = infer_azimuth_count(counts, encoder_size, where)
    if found != n_azimuths:
        raise DataError(
            f"{where}: row headers are not a sweep of the sequence: the encoder steps give "
            f"{found} azimuths per turn, the sequence's first scan {n_azimuths}"
        )


def azimuth_slots(counts: np.ndarray, n_azimuths: int, encoder_size: int) -> np.ndarray:
    """``(rows,)`` int64 azimuth slot of each row in ``[0, n_azimuths)``: slot ``k`` sits at
    encoder count ``counts[0] % step + k * step`` (``step = encoder_size / n_azimuths``),
    whichever rows are missing (row 0 too)."""
    step = encoder_size / n_azimuths
    phase = counts[0] % step
    return np.rint(((counts - phase) % encoder_size) / step).astype(np.int64) % n_azimuths


def regrid_azimuths(
    power: np.ndarray,
    counts: np.ndarray,
    timestamps: np.ndarray,
    valid: np.ndarray,
    n_azimuths: int,
    encoder_size: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Place rows at their encoder azimuths and fill missing ones (see the module docstring).

    Returns ``(power (n_azimuths, bins), azimuths, timestamps, valid)``.
    """
    step = encoder_size / n_azimuths
    phase = counts[0] % step
    slot = azimuth_slots(counts, n_azimuths, encoder_size)
    to_radians = 2 * np.pi / encoder_size
    if len(slot) == n_azimuths and np.array_equal(slot, np.arange(n_azimuths)):
        return power, (counts % encoder_size) * to_radians, timestamps, valid
    slots, first = np.unique(slot, return_index=True)
    out = np.zeros((n_azimuths, power.shape[1]), dtype=power.dtype)
    out[slots] = power[first]
    filled = np.zeros(n_azimuths, dtype=bool)
    filled[slots] = True
    expected = phase + np.arange(n_azimuths) * step
    angle_counts = expected.copy()
    angle_counts[slots] = counts[first]
    row_ts = np.zeros(n_azimuths, dtype=np.float64)
    row_ts[slots] = timestamps[first]
    missing = np.flatnonzero(~filled)
    # circular neighbours among the filled slots, and the interpolation weight
    pos = np.searchsorted(slots, missing)
    prev = slots[(pos - 1) % len(slots)]
    nxt = slots[pos % len(slots)]
    gap = (nxt - prev) % n_azimuths
    gap[gap == 0] = n_azimuths
    w = (((missing - prev) % n_azimuths) / gap)[:, None]
    out[missing] = np.rint((1 - w) * out[prev] + w * out[nxt]).astype(power.dtype)
    period = float(np.median(np.diff(timestamps))) if len(timestamps) > 1 else 0.0
    row_ts[missing] = row_ts[prev] + ((missing - prev) % n_azimuths) * period
    ok = np.zeros(n_azimuths, dtype=bool)
    ok[slots] = valid[first]
    azimuths = (angle_counts % encoder_size) * to_radians
    return out, azimuths, np.rint(row_ts).astype(np.int64), ok


@dataclass(frozen=True)
class ScanReader:
    """Decodes the scan files of one sequence; small and picklable, for worker processes.

    Attributes:
        header: the per-row header, or None for header-less formats.
        range_major: the PNG is stored (range, azimuth).
        n_azimuths: azimuths per scan (inferred from the sequence's first scan).
        n_bins: raw range bins per row (inferred from the sequence's first scan).
        range_resolution: metres per raw bin.
        options: crop and pooling applied on load.
        min_valid: the fraction of ``n_azimuths`` a scan must have measured (valid rows at
            distinct azimuths) not to be refused (header formats).
    """

    header: RowHeader | None
    range_major: bool
    n_azimuths: int
    n_bins: int
    range_resolution: float
    options: ScanConfig = field(default_factory=ScanConfig)
    min_valid: float = DEFAULT_MIN_VALID

    def __post_init__(self) -> None:
        object.__setattr__(self, "min_valid", check_min_valid(self.min_valid))

    def with_options(self, options: ScanConfig) -> ScanReader:
        return replace(self, options=options)

    def load_image(self, path: Path) -> np.ndarray:
        """The stored uint8 image of one scan file, a grey PNG; a format that stores its
        scans another way overrides this (docs/extend/dataset-format.md)."""
        return read_gray_png(path)

    def read(self, path: str | os.PathLike) -> RadarScan:
        """Decode one scan file."""
        path = Path(path)
        image = self.load_image(path)
        if self.header is None:
            return self._read_plain(image, path)
        power, azimuths, timestamps, valid, chirp = self._decode(image, path, self.header)
        return RadarScan(
            power=reduce_bins(power, self.options, self.range_resolution),
            azimuths=azimuths,
            row_timestamps=timestamps,
            valid=valid,
            chirp=chirp,
        )

    def _decode(
        self, image: np.ndarray, path: Path, header: RowHeader
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """``(power uint8, azimuths, row timestamps, valid, chirp or None)`` of a header
        format's image (``header``: this reader's)."""
        width = header.size + self.n_bins
        if image.shape[1] != width:
            raise DataError(
                f"{path}: wrong width {image.shape[1]} columns, expected {width} "
                f"({header.size} header bytes + {self.n_bins} bins, as the first scan)"
            )
        power, timestamps, counts, valid = decode_header(image, header)
        encoder_size = header.encoder_size
        check_sweep(counts, timestamps, self.n_azimuths, encoder_size, str(path))
        flags = image[:, header.valid]
        parity = None
        if header.doppler:
            parity = doppler_parity(flags, counts, self.n_azimuths, encoder_size)
        chirp = None
        if parity is not None:  # byte 10 is the chirp type: every row present was measured
            chirp, valid = flags == 255, np.ones(len(counts), dtype=bool)
        if len(power) != self.n_azimuths or np.any(np.diff(counts) <= 0):
            logger.debug(
                "%s: %d rows for %d azimuths, regridding", path, len(power), self.n_azimuths
            )
            power, azimuths, timestamps, valid = regrid_azimuths(
                power, counts, timestamps, valid, self.n_azimuths, encoder_size
            )
            if parity is not None:  # each slot's chirp, rows filled in too
                chirp = np.arange(self.n_azimuths) % 2 == parity
        else:
            azimuths = (counts % encoder_size) * (2 * np.pi / encoder_size)
        needed = int(np.ceil(self.min_valid * self.n_azimuths - 1e-9))
        if valid.sum() < needed:
            raise DataError(
                f"{path}: only {int(valid.sum())} of the {self.n_azimuths} azimuths are valid "
                f"(measured rows at distinct angles), fewer than min_valid = "
                f"{self.min_valid:g} of them ({needed}): the scan is refused, not filled in; "
                "a lower min_valid (open_sequence(min_valid=...), --min-valid) accepts it"
            )
        return power, azimuths, timestamps, valid, chirp

    def _read_plain(self, image: np.ndarray, path: Path, pooled: bool = True) -> RadarScan:
        power = image.T if self.range_major else image
        if power.shape != (self.n_azimuths, self.n_bins):
            raise DataError(
                f"{path}: wrong size {image.shape[0]} x {image.shape[1]}, expected "
                f"{self.n_bins} bins x {self.n_azimuths} azimuths as the first scan"
            )
        return RadarScan(
            power=reduce_bins(power, self.options, self.range_resolution) if pooled else power,
            azimuths=np.arange(self.n_azimuths) * (2 * np.pi / self.n_azimuths),
            row_timestamps=None,
            valid=np.ones(self.n_azimuths, dtype=bool),
        )

    def read_compact(self, path: str | os.PathLike) -> tuple[np.ndarray, float]:
        """Only the power of one scan, as :func:`pool_bins` integers and their scale: what
        worker processes send back (a quarter of the float32 bytes when unpooled)."""
        image = self.load_image(Path(path))
        if self.header is None:
            power = self._read_plain(image, Path(path), pooled=False).power
        else:
            power = self._decode(image, Path(path), self.header)[0]
        return pool_bins(power, self.options, self.range_resolution)
