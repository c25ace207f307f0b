"""Statistics that compare simulated scans with real ones."""

from __future__ import annotations

import numpy as np

from lookaround.checks import finite_matrix

HISTOGRAM_EDGES = np.linspace(0.0, 1.0, 33)  # power histogram bins, output units
AUTOCORRELATION_LAGS = (1, 2, 4, 8)


def scan_statistics(scan: np.ndarray) -> dict[str, float | list[float]]:
    """Summary statistics of a polar scan ``(n_azimuths, n_bins)`` in [0, 1].

    - ``mean_power``: the mean of all bins;
    - ``noise_floor``: the median of the farthest 20 % of range bins;
    - ``above_floor``: fraction of bins above twice the noise floor (or above 2/255 where
      the floor is 0);
    - ``range_profile``: mean power of each tenth of the range axis;
    - ``autocorr_azimuth`` / ``autocorr_range``: normalised autocorrelation at lags
      1, 2, 4, 8 (circular along azimuth);
    - ``histogram``: fraction of bins in each of 32 equal power intervals.
    """
    scan = finite_matrix(scan, "scan", "(n_azimuths, n_bins)")
    n_bins = scan.shape[1]
    floor = float(np.median(scan[:, int(0.8 * n_bins) :]))
    threshold = 2 * floor if floor > 0 else 2 / 255
    centred = scan - scan.mean()
    variance = float(np.mean(centred**2)) or 1.0

    def autocorr(axis: int) -> list[float]:
        out = []
        for lag in AUTOCORRELATION_LAGS:
            if axis == 0:
                shifted = np.roll(centred, lag, axis=0)
                out.append(float(np.mean(centred * shifted) / variance))
            else:
                out.append(float(np.mean(centred[:, lag:] * centred[:, :-lag]) / variance))
        return out

    tenths = np.array_split(scan, 10, axis=1)
    histogram, _ = np.histogram(scan, bins=HISTOGRAM_EDGES)
    return {
        "mean_power": float(scan.mean()),
        "noise_floor": floor,
        "above_floor": float(np.mean(scan > threshold)),
        "range_profile": [float(t.mean()) for t in tenths],
        "autocorr_azimuth": autocorr(0),
        "autocorr_range": autocorr(1),
        "histogram": (histogram / scan.size).tolist(),
    }


def ratio_to_reference(simulated: dict, real: dict) -> dict[str, float]:
    """Simulated / real for each scalar statistic and each autocorrelation lag."""
    out = {}
    for key in ("mean_power", "above_floor"):
        out[key] = simulated[key] / real[key] if real[key] else np.inf
    for key in ("autocorr_azimuth", "autocorr_range"):
        for lag, s, r in zip(AUTOCORRELATION_LAGS, simulated[key], real[key], strict=True):
            out[f"{key}_lag{lag}"] = s / r if r else np.inf
    return out
