"""Online localisation against a stored map.

- :mod:`~lookaround.online.localiser`: :class:`Localiser`, one scan at a time, causally;
- :mod:`~lookaround.online.candidates`: the faiss candidate stage for large maps;
- :mod:`~lookaround.online.mapfile`: maps on disk (descriptors, poses, the recipe);
- :mod:`~lookaround.online.stream`: a recorded sequence localised scan by scan.

The search kernels are those of the batch search, :mod:`lookaround.match.kernels`.
"""

from lookaround.online.candidates import CandidateStage, IndexKind, make_index
from lookaround.online.localiser import LOCALISER_SETTINGS, Localisation, Localiser
from lookaround.online.mapfile import StoredMap, build_map, load_map, save_map
from lookaround.online.stream import localise_sequence

__all__ = [
    "LOCALISER_SETTINGS",
    "CandidateStage",
    "IndexKind",
    "Localisation",
    "Localiser",
    "StoredMap",
    "build_map",
    "load_map",
    "localise_sequence",
    "make_index",
    "save_map",
]
