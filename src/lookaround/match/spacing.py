"""Keyframes spaced by the vehicle's own odometry, and the spaced searches.

A vehicle that stops repeats one place for many scans, and one that drives at another
speed than the map passes places at another rate; SeqSLAM's constant-speed trajectories
(``vmin .. vmax`` map rows per query scan) follow neither. Spacing both map and query by
distance travelled removes both: a scan is a **keyframe** when its odometry distance
enters a new interval of ``spacing`` metres (``floor(travelled / spacing)`` changes; the
first scan always is one), so a stop adds no keyframe and a keyframe falls every
``spacing`` metres whatever the speed. The search then runs over the keyframes' rows and
columns of the difference matrix (its ``W``, ``R``, ``vmin``, ``vmax`` and ``rwindow``
count keyframes), and every scan takes its keyframe's match: that of the last keyframe at
or before it. A map match is reported as its keyframe's map row. Every query scan thus
gets the match of the newest keyframe it has seen, which is what an online localiser
that searches only at keyframes reports (:class:`lookaround.online.SpacedLocaliser`).

The distances are odometry (:mod:`lookaround.data.odometry`), never the ground truth.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lookaround.core.errors import InputError
from lookaround.match.matches import Matches
from lookaround.match.settings import SearchConfig, check_spacing


def check_travelled(travelled: np.ndarray, name: str, n: int | None = None) -> np.ndarray:
    """``(n,)`` float64 odometry distances (metres), finite and non-decreasing, else
    InputError naming ``name``; ``n``: the length they must have."""
    arr = np.asarray(travelled)
    if arr.ndim != 1 or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise InputError(f"{name} must be (n,) metres travelled, got {arr.dtype} {arr.shape}")
    arr = arr.astype(np.float64)
    if n is not None and len(arr) != n:
        raise InputError(f"{name} has {len(arr)} distances for {n} scans")
    bad = np.flatnonzero(~np.isfinite(arr))
    if len(bad):
        raise InputError(f"{name}[{int(bad[0])}] is {arr[bad[0]]}: distances must be finite")
    back = np.flatnonzero(np.diff(arr) < 0)
    if len(back):
        k = int(back[0]) + 1
        raise InputError(
            f"{name}[{k}] = {arr[k]:g} m is less than {name}[{k - 1}] = {arr[k - 1]:g} m: "
            "distance travelled never decreases"
        )
    return arr


@dataclass(frozen=True)
class Keyframes:
    """The keyframes of one sequence of scans.

    Attributes:
        rows: ``(n_keys,)`` int64 increasing indices of the keyframes among the scans.
        owner: ``(n,)`` int64: for each scan, the position in ``rows`` of its keyframe (the
            last keyframe at or before it).
    """

    rows: np.ndarray
    owner: np.ndarray


def keyframes(travelled: np.ndarray, spacing: float, name: str = "travelled") -> Keyframes:
    """Keyframes of scans at odometry distances ``travelled`` (``(n,)`` metres,
    non-decreasing, :func:`check_travelled` naming ``name``): the first scan and each scan
    whose ``floor(travelled / spacing)`` differs from the scan before's."""
    arr = check_travelled(travelled, name)
    spacing = check_spacing(spacing)
    interval = np.floor(arr / spacing)
    key = np.ones(len(arr), dtype=bool)
    key[1:] = interval[1:] != interval[:-1]
    return Keyframes(np.flatnonzero(key), np.cumsum(key) - 1)


Search = Callable[[np.ndarray, SearchConfig], Matches]
"""``run(D, settings) -> Matches`` of a raw ``(n_map, n_query)`` difference matrix."""


def spaced_search(
    D: np.ndarray,
    settings: SearchConfig,
    map_travelled: np.ndarray,
    query_travelled: np.ndarray,
    run: Search,
) -> Matches:
    """Search ``run`` over the keyframes of map and query, each scan taking its keyframe's
    match.

    Args:
        D: ``(n_map, n_query)`` raw difference matrix.
        settings: the search; ``settings.spacing`` metres between keyframes, its window
            and velocities in keyframes.
        map_travelled, query_travelled: ``(n_map,)``, ``(n_query,)`` odometry distances of
            the map rows and query columns, metres (non-decreasing).
        run: the search over the keyframes' ``(n_map_keys, n_query_keys)`` matrix.

    Returns:
        ``n_query`` matches: column ``j`` has the match, score and direction of its
        keyframe, the index a map row of ``D`` (a map keyframe's), -1 where the keyframe
        has none. InputError naming W or R when the search does not fit the map's
        keyframes (:meth:`SearchConfig.check_fits`); a query with fewer keyframes than a
        window gets no matches, as a short segment.
    """
    n_map, n_query = np.shape(D)
    map_keys = keyframes(
        check_travelled(map_travelled, "map_travelled", n_map), settings.spacing, "map_travelled"
    )
    query_keys = keyframes(
        check_travelled(query_travelled, "query_travelled", n_query),
        settings.spacing,
        "query_travelled",
    )
    settings.check_fits(
        len(map_keys.rows),
        where=f"the map's {len(map_keys.rows)} keyframes every {settings.spacing:g} m",
    )
    found = run(np.ascontiguousarray(D[np.ix_(map_keys.rows, query_keys.rows)]), settings)
    return expand(found, map_keys, query_keys)


def expand(found: Matches, map_keys: Keyframes, query_keys: Keyframes) -> Matches:
    """Matches of every query scan from ``found``, the matches of the query keyframes
    against the map keyframes: each scan takes its keyframe's, the index as a map row."""
    if len(found) != len(query_keys.rows):
        raise InputError(f"{len(found)} matches for {len(query_keys.rows)} query keyframes")
    index = np.where(found.defined, map_keys.rows[np.maximum(found.index, 0)], -1)
    return Matches(
        index=index[query_keys.owner].astype(np.int64),
        score=found.score[query_keys.owner],
        direction=found.direction[query_keys.owner],
    )
