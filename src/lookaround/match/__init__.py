"""Matching: difference matrices, contrast enhancement, sequence and nearest-neighbour search."""

from lookaround.match.contrast import enhance_contrast
from lookaround.match.difference import Metric, difference_matrix
from lookaround.match.nearest import nearest_neighbour
from lookaround.match.pipeline import match_descriptors, search_difference
from lookaround.match.search import Matches, sequence_search, trajectory_costs
from lookaround.match.settings import Direction, Method, SearchSettings

__all__ = [
    "Direction",
    "Matches",
    "Method",
    "Metric",
    "SearchSettings",
    "difference_matrix",
    "enhance_contrast",
    "match_descriptors",
    "nearest_neighbour",
    "search_difference",
    "sequence_search",
    "trajectory_costs",
]
