"""Localising a whole recorded sequence scan by scan, as the robot would live."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lookaround.errors import InputError
from lookaround.match.matches import Matches
from lookaround.match.settings import SearchSettings
from lookaround.online.localiser import Localiser
from lookaround.online.mapfile import StoredMap


def localise_sequence(
    sequence: Any,
    representation: Any,
    stored_map: StoredMap,
    settings: SearchSettings | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> tuple[Matches, np.ndarray]:
    """Embed each scan of ``sequence`` in turn and feed it to a :class:`Localiser` over
    ``stored_map``.

    Args:
        sequence: the live run (``len`` and ``iter_scans()`` yielding ``(n_azimuths,
            n_bins)`` scans), e.g. a :class:`lookaround.data.Sequence`.
        representation: what embeds each scan (``key``, ``embed(scans) -> (N, D)``); its
            key must be the map's.
        stored_map: the map (:func:`~lookaround.online.mapfile.load_map`).
        settings: the search, by default the localiser's (``LOCALISER_SETTINGS``).
        progress: called with (scans done, scans in all) after each scan.
        options: further :class:`Localiser` keywords (``candidates``, ``candidate_votes``,
            ``candidate_index``, ``precision``).

    Returns:
        The matches, one per scan, and ``(n_scans,)`` float64 seconds each update took
        (the search only, descriptor in, match out).
    """
    if representation.key != stored_map.representation_key:
        raise InputError(
            f"the map was built with representation {stored_map.representation_key!r}, the "
            f"live scans are embedded with {representation.key!r}: rebuild the map with the "
            f"same model"
        )
    localiser = Localiser.from_map(stored_map, settings, **options)
    results = []
    for scan in sequence.iter_scans(workers=1):
        results.append(localiser.update(representation.embed(scan[None])[0]))
        if progress is not None:
            progress(len(results), len(sequence))
    matches = Matches(
        index=np.array([r.index for r in results], dtype=np.int64),
        score=np.array([r.score for r in results], dtype=np.float64),
        direction=np.array([r.direction for r in results], dtype=np.int8),
    )
    return matches, np.array([r.latency_s for r in results], dtype=np.float64)
