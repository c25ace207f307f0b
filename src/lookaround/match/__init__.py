"""Matching: difference matrices, contrast enhancement, sequence and nearest-neighbour search.

The matches and their CSV file are :mod:`lookaround.match.matches`.
"""

from lookaround.match.contrast import enhance_contrast
from lookaround.match.difference import EUCLIDEAN, Distance, Metric, difference_matrix
from lookaround.match.matches import Matches, load_matches, save_matches
from lookaround.match.nearest import nearest_neighbour
from lookaround.match.pipeline import match_descriptors, search_difference
from lookaround.match.search import sequence_search, trajectory_costs
from lookaround.match.settings import Direction, Method, SearchConfig

__all__ = [
    "EUCLIDEAN",
    "Direction",
    "Distance",
    "Matches",
    "Method",
    "Metric",
    "SearchConfig",
    "difference_matrix",
    "enhance_contrast",
    "load_matches",
    "match_descriptors",
    "nearest_neighbour",
    "save_matches",
    "search_difference",
    "sequence_search",
    "trajectory_costs",
]
