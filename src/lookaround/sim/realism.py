"""Statistics that compare simulated scans with real ones."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from lookaround.core.checks import finite_matrix
from lookaround.core.errors import InputError
from lookaround.sim.output import native_level
from lookaround.sim.radar_config import RadarConfig

HISTOGRAM_EDGES = np.linspace(0.0, 1.0, 33)  # power histogram bins, output units
AUTOCORRELATION_LAGS = (1, 2, 4, 8)
PERCENTILES = (90.0, 99.0, 99.9)
TRAVEL_DISTANCES = (2.0, 4.0, 10.0, 20.0)  # metres between the scans of a pair
PATCH_SHAPE = (50, 64)  # azimuths x range bins of a classifier patch
OUTPUT_STEPS = 255 * 7  # an output bin is the mean of 7 8-bit native bins: 1 / 1785 steps
NEAR_FLOOR = 18  # steps: at most three native bins of the seven at the first level above 0
WEAK = 84  # steps: seven native bins at level 12 (4 power counts, ~3 dB above the noise)
WEAK_RETURNS = ("at_floor", "near_floor", "weak_log_mean")


def scan_statistics(scan: np.ndarray) -> dict[str, float | list[float]]:
    """Summary statistics of a polar scan ``(n_azimuths, n_bins)`` in [0, 1].

    - ``mean_power``: the mean of all bins;
    - ``noise_floor``: the median of the farthest 20 % of range bins;
    - ``above_floor``: fraction of bins above twice the noise floor (or above 2/255 where
      the floor is 0);
    - ``percentiles``: power at the 90th, 99th and 99.9th percentile;
    - ``bright_regions``: 4-connected regions of bins above the scan's own 99th percentile;
    - ``range_profile``: mean power of each tenth of the range axis;
    - ``autocorr_azimuth`` / ``autocorr_range``: normalised autocorrelation at lags
      1, 2, 4, 8 (circular along azimuth);
    - ``histogram``: fraction of bins in each of 32 equal power intervals.
    """
    scan = finite_matrix(scan, "scan", "(n_azimuths, n_bins)")
    n_bins = scan.shape[1]
    floor = float(np.median(scan[:, int(0.8 * n_bins) :]))
    threshold = 2 * floor if floor > 0 else 2 / 255
    tenths = np.array_split(scan, 10, axis=1)
    histogram, _ = np.histogram(scan, bins=HISTOGRAM_EDGES)
    percentiles = np.percentile(scan, PERCENTILES)
    return {
        "mean_power": float(scan.mean()),
        "noise_floor": floor,
        "above_floor": float(np.mean(scan > threshold)),
        "percentiles": percentiles.tolist(),
        "bright_regions": float(ndimage.label(scan > percentiles[1])[1]),
        "range_profile": [float(t.mean()) for t in tenths],
        "autocorr_azimuth": _autocorrelation(scan, 0, AUTOCORRELATION_LAGS),
        "autocorr_range": _autocorrelation(scan, 1, AUTOCORRELATION_LAGS),
        "histogram": (histogram / scan.size).tolist(),
    }


def _autocorrelation(image: np.ndarray, axis: int, lags) -> list[float]:
    """Normalised autocorrelation of ``image`` at ``lags`` along ``axis`` (0: circular)."""
    centred = image - image.mean()
    variance = float(np.mean(centred**2)) or 1.0
    out = []
    for lag in lags:
        if axis == 0:
            out.append(float(np.mean(centred * np.roll(centred, lag, axis=0)) / variance))
        else:
            out.append(float(np.mean(centred[:, lag:] * centred[:, :-lag]) / variance))
    return out


def travel_correlation(
    scans: np.ndarray, travelled: np.ndarray, distances=TRAVEL_DISTANCES, tolerance: float = 0.3
) -> list[float]:
    """Mean Pearson correlation of scan pairs about ``distances`` metres apart while driving.

    Args:
        scans: ``(N, n_azimuths, n_bins)`` consecutive scans of one drive.
        travelled: ``(N,)`` distance driven up to each scan, metres, non-decreasing.
        distances: the separations to measure.
        tolerance: a pair counts for distance ``d`` when its separation is within
            ``tolerance * d`` of it; each scan pairs with the closest such later scan.

    Returns:
        one mean correlation per distance (nan where no pair qualifies).
    """
    scans = np.asarray(scans, dtype=np.float64)
    travelled = np.asarray(travelled, dtype=np.float64)
    if scans.ndim != 3 or travelled.shape != (len(scans),):
        raise InputError(
            f"scans must be (N, n_azimuths, n_bins) and travelled (N,), got {scans.shape} "
            f"and {travelled.shape}"
        )
    flat = scans.reshape(len(scans), -1)
    flat = flat - flat.mean(axis=1, keepdims=True)
    flat /= np.maximum(np.linalg.norm(flat, axis=1, keepdims=True), 1e-12)
    out = []
    for d in distances:
        values = []
        for k in range(len(scans)):
            gap = travelled[k + 1 :] - travelled[k]
            if len(gap) == 0:
                break
            j = int(np.argmin(np.abs(gap - d)))
            if abs(gap[j] - d) <= tolerance * d:
                values.append(float(flat[k] @ flat[k + 1 + j]))
        out.append(float(np.mean(values)) if values else float("nan"))
    return out


def patch_features(scan: np.ndarray, shape: tuple[int, int] = PATCH_SHAPE) -> np.ndarray:
    """Simple features of each patch of a polar scan, for a real-vs-simulated classifier.

    The scan ``(n_azimuths, n_bins)`` is cut into non-overlapping patches of ``shape``
    (azimuths x bins; the remainder is dropped). Per patch: an 8-bin power histogram,
    the 10/50/90/99th percentiles, mean and standard deviation, the mean squared
    gradient along azimuth and range, the autocorrelation at lags 1 and 2 along each
    axis, its weakest returns on a log scale (:func:`weak_returns`), and the patch's range
    band (its first bin / n_bins).

    Returns:
        ``(n_patches, 24)`` float64.
    """
    scan = finite_matrix(scan, "scan", "(n_azimuths, n_bins)")
    pa, pb = shape
    rows, cols = scan.shape[0] // pa, scan.shape[1] // pb
    if rows == 0 or cols == 0:
        raise InputError(f"scan {scan.shape} is smaller than one patch {shape}")
    out = []
    for i in range(rows):
        for j in range(cols):
            p = scan[i * pa : (i + 1) * pa, j * pb : (j + 1) * pb]
            hist = np.histogram(p, bins=8, range=(0.0, 0.5))[0] / p.size
            grads = [np.mean(np.diff(p, axis=0) ** 2), np.mean(np.diff(p, axis=1) ** 2)]
            centred = p - p.mean()
            var = float(np.mean(centred**2)) or 1.0
            autocorr = [np.mean(centred[lag:] * centred[:-lag]) / var for lag in (1, 2)] + [
                np.mean(centred[:, lag:] * centred[:, :-lag]) / var for lag in (1, 2)
            ]
            out.append(
                np.concatenate(
                    [
                        hist,
                        np.percentile(p, [10, 50, 90, 99]),
                        [p.mean(), p.std()],
                        grads,
                        autocorr,
                        weak_returns(p),
                        [j * pb / scan.shape[1]],
                    ]
                )
            )
    return np.asarray(out)


def weak_returns(powers: np.ndarray) -> np.ndarray:
    """The weakest returns of ``powers`` (any shape, output units in [0, 1]) seen on a log
    scale, in the output's steps ``s = 1785 p`` (:data:`OUTPUT_STEPS`): the share of bins
    at the floor (``s = 0``: all seven native bins below one power count), the share just
    above it (``0 < s <= 18``, :data:`NEAR_FLOOR`) and the mean of ``ln(1 + s)`` over the
    weak bins (``s <= 84``, :data:`WEAK`; 0 where there are none): the floor's shape and
    its quantisation, in the order of :data:`WEAK_RETURNS`.

    Returns:
        ``(3,)`` float64.
    """
    steps = np.rint(np.asarray(powers, dtype=np.float64) * OUTPUT_STEPS).ravel()
    if steps.size == 0:
        raise InputError("weak_returns needs at least one bin")
    weak = steps[steps <= WEAK]
    return np.array(
        [
            np.mean(steps == 0),
            np.mean((steps > 0) & (steps <= NEAR_FLOOR)),
            float(np.mean(np.log1p(weak))) if weak.size else 0.0,
        ]
    )


def band_weak_returns(scans: np.ndarray, band_bins: int = PATCH_SHAPE[1]) -> np.ndarray:
    """:func:`weak_returns` of each range band of ``band_bins`` bins (the remainder is
    dropped), pooled over ``scans`` ``(N, n_azimuths, n_bins)``.

    Returns:
        ``(n_bins // band_bins, 3)`` float64.
    """
    scans = _scan_stack(scans, "scans")
    n_bands = _band_count(scans.shape[2], band_bins)
    return np.stack(
        [weak_returns(scans[:, :, b * band_bins : (b + 1) * band_bins]) for b in range(n_bands)]
    )


def band_quantiles(
    scans: np.ndarray, quantiles: np.ndarray, band_bins: int = PATCH_SHAPE[1]
) -> np.ndarray:
    """Power quantiles of each range band of ``band_bins`` bins (the classifier's patch
    width; the remainder is dropped), pooled over ``scans`` ``(N, n_azimuths, n_bins)``.

    Returns:
        ``(n_bins // band_bins, len(quantiles))`` float64, output units.
    """
    scans = _scan_stack(scans, "scans")
    n_bands = _band_count(scans.shape[2], band_bins)
    quantiles = np.asarray(quantiles, dtype=np.float64)
    if quantiles.ndim != 1 or not np.all((quantiles >= 0) & (quantiles <= 1)):
        raise InputError(f"quantiles must be a 1-D array in [0, 1], got {quantiles}")
    return np.stack(
        [
            np.quantile(scans[:, :, b * band_bins : (b + 1) * band_bins], quantiles)
            for b in range(n_bands)
        ]
    )


def match_band_distributions(
    scans: np.ndarray,
    reference: np.ndarray,
    band_bins: int = PATCH_SHAPE[1],
    ranks: tuple[float, float] = (0.0, 1.0),
    seed: int = 0,
) -> np.ndarray:
    """``scans`` with the power distribution of each range band mapped onto
    ``reference``'s, keeping every bin's rank: a diagnostic, not a model.

    Within each band of ``band_bins`` bins, pooled over all scans, a bin of rank ``q``
    (0 the weakest, 1 the strongest; ties broken at random with ``seed``) takes the
    reference band's ``q`` quantile when ``ranks[0] <= q <= ranks[1]`` and keeps its own
    power otherwise. The patch classifier refitted on matched scans says how much of its
    separation the power distribution of each band (or that part of it) carries; what is
    left is the arrangement of the returns. Bins past the last whole band are unchanged.

    Args:
        scans: ``(N, n_azimuths, n_bins)``.
        reference: ``(M, n_azimuths', n_bins)``, the same number of range bins.

    Returns:
        ``(N, n_azimuths, n_bins)`` float64.
    """
    scans = _scan_stack(scans, "scans")
    reference = _scan_stack(reference, "reference")
    if reference.shape[2] != scans.shape[2]:
        raise InputError(
            f"scans have {scans.shape[2]} range bins but reference has {reference.shape[2]}"
        )
    low, high = ranks
    if not 0.0 <= low <= high <= 1.0:
        raise InputError(f"ranks must satisfy 0 <= low <= high <= 1, got {ranks}")
    rng = np.random.default_rng(seed)
    out = scans.copy()
    for b in range(_band_count(scans.shape[2], band_bins)):
        cut = slice(b * band_bins, (b + 1) * band_bins)
        values = scans[:, :, cut].ravel()
        order = np.lexsort((rng.random(values.size), values))
        rank = np.empty(values.size)
        rank[order] = np.arange(values.size) / max(values.size - 1, 1)
        inside = (rank >= low) & (rank <= high)
        mapped = values.copy()
        # the reference's quantiles (numpy's linear rule), read off its sorted powers
        levels = np.sort(reference[:, :, cut], axis=None)
        mapped[inside] = np.interp(
            rank[inside] * (levels.size - 1), np.arange(levels.size), levels
        )
        out[:, :, cut] = mapped.reshape(scans[:, :, cut].shape)
    return out


def _scan_stack(scans: np.ndarray, name: str) -> np.ndarray:
    """``scans`` as a finite float64 ``(N, n_azimuths, n_bins)`` stack, or InputError."""
    scans = np.asarray(scans)
    if scans.ndim != 3 or scans.size == 0:
        raise InputError(
            f"{name} must be a non-empty (N, n_azimuths, n_bins) stack, got shape {scans.shape}"
        )
    rows = finite_matrix(scans.reshape(-1, scans.shape[2]), name, "(N * n_azimuths, n_bins)")
    return rows.reshape(scans.shape)


def _band_count(n_bins: int, band_bins: int) -> int:
    if not 1 <= band_bins <= n_bins:
        raise InputError(f"band_bins must be in [1, {n_bins}], got {band_bins}")
    return n_bins // band_bins


def ratio_to_reference(simulated: dict, real: dict) -> dict[str, float]:
    """Simulated / real for each scalar statistic and each entry of the list statistics
    (autocorrelation lags, percentiles and, where present, ``travel_correlation``)."""
    out = {}
    for key in ("mean_power", "noise_floor", "above_floor", "bright_regions"):
        out[key] = simulated[key] / real[key] if real[key] else np.inf
    lists = {
        "percentiles": PERCENTILES,
        "autocorr_azimuth": AUTOCORRELATION_LAGS,
        "autocorr_range": AUTOCORRELATION_LAGS,
        "travel_correlation": TRAVEL_DISTANCES,
    }
    for key, labels in lists.items():
        if key not in real or key not in simulated:
            continue
        for label, s, r in zip(labels, simulated[key], real[key], strict=True):
            out[f"{key}_{label:g}"] = s / r if r else np.inf
    return out


def streaks(
    scan: np.ndarray, ratio: float = 1.8, window: int = 21, first_bin: int = 60
) -> list[tuple[int, int, float]]:
    """Azimuth-wide streaks of a polar scan ``(n_azimuths, n_bins)``: runs of azimuths
    whose median over bins ``first_bin:`` exceeds ``ratio`` times the running median of
    ``window`` neighbouring azimuths (circular). Returns ``(first azimuth, width in
    azimuths, peak ratio)`` per run."""
    scan = finite_matrix(scan, "scan", "(n_azimuths, n_bins)")
    if not 0 <= first_bin < scan.shape[1]:
        raise InputError(f"first_bin must be in [0, {scan.shape[1]}), got {first_bin}")
    median = np.median(scan[:, first_bin:], axis=1)
    local = ndimage.median_filter(median, size=window, mode="wrap")
    excess = median / np.maximum(local, 1 / 255)
    on = excess > ratio
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [
        (int(a), int(b - a), float(excess[a:b].max())) for a, b in zip(starts, stops, strict=True)
    ]


def quiet_azimuth_gain(
    scan: np.ndarray, first_bin: int = 380, level: float = 0.03
) -> tuple[float, float]:
    """How the receiver's gain varies from azimuth to azimuth, seen in the far range of a
    polar scan ``(n_azimuths, n_bins)``: over the azimuths whose two halves of bins
    ``first_bin:`` both average below ``level`` (no returns there), the coefficient of
    variation of the first half's per-azimuth mean and the correlation of the two halves'
    per-azimuth means (0 for noise alone, as the halves share no bins)."""
    scan = finite_matrix(scan, "scan", "(n_azimuths, n_bins)")
    far = scan[:, first_bin:]
    if far.shape[1] < 4:
        raise InputError(f"need at least 4 bins from first_bin={first_bin}, got {far.shape[1]}")
    half = far.shape[1] // 2
    a, b = far[:, :half].mean(axis=1), far[:, half:].mean(axis=1)
    quiet = (a < level) & (b < level)
    if quiet.sum() < 10:
        raise InputError(f"fewer than 10 azimuths are quiet beyond bin {first_bin}")
    a, b = a[quiet], b[quiet]
    return float(a.std() / a.mean()), float(np.corrcoef(a, b)[0, 1])


def point_falloff(
    scan: np.ndarray,
    level: float = 0.3,
    first_bin: int = 20,
    db_per_unit: float = RadarConfig.db_per_unit,
) -> np.ndarray:
    """How sharply point-like returns fall along azimuth, from a polar scan
    ``(n_azimuths, n_bins)`` in [0, 1] (output units, ``db_per_unit`` dB per unit, as the
    Navtech sensor reports): for each bright peak (above ``level``, beyond ``first_bin``,
    the largest bin within 3 azimuths and 2 bins), how many dB it stands above the mean of
    its two neighbours along azimuth (circular). A point target seen through a Gaussian
    beam of -3 dB width ``w`` is ``12.04 (step / w) ** 2`` dB down one azimuth step off
    its peak. Returns the ``(n_peaks,)`` drops, dB."""
    scan = finite_matrix(scan, "scan", "(n_azimuths, n_bins)")
    if not 0 <= first_bin < scan.shape[1]:
        raise InputError(f"first_bin must be in [0, {scan.shape[1]}), got {first_bin}")
    largest = ndimage.maximum_filter(scan, size=(7, 5), mode=("wrap", "nearest"))
    rows, cols = np.nonzero((scan == largest) & (scan > level))
    keep = cols >= first_bin
    rows, cols = rows[keep], cols[keep]
    n = scan.shape[0]
    sides = 0.5 * (scan[(rows - 1) % n, cols] + scan[(rows + 1) % n, cols])
    return (scan[rows, cols] - sides) * db_per_unit


def native_count_ratios(
    levels: np.ndarray, db_per_unit: float, counts: tuple[int, ...] = (2, 3, 4, 5, 6)
) -> np.ndarray:
    """``(len(counts),)`` how many more native bins hold ``c`` power counts than ``c + 1``,
    for each ``c`` of ``counts``, from native 8-bit ``levels`` (any shape; a level is
    ``round(2550 / db_per_unit * log10(c))``; counts that share a level are not allowed).
    Speckle of ``L`` looks of mean ``m`` counts gives about
    ``(c / (c + 1)) ** (L - 1) * exp(L / m)``: constant in ``c`` for one look, growing
    with ``c`` for more."""
    level_of = {
        c: int(native_level(np.float64(c), db_per_unit)) for c in range(1, max(counts) + 2)
    }
    for c in counts:
        if level_of[c] == level_of[c + 1] or level_of[c] == level_of[c - 1]:
            raise InputError(f"{c} power counts share a native level with a neighbour")
    tally = np.bincount(np.asarray(levels, dtype=int).ravel(), minlength=256)
    return np.array(
        [tally[level_of[c]] / max(tally[level_of[c + 1]], 1) for c in counts], dtype=float
    )


def native_transitions(levels: np.ndarray, pairs: tuple[tuple[int, int], ...]) -> np.ndarray:
    """``(len(pairs),)`` for each ``(a, b)`` of ``pairs`` the share of native bins at level
    ``a`` whose next bin along range (the last axis of ``levels``) is at level ``b``
    (NaN where no bin is at ``a``)."""
    levels = np.asarray(levels, dtype=int)
    here, after = levels[..., :-1], levels[..., 1:]
    out = []
    for a, b in pairs:
        at = here == a
        out.append(float((after[at] == b).mean()) if at.any() else float("nan"))
    return np.array(out)


def floor_clustering(levels: np.ndarray, n_native: int = 7) -> float:
    """How the native bins at the floor (level 0) cluster along range (the last axis of
    ``levels``): the share of pooled bins (``n_native`` consecutive native bins from the
    first) all at the floor over the share of native bins at it. 1: every floor bin lies
    in a run that fills its pooled bin; the share at the floor ``** (n_native - 1)`` for
    independent bins; NaN where no bin is at the floor."""
    levels = np.asarray(levels)
    n = levels.shape[-1] // n_native * n_native
    if n_native < 1 or n == 0:
        raise InputError(f"need n_native >= 1 and at least n_native bins, got {n_native}")
    floor = levels[..., :n] == 0
    share = floor.mean()
    if share == 0:
        return float("nan")
    pooled = floor.reshape(*floor.shape[:-1], n // n_native, n_native).all(axis=-1)
    return float(pooled.mean() / share)
