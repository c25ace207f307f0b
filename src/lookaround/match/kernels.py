"""The compiled search core: every numba kernel of the batch search, the online localiser
and its candidate stage, written once.

Conventions: a *profile* holds, per anchor row, the lowest cost of a trajectory anchored
there (lower is better, ``+inf`` where none fits in the map). A profile over part of the
map is given as sorted, disjoint anchor-row intervals ``[lo[i], hi[i])`` whose values are
packed at ``profile[starts[i] : starts[i] + hi[i] - lo[i]]``; the whole map is the single
interval ``[0, n_map)`` at ``starts = [0]``. ``direction`` runs alongside the profile:
+1 where a forward trajectory attains the row's cost, -1 a backward one.

- :func:`select`: the best row of a profile and its score (the selection rule).
- :func:`prefix_tree`, :func:`interval_profile` (one interval, serial) and
  :func:`region_profile` (intervals in parallel): the exact-trajectory profile over a
  window of columns given by slots.
- :func:`search_exact`: the batch exact search, one profile per query, in parallel: summed
  in float32, the rows that could be the best or second best again in float64.
- :func:`search_lines` (batch) and :func:`advance_lines` (one column online): running
  window sums along digital lines.
- :func:`follow_profile`, :func:`search_follow` (batch) and :func:`follow_match` (one
  window online): the speed-following search, cheapest monotone paths by dynamic
  programming.
- :func:`enhance_rows`, :func:`enhance_column`, :func:`standardise`: contrast enhancement
  of a matrix, of one column, of one entry.
- :func:`finish_squared`, :func:`refine_squared`: squared distances from a BLAS product,
  recomputed where the expansion cancels.
- :func:`transpose`: a tiled parallel transpose.

Arrays are float64 unless stated; rows and offsets int64; directions int8 in outputs.
"""

from __future__ import annotations

import numba
import numpy as np

COLUMN_BLOCK = 256
"""Query columns per block of :func:`enhance_rows`: a window of rows then fits in cache."""

ROW_CHUNK = 4096
"""Rows per parallel chunk of :func:`enhance_column`."""

CANCELLATION_LIMIT = 1e-4
"""Squared distances below this fraction of ``|a|^2 + |b|^2`` are recomputed from the
differences: the expansion ``|a|^2 + |b|^2 - 2ab`` has an absolute error of about
``d * eps * (|a|^2 + |b|^2)``, so everything kept from it has a relative error below
``d * eps / 1e-4`` (< 5e-9 for d = 4096, typically ~1e-11)."""


@numba.njit(cache=True)
def select(profile, direction, lo, hi, starts, n_map, rwindow):  # pragma: no cover - compiled
    """The best anchor row of a profile and its score.

    Args:
        profile: ``(sum(hi - lo),)`` costs of the anchors of the intervals, packed at
            ``starts``; rows outside the intervals count as ``+inf``.
        direction: int8, same layout: the direction attaining each cost.
        lo, hi, starts: ``(n_intervals,)`` int64 sorted disjoint ``[lo, hi)`` map rows.
        n_map: rows of the map.
        rwindow: rows ``[row - rwindow//2, row + rwindow//2)`` around the best are excluded
            from the second best.

    Returns:
        ``(row, score, direction)``: the lowest row of the lowest cost (-1 if every cost is
        ``+inf``); score = best / second best, 0 when the second best is ``+inf``, 1 when
        both are 0, NaN when the exclusion window covers the whole map; direction of the
        row (0 without a match).
    """
    best = np.inf
    best_row = -1
    best_at = -1
    for i in range(lo.shape[0]):
        base = starts[i] - lo[i]
        for r in range(lo[i], hi[i]):
            if profile[base + r] < best:  # strict: the lowest row wins a tie
                best = profile[base + r]
                best_row = r
                best_at = base + r
    if best == np.inf:
        return -1, np.nan, 0
    first = max(0, best_row - rwindow // 2)
    end = min(n_map, best_row + rwindow // 2)
    second = np.inf
    for i in range(lo.shape[0]):
        base = starts[i] - lo[i]
        for r in range(lo[i], min(hi[i], first)):
            second = min(second, profile[base + r])
        for r in range(max(lo[i], end), hi[i]):
            second = min(second, profile[base + r])
    return best_row, _score(best, second, first, end, n_map), int(direction[best_at])


@numba.njit(cache=True)
def _score(best, second, first, end, n_map):  # pragma: no cover - compiled
    """:func:`select`'s score of a best cost whose exclusion window is rows ``[first,
    end)``, against the second best outside it."""
    if first == 0 and end == n_map:
        return np.nan
    if second == 0.0:
        return 1.0
    return best / second


STEP_GROUP = 8
"""Window steps summed per pass of :func:`interval_profile`: one load and one store of a
partial sum per ``STEP_GROUP`` additions."""

BLOCK_BYTES = 2048
"""Bytes of one trajectory's partial sums per block of anchor rows in
:func:`interval_profile` (256 float64 rows, 512 float32): the block's sums and the
window's rows under it stay in L2 while every trajectory is summed over them."""

REFINED_ROWS = 64
"""Rows :func:`search_exact` sums again in float64 per query and selection step, at most;
more (a flat profile) and it sums the whole float64 profile."""

QUERY_GROUP = 8
"""Consecutive queries whose profiles :func:`search_exact` computes block by block
together: their windows share all but a few columns, read once into cache."""


@numba.njit(cache=True)
def prefix_tree(offsets):  # pragma: no cover - compiled
    """The trajectories of each set as a tree of shared prefixes, :data:`STEP_GROUP` steps
    per level: trajectories that visit the same rows over the window's first steps share
    those steps' partial sums.

    Args:
        offsets: ``(n_sets, n_trajectories, n_steps)`` int64 row of each trajectory at
            each window step relative to its anchor (``SearchConfig.anchor_offsets``).

    Returns:
        ``(tree, n_nodes)``. ``tree``: ``(n_sets, n_levels, n_trajectories, 3 +
        STEP_GROUP)`` int64, ``n_levels = ceil(n_steps / STEP_GROUP)``; node ``j`` of level
        ``g`` (``j < n_nodes[s, g]``) covers the steps of :func:`_level_steps` and holds
        ``(parent node at level g - 1 (-1 at level 0), lowest and highest offset of its
        prefix, its steps' offsets)``. The last level's nodes are the distinct
        trajectories.
    """
    n_sets, n_traj, n_steps = offsets.shape
    n_levels = (n_steps + STEP_GROUP - 1) // STEP_GROUP
    tree = np.zeros((n_sets, n_levels, n_traj, 3 + STEP_GROUP), dtype=np.int64)
    n_nodes = np.zeros((n_sets, n_levels), dtype=np.int64)
    node_of = np.empty((n_levels, n_traj), dtype=np.int64)  # each trajectory's node
    first = np.empty(n_traj, dtype=np.int64)  # a trajectory of each node
    for s in range(n_sets):
        o = offsets[s]
        for g in range(n_levels):
            k0, width = _level_steps(g, n_steps)
            k1 = k0 + width
            count = 0
            for v in range(n_traj):
                parent = node_of[g - 1, v] if g > 0 else -1
                found = -1
                for j in range(count):
                    u = first[j]
                    same = g == 0 or node_of[g - 1, u] == parent
                    for k in range(k0, k1):
                        same = same and o[u, k] == o[v, k]
                    if same:
                        found = j
                        break
                if found < 0:
                    found, count = count, count + 1
                    first[found] = v
                    node = tree[s, g, found]
                    node[0] = parent
                    node[1] = tree[s, g - 1, parent, 1] if g > 0 else o[v, 0]
                    node[2] = tree[s, g - 1, parent, 2] if g > 0 else o[v, 0]
                    for k in range(k0, k1):
                        node[1] = min(node[1], o[v, k])
                        node[2] = max(node[2], o[v, k])
                        node[3 + k - k0] = o[v, k]
                node_of[g, v] = found
            n_nodes[s, g] = count
    return tree, n_nodes


@numba.njit(cache=True, inline="always")
def _step(columns, slots, node, k0, m, lo, hi):  # pragma: no cover - compiled
    """The values under anchors ``lo .. hi - 1`` at window step ``k0 + m`` of ``node``."""
    o = node[3 + m]
    return columns[slots[k0 + m]][lo + o : hi + o]


@numba.njit(cache=True)
def interval_profile(
    columns, slots, tree, n_nodes, signs, a, b, profile, direction
):  # pragma: no cover - compiled
    """Lowest exact-trajectory cost of each anchor row ``a <= r < b``.

    Args:
        columns: ``(n_columns, n_map)`` column-major values (``DD.T`` or a cache of
            enhanced columns), float64 or float32 (the sums are then float32).
        slots: ``(W + 1,)`` int64 rows of ``columns`` forming the window, oldest first.
        tree, n_nodes: :func:`prefix_tree` of the ``(n_sets, n_trajectories, W + 1)``
            offsets: the row of each trajectory at each window column relative to its
            anchor (``SearchConfig.anchor_offsets``).
        signs: ``(n_sets,)`` int8 direction of each trajectory set.
        a, b: the anchors, ``0 <= a <= b <= n_map``.
        profile: ``(b - a,)`` output: the cost of anchor ``a + i`` at ``i``; ``+inf`` where
            no trajectory stays inside the map.
        direction: ``(b - a,)`` int8 output: its set's sign (ties keep the first set).

    Every trajectory is summed oldest column first, one addition after another, so the
    costs are those of the plain loop bit for bit. Anchors go in blocks of
    :data:`BLOCK_BYTES`; per block, each node of the tree adds its steps to its parent's
    partial sums in one contiguous loop that LLVM vectorises, and each trajectory's sums go
    into the minimum while they are in L1.
    """
    block = BLOCK_BYTES // columns.itemsize
    sums = np.empty((3, tree.shape[2], block), dtype=columns.dtype)
    for r0 in range(a, b, block):
        r1 = min(b, r0 + block)
        _block_profile(
            columns,
            slots,
            tree,
            n_nodes,
            signs,
            r0,
            r1,
            profile[r0 - a : r1 - a],
            direction[r0 - a : r1 - a],
            sums,
        )


@numba.njit(cache=True)
def _block_profile(
    columns, slots, tree, n_nodes, signs, r0, r1, profile, direction, sums
):  # pragma: no cover - compiled
    """:func:`interval_profile` of the anchors ``r0 <= r < r1`` (at most ``block``)
    into ``profile`` and ``direction`` (``(r1 - r0,)``); ``sums``: ``(3, n_trajectories,
    block)`` scratch of the columns' dtype: the partial sums of two tree levels, and a
    second set's lowest costs. Minima and the direction's choice are branch-free loops."""
    n_sets, n_levels = tree.shape[0], tree.shape[1]
    n_steps = slots.shape[0]
    n_map = columns.shape[1]
    profile[:] = np.inf
    for s in range(n_sets):
        # the set's lowest cost per anchor: into the profile (first set) or beside it
        low = profile if s == 0 else sums[2, 0, : r1 - r0]
        low[:] = np.inf
        for g in range(n_levels):
            k0, width = _level_steps(g, n_steps)
            for j in range(n_nodes[s, g]):
                node = tree[s, g, j]
                lo = max(r0, -node[1])  # the anchors whose prefix stays in the map
                hi = min(r1, n_map - node[2])
                n = hi - lo
                if n <= 0:
                    continue
                total = sums[g % 2, j, lo - r0 : hi - r0]
                parent = sums[(g + 1) % 2, max(node[0], 0), lo - r0 : hi - r0]
                if width == STEP_GROUP and g > 0:  # left to right: the plain loop's order
                    x0 = _step(columns, slots, node, k0, 0, lo, hi)
                    x1 = _step(columns, slots, node, k0, 1, lo, hi)
                    x2 = _step(columns, slots, node, k0, 2, lo, hi)
                    x3 = _step(columns, slots, node, k0, 3, lo, hi)
                    x4 = _step(columns, slots, node, k0, 4, lo, hi)
                    x5 = _step(columns, slots, node, k0, 5, lo, hi)
                    x6 = _step(columns, slots, node, k0, 6, lo, hi)
                    x7 = _step(columns, slots, node, k0, 7, lo, hi)
                    for i in range(n):
                        total[i] = (
                            parent[i]
                            + x0[i]
                            + x1[i]
                            + x2[i]
                            + x3[i]
                            + x4[i]
                            + x5[i]
                            + x6[i]
                            + x7[i]
                        )
                else:  # the first level: step by step
                    x = _step(columns, slots, node, k0, 0, lo, hi)
                    for i in range(n):
                        total[i] = x[i] if g == 0 else parent[i] + x[i]
                    for m in range(1, width):
                        x = _step(columns, slots, node, k0, m, lo, hi)
                        for i in range(n):
                            total[i] += x[i]
                if g == n_levels - 1:  # a trajectory
                    best = low[lo - r0 : hi - r0]
                    for i in range(n):
                        best[i] = min(best[i], total[i])
        sign = signs[s]
        for i in range(r1 - r0):  # strict: ties stay with the first set
            if s == 0:
                direction[i] = sign if low[i] < np.inf else 0
            else:
                better = low[i] < profile[i]
                direction[i] = sign if better else direction[i]
                profile[i] = low[i] if better else profile[i]


@numba.njit(cache=True)
def _level_steps(g, n_steps):  # pragma: no cover - compiled
    """``(k0, width)``: level ``g`` of a :func:`prefix_tree` covers window steps ``k0 ..
    k0 + width - 1``; the first level the remainder (1 .. :data:`STEP_GROUP` steps), the
    others :data:`STEP_GROUP` each."""
    first = n_steps - STEP_GROUP * ((n_steps - 1) // STEP_GROUP)
    if g == 0:
        return 0, first
    return first + (g - 1) * STEP_GROUP, STEP_GROUP


@numba.njit(cache=True, parallel=True)
def region_profile(
    columns, slots, offsets, signs, lo, hi, starts, profile, direction
):  # pragma: no cover - compiled
    """:func:`interval_profile` of every interval ``[lo[i], hi[i])``, in parallel, into
    ``profile`` and ``direction`` packed at ``starts`` (see the module docstring);
    ``offsets``: ``(n_sets, n_trajectories, len(slots))`` as ``SearchConfig.anchor_offsets``."""
    tree, n_nodes = prefix_tree(offsets)
    for i in numba.prange(lo.shape[0]):
        n = hi[i] - lo[i]
        interval_profile(
            columns,
            slots,
            tree,
            n_nodes,
            signs,
            lo[i],
            hi[i],
            profile[starts[i] : starts[i] + n],
            direction[starts[i] : starts[i] + n],
        )


@numba.njit(cache=True)
def _window_steps(first, n_steps, n_columns, partial):  # pragma: no cover - compiled
    """``(k_lo, k_hi)``: the steps ``k_lo <= k < k_hi`` of a window whose step 0 is column
    ``first``: all ``n_steps``, or with ``partial`` those on columns ``0 .. n_columns - 1``."""
    if not partial:
        return 0, n_steps
    return max(0, -first), min(n_steps, n_columns - first)


@numba.njit(cache=True)
def _record(q, match, index_shift, n_map, index, score, dirs):  # pragma: no cover
    """Store the match ``(row, score, direction)`` of query ``q``, its row shifted by
    ``index_shift`` and clipped to the map; nothing without a match."""
    row, s, d = match
    if row < 0:
        return
    index[q] = min(max(row + index_shift, 0), n_map - 1)
    score[q] = s
    dirs[q] = d


@numba.njit(cache=True, parallel=True)
def search_exact(
    ddt,
    rough,
    error,
    offsets,
    signs,
    first_column,
    q_lo,
    q_hi,
    index_shift,
    rwindow,
    partial,
    index,
    score,
    dirs,
    profiles,
):  # pragma: no cover - compiled
    """The exact search of queries ``q_lo <= q < q_hi``, in parallel.

    Args:
        ddt: ``(n_query, n_map)`` ``DD.T``: C-contiguous, or with ``rough`` any view (only
            single rows are summed from it then, and the profiles where more than
            :data:`REFINED_ROWS` rows need them).
        rough: ``(n_query, n_map)`` C-contiguous float32 ``DD.T``, or a ``(0, 1)``
            placeholder. Given, the profiles are summed from it and only the rows that
            could be the best or the second best are summed again from ``ddt``
            (:func:`_refined_match`), which gives the float64 matches bit for bit.
        error: a bound on the difference between any trajectory's float32 and float64
            sums (``rough`` given).
        offsets, signs: as :func:`region_profile`.
        first_column: the window of query ``q`` is columns ``q + first_column ..
            q + first_column + W``.
        index_shift: added to the best anchor row to give the reported index (clipped).
        rwindow: as :func:`select`.
        partial: a window that reaches past the first or last column keeps the steps it
            has (the trajectories summed over those columns only).
        index, score, dirs: ``(n_query,)`` outputs (int64, float64, int8), written at the
            searched queries that have a match.
        profiles: ``(n_query, n_map)`` output of every float64 profile, or a ``(0, 1)``
            placeholder when they are not wanted (they are not, with ``rough``).

    Full windows go in groups of :data:`QUERY_GROUP` consecutive queries, block by block
    of anchor rows, so the columns the group shares are read from cache; partial windows
    (their own trajectory tree) one by one.
    """
    n_query, n_map = ddt.shape
    n_steps = offsets.shape[2]
    tree, n_nodes = prefix_tree(offsets)
    # the queries whose window lies inside the columns: [full_lo, full_hi)
    full_lo = min(max(q_lo, -first_column), q_hi)
    full_hi = max(min(q_hi, n_query - n_steps + 1 - first_column), full_lo)
    n_before = full_lo - q_lo
    for i in numba.prange(n_before + q_hi - full_hi):  # partial windows
        q = q_lo + i if i < n_before else full_hi + i - n_before
        first = q + first_column
        k_lo, k_hi = _window_steps(first, n_steps, n_query, partial)
        part_tree, part_nodes = prefix_tree(np.ascontiguousarray(offsets[:, :, k_lo:k_hi]))
        direction = np.empty(n_map, dtype=np.int8)
        slots = np.arange(first + k_lo, first + k_hi)
        if rough.shape[0] > 0:
            low = np.empty(n_map, dtype=np.float32)
            interval_profile(rough, slots, part_tree, part_nodes, signs, 0, n_map, low, direction)
            match = _refined_match(ddt, slots, part_tree, part_nodes, signs, low, error, rwindow)
            _record(q, match, index_shift, n_map, index, score, dirs)
        else:
            profile = np.empty(n_map)
            interval_profile(
                ddt, slots, part_tree, part_nodes, signs, 0, n_map, profile, direction
            )
            _finish(q, profile, direction, index_shift, rwindow, index, score, dirs, profiles)
    n_groups = (full_hi - full_lo + QUERY_GROUP - 1) // QUERY_GROUP
    for g in numba.prange(n_groups):
        qa = full_lo + g * QUERY_GROUP
        qb = min(full_hi, qa + QUERY_GROUP)
        columns = np.arange(qa + first_column, qb - 1 + first_column + n_steps)
        direction = np.empty((qb - qa, n_map), dtype=np.int8)
        if rough.shape[0] > 0:
            low = np.empty((qb - qa, n_map), dtype=np.float32)
            _group_profiles(rough, columns, tree, n_nodes, signs, low, direction)
            for q in range(qa, qb):
                slots = columns[q - qa : q - qa + n_steps]
                match = _refined_match(
                    ddt, slots, tree, n_nodes, signs, low[q - qa], error, rwindow
                )
                _record(q, match, index_shift, n_map, index, score, dirs)
        else:
            profile = np.empty((qb - qa, n_map))
            _group_profiles(ddt, columns, tree, n_nodes, signs, profile, direction)
            for q in range(qa, qb):
                _finish(
                    q,
                    profile[q - qa],
                    direction[q - qa],
                    index_shift,
                    rwindow,
                    index,
                    score,
                    dirs,
                    profiles,
                )


@numba.njit(cache=True)
def _group_profiles(
    columns, slots, tree, n_nodes, signs, profile, direction
):  # pragma: no cover - compiled
    """The profiles of ``n_group`` consecutive windows, ``slots[i : i + n_steps]`` for
    window ``i``, into ``(n_group, n_map)`` ``profile`` (the columns' dtype) and
    ``direction``, block by block of anchor rows (:data:`BLOCK_BYTES`), every window per
    block."""
    n_group, n_map = profile.shape
    n_steps = slots.shape[0] - n_group + 1
    block = BLOCK_BYTES // columns.itemsize
    sums = np.empty((3, tree.shape[2], block), dtype=columns.dtype)
    for r0 in range(0, n_map, block):
        r1 = min(n_map, r0 + block)
        for i in range(n_group):
            _block_profile(
                columns,
                slots[i : i + n_steps],
                tree,
                n_nodes,
                signs,
                r0,
                r1,
                profile[i, r0:r1],
                direction[i, r0:r1],
                sums,
            )


@numba.njit(cache=True)
def _refined_match(
    ddt, slots, tree, n_nodes, signs, rough, error, rwindow
):  # pragma: no cover - compiled
    """:func:`select` over the whole map of the float64 profile of the window ``slots``,
    from ``rough``, its ``(n_map,)`` float32 profile, within ``error`` of it at every row.

    The best row is among the rows whose rough cost is within ``2 * error`` of the rough
    minimum, and the second best among those outside its exclusion window within ``2 *
    error`` of the rough minimum there: only those are summed in float64. Where either
    holds more than :data:`REFINED_ROWS` rows, the whole float64 profile is computed.
    Returns ``(row, score, direction)``.
    """
    n_map = rough.shape[0]
    low = np.inf
    for r in range(n_map):
        low = min(low, rough[r])
    if low == np.inf:
        return -1, np.nan, 0
    best, row, sign = _lowest_exact(ddt, slots, tree, n_nodes, signs, rough, low + 2 * error, 0, 0)
    if row < 0:
        return _whole_match(ddt, slots, tree, n_nodes, signs, rwindow)
    first = max(0, row - rwindow // 2)
    end = min(n_map, row + rwindow // 2)
    low = np.inf
    for r in range(first):
        low = min(low, rough[r])
    for r in range(end, n_map):
        low = min(low, rough[r])
    second = np.inf
    if low < np.inf:
        second, at, _ = _lowest_exact(
            ddt, slots, tree, n_nodes, signs, rough, low + 2 * error, first, end
        )
        if at < 0:
            return _whole_match(ddt, slots, tree, n_nodes, signs, rwindow)
    return row, _score(best, second, first, end, n_map), sign


@numba.njit(cache=True)
def _lowest_exact(
    ddt, slots, tree, n_nodes, signs, rough, threshold, skip_lo, skip_hi
):  # pragma: no cover - compiled
    """``(cost, row, direction)``: the lowest float64 cost (lowest row on a tie) among
    the rows outside ``[skip_lo, skip_hi)`` whose ``rough`` cost is ``<= threshold``;
    row -1 when they are more than :data:`REFINED_ROWS`."""
    n_map = rough.shape[0]
    count = 0
    for r in range(n_map):
        count += (r < skip_lo or r >= skip_hi) and rough[r] <= threshold
    if count > REFINED_ROWS:
        return np.inf, -1, 0
    cost = np.empty(1)
    sign = np.empty(1, dtype=np.int8)
    sums = np.empty((3, tree.shape[2], 1))
    best, best_row, best_sign = np.inf, -1, 0
    for r in range(n_map):
        if (r < skip_lo or r >= skip_hi) and rough[r] <= threshold:
            _block_profile(ddt, slots, tree, n_nodes, signs, r, r + 1, cost, sign, sums)
            if cost[0] < best:
                best, best_row, best_sign = cost[0], r, int(sign[0])
    return best, best_row, best_sign


@numba.njit(cache=True)
def _whole_match(ddt, slots, tree, n_nodes, signs, rwindow):  # pragma: no cover - compiled
    """:func:`select` over the whole float64 profile of the window ``slots``."""
    n_map = ddt.shape[1]
    profile = np.empty(n_map)
    direction = np.empty(n_map, dtype=np.int8)
    interval_profile(ddt, slots, tree, n_nodes, signs, 0, n_map, profile, direction)
    whole = np.zeros(1, dtype=np.int64)
    return select(profile, direction, whole, whole + n_map, whole, n_map, rwindow)


@numba.njit(cache=True)
def _finish(
    q, profile, direction, index_shift, rwindow, index, score, dirs, profiles
):  # pragma: no cover - compiled
    """Keep query ``q``'s ``(n_map,)`` profile if ``profiles`` is not the placeholder, and
    record its match (:func:`select` over the whole map, :func:`_record`)."""
    n_map = profile.shape[0]
    if profiles.shape[0] > 0:
        profiles[q] = profile
    whole = np.zeros(1, dtype=np.int64)
    match = select(
        profile, direction, whole, np.full(1, n_map, dtype=np.int64), whole, n_map, rwindow
    )
    _record(q, match, index_shift, n_map, index, score, dirs)


@numba.njit(cache=True, parallel=True)
def search_lines(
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
    """The lines search: window sums along digital lines ``row = b + sign * floors[j, t]``.

    Args:
        ddt: ``(n_query, n_map)`` ``DD.T``.
        floors: ``(n_slopes, n_query)`` int64 ``floor(t * v_j)``.
        line_sets: ``(n_sets, 3)`` int64 ``(sign, d, k_ref)``: the line of anchor ``c``
            passes row ``c + d`` at step ``k_ref`` of the window.
        signs: ``(n_sets,)`` int8, the sign of each set.
        W: the window is ``W + 1`` columns from ``q + first_column``.
        n_chunks: queries are split into this many chunks that each run their own sums.
        q_lo, q_hi, index_shift, rwindow, index, score, dirs, profiles: as
            :func:`search_exact`.
    """
    n_query, n_map = ddt.shape
    n_slopes = floors.shape[0]
    n_sets = line_sets.shape[0]
    span = q_hi - q_lo
    whole = np.zeros(1, dtype=np.int64)
    end = np.full(1, n_map, dtype=np.int64)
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
            if profiles.shape[0] > 0:
                profiles[q] = profile
            match = select(profile, direction, whole, end, whole, n_map, rwindow)
            _record(q, match, index_shift, n_map, index, score, dirs)


@numba.njit(cache=True)
def _follow_step(cur, nxt, low, column, shift, penalty):  # pragma: no cover - compiled
    """One column of the speed-following programme: ``nxt[s, r]`` = ``column[r]`` + the
    cheapest way to arrive at row ``r`` by a move of ``s`` rows (``r - shift * s`` before),
    ``cur[s', p]`` plus ``penalty`` unless ``s' = s``; ``+inf`` where that row is outside
    the map. ``low`` is scratch (``(n_map,)``); ``column`` empty adds nothing."""
    n_states, n_map = cur.shape
    for r in range(n_map):
        low[r] = cur[0, r]
    for s in range(1, n_states):
        row = cur[s]
        for r in range(n_map):
            low[r] = min(low[r], row[r])
    for s in range(n_states):
        o = shift * s
        lo = max(0, o)
        hi = min(n_map, n_map + o)
        out = nxt[s]
        for r in range(0, min(lo, n_map)):
            out[r] = np.inf
        for r in range(max(hi, 0), n_map):
            out[r] = np.inf
        if hi <= lo:
            continue
        same = cur[s, lo - o : hi - o]
        other = low[lo - o : hi - o]
        target = out[lo:hi]
        if column.shape[0] == 0:
            for i in range(hi - lo):
                target[i] = min(same[i], other[i] + penalty)
        else:
            values = column[lo:hi]
            for i in range(hi - lo):
                target[i] = values[i] + min(same[i], other[i] + penalty)


@numba.njit(cache=True)
def _follow_sweep(
    columns, slots, first, last, shift, penalty, cur, nxt, low, add_last
):  # pragma: no cover - compiled
    """Cheapest paths over window steps ``first .. last`` (either order), ending at ``last``.

    On return ``cur[s, r]`` (``nxt`` is scratch) is the lowest cost of a path over the
    columns ``slots[first] .. slots[last]`` that is at row ``r`` at step ``last`` and made
    its last move, ``s`` rows, there; each move is ``r -> r + shift * s`` per step of
    ``first -> last``. ``add_last`` False leaves the column of ``last`` out of the cost.
    Returns the buffer holding the result (``cur`` or ``nxt``).
    """
    start = columns[slots[first]]
    for s in range(cur.shape[0]):
        cur[s] = start
    dt = 1 if last >= first else -1
    empty = start[:0]
    k = first
    while k != last:
        k += dt
        column = columns[slots[k]] if (add_last or k != last) else empty
        _follow_step(cur, nxt, low, column, shift, penalty)
        cur, nxt = nxt, cur
    return cur


@numba.njit(cache=True)
def _follow_set(columns, slots, anchor, max_step, penalty, sign, out):  # pragma: no cover
    """One direction's speed-following profile into ``out`` (``(n_map,)``): the cheapest
    path through each row at window step ``anchor``, moves ``sign * (0 .. max_step)``
    (arguments as :func:`follow_profile`)."""
    n_map = columns.shape[1]
    n_last = slots.shape[0] - 1
    n_states = max_step + 1
    buffers = np.empty((4, n_states, n_map))
    low = np.empty(n_map)
    before = _follow_sweep(
        columns, slots, 0, anchor, sign, penalty, buffers[0], buffers[1], low, True
    )
    if anchor == n_last:
        out[:] = before[0]
        for s in range(1, n_states):
            row = before[s]
            for r in range(n_map):
                out[r] = min(out[r], row[r])
        return
    # after: paths from the newest column back to the anchor, the anchor's column left
    # out; state s is then the move out of the anchor row
    after = _follow_sweep(
        columns, slots, n_last, anchor, -sign, penalty, buffers[2], buffers[3], low, False
    )
    for r in range(n_map):
        low_before = before[0, r]
        low_after = after[0, r]
        best = before[0, r] + after[0, r]
        for s in range(1, n_states):
            low_before = min(low_before, before[s, r])
            low_after = min(low_after, after[s, r])
            best = min(best, before[s, r] + after[s, r])
        out[r] = min(best, low_before + low_after + penalty)


@numba.njit(cache=True)
def _merge_sets(per_set, signs, profile, direction):  # pragma: no cover - compiled
    """``profile`` = the minimum over ``per_set`` (``(n_sets, n_map)``) rows, ``direction``
    the sign of the set attaining it (ties keep the first set; 0 where all are ``+inf``)."""
    profile[:] = np.inf
    direction[:] = 0
    for i in range(signs.shape[0]):
        row = per_set[i]
        for r in range(profile.shape[0]):
            if row[r] < profile[r]:  # strict: ties stay with the first set
                profile[r] = row[r]
                direction[r] = signs[i]


@numba.njit(cache=True)
def follow_profile(
    columns, slots, anchor, max_step, penalty, signs, profile, direction
):  # pragma: no cover - compiled
    """The speed-following profile: per anchor row, the cheapest monotone path through the
    window, each query step advancing ``0 .. max_step`` map rows.

    Args:
        columns: ``(n_columns, n_map)`` column-major values (``DD.T`` or a ring of columns).
        slots: ``(W + 1,)`` int64 rows of ``columns`` forming the window, oldest first.
        anchor: the window step whose row is the profile row (``W/2`` centred, ``W``
            causal; less in a partial window), ``0 <= anchor < len(slots)``.
        max_step: the largest move per step, in map rows.
        penalty: added to a path's cost for every change of move between steps.
        signs: ``(n_sets,)`` int8: +1 rows increase along the window (forward), -1 decrease.
        profile: ``(n_map,)`` output: the path cost through each row at ``anchor`` (``+inf``
            where none); direction: ``(n_map,)`` int8 output, the sign that attains it
            (ties keep the first set).
    """
    per_set = np.empty((signs.shape[0], columns.shape[1]))
    for i in range(signs.shape[0]):
        _follow_set(columns, slots, anchor, max_step, penalty, signs[i], per_set[i])
    _merge_sets(per_set, signs, profile, direction)


@numba.njit(cache=True, parallel=True)
def search_follow(
    ddt,
    signs,
    max_step,
    penalty,
    W,
    anchor,
    first_column,
    q_lo,
    q_hi,
    rwindow,
    partial,
    index,
    score,
    dirs,
    profiles,
):  # pragma: no cover - compiled
    """The speed-following search of queries ``q_lo <= q < q_hi``, in parallel over queries.

    Args:
        ddt: ``(n_query, n_map)`` ``DD.T``.
        signs, max_step, penalty, anchor: as :func:`follow_profile`.
        W: the window of query ``q`` is columns ``q + first_column .. q + first_column + W``.
        q_lo, q_hi, rwindow, partial, index, score, dirs, profiles: as
            :func:`search_exact`; the reported index is the anchor row.
    """
    n_query, n_map = ddt.shape
    whole = np.zeros(1, dtype=np.int64)
    end = np.full(1, n_map, dtype=np.int64)
    for q in numba.prange(q_lo, q_hi):
        first = q + first_column
        k_lo, k_hi = _window_steps(first, W + 1, n_query, partial)
        slots = np.arange(first + k_lo, first + k_hi)
        profile = np.empty(n_map)
        direction = np.empty(n_map, dtype=np.int8)
        follow_profile(ddt, slots, anchor - k_lo, max_step, penalty, signs, profile, direction)
        if profiles.shape[0] > 0:
            profiles[q] = profile
        match = select(profile, direction, whole, end, whole, n_map, rwindow)
        _record(q, match, 0, n_map, index, score, dirs)


@numba.njit(cache=True, parallel=True)
def follow_match(columns, slots, max_step, penalty, signs, rwindow):  # pragma: no cover
    """The causal speed-following match of one window (the online search): the
    :func:`follow_profile` anchored at the newest column, its directions in parallel, then
    :func:`select` over the whole map; returns ``(row, score, direction)``."""
    n_map = columns.shape[1]
    per_set = np.empty((signs.shape[0], n_map))
    anchor = slots.shape[0] - 1
    for i in numba.prange(signs.shape[0]):
        _follow_set(columns, slots, anchor, max_step, penalty, signs[i], per_set[i])
    profile = np.empty(n_map)
    direction = np.empty(n_map, dtype=np.int8)
    _merge_sets(per_set, signs, profile, direction)
    whole = np.zeros(1, dtype=np.int64)
    return select(
        profile, direction, whole, np.full(1, n_map, dtype=np.int64), whole, n_map, rwindow
    )


@numba.njit(cache=True)
def advance_lines(sums, new, old, floors, signs, has_previous, full, rwindow):  # pragma: no cover
    """Advance the running window sums along every line by one column; match if ``full``.

    Args:
        sums: ``(n_sets, n_slopes, n_map)`` in place: ``sums[s, j, e]`` is the sum over the
            window of the line (sign ``signs[s]``, slope ``j``) that is at row ``e`` in the
            newest column.
        new: ``(n_map,)`` the newest column; ``old``: ``(n_map,)`` the column leaving the
            window, or empty while none leaves.
        floors: ``(n_slopes, 4)`` int64 ``floor(t v_j)`` at ``t``, ``t - 1``, ``t - W - 1``
            and ``t - W``.
        signs: ``(n_sets,)`` int8.
        has_previous: a previous column was added (``t > 0``).
        full: the window holds ``W + 1`` columns: select the match.
        rwindow: as :func:`select`.

    Returns:
        ``(row, score, direction)`` of :func:`select` (row = the line's row at the newest
        column), or ``(-1, nan, 0)`` while not ``full``.
    """
    n_sets, n_slopes, n_map = sums.shape
    profile = np.full(n_map, np.inf)
    direction = np.zeros(n_map, dtype=np.int8)
    shifted = np.empty(n_map)
    low = np.empty(n_map)  # one set's lowest sums
    for s in range(n_sets):
        sign = signs[s]
        low[:] = np.inf
        for j in range(n_slopes):
            line = sums[s, j]
            step = sign * (floors[j, 0] - floors[j, 1]) if has_previous else 0
            # the line now at row e was at row e - step in the previous column
            lo, hi = _shifted_rows(step, n_map)
            shifted[:lo] = 0.0
            shifted[hi:] = 0.0
            shifted[lo:hi] = line[lo - step : hi - step]
            for e in range(n_map):
                line[e] = shifted[e] + new[e]
            if old.shape[0] > 0:  # the column leaving the window
                back = sign * (floors[j, 0] - floors[j, 2])
                lo, hi = _shifted_rows(back, n_map)
                target = line[lo:hi]
                leaving = old[lo - back : hi - back]
                for e in range(hi - lo):
                    target[e] -= leaving[e]
            if full:
                reach = sign * (floors[j, 0] - floors[j, 3])  # rows covered by the window
                lo, hi = _shifted_rows(reach, n_map)
                best = low[lo:hi]
                sums_in = line[lo:hi]
                for e in range(hi - lo):
                    best[e] = min(best[e], sums_in[e])
        if full:  # branch-free: strict, ties stay with the first set
            for e in range(n_map):
                better = low[e] < profile[e]
                direction[e] = sign if better else direction[e]
                profile[e] = low[e] if better else profile[e]
    if not full:
        return -1, np.nan, 0
    whole = np.zeros(1, dtype=np.int64)
    return select(
        profile, direction, whole, np.full(1, n_map, dtype=np.int64), whole, n_map, rwindow
    )


@numba.njit(cache=True)
def _shifted_rows(shift, n_map):  # pragma: no cover - compiled
    """``(lo, hi)``: the rows ``e`` with ``0 <= e - shift < n_map``, ``0 <= lo <= hi <= n_map``."""
    lo = min(max(0, shift), n_map)
    return lo, max(min(n_map, n_map + shift), lo)


@numba.njit(cache=True, parallel=True)
def enhance_rows(D, half, out):  # pragma: no cover - compiled
    """Contrast enhancement of ``(n_map, n_query)`` ``D`` into ``out``, before the shift:
    each entry standardised over rows ``i - half .. i + half`` (clipped) of its column
    (``ddof=1``; 0 where the window has no spread). Two-pass window mean and spread, over
    blocks of :data:`COLUMN_BLOCK` columns so the window stays cached."""
    n_map, n_query = D.shape
    n_blocks = (n_query + COLUMN_BLOCK - 1) // COLUMN_BLOCK
    for block in numba.prange(n_blocks):
        j0 = block * COLUMN_BLOCK
        width = min(n_query, j0 + COLUMN_BLOCK) - j0
        mean = np.empty(width)
        var = np.empty(width)
        spread = np.empty(width, dtype=np.bool_)
        for i in range(n_map):
            first = max(0, i - half)
            last = min(n_map - 1, i + half)
            count = last - first + 1
            mean[:] = 0.0
            spread[:] = False
            top = D[first, j0 : j0 + width]
            for k in range(first, last + 1):
                row = D[k, j0 : j0 + width]
                for j in range(width):
                    mean[j] += row[j]
                    spread[j] |= row[j] != top[j]
            for j in range(width):
                mean[j] /= count
            var[:] = 0.0
            for k in range(first, last + 1):
                row = D[k, j0 : j0 + width]
                for j in range(width):
                    dev = row[j] - mean[j]
                    var[j] += dev * dev
            centre = D[i, j0 : j0 + width]
            target = out[i, j0 : j0 + width]
            for j in range(width):
                scale = np.sqrt(var[j] / (count - 1))
                if not spread[j] or scale == 0.0:  # no spread, or it underflows to 0
                    target[j] = 0.0
                else:
                    target[j] = (centre[j] - mean[j]) / scale


@numba.njit(cache=True, parallel=True)
def enhance_column(x, half, out):  # pragma: no cover - compiled
    """One column ``(n_map,)`` of :func:`enhance_rows`, into ``out``, in parallel over
    chunks of :data:`ROW_CHUNK` rows.

    Same arithmetic, in the same order, as the matrix kernel (:func:`standardise` per row),
    so the values are identical; the rows whose window is whole go in lockstep, which
    LLVM vectorises.
    """
    n = x.shape[0]
    n_chunks = (n + ROW_CHUNK - 1) // ROW_CHUNK
    for c in numba.prange(n_chunks):
        a, b = c * ROW_CHUNK, min(n, (c + 1) * ROW_CHUNK)
        lo = min(max(a, half), b)  # rows lo .. hi - 1 have the whole window
        hi = max(min(b, n - half), lo)
        for i in range(a, lo):
            out[i] = standardise(x, max(0, i - half), min(n - 1, i + half), i)
        for i in range(hi, b):
            out[i] = standardise(x, max(0, i - half), min(n - 1, i + half), i)
        # the others row by row in lockstep: window offset j outer, rows inner
        m, count = hi - lo, 2 * half + 1
        mean = np.zeros(m)
        var = np.zeros(m)
        spread = np.zeros(m, dtype=np.bool_)
        top = x[lo - half : hi - half]
        for j in range(count):
            row = x[lo - half + j : hi - half + j]
            for i in range(m):
                mean[i] += row[i]
                spread[i] |= row[i] != top[i]
        for i in range(m):
            mean[i] /= count
        for j in range(count):
            row = x[lo - half + j : hi - half + j]
            for i in range(m):
                dev = row[i] - mean[i]
                var[i] += dev * dev
        centre = x[lo:hi]
        target = out[lo:hi]
        for i in range(m):
            scale = np.sqrt(var[i] / (count - 1))
            if not spread[i] or scale == 0.0:  # no spread, or it underflows to 0
                target[i] = 0.0
            else:
                target[i] = (centre[i] - mean[i]) / scale


@numba.njit(cache=True)
def standardise(x, first, last, i):  # pragma: no cover - compiled
    """``x[i]`` standardised over ``x[first..last]`` (inclusive), as :func:`enhance_rows`."""
    count = last - first + 1
    mean = 0.0
    spread = False
    for k in range(first, last + 1):
        mean += x[k]
        spread |= x[k] != x[first]
    mean /= count
    var = 0.0
    for k in range(first, last + 1):
        dev = x[k] - mean
        var += dev * dev
    scale = np.sqrt(var / (count - 1))
    if not spread or scale == 0.0:
        return 0.0
    return (x[i] - mean) / scale


@numba.njit(cache=True, parallel=True)
def finish_squared(sq, a, b, a2, b2):  # pragma: no cover - compiled
    """In place: ``(n_a, n_b)`` ``sq`` holds ``a @ b.T`` on entry and the squared distances
    on exit; ``a`` ``(n_a, d)``, ``b`` ``(n_b, d)``, ``a2``, ``b2`` their squared norms."""
    n_a, n_b = sq.shape
    for i in numba.prange(n_a):
        row = sq[i]
        for j in range(n_b):
            row[j] = refine_squared(row[j], a[i], b[j], a2[i], b2[j])


@numba.njit(cache=True)
def refine_squared(product, a, b, a2, b2):  # pragma: no cover - compiled
    """``|a - b|^2`` of two ``(d,)`` vectors from ``product = a @ b`` and the squared norms,
    recomputed from the differences where the expansion cancels (:data:`CANCELLATION_LIMIT`)."""
    scale = a2 + b2
    value = scale - 2.0 * product
    if value < CANCELLATION_LIMIT * scale:
        value = 0.0
        for k in range(a.shape[0]):
            diff = a[k] - b[k]
            value += diff * diff
    return max(value, 0.0)


@numba.njit(cache=True, parallel=True)
def transpose(a, dtype=np.float64):  # pragma: no cover - compiled
    """C-contiguous ``a.T`` of a 2-D array as ``dtype``, in cache-sized tiles, in parallel."""
    n_rows, n_cols = a.shape
    out = np.empty((n_cols, n_rows), dtype=dtype)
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
