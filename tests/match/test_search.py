import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from reference import search_lines_loop, search_loop, search_shift_add

from lookaround.core.errors import InputError
from lookaround.match import Matches, enhance_contrast, sequence_search, trajectory_costs
from lookaround.match.settings import trajectory_offsets


def assert_same(m: Matches, index, score, direction=None):
    np.testing.assert_array_equal(m.index, index)
    np.testing.assert_array_equal(np.isnan(m.score), np.isnan(score))
    ok = ~np.isnan(score)
    np.testing.assert_allclose(m.score[ok], score[ok], rtol=1e-9, atol=1e-12)
    if direction is not None:
        np.testing.assert_array_equal(m.direction, direction)


def diagonal_matrix(n_map, n_query, rows_of_query, rng, noise=0.3):
    """Low cost where map row == rows_of_query[q], random elsewhere."""
    D = 1.0 + noise * rng.random((n_map, n_query))
    for q, r in enumerate(rows_of_query):
        if 0 <= r < n_map:
            D[int(r), q] = noise * rng.random()
    return D


search_params = st.tuples(
    st.integers(1, 9),  # W
    st.sampled_from([0.5, 0.8, 1.0]),  # vmin
    st.sampled_from([1.0, 1.2, 1.5]),  # vmax
    st.integers(0, 7),  # rwindow
    st.sampled_from(["forward", "backward", "both"]),
    st.booleans(),  # causal
)


@settings(max_examples=60, deadline=None)
@given(
    DD=arrays(
        np.float64,
        st.tuples(st.integers(1, 24), st.integers(1, 24)),
        elements=st.floats(0, 10, allow_nan=False),
    ),
    params=search_params,
)
def test_exact_equals_literal_loop_on_random_matrices(DD, params):
    W, vmin, vmax, rwindow, direction, causal = params
    search = dict(W=W, vmin=vmin, vmax=vmax, rwindow=rwindow, direction=direction, causal=causal)
    if 2 * (rwindow // 2) >= len(DD):  # the window can cover the map: no score
        with pytest.raises(InputError, match=f"rwindow = {rwindow}: the rows excluded"):
            sequence_search(DD, **search)
        return
    m = sequence_search(DD, **search)
    index, score, dirs = search_loop(DD, W, vmin, vmax, rwindow, direction, causal)
    assert_same(m, index, score, dirs)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), W=st.integers(2, 30), rwindow=st.integers(0, 20))
def test_exact_forward_equals_numpy_shift_and_add(seed, W, rwindow):
    rng = np.random.default_rng(seed)
    DD = enhance_contrast(rng.random((120, 90)), R=10)
    m = sequence_search(DD, W=W, rwindow=rwindow, direction="forward")
    index, score = search_shift_add(DD, W=W, rwindow=rwindow)
    assert_same(m, index, score)


def test_exact_equals_references_on_structured_matrix():
    rng = np.random.default_rng(3)
    rows = np.round(np.linspace(40, 200, 150)).astype(int)  # speed ~1.07 rows per scan
    DD = enhance_contrast(diagonal_matrix(260, 150, rows, rng), R=10)
    m = sequence_search(DD, W=10, direction="forward")
    assert_same(m, *search_shift_add(DD, W=10))
    for direction in ("backward", "both"):
        for causal in (False, True):
            m = sequence_search(DD, W=6, direction=direction, causal=causal)
            assert_same(m, *search_loop(DD, 6, 0.8, 1.2, 10, direction, causal))


def test_forward_search_finds_a_forward_traversal():
    rng = np.random.default_rng(0)
    rows = 30 + np.arange(100)
    DD = enhance_contrast(diagonal_matrix(200, 100, rows, rng), R=10)
    m = sequence_search(DD, W=10, direction="forward")
    valid = m.defined
    assert valid.sum() == 100 - 10
    np.testing.assert_array_equal(m.index[valid], rows[valid])
    assert (m.direction[valid] == 1).all()


def test_reverse_traversal_missed_by_forward_found_by_both():
    rng = np.random.default_rng(1)
    rows = 180 - np.arange(120)  # the query drives the map backwards
    DD = enhance_contrast(diagonal_matrix(220, 120, rows, rng), R=10)
    fwd = sequence_search(DD, W=10, direction="forward")
    both = sequence_search(DD, W=10, direction="both")
    valid = both.defined
    assert np.mean(np.abs(fwd.index[valid] - rows[valid]) <= 2) < 0.2
    np.testing.assert_array_equal(both.index[valid], rows[valid])
    assert (both.direction[valid] == -1).all()
    # the true reverse match is distinctive; the forward search's best guess is not
    assert np.nanmedian(both.score) < 0.5 * np.nanmedian(fwd.score)


def test_both_finds_forward_and_backward_stretches_of_one_query():
    rng = np.random.default_rng(2)
    rows = np.concatenate([20 + np.arange(80), 250 - np.arange(80)])
    DD = enhance_contrast(diagonal_matrix(300, 160, rows, rng), R=10)
    m = sequence_search(DD, W=10, direction="both")
    inner = np.r_[10:70, 90:150]  # away from the switch, whose windows mix both
    np.testing.assert_array_equal(m.index[inner], rows[inner])
    np.testing.assert_array_equal(m.direction[inner], np.where(inner < 80, 1, -1))


def test_causal_index_is_the_row_at_the_query_column():
    rng = np.random.default_rng(4)
    rows = 10 + np.arange(90)
    DD = enhance_contrast(diagonal_matrix(150, 90, rows, rng), R=10)
    m = sequence_search(DD, W=10, direction="both", causal=True)
    assert not m.defined[:10].any() and m.defined[10:].all()
    np.testing.assert_array_equal(m.index[10:], rows[10:])


def test_w_is_made_even():
    rng = np.random.default_rng(5)
    DD = rng.random((60, 40))
    a = sequence_search(DD, W=7, direction="forward")
    b = sequence_search(DD, W=8, direction="forward")
    assert_same(a, b.index, b.score, b.direction)


def test_offsets_are_the_floors_of_k_times_v():
    offsets = trajectory_offsets(10, 0.8, 1.2)
    assert offsets.shape == (5, 11)
    np.testing.assert_array_equal(offsets[0], [0, 0, 1, 2, 3, 4, 4, 5, 6, 7, 8])
    np.testing.assert_array_equal(offsets[2], np.arange(11))
    np.testing.assert_array_equal(offsets[4], [0, 1, 2, 3, 4, 6, 7, 8, 9, 10, 12])


@pytest.mark.parametrize("causal", [False, True])
def test_fewer_queries_than_the_window_gives_no_match(causal):
    m = sequence_search(np.random.default_rng(0).random((30, 10)), W=10, causal=causal)
    assert len(m) == 10
    assert (m.index == -1).all() and np.isnan(m.score).all() and (m.direction == 0).all()


def test_map_shorter_than_every_trajectory_gives_no_match():
    DD = np.random.default_rng(0).random((5, 40))
    m = sequence_search(DD, W=10, rwindow=4, direction="forward")
    assert (m.index == -1).all() and np.isnan(m.score).all()


def test_an_exclusion_window_that_can_cover_the_map_is_refused():
    DD = np.random.default_rng(0).random((3, 20))
    for rwindow in (4, 20, 10**6):
        with pytest.raises(InputError, match=f"rwindow = {rwindow}: .* cover the map's 3 rows"):
            sequence_search(DD, W=2, vmin=0.5, vmax=1.0, rwindow=rwindow, direction="both")
    m = sequence_search(DD, W=2, vmin=0.5, vmax=1.0, rwindow=3, direction="both")
    assert m.defined[1:-1].all() and np.isfinite(m.score[m.defined]).all()


def test_constant_matrix_scores_one():
    m = sequence_search(np.zeros((50, 30)), W=6, direction="both")
    assert m.defined.sum() == 30 - 6
    np.testing.assert_array_equal(m.score[m.defined], 1.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_is_rejected(bad):
    DD = np.ones((20, 20))
    DD[3, 4] = bad
    with pytest.raises(InputError, match=r"DD contains NaN or inf \(first at \[3, 4\]"):
        sequence_search(DD)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"W": 0}, "W must be >= 1"),
        ({"W": 2.5}, "W must be an integer"),
        ({"vmin": 1.5, "vmax": 1.0}, "vmin <= vmax"),
        ({"vmin": -0.1}, "0 <= vmin"),
        ({"rwindow": -1}, "rwindow must be >= 0"),
        ({"direction": "sideways"}, "sideways"),
        ({"method": "magic"}, "magic"),
        ({"method": "lines", "n_velocities": 0}, "n_velocities must be >= 1"),
    ],
)
def test_bad_parameters_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sequence_search(np.ones((20, 20)), **kwargs)


@pytest.mark.parametrize("shape", [(0, 5), (5, 0), (5,), (2, 2, 2)])
def test_bad_shapes_are_rejected(shape):
    with pytest.raises(InputError, match="DD"):
        sequence_search(np.ones(shape))


# --- the W-independent "lines" method -------------------------------------------------


@pytest.mark.parametrize("direction", ["forward", "backward", "both"])
@pytest.mark.parametrize("causal", [False, True])
def test_lines_with_unit_speed_equals_exact(direction, causal):
    # With vmin = vmax = 1 both methods follow the same diagonals.
    rng = np.random.default_rng(7)
    DD = rng.random((80, 70))
    exact = sequence_search(DD, W=10, vmin=1.0, vmax=1.0, direction=direction, causal=causal)
    lines = sequence_search(
        DD,
        W=10,
        vmin=1.0,
        vmax=1.0,
        direction=direction,
        causal=causal,
        method="lines",
        n_velocities=1,
    )
    assert_same(lines, exact.index, exact.score, exact.direction)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(5, 30), st.integers(5, 40)),
    W=st.integers(1, 8),
    n_velocities=st.integers(1, 4),
    direction=st.sampled_from(["forward", "backward", "both"]),
    causal=st.booleans(),
)
def test_lines_equals_literal_line_sums(seed, shape, W, n_velocities, direction, causal):
    DD = np.random.default_rng(seed).random(shape)
    m = sequence_search(
        DD,
        W=W,
        vmin=0.7,
        vmax=1.3,
        rwindow=4,
        direction=direction,
        causal=causal,
        method="lines",
        n_velocities=n_velocities,
    )
    slopes = np.unique(np.linspace(0.7, 1.3, n_velocities))
    assert_same(m, *search_lines_loop(DD, W, slopes, 4, direction, causal))


def test_lines_match_exact_on_a_structured_matrix():
    rng = np.random.default_rng(8)
    speed = 1.0 + 0.15 * np.sin(np.arange(400) / 40.0)
    rows = np.concatenate([50 + np.cumsum(speed[:250]), 430 - np.cumsum(speed[250:])])
    DD = enhance_contrast(diagonal_matrix(500, 400, np.round(rows).astype(int), rng), R=10)
    exact = sequence_search(DD, W=30, direction="both")
    lines = sequence_search(DD, W=30, direction="both", method="lines", n_velocities=5)
    both = exact.defined & lines.defined
    assert both.sum() > 300
    agree = np.abs(exact.index[both] - lines.index[both]) <= 2
    assert agree.mean() > 0.95


@pytest.mark.parametrize("direction", ["forward", "backward", "both"])
@pytest.mark.parametrize("causal", [False, True])
def test_trajectory_costs_are_the_searched_profiles(direction, causal):
    rng = np.random.default_rng(11)
    DD = rng.random((30, 25))
    W, h = 6, 3
    costs = trajectory_costs(DD, W=W, vmin=0.5, vmax=1.5, direction=direction, causal=causal)
    assert costs.shape == DD.shape
    defined = np.arange(25) >= W if causal else (np.arange(25) >= h) & (np.arange(25) < 25 - h)
    assert np.isnan(costs[:, ~defined]).all() and not np.isnan(costs[:, defined]).any()
    offsets = trajectory_offsets(W, 0.5, 1.5)
    for q in np.flatnonzero(defined)[::4]:
        for r in range(30):
            best = np.inf
            for o in offsets:
                for sign in {"forward": [1], "backward": [-1], "both": [1, -1]}[direction]:
                    if causal:
                        rows = r - sign * o[-1] + sign * o
                    elif direction == "both":
                        rows = r - sign * h + sign * o
                    else:
                        rows = r + sign * o
                    if rows.min() >= 0 and rows.max() < 30:
                        cols = np.arange(q - W, q + 1) if causal else np.arange(q - h, q + h + 1)
                        best = min(best, DD[rows, cols].sum())
            assert costs[r, q] == pytest.approx(best, rel=1e-12) or best == costs[r, q] == np.inf
    m = sequence_search(DD, W=W, vmin=0.5, vmax=1.5, direction=direction, causal=causal)
    shift = 0 if causal or direction == "both" else (h if direction == "forward" else -h)
    q = np.flatnonzero(m.defined)
    np.testing.assert_array_equal(
        m.index[q], np.clip(np.argmin(costs[:, q], axis=0) + shift, 0, 29)
    )
