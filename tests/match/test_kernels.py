"""The shared kernels against their literal definitions: the selection rule over a profile
given as intervals, the exact-trajectory profile over a window given by slots (blocked,
over a tree of shared prefixes: bit for bit the plain sums), the enhancement of one
column, the transpose."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import profile_loop, select_row

from lookaround.match import SearchConfig, kernels, trajectory_costs
from lookaround.match.search import _float32_pass
from lookaround.match.settings import trajectory_offsets


def random_intervals(rng, n_map, n_max=4):
    """Sorted disjoint non-empty ``[lo, hi)`` intervals of ``range(n_map)``, and their starts."""
    cuts = np.unique(rng.integers(0, n_map + 1, size=2 * rng.integers(1, n_max + 1)))
    if len(cuts) % 2:
        cuts = cuts[:-1]
    if len(cuts) == 0:  # one cut only: the whole map
        cuts = np.array([0, n_map])
    lo, hi = cuts[0::2].astype(np.int64), cuts[1::2].astype(np.int64)
    return lo, hi, np.concatenate([[0], np.cumsum(hi - lo)[:-1]]).astype(np.int64)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 10**6), n_map=st.integers(1, 40), rwindow=st.integers(0, 50))
def test_select_over_intervals_is_the_rule_over_the_map_with_inf_outside(seed, n_map, rwindow):
    rng = np.random.default_rng(seed)
    full = rng.choice([0.0, 0.5, 1.0, 2.0, np.inf], size=n_map)  # ties, zeros and +inf
    dirs = rng.choice(np.array([-1, 1], dtype=np.int8), size=n_map)
    lo, hi, starts = random_intervals(rng, n_map)
    inside = np.zeros(n_map, dtype=bool)
    for a, b in zip(lo, hi, strict=True):
        inside[a:b] = True
    packed = np.ascontiguousarray(full[inside])
    row, score, direction = kernels.select(packed, dirs[inside], lo, hi, starts, n_map, rwindow)
    ref_row, ref_score = select_row(np.where(inside, full, np.inf), rwindow)
    assert row == (-1 if ref_row is None else ref_row)
    np.testing.assert_equal(score, ref_score)
    assert direction == (0 if ref_row is None else dirs[ref_row])
    # the whole map is the single interval [0, n_map)
    whole = np.zeros(1, dtype=np.int64)
    row, score, _ = kernels.select(full, dirs, whole, whole + n_map, whole, n_map, rwindow)
    ref_row, ref_score = select_row(full, rwindow)
    assert row == (-1 if ref_row is None else ref_row)
    np.testing.assert_equal(score, ref_score)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_map=st.integers(5, 60),
    W=st.integers(2, 8),
    direction=st.sampled_from(["forward", "backward", "both"]),
    causal=st.booleans(),
)
def test_region_profile_is_the_batch_trajectory_cost(seed, n_map, W, direction, causal):
    """Over slots into a shuffled store of columns and any intervals: the costs of
    ``trajectory_costs`` bit for bit, and the direction of the set that attains them."""
    rng = np.random.default_rng(seed)
    s = SearchConfig(W=W, direction=direction, causal=causal)
    n_query = s.W + 3
    DD = rng.random((n_map, n_query))
    costs = trajectory_costs(DD, s)
    order = rng.permutation(n_query)  # column j of DD stored at row where[j]
    store = np.ascontiguousarray(DD.T[order])
    where = np.argsort(order)
    offsets, signs = s.anchor_offsets(), s.signs
    lo, hi, starts = random_intervals(rng, n_map)
    n = int((hi - lo).sum())
    first_column = -s.W if causal else -s.half
    for q in range(s.W if causal else s.half, n_query if causal else n_query - s.half):
        slots = where[np.arange(q + first_column, q + first_column + s.W + 1)].astype(np.int64)
        profile, dirs = np.empty(n), np.empty(n, dtype=np.int8)
        kernels.region_profile(store, slots, offsets, signs, lo, hi, starts, profile, dirs)
        expected = np.concatenate([costs[a:b, q] for a, b in zip(lo, hi, strict=True)])
        np.testing.assert_array_equal(profile, expected)
        # the direction is the sign of the first set attaining the cost (0: +inf)
        rows = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi, strict=True)])
        if len(signs) == 1:
            want = np.full(n, signs[0])
        else:  # forward trajectories alone; centred, their anchor is the start row
            shift = 0 if causal else s.half
            forward = trajectory_costs(DD, s.replace(direction="forward"))[:, q]
            ahead = np.full(n, np.inf)
            ok = (rows - shift >= 0) & (rows - shift < n_map)
            ahead[ok] = forward[rows[ok] - shift]
            want = np.where(ahead == profile, 1, -1)
        np.testing.assert_array_equal(dirs, np.where(np.isinf(profile), 0, want))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_map=st.integers(1, 3 * kernels.BLOCK_BYTES // 4),  # float32 blocks too
    W=st.integers(1, 3 * kernels.STEP_GROUP),
    vmin=st.sampled_from([0.0, 0.5, 0.8, 1.0]),
    spread=st.sampled_from([0.0, 0.4, 1.0]),
    direction=st.sampled_from(["forward", "backward", "both"]),
    causal=st.booleans(),
    dtype=st.sampled_from([np.float64, np.float32]),
)
def test_region_profile_is_the_plain_sum_bit_for_bit(
    seed, n_map, W, vmin, spread, direction, causal, dtype
):
    """Anchor blocks, tree levels, partial groups of steps and float32 columns: the costs
    of summing each trajectory on its own, in the same order, and their direction."""
    rng = np.random.default_rng(seed)
    s = SearchConfig(W=W, vmin=vmin, vmax=vmin + spread, direction=direction, causal=causal)
    store = rng.random((s.W + 4, n_map)).astype(dtype)
    store[:, rng.random(n_map) < 0.1] = 0.5  # repeated values: ties between trajectories
    slots = rng.permutation(s.W + 4)[: s.W + 1].astype(np.int64)
    offsets = s.anchor_offsets()
    lo, hi, starts = random_intervals(rng, n_map)
    n = int((hi - lo).sum())
    profile, dirs = np.empty(n, dtype=dtype), np.empty(n, dtype=np.int8)
    kernels.region_profile(store, slots, offsets, s.signs, lo, hi, starts, profile, dirs)
    for a, b, at in zip(lo, hi, starts, strict=True):
        want, want_dirs = profile_loop(store, slots, offsets, s.signs, a, b)
        np.testing.assert_array_equal(profile[at : at + b - a], want)
        np.testing.assert_array_equal(dirs[at : at + b - a], want_dirs)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_map=st.integers(30, 2 * kernels.BLOCK_BYTES // 8 + 40),
    n_query=st.integers(1, 3 * kernels.QUERY_GROUP + 5),
    W=st.integers(2, 20),
    direction=st.sampled_from(["forward", "backward", "both"]),
    causal=st.booleans(),
    partial=st.booleans(),
)
def test_search_costs_are_the_plain_profiles(seed, n_map, n_query, W, direction, causal, partial):
    """The batch search's groups of queries and its partial windows: every query's
    profile is the plain sum over the columns its window has."""
    rng = np.random.default_rng(seed)
    s = SearchConfig(W=W, direction=direction, causal=causal, partial=partial)
    DD = rng.random((n_map, n_query))
    costs = trajectory_costs(DD, s)
    offsets, columns = s.anchor_offsets(), np.ascontiguousarray(DD.T)
    first_column = -s.W if causal else -s.half
    for q in range(n_query):
        first = q + first_column
        k = np.arange(s.W + 1)
        inside = (first + k >= 0) & (first + k < n_query)
        if not (partial or inside.all()):
            assert np.isnan(costs[:, q]).all()
            continue
        want, _ = profile_loop(
            columns, first + k[inside], offsets[:, :, inside], s.signs, 0, n_map
        )
        np.testing.assert_array_equal(costs[:, q], want)


def _exact_search(DD, s, float32):
    """``kernels.search_exact`` over ``DD`` with or without the float32 pass."""
    n_map, n_query = DD.shape
    rough, error = _float32_pass(DD, s.W + 1) if float32 else (None, 0.0)
    ddt = DD.T if float32 else kernels.transpose(DD)  # as sequence_search passes them
    rough = np.empty((0, 1), dtype=np.float32) if rough is None else rough
    out = np.full(n_query, -1), np.full(n_query, np.nan), np.zeros(n_query, dtype=np.int8)
    first_column, q_lo, q_hi = (
        (-s.W, s.W, n_query) if s.causal else (-s.half, s.half, n_query - s.half)
    )
    if s.partial:
        q_lo, q_hi = 0, n_query
    shift = int(s.signs[0]) * s.half if len(s.signs) == 1 and not s.causal else 0
    kernels.search_exact(ddt, rough, error, s.anchor_offsets(), s.signs, first_column, q_lo,
                         q_hi, shift, s.rwindow, s.partial, *out, np.empty((0, 1)))  # fmt: skip
    return out


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_map=st.integers(12, 700),
    n_query=st.integers(1, 3 * kernels.QUERY_GROUP + 5),
    W=st.integers(2, 30),
    rwindow=st.integers(0, 12),
    direction=st.sampled_from(["forward", "backward", "both"]),
    causal=st.booleans(),
    partial=st.booleans(),
    values=st.sampled_from(["random", "levels", "near ties", "large", "flat"]),
)
def test_float32_pass_gives_the_float64_matches_bit_for_bit(
    seed, n_map, n_query, W, rwindow, direction, causal, partial, values
):
    """Rows, scores and directions, whether the float64 pass refines a few rows, finds
    ties, or sums the whole profile (costs that float32 cannot tell apart)."""
    rng = np.random.default_rng(seed)
    s = SearchConfig(W=W, rwindow=rwindow, direction=direction, causal=causal, partial=partial)
    DD = {
        "random": lambda: rng.random((n_map, n_query)),
        "levels": lambda: rng.integers(0, 3, (n_map, n_query)) * 0.5,  # exact ties
        "near ties": lambda: (
            rng.integers(0, 4, (n_map, n_query)) * 0.25 + 1e-9 * rng.random((n_map, n_query))
        ),
        "large": lambda: 1e6 * rng.random((n_map, n_query)) + 1e3,
        "flat": lambda: np.full((n_map, n_query), 0.7),  # every row ties: the whole profile
    }[values]()
    for got, want in zip(_exact_search(DD, s, True), _exact_search(DD, s, False), strict=True):
        np.testing.assert_array_equal(got, want)


def test_prefix_tree_holds_every_trajectory_once_and_shares_first_steps():
    """W = 60, v 0.8-1.2: walking up from each leaf gives back the 25 trajectories, each
    leaf's lowest and highest offset are its trajectory's, and the first level is shared."""
    offsets = trajectory_offsets(60, 0.8, 1.2)[None]
    tree, n_nodes = kernels.prefix_tree(offsets)
    G, n_levels = kernels.STEP_GROUP, tree.shape[1]
    widths = [61 - G * (n_levels - 1)] + [G] * (n_levels - 1)  # the first level: the rest
    paths = []
    for leaf in range(n_nodes[0, -1]):
        path, j = [], leaf
        for g in range(n_levels - 1, -1, -1):
            path[:0] = tree[0, g, j, 3 : 3 + widths[g]].tolist()
            j = tree[0, g, j, 0]
        assert tree[0, -1, leaf, 1] == min(path) and tree[0, -1, leaf, 2] == max(path)
        paths.append(path)
    assert sorted(paths) == sorted(offsets[0].tolist())
    assert n_levels == -(-61 // G) and n_nodes[0, 0] < 25


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n=st.integers(2, 2 * kernels.ROW_CHUNK + 50),  # a map has R >= 2 rows
    half=st.integers(1, 20),
    runs=st.booleans(),
)
def test_enhance_column_is_the_matrix_kernel_bit_for_bit(seed, n, half, runs):
    """Chunks, the rows near the ends, windows without spread (runs of one value)."""
    rng = np.random.default_rng(seed)
    x = rng.random(n)
    if runs:
        x = np.repeat(rng.random(n // 30 + 1), 30)[:n]
    want = np.empty((n, 1))
    kernels.enhance_rows(np.ascontiguousarray(x[:, None]), half, want)
    out = np.empty(n)
    kernels.enhance_column(x, half, out)
    np.testing.assert_array_equal(out, want[:, 0])


def test_transpose():
    a = np.random.default_rng(0).random((130, 70))
    np.testing.assert_array_equal(kernels.transpose(a), a.T)
    assert kernels.transpose(a).flags.c_contiguous
