"""Online localisation against a stored map.

- :mod:`~lookaround.online.localiser`: :class:`Localiser`, one scan at a time, causally;
- :mod:`~lookaround.online.spaced`: :class:`SpacedLocaliser`, searching only at keyframes
  spaced by the vehicle's odometry;
- :mod:`~lookaround.online.candidates`: the faiss candidate stage for large maps;
- :mod:`~lookaround.online.mapfile`: maps on disk (descriptors, poses, the recipe);
- :mod:`~lookaround.online.stream`: a recorded sequence localised scan by scan.

The search kernels are those of the batch search, :mod:`lookaround.match.kernels`.
"""

from lookaround.online.candidates import CandidateStage, IndexKind, index_parameters, make_index
from lookaround.online.localiser import LOCALISER_SETTINGS, Localisation, Localiser
from lookaround.online.mapfile import ScanRecipe, StoredMap, build_map, load_map, save_map
from lookaround.online.spaced import SpacedLocaliser
from lookaround.online.stream import (
    check_representation,
    localise_sequence,
    map_representation,
    open_live,
)

__all__ = [
    "LOCALISER_SETTINGS",
    "CandidateStage",
    "IndexKind",
    "Localisation",
    "Localiser",
    "ScanRecipe",
    "SpacedLocaliser",
    "StoredMap",
    "build_map",
    "check_representation",
    "index_parameters",
    "load_map",
    "localise_sequence",
    "make_index",
    "map_representation",
    "open_live",
    "save_map",
]
