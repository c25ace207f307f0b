"""The shared kernels against their literal definitions: the selection rule over a profile
given as intervals, the exact-trajectory profile over a window given by slots, the
transpose."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import select_row

from lookaround.match import SearchConfig, kernels, trajectory_costs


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


def test_transpose():
    a = np.random.default_rng(0).random((130, 70))
    np.testing.assert_array_equal(kernels.transpose(a), a.T)
    assert kernels.transpose(a).flags.c_contiguous
