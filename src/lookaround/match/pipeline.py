"""The matching pipeline, written once: difference matrix -> contrast enhancement ->
sequence search (or nearest neighbour), or a registered search
(:mod:`lookaround.match.registry`)."""

from __future__ import annotations

import numpy as np

from lookaround.core.errors import InputError
from lookaround.match.contrast import enhance_contrast
from lookaround.match.difference import Distance, Metric, difference_matrix
from lookaround.match.matches import Matches
from lookaround.match.nearest import nearest_neighbour
from lookaround.match.registry import SEARCHES, check_search
from lookaround.match.search import sequence_search
from lookaround.match.settings import Method, SearchConfig
from lookaround.match.spacing import spaced_search

Odometry = tuple[np.ndarray, np.ndarray]
"""``(map_travelled, query_travelled)``: ``(n_map,)`` and ``(n_query,)`` metres travelled by
the map's and the query's odometry at each row and column (:mod:`lookaround.match.spacing`)."""


def search_difference(
    D: np.ndarray,
    settings: SearchConfig | None,
    search: str | None = None,
    odometry: Odometry | None = None,
) -> Matches:
    """Matches of every query column of a ``(n_map, n_query)`` difference matrix.

    ``settings`` None: the nearest map row of each query (:func:`nearest_neighbour`).
    Otherwise ``D`` is contrast-enhanced over ``settings.R`` rows and searched with
    ``settings`` (:func:`sequence_search`).

    ``search`` names a registered search (:data:`~lookaround.match.registry.SEARCHES`): a
    sequence search needs ``settings``, a single-scan one takes none; one with its own
    ``run`` gets ``D`` and ``settings`` as they are, the built-in ones run the above. A
    spaced search (``seqslam-spaced``, ``lay-spaced``) runs that over the keyframes of map
    and query (:func:`lookaround.match.spacing.spaced_search`) and needs ``odometry``; a
    search registered with ``partial`` cuts its windows at the query's ends.
    """
    if search is not None:
        info = SEARCHES[check_search(search)]
        if (info.direction is None) != (settings is None):
            needs = "takes no settings" if info.direction is None else "needs settings"
            raise InputError(f"settings: search {search!r} {needs}")
        run = info.function()
        if settings is not None:
            settings = info.settings(settings)
        if info.spaced:
            assert settings is not None  # a spaced search is a sequence search
            if odometry is None:
                raise InputError(
                    f"odometry: search {search!r} spaces its keyframes by odometry; give the "
                    "map's and the query's distances travelled"
                )
            return spaced_search(D, settings, *odometry, run or search_difference)
        if run is not None:
            return run(D, settings)
    if settings is None:
        return nearest_neighbour(D)
    return sequence_search(enhance_contrast(D, R=settings.R), settings)


def match_descriptors(
    map_desc: np.ndarray,
    query_desc: np.ndarray,
    settings: SearchConfig | None = None,
    metric: Distance | Metric | str = Metric.EUCLIDEAN,
    search: str | None = None,
    odometry: Odometry | None = None,
) -> Matches:
    """Match ``(n_query, d)`` query descriptors against ``(n_map, d)`` map descriptors:
    their difference matrix under ``metric`` (a :class:`~lookaround.match.Distance` or its
    name, e.g. a representation's declared ``"shift-cosine:60"``), then
    :func:`search_difference` (with ``search``, a registered search's name, and for a
    spaced one the ``odometry`` of map and query).

    Raises InputError naming W or R when the search does not fit the data
    (:meth:`SearchConfig.check_fits`).
    """
    D = difference_matrix(map_desc, query_desc, metric)
    if settings is not None:
        if search is not None:
            settings = SEARCHES[check_search(search)].settings(settings)
        settings.check_fits(*D.shape)
    return search_difference(D, settings, search, odometry)


def search_follow(D: np.ndarray, settings: SearchConfig | None) -> Matches:
    """The speed-following search of a raw ``(n_map, n_query)`` difference matrix (the
    searches ``seqslam-follow`` and ``lay-follow`` of the registry).

    ``D`` is contrast-enhanced over ``settings.R`` map rows, then the result over
    ``settings.R`` query columns (each map row standardised along the query), and searched
    with :func:`sequence_search`, ``method="follow"`` and the rest of ``settings``. The
    second enhancement removes "hub" map rows, low in every column: a path that stops may
    stay on one row, and without it the cheapest path sits on such a row for every query.
    """
    if settings is None:
        raise InputError("settings: the speed-following search needs settings")
    rows = enhance_contrast(D, R=settings.R)
    both = np.ascontiguousarray(enhance_contrast(np.ascontiguousarray(rows.T), R=settings.R).T)
    return sequence_search(both, settings.replace(method=Method.FOLLOW))
