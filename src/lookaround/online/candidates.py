"""Candidate stage of the online localiser, for large maps.

A faiss index over the map gives the ``K`` map rows nearest to each live descriptor: the
*candidate cells* (window column, row) of the last ``W + 1`` scans. A causal trajectory
that passes candidate row ``c`` at window column ``k`` has its anchor (its row at the
newest column) among ``c - offsets[s, :, k]``: the cell votes for those anchors. The
anchors with at least ``votes`` votes in one trajectory set (forward or backward), widened
by ``rwindow // 2 + 1`` rows on each side (so that the rows just outside the best match's
exclusion window take part in the second best), are the *region* the search runs over.
One vote searches near every candidate; two already leave out most of the false ones,
which rarely line up (docs/online.md has the measurements). Distances and enhanced values
are computed only at the rows the region's trajectories visit and their contrast
windows, and kept per window column until the column leaves the window: memory is
``18 (W + 1) n_map`` bytes at most (the exhaustive search keeps ``8 (W + 2) n_map``).

The match equals the exhaustive search's whenever the region holds the exhaustive best
anchor row and the row of its second best (up to rounding: the distances are dot products
of their own, not the exhaustive search's BLAS product).
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import numba
import numpy as np

from lookaround.core.errors import InputError
from lookaround.match.contrast import z_score_bound
from lookaround.match.kernels import refine_squared, region_profile, select, standardise
from lookaround.match.settings import SearchConfig

HNSW_M = 32  # graph neighbours per node: build time and memory against recall
HNSW_EF_CONSTRUCTION = 40  # faiss's default
HNSW_EF_SEARCH = 128  # search breadth (raised to K): about 0.6 ms a query at 100,000 scans
IVF_TRAIN_PER_LIST = 40  # k-means training points per inverted list (faiss asks for 39)
IVF_NPROBE = 16  # lists scanned per query, of about sqrt(n_map)


class IndexKind(str, Enum):
    """The faiss index that proposes the candidates (docs/online.md: build times, recall)."""

    IVF = "ivf"  # approximate, O(sqrt(n_map)) per query, seconds to build: IndexIVFFlat
    HNSW = "hnsw"  # approximate, sub-linear, minutes to build: IndexHNSWFlat
    FLAT = "flat"  # exact, O(n_map) per query: IndexFlatL2


def index_kind(value: IndexKind | str) -> IndexKind:
    """``value`` as an :class:`IndexKind`, or InputError naming the choices."""
    try:
        return IndexKind(value)
    except ValueError:
        raise InputError(
            f"candidate_index must be 'hnsw', 'ivf', 'flat' or a faiss index, got {value!r}"
        ) from None


def index_parameters(kind: IndexKind | str, n_map: int) -> dict[str, Any]:
    """The build parameters of a ``kind`` index over ``n_map`` descriptors: what a stored
    index is keyed by (one stored with other parameters is rebuilt)."""
    kind = index_kind(kind)
    if kind is IndexKind.HNSW:
        return {"M": HNSW_M, "ef_construction": HNSW_EF_CONSTRUCTION, "ef_search": HNSW_EF_SEARCH}
    if kind is IndexKind.IVF:
        n_lists = max(1, min(int(np.sqrt(n_map)), n_map // IVF_TRAIN_PER_LIST))
        return {
            "n_lists": n_lists,
            "train_points": IVF_TRAIN_PER_LIST * n_lists,
            "train_seed": 0,
            "nprobe": min(IVF_NPROBE, n_lists),
        }
    return {}


def make_index(map_descriptors: np.ndarray, index: IndexKind | str | Any) -> Any:
    """The faiss index that proposes the candidates: built over the ``(n_map, d)`` map
    descriptors for ``"hnsw"``, ``"ivf"`` or ``"flat"`` (with all of faiss's threads, the
    parameters of :func:`index_parameters`), or a given faiss index over them (checked
    for its size)."""
    n_map, dim = map_descriptors.shape
    if not isinstance(index, str):
        if getattr(index, "ntotal", None) != n_map or getattr(index, "d", None) != dim:
            raise InputError(
                f"candidate_index must be 'hnsw', 'ivf', 'flat' or a faiss index of the {n_map} "
                f"map descriptors of size {dim}, got {index!r}"
            )
        return index
    kind = index_kind(index)
    params = index_parameters(kind, n_map)
    import faiss

    x = np.ascontiguousarray(map_descriptors, dtype=np.float32)
    built: faiss.Index
    if kind is IndexKind.HNSW:
        hnsw = faiss.IndexHNSWFlat(dim, params["M"])
        hnsw.hnsw.efConstruction = params["ef_construction"]
        hnsw.hnsw.efSearch = params["ef_search"]
        built = hnsw
    elif kind is IndexKind.IVF:
        ivf = faiss.IndexIVFFlat(faiss.IndexFlatL2(dim), dim, params["n_lists"])
        order = np.random.default_rng(params["train_seed"]).permutation(n_map)
        ivf.train(x[np.sort(order[: params["train_points"]])])
        ivf.nprobe = params["nprobe"]
        built = ivf
    else:
        built = faiss.IndexFlatL2(dim)
    built.add(x)
    return built


class CandidateStage:
    """Candidates of the last ``W + 1`` scans and the restricted causal search.

    Args:
        map_centred: ``(n_map, d)`` centred map descriptors (float32 or float64), shared
            with the localiser.
        map_sq: ``(n_map,)`` float64 squared norms of ``map_centred``.
        index: faiss index over the (uncentred) map descriptors, see :func:`make_index`.
        K: candidates per scan (at most ``n_map``).
        votes: candidate cells an anchor needs to be searched.
        settings: the localiser's causal search (its W, R, rwindow and directions).
    """

    def __init__(
        self,
        map_centred: np.ndarray,
        map_sq: np.ndarray,
        index: Any,
        K: int,
        votes: int,
        settings: SearchConfig,
    ) -> None:
        import faiss

        n_map, dim = map_centred.shape
        self.index = index
        self.K = min(K, n_map)
        self._params = None  # an HNSW search must be at least K wide to find K rows
        if isinstance(index, faiss.IndexHNSW):
            self._params = faiss.SearchParametersHNSW()
            self._params.efSearch = max(index.hnsw.efSearch, self.K)
        W = settings.W
        self.W = W
        self.half = settings.R // 2
        self.bound = z_score_bound(settings.R)
        self.rwindow = settings.rwindow
        self.votes = votes
        self.margin = settings.rwindow // 2 + 1
        self.signs = settings.signs
        self._map = map_centred
        self._map_sq = map_sq
        n_keep = W + 1
        # per window column and map row: distance and enhanced value, and whether known
        self._distance = np.zeros((n_keep, n_map))
        self._enhanced = np.zeros((n_keep, n_map))
        self._has_distance = np.zeros((n_keep, n_map), dtype=np.bool_)
        self._has_enhanced = np.zeros((n_keep, n_map), dtype=np.bool_)
        self._desc = np.zeros((n_keep, dim), dtype=map_centred.dtype)
        self._desc_sq = np.zeros(n_keep)
        self._candidates = np.full((n_keep, self.K), -1, dtype=np.int64)
        self.region = np.zeros((0, 2), dtype=np.int64)

    def arrays(self) -> list[np.ndarray]:
        """The per-column caches the stage holds (for memory accounting)."""
        return [
            self._distance,
            self._enhanced,
            self._has_distance,
            self._has_enhanced,
            self._desc,
            self._desc_sq,
            self._candidates,
        ]

    def reset(self) -> None:
        """Forget the region (each column's values are dropped when its slot is reused)."""
        self.region = np.zeros((0, 2), dtype=np.int64)

    def add(self, t: int, desc: np.ndarray, b: np.ndarray, b2: float) -> None:
        """Column ``t`` (scans since the reset): the ``(d,)`` descriptor ``desc`` (asked of
        the index), ``b`` the same centred in the map's dtype, ``b2 = |b|^2``."""
        slot = t % (self.W + 1)
        self._desc[slot] = b
        self._desc_sq[slot] = b2
        self._has_distance[slot] = False
        self._has_enhanced[slot] = False
        _, labels = self.index.search(
            desc[None, :].astype(np.float32), self.K, params=self._params
        )
        self._candidates[slot] = labels[0]

    def search(self, t: int, offsets: np.ndarray) -> tuple[int, float, int]:
        """Match column ``t`` (``t >= W``) over the region of the window's candidates.

        ``offsets``: ``(n_sets, n_trajectories, W + 1)`` rows of each trajectory relative
        to its anchor, oldest column first. Returns (index, score, direction).
        """
        W, n_map = self.W, len(self._map)
        slots = (np.arange(t - W, t + 1) % (W + 1)).astype(np.int64)
        lo, hi = _region(self._candidates[slots], offsets, self.votes, self.margin, n_map)
        self.region = np.column_stack([lo, hi])
        # the rows the region's trajectories visit, then the rows of their contrast windows
        visited = _claim_visited(
            self._has_enhanced, slots, lo, hi, offsets.min(axis=1), offsets.max(axis=1), n_map
        )
        windows = _claim_windows(self._has_distance, visited, slots, self.half, n_map)
        _distances(
            self._distance, windows, slots, self._desc, self._desc_sq, self._map, self._map_sq
        )
        _enhance(self._enhanced, self._distance, visited, slots, self.half, self.bound)
        starts = np.concatenate([[0], np.cumsum(hi - lo)])
        profile = np.empty(starts[-1])
        direction = np.zeros(starts[-1], dtype=np.int8)
        region_profile(
            self._enhanced, slots, offsets, self.signs, lo, hi, starts, profile, direction
        )
        return select(profile, direction, lo, hi, starts, n_map, self.rwindow)


def _region(candidates, offsets, votes, margin, n_map):
    """Sorted disjoint anchor-row intervals ``[lo, hi)``: the anchors with a trajectory
    set in which ``votes`` or more of the ``(W + 1, K)`` candidate cells (-1: none) lie on
    a trajectory of the anchor, widened by ``margin`` rows and clipped to the map."""
    found = candidates >= 0
    lo, hi = [], []
    for set_offsets in offsets:  # (n_trajectories, W + 1)
        # the anchors of the trajectories through row c at column k: c - offsets[:, k]
        first = (candidates - set_offsets.max(axis=0)[:, None])[found]
        end = (candidates - set_offsets.min(axis=0)[:, None] + 1)[found]
        a, b = _covered(first, end, votes)
        lo.append(a - margin)
        hi.append(b + margin)
    return _merged(np.clip(np.concatenate(lo), 0, n_map), np.clip(np.concatenate(hi), 0, n_map))


def _covered(lo, hi, votes):
    """The segments ``[a, b)`` covered by ``votes`` or more of the intervals ``[lo, hi)``."""
    at = np.concatenate([hi, lo])
    step = np.concatenate([np.full(len(hi), -1), np.ones(len(lo), dtype=np.int64)])
    order = np.argsort(at, kind="stable")
    at, depth = at[order], np.cumsum(step[order])
    # after the last step at a row, depth holds up to the next row with a step
    keep = (depth[:-1] >= votes) & (at[1:] > at[:-1])
    return at[:-1][keep], at[1:][keep]


def _merged(lo, hi):
    """Sorted disjoint union of the non-empty intervals ``[lo, hi)``."""
    keep = lo < hi
    order = np.argsort(lo[keep], kind="stable")
    lo, hi = lo[keep][order], hi[keep][order]
    if len(lo) == 0:
        return lo, hi
    reach = np.maximum.accumulate(hi)
    new = np.ones(len(lo), dtype=bool)
    new[1:] = lo[1:] > reach[:-1]
    begins = np.flatnonzero(new)
    ends = np.append(begins[1:] - 1, len(lo) - 1)
    return lo[begins], reach[ends]


@numba.njit(cache=True)
def _claim_visited(known, slots, lo, hi, off_min, off_max, n_map):  # pragma: no cover
    """``(n_runs, 3)`` runs (window column, first row, end row) of the rows that the
    trajectories of anchors ``[lo, hi)`` visit and ``known`` lacks; marks them known.

    ``off_min``, ``off_max``: ``(n_sets, W + 1)`` extreme trajectory offsets per column.
    """
    runs = np.empty((1024, 3), dtype=np.int64)
    n = 0
    for k in range(slots.shape[0]):
        for s in range(off_min.shape[0]):
            for i in range(lo.shape[0]):
                runs, n = _claim(
                    known[slots[k]],
                    k,
                    max(0, lo[i] + off_min[s, k]),
                    min(n_map, hi[i] + off_max[s, k]),
                    runs,
                    n,
                )
    return runs[:n]


@numba.njit(cache=True)
def _claim_windows(known, runs, slots, half, n_map):  # pragma: no cover
    """Runs of the rows whose distances the standardising windows of ``runs`` need and
    ``known`` lacks; marks them known."""
    out = np.empty((1024, 3), dtype=np.int64)
    n = 0
    for j in range(runs.shape[0]):
        k = runs[j, 0]
        out, n = _claim(
            known[slots[k]], k, max(0, runs[j, 1] - half), min(n_map, runs[j, 2] + half), out, n
        )
    return out[:n]


@numba.njit(cache=True)
def _claim(known, k, first, end, runs, n):  # pragma: no cover
    """Add the rows of ``[first, end)`` not ``known`` to the ``n`` runs so far (extending
    the last where they continue it) and mark them known; return the runs (grown when
    full) and their number."""
    for r in range(first, end):
        if known[r]:
            continue
        known[r] = True
        if n > 0 and runs[n - 1, 0] == k and runs[n - 1, 2] == r:
            runs[n - 1, 2] = r + 1
            continue
        if n == runs.shape[0]:
            grown = np.empty((2 * n, 3), dtype=np.int64)
            grown[:n] = runs
            runs = grown
        runs[n, 0], runs[n, 1], runs[n, 2] = k, r, r + 1
        n += 1
    return runs, n


@numba.njit(cache=True, parallel=True)
def _distances(distance, runs, slots, desc, desc_sq, map_, map_sq):  # pragma: no cover
    """Distances of each run's rows to its column's descriptor, into ``distance``."""
    for j in numba.prange(runs.shape[0]):
        slot = slots[runs[j, 0]]
        b = desc[slot]
        for i in range(runs[j, 1], runs[j, 2]):
            product = _dot(map_[i], b)
            distance[slot, i] = np.sqrt(
                refine_squared(product, map_[i], b, map_sq[i], desc_sq[slot])
            )


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _dot(a, b):  # pragma: no cover
    """``a @ b`` accumulated in float64 (in any order: vectorised)."""
    total = 0.0
    for c in range(a.shape[0]):
        total += a[c] * b[c]
    return total


@numba.njit(cache=True, parallel=True)
def _enhance(enhanced, distance, runs, slots, half, bound):  # pragma: no cover
    """Enhanced values (shifted by ``bound``) of each run's rows, as ``enhance_column``."""
    n_map = distance.shape[1]
    for j in numba.prange(runs.shape[0]):
        slot = slots[runs[j, 0]]
        for i in range(runs[j, 1], runs[j, 2]):
            enhanced[slot, i] = (
                standardise(distance[slot], max(0, i - half), min(n_map - 1, i + half), i) + bound
            )
