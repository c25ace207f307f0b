"""SeqSLAM sequence search, forward, backward, or both ("Look Around You").

Conventions: ``DD[r, q]`` has map rows ``r`` and query columns ``q``; lower is better.

A query ``q`` is matched by sweeping straight trajectories through a window of ``W + 1``
query columns. Centred (the paper, pySeqSLAM): the window is columns ``q - h .. q + h``
(``h = W/2``, ``W`` made even). Causal (online): the window is columns ``q - W .. q``.
For every integer move ``m`` from ``int(vmin*W)`` to ``int(vmax*W)``, ``v = m/W``, the
trajectory visits rows ``start + o_k`` (forward) or ``start - o_k`` (backward) with
``o_k = floor(k*v)``, ``k = 0..W``; its cost is the sum of ``DD`` along it, ``+inf`` if it
leaves the map. The best trajectory's row gives the match, and the score is its cost over
the best cost outside a window of ``rwindow`` rows around it (lower = more distinctive).

Two methods:

- ``"exact"``: the trajectories above, identical to pySeqSLAM for the forward search;
  cost grows with ``W`` and the number of velocities.
- ``"lines"``: digital lines ``row = b + floor(t*v)`` over a fixed number of slopes
  ``n_velocities`` between ``vmin`` and ``vmax``, summed with running window sums along
  each line, so the cost does not depend on ``W``. Each line deviates from the exact
  trajectory with the same start by at most one row; the benchmark measures how often the
  matches differ.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from lookaround.checks import finite_matrix
from lookaround.match.matches import Matches
from lookaround.match.settings import Direction, Method, SearchSettings


def sequence_search(
    DD: np.ndarray, settings: SearchSettings | None = None, **fields: Any
) -> Matches:
    """Best trajectory match for every query column of an enhanced difference matrix.

    Args:
        DD: ``(n_map, n_query)`` finite (contrast-enhanced) difference matrix.
        settings: the search (:class:`SearchSettings`; its ``R`` is not used here), by
            default ``SearchSettings()``: W=10, v 0.8-1.2, rwindow=10, both directions,
            exact, centred.
        fields: :class:`SearchSettings` fields that replace those of ``settings``, e.g.
            ``W=10, direction="forward", causal=True, method="lines"``.

    Returns:
        Matches of length ``n_query``. Centred: defined for ``h <= q < n_query - h``; causal:
        for ``q >= W``. Forward: ``index = r* + h`` where ``r*`` is the best start row
        (clipped to the last row, reachable only when ``vmin*W < h``). Backward:
        ``index = r* - h`` (clipped to 0). Both: the best centre row ``c`` of
        ``min(F[c - h], B[c + h])``; direction +1 where the forward trajectory attains it
        (ties count as forward). Score = best / second best, where the second best is the
        minimum outside rows ``[i - rwindow//2, i + rwindow//2)`` of the profile; 0 when the
        second best is +inf, 1 when both are 0, NaN when no row lies outside the window.
    """
    matches, _ = _run(DD, SearchSettings.build(settings, **fields), keep_costs=False)
    return matches


def trajectory_costs(
    DD: np.ndarray, settings: SearchSettings | None = None, **fields: Any
) -> np.ndarray:
    """The match-score matrix the search minimises (the paper's Fig. 4 e-h).

    Args:
        DD, settings, fields: as :func:`sequence_search`, except that without ``settings``
            the direction defaults to forward.

    Returns:
        ``(n_map, n_query)`` float64: entry ``[r, q]`` is the lowest cost of a trajectory
        whose profile row is ``r`` for query ``q`` (start row for one direction, centre row
        for both, row at ``q`` when causal; see :func:`sequence_search`); +inf where no
        trajectory fits in the map, NaN in the columns that have no window.
    """
    if settings is None:
        fields.setdefault("direction", Direction.FORWARD)
    _, costs = _run(DD, SearchSettings.build(settings, **fields), keep_costs=True)
    return costs


def _run(DD: np.ndarray, settings: SearchSettings, keep_costs: bool):
    """Validate, run the kernel; return the matches and (if asked) the cost matrix."""
    DD = finite_matrix(DD, "DD", "(n_map, n_query)")
    W, h, signs = settings.W, settings.half, settings.signs
    n_map, n_query = DD.shape
    if settings.causal:
        first_column, q_lo, q_hi, index_shift = -W, W, n_query, 0
    else:
        first_column, q_lo, q_hi = -h, h, n_query - h
        one_way = settings.direction is not Direction.BOTH
        index_shift = int(signs[0]) * h if one_way else 0

    index = np.full(n_query, -1, dtype=np.int64)
    score = np.full(n_query, np.nan)
    dirs = np.zeros(n_query, dtype=np.int8)
    # query-major costs, or a 1 x 1 placeholder when not kept
    costs = np.full((n_query, n_map) if keep_costs else (1, 1), np.nan)
    if q_hi > q_lo:
        ddt = _transpose(DD)
        rwindow = settings.rwindow
        if settings.method is Method.EXACT:
            _search_exact(
                ddt, settings.anchor_offsets(), signs, first_column, q_lo, q_hi, index_shift,
                rwindow, index, score, dirs, costs,
            )  # fmt: skip
        else:
            slopes = settings.slopes()
            floors = np.floor(np.arange(n_query)[None, :] * slopes[:, None]).astype(np.int64)
            n_chunks = max(1, min(4 * numba.get_num_threads(), (q_hi - q_lo) // (4 * W + 1)))
            _search_lines(
                ddt, floors, _line_sets(settings), signs, W, first_column, q_lo, q_hi,
                n_chunks, index_shift, rwindow, index, score, dirs, costs,
            )  # fmt: skip
    matches = Matches(index=index, score=score, direction=dirs)
    return matches, (np.ascontiguousarray(costs.T) if keep_costs else None)


def _line_sets(settings: SearchSettings) -> np.ndarray:
    """``(n_sets, 3)``: (sign, row offset of the anchor at the reference step, that step)."""
    W, h = settings.W, settings.half
    if settings.causal:
        sets = {Direction.FORWARD: (1, 0, W), Direction.BACKWARD: (-1, 0, W)}
    elif settings.direction is Direction.BOTH:
        sets = {Direction.FORWARD: (1, -h, 0), Direction.BACKWARD: (-1, h, 0)}
    else:
        sets = {Direction.FORWARD: (1, 0, 0), Direction.BACKWARD: (-1, 0, 0)}
    return np.array([sets[d] for d in settings.directions], dtype=np.int64)


@numba.njit(cache=True, parallel=True)
def _transpose(a):  # pragma: no cover - compiled
    """C-contiguous ``a.T``, in cache-sized tiles, in parallel."""
    n_rows, n_cols = a.shape
    out = np.empty((n_cols, n_rows))
    tile = 64
    n_tiles = (n_cols + tile - 1) // tile
    for tc in numba.prange(n_tiles):
        c0 = tc * tile
        c1 = min(n_cols, c0 + tile)
        for r0 in range(0, n_rows, tile):
            r1 = min(n_rows, r0 + tile)
            for c in range(c0, c1):
                for r in range(r0, r1):
                    out[c, r] = a[r, c]
    return out


@numba.njit(cache=True)
def _select(
    profile, direction_of_row, q, index_shift, rwindow, index, score, dirs
):  # pragma: no cover
    """Best row of ``profile``, its score against the second best outside ``rwindow``."""
    n = profile.shape[0]
    best_row = 0
    best = profile[0]
    for r in range(1, n):
        if profile[r] < best:
            best = profile[r]
            best_row = r
    if best == np.inf:
        return
    lo = max(0, best_row - rwindow // 2)
    hi = min(n, best_row + rwindow // 2)
    second = np.inf
    outside = False
    for r in range(0, lo):
        outside = True
        second = min(second, profile[r])
    for r in range(hi, n):
        outside = True
        second = min(second, profile[r])
    row = min(max(best_row + index_shift, 0), n - 1)
    index[q] = row
    dirs[q] = direction_of_row[best_row]
    if not outside:
        score[q] = np.nan
    elif second == 0.0:
        score[q] = 1.0
    else:
        score[q] = best / second


@numba.njit(cache=True, parallel=True)
def _search_exact(
    ddt,
    offsets,
    signs,
    first_column,
    q_lo,
    q_hi,
    index_shift,
    rwindow,
    index,
    score,
    dirs,
    profiles,
):  # pragma: no cover - compiled
    """Exact trajectory sums; ``ddt`` is ``DD.T`` (query-major), offsets ``(sets, v, W+1)``.

    Loops run over contiguous slices (views indexed from 0) so that LLVM vectorises them.
    """
    n_sets, n_vel, n_steps = offsets.shape
    n_map = ddt.shape[1]
    # rows [lo, hi) whose trajectory stays inside the map, per (set, velocity)
    lo = np.zeros((n_sets, n_vel), dtype=np.int64)
    hi = np.full((n_sets, n_vel), n_map, dtype=np.int64)
    for s in range(n_sets):
        for v in range(n_vel):
            for k in range(n_steps):
                lo[s, v] = max(lo[s, v], -offsets[s, v, k])
                hi[s, v] = min(hi[s, v], n_map - offsets[s, v, k])
            hi[s, v] = max(hi[s, v], lo[s, v])
    for q in numba.prange(q_lo, q_hi):
        profile = np.full(n_map, np.inf)
        direction = np.zeros(n_map, dtype=np.int8)
        acc = np.empty((n_vel, n_map))
        for s in range(n_sets):
            for k in range(n_steps):
                column = ddt[q + first_column + k]
                for v in range(n_vel):
                    a, b, o = lo[s, v], hi[s, v], offsets[s, v, k]
                    total = acc[v, a:b]
                    values = column[a + o : b + o]
                    if k == 0:
                        for r in range(b - a):
                            total[r] = values[r]
                    else:
                        for r in range(b - a):
                            total[r] += values[r]
            sign = signs[s]
            for v in range(n_vel):
                a, b = lo[s, v], hi[s, v]
                total = acc[v, a:b]
                best = profile[a:b]
                best_dir = direction[a:b]
                for r in range(b - a):
                    if total[r] < best[r]:  # strict: ties stay with the first set
                        best[r] = total[r]
                        best_dir[r] = sign
        if profiles.shape[0] > 1:
            profiles[q] = profile
        _select(profile, direction, q, index_shift, rwindow, index, score, dirs)


@numba.njit(cache=True, parallel=True)
def _search_lines(
    ddt,
    floors,
    line_sets,
    signs,
    W,
    first_column,
    q_lo,
    q_hi,
    n_chunks,
    index_shift,
    rwindow,
    index,
    score,
    dirs,
    profiles,
):  # pragma: no cover - compiled
    """Window sums along digital lines ``row = b + sign * floors[j, t]``.

    ``floors`` is ``(n_slopes, n_query)``: ``floor(t * v_j)``. ``line_sets[s]`` is
    ``(sign, d, k_ref)``: the line of anchor ``c`` passes row ``c + d`` at step ``k_ref`` of
    the window. Queries are split into chunks that each run their own window sums.
    """
    n_query, n_map = ddt.shape
    n_slopes = floors.shape[0]
    n_sets = line_sets.shape[0]
    span = q_hi - q_lo
    for chunk in numba.prange(n_chunks):
        qa = q_lo + chunk * span // n_chunks
        qb = q_lo + (chunk + 1) * span // n_chunks
        t_first = qa + first_column
        t_last = qb - 1 + first_column + W
        # per (set, slope): lines b in [b_min, b_min + n_lines)
        b_min = np.empty((n_sets, n_slopes), dtype=np.int64)
        n_lines = 0
        for s in range(n_sets):
            sign = line_sets[s, 0]
            for j in range(n_slopes):
                lo_f = floors[j, t_first]
                hi_f = floors[j, t_last]
                b_min[s, j] = -hi_f if sign > 0 else lo_f
                n_lines = max(n_lines, n_map + hi_f - lo_f)
        window = np.zeros((n_sets, n_slopes, n_lines))
        profile = np.empty(n_map)
        direction = np.zeros(n_map, dtype=np.int8)
        for t in range(t_first, t_last + 1):
            t_old = t - W - 1
            for s in range(n_sets):
                sign = line_sets[s, 0]
                for j in range(n_slopes):
                    win = window[s, j]
                    base = b_min[s, j]
                    shift = sign * floors[j, t]  # row = b + shift
                    column = ddt[t]
                    for row in range(n_map):
                        win[row - shift - base] += column[row]
                    if t_old >= t_first:
                        shift = sign * floors[j, t_old]
                        column = ddt[t_old]
                        for row in range(n_map):
                            win[row - shift - base] -= column[row]
            if t - W < t_first:
                continue
            q = t - W - first_column
            t_start = t - W
            profile[:] = np.inf
            for s in range(n_sets):
                sign = line_sets[s, 0]
                d = line_sets[s, 1]
                k_ref = line_sets[s, 2]
                for j in range(n_slopes):
                    win = window[s, j]
                    base = b_min[s, j]
                    # anchor c: b = c + d - sign * floors[t_start + k_ref]
                    b_of_c = d - sign * floors[j, t_start + k_ref]
                    start_shift = sign * floors[j, t_start]
                    end_shift = sign * floors[j, t]
                    # valid when both ends lie in the map: 0 <= c + b_of_c + shift < n_map
                    lo = max(0, -(b_of_c + start_shift), -(b_of_c + end_shift))
                    hi = min(n_map, n_map - (b_of_c + start_shift), n_map - (b_of_c + end_shift))
                    for c in range(lo, hi):
                        value = win[c + b_of_c - base]
                        if value < profile[c]:  # strict: ties stay with the first set
                            profile[c] = value
                            direction[c] = signs[s]
            if profiles.shape[0] > 1:
                profiles[q] = profile
            _select(profile, direction, q, index_shift, rwindow, index, score, dirs)
