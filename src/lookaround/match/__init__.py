"""Matching: difference matrices, contrast enhancement, sequence and nearest-neighbour search."""

from lookaround.match.contrast import enhance_contrast
from lookaround.match.difference import Metric, difference_matrix
from lookaround.match.nearest import nearest_neighbour
from lookaround.match.search import (
    Direction,
    Matches,
    Method,
    sequence_search,
    trajectory_costs,
)

__all__ = [
    "Direction",
    "Matches",
    "Method",
    "Metric",
    "difference_matrix",
    "enhance_contrast",
    "nearest_neighbour",
    "sequence_search",
    "trajectory_costs",
]
