"""What the sensor reports for an expected power: the output table (Rician over speckle,
quantised to 8-bit 0.5 dB steps, mean-pooled into the output bin), the quantiles that
neighbouring bins share, and the look-up that forms the output scan."""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np
from scipy import stats

from lookaround.core.errors import InputError

TABLE_QUANTILES = 64  # quantiles per expected power in the output table
_TABLE_STEP = 0.05  # log10 steps of expected power in the output table
_TABLE_FLOOR = -1.0  # log10 of the lowest expected power in the table (gain below 1)
_COHERENT_STEPS = 8  # diffuse shares 1, 1/2, ..., 1/128 in the output table
_LOG_SLACK = 5e-4  # table steps from where a level changes within which the scalar log decides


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
    """The weight ``a`` in [0, 1] of :func:`correlated_quantiles` that gives neighbouring
    bins' quantiles the rank correlation :func:`adjacent_bin_correlation` (at most ~0.5,
    that of ``a = 1``: a one-bin moving average cannot give more)."""
    draws = np.random.default_rng(20200602).integers(0, 65536, (50, 1001), dtype=np.uint16)
    weights = np.linspace(0.0, 1.0, 51)
    achieved = []
    for a in weights:
        q = correlated_quantiles(draws, a, TABLE_QUANTILES).astype(float)
        achieved.append(float(np.corrcoef(q[:, :-1].ravel(), q[:, 1:].ravel())[0, 1]))
    target = adjacent_bin_correlation(n_native, cell_bins)
    return float(np.interp(target, np.maximum.accumulate(achieved), weights))


@numba.njit(cache=True, fastmath=True)
def correlated_quantiles(draws, a, n_q):  # pragma: no cover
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
    n_native: int,
    cell_bins: float,
    noise_counts: float,
    db_per_unit: float,
    looks: int = 1,
    uncorrelated: float = 0.0,
) -> np.ndarray:
    """What the sensor reports for an expected power, as quantiles.

    A bin of expected power ``T`` (in noise units: the receiver noise alone is 1, or its
    azimuth's gain :func:`lookaround.sim.receiver.azimuth_gain`) holds a steady
    (coherent) share ``f`` and a random (diffuse: speckle of distributed scatterers plus
    receiver noise) share ``1 - f``: each native bin holds
    ``T * noise_counts * mean_l |sqrt(f) + sqrt(1 - f) a_l|^2`` power counts, the mean over
    ``looks`` independent ``a_l``, each a unit-power complex Gaussian correlated along range
    over ``cell_bins`` native bins (the range impulse response's amplitude spread) but for
    a share ``uncorrelated`` of its power, independent from native bin to native bin
    (:func:`_mixed_in`). The sensor reports ``round(2550 / db_per_unit * log10(count))``
    of the integer count (0 below 1 count), clipped to 255, and ``n_native`` such bins are
    mean-pooled. Each power level draws its own 2048 samples; the quantiles are then
    sorted along the power axis.

    Returns:
        ``(8, n_levels, 64)`` float32 output in [0, 1], multiples of ``1 / (255
        n_native)`` (the nearest float32): ``[j, k]`` holds the 64 quantiles (at
        ``(q + 0.5) / 64``) for a diffuse share ``1 - f = 2 ** -j`` and
        ``log10 T = -1 + k * 0.05`` (:func:`table_level`). Deterministic.
    """
    if looks < 1:
        raise InputError(f"looks must be >= 1, got {looks}")
    if not 0 <= uncorrelated < 1:
        raise InputError(f"uncorrelated must be in [0, 1), got {uncorrelated}")
    rng = np.random.default_rng(20200531)
    saturated = db_per_unit / 10 - np.log10(noise_counts) + 1.0
    log_t = np.arange(_TABLE_FLOOR, saturated + _TABLE_STEP / 2, _TABLE_STEP)
    samples = 2048
    stride = n_native + int(np.ceil(4 * cell_bins))
    picks = ((np.arange(TABLE_QUANTILES) + 0.5) / TABLE_QUANTILES * samples).astype(int)
    table = np.empty((_COHERENT_STEPS, len(log_t), TABLE_QUANTILES), dtype=np.float32)
    for k, log_power in enumerate(log_t):
        # each level draws its own samples, so the sampling errors of neighbouring levels
        # are independent and average out over the levels a scan's bins take (samples
        # shared by all levels would bias every level alike); each sample's n_native bins
        # from the field, samples far enough apart to be independent
        fields = [
            _mixed_in(
                rng,
                _range_field(rng, samples * stride, cell_bins)
                .reshape(samples, stride)[:, :n_native]
                .ravel(),
                uncorrelated,
            )
            for _ in range(looks)
        ]
        phase = np.repeat(np.exp(2j * np.pi * rng.random(samples)), n_native)  # one per return
        for j in range(_COHERENT_STEPS):
            share = 2.0**-j
            unit = np.mean(
                [np.abs(np.sqrt(1 - share) * phase + np.sqrt(share) * f) ** 2 for f in fields],
                axis=0,
            )
            counts = np.floor(10**log_power * noise_counts * unit)
            pooled = (
                native_level(counts, db_per_unit).reshape(samples, n_native).mean(axis=1) / 255
            )
            table[j, k] = np.sort(pooled)[picks]
    # each quantile grows with the power, as it does for any one sample; independent
    # samples per level can break that by their sampling error, and sorting along the
    # levels restores it without biasing them (monotone rearrangement); each entry is
    # made the nearest float32 to its multiple of 1 / (255 n_native), as the sensor's is
    steps = 255 * n_native
    return (np.floor(np.sort(table, axis=1).astype(np.float64) * steps + 0.5) / steps).astype(
        np.float32
    )


def native_levels(
    log10_power: float,
    n: int,
    cell_bins: float,
    noise_counts: float,
    db_per_unit: float,
    looks: int = 1,
    seed: int = 0,
    uncorrelated: float = 0.0,
) -> np.ndarray:
    """``(n,)`` int native 8-bit levels along range of a stretch of diffuse returns (no
    steady share) of uniform expected power ``10 ** log10_power`` in noise units, as the
    output table models a native bin before pooling (:func:`pooled_output_table`): the
    power count ``floor(T noise_counts mean_l |a_l|^2)`` of ``looks`` unit-power complex
    Gaussian fields ``a_l`` correlated over ``cell_bins`` native bins but for a share
    ``uncorrelated`` of their power (:func:`_mixed_in`), reported as
    ``round(2550 / db_per_unit * log10(count))`` (0 below 1 count), clipped to 255."""
    if looks < 1 or n < 1:
        raise InputError(f"looks and n must be >= 1, got {looks} and {n}")
    rng = np.random.default_rng(seed)
    unit = np.mean(
        [
            np.abs(_mixed_in(rng, _range_field(rng, n, cell_bins), uncorrelated)) ** 2
            for _ in range(looks)
        ],
        axis=0,
    )
    counts = np.floor(10**log10_power * noise_counts * unit)
    return native_level(counts, db_per_unit).astype(int)


def native_level(counts: np.ndarray, db_per_unit: float) -> np.ndarray:
    """The sensor's native 8-bit level (float, same shape) of integer power ``counts``:
    ``round(2550 / db_per_unit * log10(count))``, 0 below one count, clipped to 255."""
    per_decade = 2550.0 / db_per_unit
    return np.minimum(np.round(per_decade * np.log10(np.maximum(counts, 1.0))), 255)


def table_level(log10_power: float) -> int:
    """Index along :func:`pooled_output_table`'s power axis of the level
    ``10 ** log10_power`` (a multiple of the table's 0.05 step)."""
    return int(round((log10_power - _TABLE_FLOOR) / _TABLE_STEP))


def _range_field(rng: np.random.Generator, n: int, cell_bins: float) -> np.ndarray:
    """``(n,)`` unit-power complex Gaussian along range, its amplitude correlated over
    ``cell_bins`` native bins (white noise through a Gaussian range impulse response)."""
    pad = int(np.ceil(4 * cell_bins)) + 1
    noise = rng.standard_normal((2, n + 2 * pad), dtype=np.float32)
    kernel = np.exp(-0.5 * (np.arange(-pad, pad + 1) / max(cell_bins, 1e-3)) ** 2).astype(
        np.float32
    )
    real, imag = (np.convolve(part, kernel, mode="valid")[:n] for part in noise)
    return (real + 1j * imag) / np.sqrt(2 * np.sum(kernel**2))


def _mixed_in(rng: np.random.Generator, field: np.ndarray, uncorrelated: float) -> np.ndarray:
    """The unit-power complex Gaussian ``field`` ``(n,)`` with a share ``uncorrelated`` of
    its power replaced by one independent from native bin to native bin (still unit
    power, still complex Gaussian: the diffuse amplitude's part the range response does
    not correlate)."""
    if uncorrelated == 0:
        return field
    white = (rng.standard_normal(len(field)) + 1j * rng.standard_normal(len(field))) / np.sqrt(2)
    return np.sqrt(1 - uncorrelated) * field + np.sqrt(uncorrelated) * white


def draw_output(
    points: np.ndarray,
    walls: np.ndarray,
    shares: np.ndarray,
    self_coherent: np.ndarray,
    ground: np.ndarray,
    bin_diffuse: np.ndarray,
    row_diffuse: np.ndarray,
    row_gain: np.ndarray,
    quantiles: np.ndarray,
    dither: np.ndarray,
    table: np.ndarray,
) -> np.ndarray:
    """Output of each bin (its power assembled from
    :class:`lookaround.sim.radar.PowerParts`, the receiver noise
    included in ``bin_diffuse``, the rough ground's continuum ``ground`` ``(n_azimuths,
    n_bins)`` diffuse, times its azimuth's ``row_gain``): its quantile
    ``quantiles`` ``(n_azimuths, n_bins)`` of the table at its diffuse share and at one of
    the two table levels around its expected power, the upper with the chance of its
    position between them (``dither`` ``(n_azimuths, n_bins)`` uint8, uniform draws in
    256ths), so the output is one the table holds (:func:`pooled_output_table`): a mean
    of 8-bit native bins, on the lattice real pooling gives (:func:`pooling_lattice`)."""
    total, diffuse = _assemble(
        points, walls, shares, self_coherent, ground, bin_diffuse, row_diffuse, row_gain
    )
    return _look_up(
        total,
        diffuse,
        np.log(total),  # numpy's vectorised log: the table positions, but near their edges
        quantiles,
        dither,
        table,
        _TABLE_FLOOR,
        _TABLE_STEP,
    )


def pooling_lattice(n_native: int, db_per_unit: float) -> np.ndarray:
    """``(255 n_native + 1,)`` bool: which sums of ``n_native`` native 8-bit levels the
    sensor can report, index = the sum (the output in steps of ``1 / (255 n_native)``).
    A native level is ``round(2550 / db_per_unit * log10(c))`` of an integer power count
    ``c >= 1`` (0 below one count), clipped to 255, so near the floor only some levels
    occur (0, 6, 9, 12, 14, ... at 129.4 dB a unit) and so only some of their sums."""
    # beyond a few counts the levels are consecutive (one count apart is under one level)
    counts = np.arange(1, 1 + int(np.ceil(25500.0 / db_per_unit)))
    levels = native_level(counts, db_per_unit).astype(int)
    levels = np.union1d(levels, np.arange(levels[-1], 256))
    reach = np.zeros(255 * n_native + 1, dtype=bool)
    reach[0] = True
    for _ in range(n_native):
        nxt = np.zeros_like(reach)
        for level in levels:
            nxt[level:] |= reach[: len(reach) - level]
        reach = nxt
    return reach


@numba.njit(cache=True, fastmath=True)
def _assemble(
    points, walls, shares, self_coherent, ground, bin_diffuse, row_diffuse, row_gain
):  # pragma: no cover
    """Total and diffuse (at least the receiver noise, 1) power of each bin, times its
    azimuth's gain; ``shares``: the steady shares of the points' and the walls' power."""
    n_az, n_bins = walls.shape
    n_near = self_coherent.shape[1]
    total = np.empty_like(walls)
    diffuse = np.empty_like(walls)
    ps, ws = shares[0], shares[1]
    for i in range(n_az):
        g = row_gain[i]
        for b in range(n_bins):
            p, w = points[i, b], walls[i, b]
            own = self_coherent[i, b] if b < n_near else 0.0
            coherent = np.float32(g * (ps * p + ws * w + own))
            rest = (1 - ps) * p + (1 - ws) * w + ground[i, b] + bin_diffuse[b] + row_diffuse[i]
            diffuse[i, b] = g * max(rest, 1.0)
            total[i, b] = coherent + diffuse[i, b]
    return total, diffuse


@numba.njit(cache=True, fastmath=True)
def _look_up(
    total, diffuse, log_total, quantiles, dither, table, log_floor, log_step
):  # pragma: no cover
    """Table quantile of each bin of ``total`` power with ``diffuse`` power: at the
    diffuse share's step (the nearest power of 1/2) and at the power level below or above
    ``total`` (the table's first level is ``10 ** log_floor``), the level above with the
    chance of the bin's position between the two in log power (``dither`` in 256ths):
    that entry of the table, as it is.

    The position is that of the natural log of ``total`` as the scalar ``logf`` gives it.
    ``log_total`` is that log from a vectorised routine, a few float32 units in the last
    place from it (under 1e-4 table steps): it places each bin more than
    :data:`_LOG_SLACK` steps from where its level changes, and the scalar log places the
    rest (~0.2 % of bins), so the output is the same bit for bit. Per row, the table
    positions first (a loop the compiler vectorises), then the near bins, found eight
    flags at a time, then the look-ups."""
    n_az, n_bins = total.shape
    steps, top, n_q = table.shape[0] - 1, table.shape[1] - 1, table.shape[2]
    flat = table.ravel()
    floor = np.float32(log_floor * np.log(10.0))  # natural logs
    step = np.float32(log_step * np.log(10.0))
    halves = (2.0 ** (np.arange(1, steps + 1) - 0.5)).astype(np.float32)  # j's boundaries
    slack = np.float32(_LOG_SLACK)
    out = np.empty_like(total)
    index = np.empty(n_bins, dtype=np.int64)
    near = np.zeros(-(-n_bins // 8) * 8, dtype=np.uint8)
    near_words = near.view(np.uint64)
    for i in range(n_az):
        t_row, d_row, log_row = total[i], diffuse[i], log_total[i]
        q_row, u_row = quantiles[i], dither[i]
        for b in range(n_bins):
            j = _share_step(t_row[b] / d_row[b], halves)
            level, margin = _level(log_row[b], u_row[b], floor, step, top)
            index[b] = (j * (top + 1) + level) * n_q + q_row[b]
            near[b] = margin < slack
        for c in range(len(near_words)):
            if near_words[c]:
                for b in range(8 * c, min(8 * c + 8, n_bins)):
                    if near[b]:
                        j = _share_step(t_row[b] / d_row[b], halves)
                        level = _level(np.log(t_row[b]), u_row[b], floor, step, top)[0]
                        index[b] = (j * (top + 1) + level) * n_q + q_row[b]
        o = out[i]
        for b in range(n_bins):
            o[b] = flat[index[b]]
    return out


@numba.njit(fastmath=True, inline="always")
def _share_step(ratio, halves):  # pragma: no cover
    """The table's diffuse-share step ``j`` of a bin whose total is ``ratio`` times its
    diffuse power: how many of ``halves`` (``2 ** (m + 1/2)``) the ratio reaches."""
    j = 0
    for m in range(len(halves)):
        j += ratio >= halves[m]
    return j


@numba.njit(fastmath=True, inline="always")
def _level(log_total, dither, floor, step, top):  # pragma: no cover
    """The table level (``0 .. top``) a bin takes: the one below its position
    ``(log_total - floor) / step`` or, with the chance of where it lies between the two
    (``dither`` in 256ths), the one above; and the margin, in table steps, from where the
    level would change (the nearest whole position, the dither's threshold)."""
    position = (log_total - floor) / step
    f = max(position, np.float32(0.0))
    k = min(int(f), top - 1)
    w = min(f - np.float32(k), np.float32(1.0))  # exact: k is f's whole part or less
    threshold = (np.float32(dither) + np.float32(0.5)) * np.float32(1.0 / 256)
    edge = abs(position - np.floor(position + np.float32(0.5)))
    return k + (threshold < w), min(edge, abs(w - threshold))
