"""Online localisation: one query scan at a time against a stored map, causally.

Each update takes the live scan's descriptor, computes its distances to every map
descriptor, contrast-enhances that one column (``enhance_contrast(..., shift="bound")``,
which needs no other column) and runs the causal sequence search over the last ``W + 1``
columns (constant-speed trajectories, digital lines, or the speed-following paths of
``method="follow"``) (see :func:`lookaround.match.sequence_search` with ``causal=True``), with the
kernels of :mod:`lookaround.match.kernels`. The result equals the batch causal search
over the same columns.

Memory is ``O(n_map x W)``: the last ``W + 2`` enhanced columns (the window and the
column that just left it), plus, for the ``"lines"`` method, one running window sum per
slope and direction (``O(n_map)`` each), updated in ``O(n_map)`` per scan whatever ``W``
is.

A map whose representation declares its own distance (Scan Context's ``shift-cosine``)
is compared with it: each new column of distances is that distance's
(:func:`lookaround.match.difference.prepared_difference`, the map's side computed once).
Such a map is searched whole: the candidate indexes (faiss) and a stored PCA are
Euclidean, so they are refused.

With ``candidates=K`` (large maps) a faiss index proposes the ``K`` nearest map rows of
each scan, and the search runs only over the anchor rows whose trajectories pass at least
``candidate_votes`` of those of the window's scans (:mod:`lookaround.online.candidates`):
the same trajectories and costs, with distances computed only where they are needed.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from threadpoolctl import ThreadpoolController

from lookaround.core.checks import finite_matrix, fits_in_memory, positive_int
from lookaround.core.errors import InputError
from lookaround.match import kernels
from lookaround.match.contrast import z_score_bound
from lookaround.match.difference import Distance, prepared_difference
from lookaround.match.settings import Direction, Method, SearchConfig
from lookaround.online.candidates import CandidateStage, IndexKind, index_kind, make_index
from lookaround.online.mapfile import StoredMap

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Localisation:
    """The outcome of one update.

    Attributes:
        index: matched map row, -1 while the window is filling or after a dropped scan.
        score: best / second best trajectory cost (lower is better), NaN without a match.
        direction: +1 the map is driven the same way, -1 the other way, 0 no match.
        pose: ``(3,)`` map pose of the match, when the map has poses (else None).
        latency_s: seconds this update took.
    """

    index: int
    score: float
    direction: int
    pose: np.ndarray | None
    latency_s: float

    @property
    def matched(self) -> bool:
        return self.index >= 0


LOCALISER_SETTINGS = SearchConfig(
    W=60, R=37, direction=Direction.BOTH, method=Method.LINES, causal=True
)
"""The localiser's default search: W=60, R=37, both directions, the lines method, causal
(``rwindow`` and the velocities are the :class:`SearchConfig` defaults)."""


def checked_map_poses(map_poses: np.ndarray | None, n_map: int) -> np.ndarray | None:
    """``map_poses`` as ``(n_map, 3)`` float64 (x, y, yaw), or None; InputError naming it
    when its shape is not the map's."""
    if map_poses is None:
        return None
    poses = np.asarray(map_poses, dtype=np.float64)
    if poses.shape != (n_map, 3):
        raise InputError(f"map_poses must be ({n_map}, 3) like the map, got {poses.shape}")
    return poses


class Localiser:
    """Streaming LAY (or SeqSLAM) localiser over a map of descriptors.

    Args:
        map_descriptors: ``(n_map, d)`` descriptors of the teach run, in driving order.
        settings: the search (:class:`~lookaround.match.SearchConfig`), by default
            :data:`LOCALISER_SETTINGS`; always run causal (its ``causal`` is set).
        W, R, vmin, vmax, rwindow, direction, method, n_velocities, max_step, step_penalty,
            partial: fields that replace those of ``settings`` when given (see
            :class:`~lookaround.match.SearchConfig`; ``method="follow"`` and
            ``partial`` search the whole map, without ``candidates``; ``partial`` matches
            from the first scan, over the window so far).
        map_poses: optional ``(n_map, 3)`` poses reported with each match.
        projection: optional ``(mean (D,), components (d, D))`` applied to each live
            descriptor first (a map stored PCA-reduced).
        precision: ``"float64"`` (results equal the batch search) or ``"float32"``: the
            map is held and multiplied in float32, half the memory and bandwidth, distances
            accurate to about 1e-6 relative.
        candidates: None (search the whole map) or ``K``: search only the trajectories
            near the ``K`` map rows nearest to each of the last ``W + 1`` scans
            (``K > n_map`` means ``n_map``); the ``"lines"`` method then re-sums its lines
            over those rows.
        candidate_votes: how many of those candidates the trajectories of a searched row
            must pass (1: search near every candidate; more: fewer rows, faster).
        candidate_index: the faiss index that proposes the candidates: ``"ivf"``
            (approximate, ``O(sqrt(n_map))`` per scan, seconds to build), ``"hnsw"``
            (approximate, sub-linear, minutes to build), ``"flat"`` (exact, ``O(n_map)``),
            or an index of your own over ``map_descriptors`` (e.g. one stored with the
            map); see :mod:`lookaround.online.candidates`.
        distance: the distance between descriptors (a :class:`~lookaround.match.Distance`
            or its name), the map's representation's; other than ``"euclidean"`` it
            takes neither ``candidates`` nor ``projection``.
    """

    def __init__(
        self,
        map_descriptors: np.ndarray,
        settings: SearchConfig | None = None,
        *,
        W: int | None = None,
        R: int | None = None,
        vmin: float | None = None,
        vmax: float | None = None,
        rwindow: int | None = None,
        direction: Direction | str | None = None,
        method: Method | str | None = None,
        n_velocities: int | None = None,
        max_step: int | None = None,
        step_penalty: float | None = None,
        partial: bool | None = None,
        map_poses: np.ndarray | None = None,
        projection: tuple[np.ndarray, np.ndarray] | None = None,
        precision: str = "float64",
        candidates: int | None = None,
        candidate_votes: int = 2,
        candidate_index: IndexKind | str | Any = IndexKind.IVF,
        distance: Distance | str = "euclidean",
    ) -> None:
        shape = np.shape(map_descriptors)  # the memory check comes before any copy
        if len(shape) != 2:
            finite_matrix(map_descriptors, "map_descriptors", "(n_map, d) descriptor")
        n_map, dim = shape
        self.distance = Distance.parse(distance)
        if not self.distance.euclidean and (candidates is not None or projection is not None):
            raise InputError(
                f"the map's distance is {self.distance}: candidate indexes and PCA are "
                f"Euclidean, so such a map is searched whole (leave out candidates) and "
                f"stored without PCA"
            )
        given = {
            "W": W,
            "R": R,
            "vmin": vmin,
            "vmax": vmax,
            "rwindow": rwindow,
            "direction": direction,
            "method": method,
            "n_velocities": n_velocities,
            "max_step": max_step,
            "step_penalty": step_penalty,
            "partial": partial,
        }
        self.settings = SearchConfig.build(
            LOCALISER_SETTINGS if settings is None else settings,
            **{name: value for name, value in given.items() if value is not None},
            causal=True,
        )
        s = self.settings
        if candidates is None:  # the map's copy, the window's columns and line sums
            rows = dim + 1 + s.W + 2 + len(s.signs) * s.n_velocities
            fits_in_memory(rows * n_map * 8, f"W = {s.W} over a map of {n_map} rows")
        desc = finite_matrix(map_descriptors, "map_descriptors", "(n_map, d) descriptor")
        s.check_fits(n_map, where="the localiser")
        self.map_poses = checked_map_poses(map_poses, len(desc))
        self.n_map, self.dim = desc.shape
        self._projection = projection
        if projection is not None:
            mean, components = (np.asarray(p, dtype=np.float64) for p in projection)
            if components.shape[0] != self.dim or mean.shape != (components.shape[1],):
                raise InputError(
                    f"projection must map ({components.shape[1]},) descriptors to the map's "
                    f"{self.dim}, got mean {mean.shape} and components {components.shape}"
                )
            self._projection = (mean, components)
            self.dim = components.shape[1]
        self._blas = ThreadpoolController()
        if precision not in ("float64", "float32"):
            raise InputError(f"precision must be 'float64' or 'float32', got {precision!r}")
        self._centre = desc.mean(axis=0) if self.distance.euclidean else np.zeros(desc.shape[1])
        centred = desc - self._centre
        self._map_sq = np.einsum("ij,ij->i", centred, centred)
        self._map = np.ascontiguousarray(centred, dtype=precision)
        if not self.distance.euclidean:  # the map's side of the distance, computed once
            self._difference = prepared_difference(self._map, self.distance)
        self._offsets = s.anchor_offsets()
        self._slopes = s.slopes()
        # the exact search's anchor rows in chunks, searched in parallel
        bounds = np.unique(
            np.linspace(0, self.n_map, 4 * numba.get_num_threads() + 1).astype(np.int64)
        )
        self._chunks = (bounds[:-1], bounds[1:])
        self._stage = None
        if candidates is not None:
            K = positive_int(candidates, "candidates")
            votes = positive_int(candidate_votes, "candidate_votes")
            if votes > s.W + 1:
                raise InputError(
                    f"candidate_votes must be <= W + 1 = {s.W + 1} (the scans in the "
                    f"window), got {votes}"
                )
            if s.partial:
                raise InputError(
                    "candidates: partial windows search the whole map; leave out candidates"
                )
            if s.method is Method.FOLLOW:
                raise InputError(
                    "candidates: the follow method searches the whole map; leave out "
                    "candidates or use method 'exact' or 'lines'"
                )
            self._stage = CandidateStage(
                self._map, self._map_sq, make_index(desc, candidate_index), K, votes, s
            )
        self.reset()

    @classmethod
    def from_map(
        cls, stored_map: StoredMap, settings: SearchConfig | None = None, **options: Any
    ) -> Localiser:
        """A localiser over a :class:`~lookaround.online.mapfile.StoredMap`: its poses
        reported, its PCA applied to the live descriptors; ``options`` as the constructor's.

        With ``candidates``, a ``candidate_index`` kind (default ``"ivf"``) is read from the
        map when it stores one built with the same parameters, else built in memory (and
        logged: ``lookaround map build --candidate-index`` stores it).
        """
        projection: tuple[np.ndarray, np.ndarray] | None = None
        if stored_map.pca_components is not None:
            assert stored_map.pca_mean is not None  # stored together with the components
            projection = (stored_map.pca_mean, stored_map.pca_components)
        kind = options.get("candidate_index", IndexKind.IVF)
        if options.get("candidates") is not None and isinstance(kind, str):
            stored_index = stored_map.candidate_index(kind)
            if stored_index is None:
                logger.warning(
                    "%s stores no %s candidate index with today's parameters: building one "
                    "in memory (lookaround map build --candidate-index %s stores it)",
                    stored_map.root,
                    index_kind(kind).value,
                    index_kind(kind).value,
                )
            else:
                options = {**options, "candidate_index": stored_index}
        return cls(
            stored_map.descriptors,
            settings,
            map_poses=stored_map.poses,
            projection=projection,
            distance=stored_map.distance,
            **options,
        )

    @property
    def memory_bytes(self) -> int:
        """Bytes of the arrays the localiser holds: its copy of the map and the search
        state (enhanced columns and line sums, or the candidate stage's caches); a
        candidate index is not counted."""
        held = [self._map, self._map_sq]
        if self._stage is None:
            held += [self._columns, self._sums]
        else:
            held += self._stage.arrays()
        return sum(a.nbytes for a in held)

    @property
    def searched_rows(self) -> np.ndarray | None:
        """``(n_intervals, 2)`` int64 ``[start, stop)`` anchor rows the last update searched
        with candidates (sorted, disjoint; empty before a match); None without."""
        return None if self._stage is None else self._stage.region

    def reset(self) -> None:
        """Forget the window (a restart, or after a gap in the scans)."""
        self._t = 0  # columns seen since the last reset
        if self._stage is not None:
            self._stage.reset()
            return
        # W + 1 columns in the window and the one that just left it
        self._columns = np.zeros((self.settings.W + 2, self.n_map))
        self._sums = np.zeros((len(self.settings.signs), len(self._slopes), self.n_map))

    def update(self, descriptor: np.ndarray) -> Localisation:
        """Add the live scan's ``(d,)`` descriptor; return the match for it.

        A descriptor of NaN marks a dropped scan: it resets the window (the trajectory
        model assumes consecutive scans), and matching resumes ``W + 1`` scans later.
        """
        start = time.perf_counter()
        desc = np.asarray(descriptor)
        real = np.issubdtype(desc.dtype, np.integer) or np.issubdtype(desc.dtype, np.floating)
        if desc.dtype == bool or not real:
            raise InputError(f"descriptor must hold real numbers, got dtype {desc.dtype}")
        desc = desc.astype(np.float64).ravel()
        if desc.shape != (self.dim,):
            raise InputError(f"descriptor must have {self.dim} values, got shape {desc.shape}")
        if not np.isfinite(desc).all():
            self.reset()
            return Localisation(-1, np.nan, 0, None, time.perf_counter() - start)
        if self._projection is not None:
            desc = (desc - self._projection[0]) @ self._projection[1].T
        search = self._candidate_update if self._stage is not None else self._full_update
        index, score, direction = search(desc)
        pose = self.map_poses[index] if (index >= 0 and self.map_poses is not None) else None
        return Localisation(
            int(index), float(score), int(direction), pose, time.perf_counter() - start
        )

    def _full_update(self, desc: np.ndarray) -> tuple[int, float, int]:
        """Add the scan's enhanced column over the whole map; search once the window is full."""
        s = self.settings
        column = self._enhanced_column(desc)
        n_keep = s.W + 2
        self._columns[self._t % n_keep] = column
        t = self._t
        self._t += 1
        if s.method is Method.LINES:
            old = self._columns[(t - s.W - 1) % n_keep] if t > s.W else column[:0]
            floors = np.floor(
                np.array([t, max(t - 1, 0), t - s.W - 1, t - s.W])[None, :] * self._slopes[:, None]
            ).astype(np.int64)
            return kernels.advance_lines(
                self._sums, column, old, floors, s.signs, t > 0, t >= s.W, s.rwindow
            )
        if t < s.W and not s.partial:
            return -1, np.nan, 0
        first = max(t - s.W, 0)  # the window, oldest column first (partial: what there is)
        slots = np.arange(first, t + 1) % n_keep
        if s.method is Method.FOLLOW:
            return kernels.follow_match(
                self._columns, slots, s.max_step, s.step_penalty, s.signs, s.rwindow
            )
        lo, hi = self._chunks
        profile = np.empty(self.n_map)
        direction = np.empty(self.n_map, dtype=np.int8)
        offsets = self._offsets[:, :, s.W - (t - first) :]
        kernels.region_profile(
            self._columns, slots, offsets, s.signs, lo, hi, lo, profile, direction
        )
        return kernels.select(profile, direction, lo[:1], hi[-1:], lo[:1], self.n_map, s.rwindow)

    def _candidate_update(self, desc: np.ndarray) -> tuple[int, float, int]:
        """Add the scan to the candidate stage; search its region once the window is full."""
        s, stage = self.settings, self._stage
        assert stage is not None  # this update runs only with a candidate stage
        t = self._t
        self._t += 1
        b = (desc - self._centre).astype(self._map.dtype)
        stage.add(t, desc, b, float(b.astype(np.float64) @ b.astype(np.float64)))
        if t < s.W:
            return -1, np.nan, 0
        if s.method is Method.EXACT:
            offsets = self._offsets
        else:  # the digital lines through the newest column, relative to it
            floors = np.floor(np.arange(t - s.W, t + 1)[None, :] * self._slopes[:, None])
            rows = floors.astype(np.int64) - floors[:, -1:].astype(np.int64)
            offsets = np.ascontiguousarray(s.signs[:, None, None] * rows[None])
        return stage.search(t, offsets)

    def _enhanced_column(self, desc: np.ndarray) -> np.ndarray:
        """``(n_map,)`` distances to the map, standardised over map rows, shifted >= 0."""
        out = np.empty(self.n_map)
        if not self.distance.euclidean:
            column = self._difference(desc[None])[:, 0]
            kernels.enhance_column(column, self.settings.R // 2, out)
            return out + z_score_bound(self.settings.R)
        b = (desc - self._centre).astype(self._map.dtype)
        # one BLAS thread: spinning BLAS threads would starve the parallel kernels that
        # follow (measured: p99 46 -> 28 ms at 100,000 scans)
        with self._blas.limit(limits=1, user_api="blas"):
            product = self._map @ b
        sq = product.astype(np.float64, copy=False).reshape(-1, 1)  # C order, unlike [:, None]
        b2 = np.array([float(b.astype(np.float64) @ b.astype(np.float64))])
        kernels.finish_squared(sq, self._map, b[None, :], self._map_sq, b2)
        kernels.enhance_column(np.sqrt(sq[:, 0]), self.settings.R // 2, out)
        out += z_score_bound(self.settings.R)
        return out
