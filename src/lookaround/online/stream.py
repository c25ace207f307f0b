"""Localising a recorded sequence scan by scan, as the robot would live, with the recipe
the map was built with: its scan options, its representation."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from lookaround.core.errors import InputError
from lookaround.data.scan import DEFAULT_MIN_VALID
from lookaround.match.matches import Matches
from lookaround.match.settings import SearchConfig
from lookaround.match.spacing import check_travelled
from lookaround.online.localiser import Localisation, Localiser
from lookaround.online.mapfile import StoredMap
from lookaround.online.spaced import SpacedLocaliser

if TYPE_CHECKING:
    from lookaround.data import Sequence
    from lookaround.represent.interface import Representation


def open_live(
    path: str | os.PathLike, stored_map: StoredMap, min_valid: float = DEFAULT_MIN_VALID
) -> Sequence:
    """The sequence at ``path``, its scans read with the map's options (max range,
    downsample, pooling), checked against the map's scan shape and resolution; a scan with
    fewer valid azimuths than the fraction ``min_valid`` is refused as it is read."""
    from lookaround.data import open_sequence

    options = stored_map.scans.options
    sequence = open_sequence(
        path,
        max_range=options.max_range,
        downsample=options.downsample,
        pooling=options.pooling,
        min_valid=min_valid,
    )
    stored_map.scans.check(sequence, str(stored_map.root))
    return sequence


def map_representation(
    stored_map: StoredMap, checkpoint: str | os.PathLike | None = None
) -> Representation:
    """The representation the map was built with, built again (torch for networks; with
    the map's vocabulary for one fitted on the teach run).

    Args:
        stored_map: the map.
        checkpoint: the network's checkpoint file if it moved since the map was built
            (None: the path the map records).

    Raises InputError if the checkpoint is missing or its key is not the map's.
    """
    from lookaround.represent.registry import build_representation

    spec = stored_map.representation
    if checkpoint is not None:
        if spec.checkpoint is None:
            raise InputError(
                f"the map {stored_map.root} was built with an untrained {spec.name} "
                f"(seed {spec.seed}), not a checkpoint: no --model to give"
            )
        spec = dataclasses.replace(spec, checkpoint=str(checkpoint))
    if spec.checkpoint is not None and not os.path.isfile(spec.checkpoint):
        raise InputError(
            f"checkpoint {spec.checkpoint} of the map {stored_map.root} not found; if it "
            f"moved, give its new path (lookaround localise --model)"
        )
    options: dict[str, Any] = (
        {} if stored_map.vocabulary is None else {"vocabulary": stored_map.vocabulary}
    )
    built = build_representation(
        spec, range_resolution=stored_map.scans.range_resolution, **options
    )
    check_representation(built, stored_map)
    return built


def check_representation(representation: Representation, stored_map: StoredMap) -> None:
    """InputError naming both keys unless ``representation`` is the map's."""
    if representation.key != stored_map.representation_key:
        raise InputError(
            f"the map {stored_map.root} was built with representation key "
            f"{stored_map.representation_key!r}, the live scans would be embedded with "
            f"{representation.key!r}: rebuild the map with the same model"
        )


def localise_sequence(
    sequence: Sequence,
    representation: Representation,
    stored_map: StoredMap,
    settings: SearchConfig | None = None,
    *,
    travelled: np.ndarray | None = None,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> tuple[Matches, np.ndarray]:
    """Embed each scan of ``sequence`` in turn and feed it to a :class:`Localiser` over
    ``stored_map``, or with ``travelled`` to a :class:`SpacedLocaliser` over it.

    Args:
        sequence: the live run, a loaded :class:`lookaround.data.Sequence` read as the map's
            (see :func:`open_live`); its scan options, shape and resolution must be the
            map's.
        representation: what embeds each scan (``key``, ``embed(scans) -> (N, D)``); its
            key must be the map's (see :func:`map_representation`).
        stored_map: the map (:func:`~lookaround.online.mapfile.load_map`).
        settings: the search, by default the localiser's (``LOCALISER_SETTINGS``); with
            ``travelled`` its ``spacing`` is the metres between keyframes.
        travelled: ``(n_scans,)`` metres the live run's odometry travelled at each scan
            (:mod:`lookaround.data.odometry`): search only at keyframes spaced by it,
            over the map's keyframes spaced by the odometry stored with it; None: search
            every scan.
        progress: called with (scans done, scans in all) after each scan.
        options: further :class:`Localiser` keywords (``candidates``, ``candidate_votes``,
            ``candidate_index``, ``precision``).

    Returns:
        The matches, one per scan, and ``(n_scans,)`` float64 seconds each update took
        (the search only: descriptor in, match out).

    Raises InputError naming both values where the scans or the representation differ
    from the map's, or where ``travelled`` is given and the map stores no odometry.
    """
    stored_map.scans.check(sequence, str(stored_map.root))
    check_representation(representation, stored_map)
    if travelled is None:
        localiser = Localiser.from_map(stored_map, settings, **options)
    else:
        along = check_travelled(travelled, "travelled", len(sequence))
        moved = np.diff(along, prepend=along[:1])
        spaced = SpacedLocaliser.from_map(stored_map, settings, **options)
    results: list[Localisation] = []
    for i, scan in enumerate(sequence.iter_scans(workers=1)):
        descriptor = representation.embed(scan[None])[0]
        found = (
            localiser.update(descriptor)
            if travelled is None
            else spaced.update(descriptor, float(moved[i]))
        )
        results.append(found)
        if progress is not None:
            progress(len(results), len(sequence))
    matches = Matches(
        index=np.array([r.index for r in results], dtype=np.int64),
        score=np.array([r.score for r in results], dtype=np.float64),
        direction=np.array([r.direction for r in results], dtype=np.int8),
    )
    return matches, np.array([r.latency_s for r in results], dtype=np.float64)
