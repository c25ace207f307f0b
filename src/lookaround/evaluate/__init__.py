"""Evaluation: ground truth, PR curves, and the paper's summary metrics."""

from lookaround.evaluate.grid import GridChoice, select_grid_point, select_grid_points
from lookaround.evaluate.ground_truth import (
    DEFAULT_RADIUS,
    Coverage,
    Evaluation,
    evaluate_ball_search,
    evaluate_matches,
    match_coverage,
)
from lookaround.evaluate.metrics import (
    PRCurve,
    PRSummary,
    auc,
    f_beta,
    pr_curve,
    precision_at_recall,
    recall_at_precision,
    summarise,
)
from lookaround.evaluate.recall import RECALL_NS, recall_at_1_of_matches, recall_at_n
from lookaround.evaluate.reverse import (
    ReverseRevisits,
    opposed_headings,
    opposite_direction_recall,
    opposite_matches,
    reverse_revisits_of_ball_search,
    reverse_revisits_of_matches,
)

__all__ = [
    "DEFAULT_RADIUS",
    "RECALL_NS",
    "Coverage",
    "Evaluation",
    "GridChoice",
    "PRCurve",
    "PRSummary",
    "ReverseRevisits",
    "auc",
    "evaluate_ball_search",
    "evaluate_matches",
    "f_beta",
    "match_coverage",
    "opposite_matches",
    "pr_curve",
    "precision_at_recall",
    "recall_at_1_of_matches",
    "recall_at_n",
    "recall_at_precision",
    "opposed_headings",
    "opposite_direction_recall",
    "reverse_revisits_of_ball_search",
    "reverse_revisits_of_matches",
    "select_grid_point",
    "select_grid_points",
    "summarise",
]
