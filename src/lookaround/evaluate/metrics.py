"""Precision-recall curves and their summaries (the paper's Table II columns)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from lookaround.core.errors import InputError


@dataclass(frozen=True)
class PRCurve:
    """Precision and recall at every distinct score threshold, strictest first.

    Attributes:
        threshold: ``(n,)`` ascending scores; an item is accepted when its score <= threshold.
        precision: ``(n,)`` correct accepted / accepted.
        recall: ``(n,)`` correct accepted / ``n_positives`` (non-decreasing).
        n_positives: number of items that could be retrieved correctly.
    """

    threshold: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    n_positives: int


@dataclass(frozen=True)
class PRSummary:
    """Summary statistics of one PR curve."""

    auc: float
    max_f1: float
    max_f2: float
    max_f05: float
    recall_at_p60: float
    recall_at_p80: float
    precision_at_r80: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def pr_curve(scores: np.ndarray, correct: np.ndarray, n_positives: int) -> PRCurve:
    """Sweep a threshold over every distinct score.

    Args:
        scores: ``(n,)`` lower is better; NaN items are never accepted.
        correct: ``(n,)`` bool, whether accepting the item is a true positive.
        n_positives: the recall denominator (> 0).
    """
    scores = np.asarray(scores, dtype=np.float64).ravel()
    correct = np.asarray(correct, dtype=bool).ravel()
    if scores.shape != correct.shape:
        raise InputError(
            f"scores and correct differ in length: {scores.shape[0]} != {correct.shape[0]}"
        )
    if n_positives <= 0:
        raise InputError("no positives: recall is undefined (no item can be retrieved correctly)")
    if np.isinf(scores).any():
        raise InputError("scores contain inf; use NaN for items that are never accepted")
    keep = ~np.isnan(scores)
    scores, correct = scores[keep], correct[keep]
    order = np.argsort(scores, kind="stable")
    scores, correct = scores[order], correct[order]
    true_pos = np.cumsum(correct)
    accepted = np.arange(1, len(scores) + 1)
    last = np.append(scores[1:] != scores[:-1], True) if len(scores) else np.zeros(0, bool)
    true_pos, accepted = true_pos[last], accepted[last]
    if true_pos.size and true_pos[-1] > n_positives:
        raise InputError(f"more correct items ({true_pos[-1]}) than positives ({n_positives})")
    return PRCurve(
        threshold=scores[last],
        precision=true_pos / accepted,
        recall=true_pos / n_positives,
        n_positives=int(n_positives),
    )


def auc(curve: PRCurve) -> float:
    """Area under the PR curve by the trapezoid rule over recall.

    The curve is closed on the left by extending its strictest point horizontally to
    recall 0, and not extended past its largest recall (so AUC <= max recall).
    """
    if curve.recall.size == 0:
        return 0.0
    recall = np.concatenate([[0.0], curve.recall])
    precision = np.concatenate([[curve.precision[0]], curve.precision])
    return float(np.sum(np.diff(recall) * (precision[1:] + precision[:-1]) / 2.0))


def f_beta(precision: np.ndarray, recall: np.ndarray, beta: float) -> np.ndarray:
    """``(1 + b^2) P R / (b^2 P + R)``, 0 where P + R = 0."""
    precision = np.asarray(precision, dtype=np.float64)
    recall = np.asarray(recall, dtype=np.float64)
    b2 = beta * beta
    denominator = b2 * precision + recall
    with np.errstate(invalid="ignore", divide="ignore"):
        f = (1 + b2) * precision * recall / denominator
    return np.where(denominator > 0, f, 0.0)


def recall_at_precision(curve: PRCurve, precision: float) -> float:
    """Largest recall among thresholds whose precision >= ``precision`` (0 if none)."""
    ok = curve.precision >= precision
    return float(curve.recall[ok].max()) if ok.any() else 0.0


def precision_at_recall(curve: PRCurve, recall: float) -> float:
    """Largest precision among thresholds whose recall >= ``recall`` (0 if none)."""
    ok = curve.recall >= recall
    return float(curve.precision[ok].max()) if ok.any() else 0.0


def summarise(curve: PRCurve) -> PRSummary:
    """AUC, max F1/F2/F0.5, recall at 60 % / 80 % precision, precision at 80 % recall."""

    def max_f(beta: float) -> float:
        f = f_beta(curve.precision, curve.recall, beta)
        return float(f.max()) if f.size else 0.0

    return PRSummary(
        auc=auc(curve),
        max_f1=max_f(1.0),
        max_f2=max_f(2.0),
        max_f05=max_f(0.5),
        recall_at_p60=recall_at_precision(curve, 0.6),
        recall_at_p80=recall_at_precision(curve, 0.8),
        precision_at_r80=precision_at_recall(curve, 0.8),
    )
