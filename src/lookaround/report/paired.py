"""Paired comparisons of two Table II rows over the same map/query pairs.

Per pair, the difference ``candidate - baseline`` of one metric; over the pairs, the
wins (difference > 0), ties and losses, the mean difference and a percentile bootstrap
interval of that mean: :data:`RESAMPLES` resamples of the pairs with replacement, seeded,
the 2.5th and 97.5th percentiles of their means. A comparison is *held* only when the
whole interval lies above zero, so a single large win among losses is not enough. With
one pair there is nothing to resample: the interval is undefined (NaN) and the
comparison is :attr:`Outcome.UNDEFINED`, never held.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from lookaround.core.errors import InputError

RESAMPLES = 10_000
"""Bootstrap resamples of the pairs."""

LEVEL = 0.95
"""Coverage of the bootstrap interval."""


def bootstrap_interval(
    differences: Sequence[float] | np.ndarray,
    resamples: int = RESAMPLES,
    seed: int = 0,
    level: float = LEVEL,
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``differences`` (``(n,)``, finite).

    ``resamples`` means of ``n`` values drawn with replacement (``numpy.random.default_rng
    (seed)``), their ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles. NaN, NaN when
    ``n < 2``.
    """
    d = np.asarray(differences, dtype=np.float64)
    if d.ndim != 1 or not np.isfinite(d).all():
        raise InputError(f"differences must be a 1-D array of finite numbers, got shape {d.shape}")
    if resamples < 1:
        raise InputError(f"resamples must be >= 1, got {resamples}")
    if not 0 < level < 1:
        raise InputError(f"level must lie in (0, 1), got {level}")
    if len(d) < 2:
        return math.nan, math.nan
    picks = np.random.default_rng(seed).integers(0, len(d), size=(resamples, len(d)))
    means = d[picks].mean(axis=1)
    low, high = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


class Outcome(str, Enum):
    """Where a comparison's interval lies."""

    ABOVE = "held"  # the interval lies above zero: the candidate is better
    BELOW = "below zero"  # the interval lies below zero: the baseline is better
    SPANS = "includes zero"  # no clear difference
    UNDEFINED = "one pair, no interval"


@dataclass(frozen=True)
class PairedComparison:
    """A candidate row against a baseline row on one metric, pair by pair.

    Attributes:
        candidate, baseline: ``(representation, search)`` rows.
        metric: the metric's title (e.g. ``"AUC"``).
        pairs: the pairs compared (query traversal names), in order.
        candidate_values, baseline_values: ``(n,)`` the metric per pair.
        low, high: the bootstrap interval of the mean difference; NaN with one pair.
    """

    candidate: tuple[str, str]
    baseline: tuple[str, str]
    metric: str
    pairs: tuple[str, ...]
    candidate_values: tuple[float, ...]
    baseline_values: tuple[float, ...]
    low: float
    high: float

    @property
    def differences(self) -> np.ndarray:
        """``(n,)`` candidate minus baseline, per pair."""
        return np.subtract(self.candidate_values, self.baseline_values)

    @property
    def wins(self) -> int:
        return int((self.differences > 0).sum())

    @property
    def losses(self) -> int:
        return int((self.differences < 0).sum())

    @property
    def candidate_mean(self) -> float:
        return float(np.mean(self.candidate_values))

    @property
    def baseline_mean(self) -> float:
        return float(np.mean(self.baseline_values))

    @property
    def mean_difference(self) -> float:
        return float(self.differences.mean())

    @property
    def outcome(self) -> Outcome:
        if math.isnan(self.low):
            return Outcome.UNDEFINED
        if self.low > 0:
            return Outcome.ABOVE
        return Outcome.BELOW if self.high < 0 else Outcome.SPANS

    @property
    def held(self) -> bool:
        """Whether the interval lies above zero."""
        return self.outcome is Outcome.ABOVE


def compare_pairs(
    candidate: tuple[str, str],
    baseline: tuple[str, str],
    metric: str,
    candidate_values: dict[str, float],
    baseline_values: dict[str, float],
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> PairedComparison | None:
    """Compare two rows over the pairs both have (``{pair name: value}`` each, finite);
    None when they share no pair."""
    pairs = tuple(p for p in candidate_values if p in baseline_values)
    if not pairs:
        return None
    c = tuple(float(candidate_values[p]) for p in pairs)
    b = tuple(float(baseline_values[p]) for p in pairs)
    low, high = bootstrap_interval(np.subtract(c, b), resamples, seed)
    return PairedComparison(candidate, baseline, metric, pairs, c, b, low, high)
