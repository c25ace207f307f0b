"""Online localisation over keyframes spaced by the vehicle's own odometry.

The online form of the spaced searches (:mod:`lookaround.match.spacing`): the map is cut
to its keyframes (one every ``spacing`` metres of the teach run's odometry), and each live
scan comes with the distance the vehicle's odometry moved since the scan before. A scan
whose running distance enters a new interval of ``spacing`` metres is a keyframe: it is
searched (:class:`~lookaround.online.Localiser`, causal, over the last ``W + 1``
keyframes); every other scan gets the match of the last keyframe, without a search. The
result equals the batch causal spaced search over the same scans
(:func:`~lookaround.match.spacing.spaced_search` of ``causal=True`` settings with the
localiser's bounded enhancement).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from lookaround.core.checks import finite_matrix
from lookaround.core.errors import InputError
from lookaround.match.settings import SearchConfig
from lookaround.match.spacing import check_travelled, keyframes
from lookaround.online.localiser import (
    LOCALISER_SETTINGS,
    Localisation,
    Localiser,
    checked_map_poses,
)

if TYPE_CHECKING:
    from lookaround.online.mapfile import StoredMap


class SpacedLocaliser:
    """A streaming localiser that searches only at keyframes spaced by odometry.

    Args:
        map_descriptors: ``(n_map, d)`` descriptors of the teach run, in driving order.
        map_travelled: ``(n_map,)`` metres travelled by the teach run's odometry at each
            map scan (non-decreasing; :mod:`lookaround.data.odometry`).
        settings: the search (default :data:`~lookaround.online.LOCALISER_SETTINGS`), its
            ``spacing`` the metres between keyframes and its ``W``, ``R``, ``vmin``,
            ``vmax``, ``rwindow`` in keyframes.
        map_poses: optional ``(n_map, 3)`` poses reported with each match.
        options: the other keywords of :class:`~lookaround.online.Localiser` (``W``,
            ``method``, ``candidates``, ``precision``, ``distance``, ...), for the search
            over the map's keyframes.
    """

    def __init__(
        self,
        map_descriptors: np.ndarray,
        map_travelled: np.ndarray,
        settings: SearchConfig | None = None,
        *,
        map_poses: np.ndarray | None = None,
        **options: Any,
    ) -> None:
        desc = finite_matrix(map_descriptors, "map_descriptors", "(n_map, d) descriptor")
        base = SearchConfig.build(LOCALISER_SETTINGS if settings is None else settings)
        travelled = check_travelled(map_travelled, "map_travelled", len(desc))
        self.spacing = base.spacing
        self.map_rows = keyframes(travelled, self.spacing, "map_travelled").rows
        """``(n_keys,)`` the map rows of the map's keyframes."""
        self.map_poses = checked_map_poses(map_poses, len(desc))
        self.localiser = Localiser(desc[self.map_rows], base, **options)
        """The search over the map's keyframes."""
        self.settings = self.localiser.settings
        self.reset()

    @classmethod
    def from_map(
        cls, stored_map: StoredMap, settings: SearchConfig | None = None, **options: Any
    ) -> SpacedLocaliser:
        """A spaced localiser over a :class:`~lookaround.online.mapfile.StoredMap` and the
        teach run's odometry stored with it: its poses reported, its PCA applied to the
        live descriptors, its distance; ``options`` as the :class:`Localiser`'s (a
        candidate index is built in memory over the keyframes).

        Raises InputError when the map stores no odometry.
        """
        if stored_map.travelled is None:
            raise InputError(
                f"the map {stored_map.root} stores no odometry (travelled.npy), which "
                "keyframes spaced by odometry are cut by: rebuild it with lookaround map "
                "build from a sequence whose format records odometry, or give its odometry "
                "(--odometry)"
            )
        if stored_map.pca_components is not None:
            assert stored_map.pca_mean is not None  # stored together with the components
            options = {**options, "projection": (stored_map.pca_mean, stored_map.pca_components)}
        return cls(
            stored_map.descriptors,
            stored_map.travelled,
            settings,
            map_poses=stored_map.poses,
            distance=stored_map.distance,
            **options,
        )

    def reset(self) -> None:
        """Forget the window; the next scan is a keyframe (a restart, a gap in the scans)."""
        self.localiser.reset()
        self._travelled = 0.0
        self._interval: int | None = None
        self._last = (-1, math.nan, 0)

    def update(self, descriptor: np.ndarray, moved: float) -> Localisation:
        """Add the live scan's ``(d,)`` descriptor and the metres ``moved`` (finite, >= 0)
        by the odometry since the previous scan (the first scan's counts from 0); return
        the match for it.

        A keyframe is searched; any other scan gets the last keyframe's match and its
        descriptor is not read. A keyframe's NaN descriptor marks a dropped scan: the
        window restarts (as :meth:`Localiser.update`'s), the scan gets no match, and the
        next scan becomes the keyframe of its interval.
        """
        start = time.perf_counter()
        step = math.nan if isinstance(moved, bool) else _number(moved)
        if not (math.isfinite(step) and step >= 0):
            raise InputError(f"moved must be finite metres >= 0, got {moved!r}")
        self._travelled += step
        interval = math.floor(self._travelled / self.spacing)
        if interval != self._interval:
            found = self.localiser.update(descriptor)
            dropped = found.index < 0 and not np.isfinite(np.asarray(descriptor)).all()
            self._interval = None if dropped else interval
            row = int(self.map_rows[found.index]) if found.index >= 0 else -1
            self._last = (row, found.score, found.direction)
        row, score, direction = self._last
        pose = self.map_poses[row] if (row >= 0 and self.map_poses is not None) else None
        return Localisation(row, score, direction, pose, time.perf_counter() - start)


def _number(value: object) -> float:
    """``value`` as a float, NaN when it is not a real number."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan
