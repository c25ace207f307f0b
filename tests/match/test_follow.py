"""The speed-following search (``method="follow"``): its dynamic programme against a
literal enumeration of every admissible path, its matches under stops and speed changes,
and its settings."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from reference import follow_costs_loop, select_row

from lookaround.core.errors import InputError
from lookaround.match import SearchConfig, enhance_contrast, sequence_search, trajectory_costs
from lookaround.match.pipeline import search_difference
from lookaround.match.registry import SEARCHES, default_searches, is_sequence_search


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_map=st.integers(1, 8),
    n_query=st.integers(1, 9),
    W=st.integers(1, 4),
    max_step=st.integers(1, 3),
    penalty=st.sampled_from([0.0, 0.25, 2.0]),
    direction=st.sampled_from(["forward", "backward", "both"]),
    causal=st.booleans(),
    rwindow=st.integers(0, 5),
    partial=st.booleans(),
)
def test_programme_equals_enumeration_of_every_path(
    seed, n_map, n_query, W, max_step, penalty, direction, causal, rwindow, partial
):
    """Costs equal the literal minimum over every admissible path; the match is the
    selection rule over those costs, the reported row the path's row at the query."""
    assume(2 * (rwindow // 2) < n_map)  # a wider rwindow is refused (test_settings.py)
    DD = np.random.default_rng(seed).random((n_map, n_query))
    s = SearchConfig(
        W=W,
        method="follow",
        max_step=max_step,
        step_penalty=penalty,
        direction=direction,
        causal=causal,
        rwindow=rwindow,
        partial=partial,
    )
    ref = follow_costs_loop(DD, W, max_step, penalty, direction, causal, partial)
    costs = trajectory_costs(DD, s)
    np.testing.assert_allclose(costs, ref, rtol=1e-12, atol=0, equal_nan=True)
    m = sequence_search(DD, s)
    for q in range(n_query):
        if np.isnan(ref[:, q]).all():
            assert m.index[q] == -1 and np.isnan(m.score[q]) and m.direction[q] == 0
            continue
        row, score = select_row(costs[:, q], s.rwindow)
        assert m.index[q] == row
        np.testing.assert_equal(m.score[q], score)


def stop_and_go(rng, noise=0.3):
    """A map driven at one row per scan and a query that stops, crawls and hurries:
    ``(D, true rows of the query, mask of its columns inside stops)``."""
    parts = [
        np.arange(0, 60),  # moving
        np.full(40, 60),  # a 40-scan stop
        np.arange(60, 120),
        np.repeat(np.arange(120, 150), 2),  # half speed: a map row for two scans
        np.arange(150, 210, 2),  # double speed (the map stopped or crawled)
        np.full(25, 210),  # a 25-scan stop
        np.arange(210, 260),
    ]
    rows = np.concatenate(parts)
    stopped = np.zeros(len(rows), dtype=bool)
    stopped[60:100] = True
    stopped[60 + 40 + 60 + 60 + 30 : 60 + 40 + 60 + 60 + 30 + 25] = True
    n_map = 270
    D = 1.0 + noise * rng.random((n_map, len(rows)))
    D[rows, np.arange(len(rows))] = noise * rng.random(len(rows))
    return D, rows, stopped


@pytest.mark.parametrize("causal", [False, True])
@pytest.mark.parametrize("direction", ["forward", "both"])
def test_stops_of_known_length_defeat_constant_speed_and_are_followed(direction, causal):
    D, rows, stopped = stop_and_go(np.random.default_rng(3))
    DD = enhance_contrast(D, R=10)
    s = SearchConfig(W=20, R=10, direction=direction, causal=causal)
    constant = sequence_search(DD, s)
    follow = sequence_search(DD, s.replace(method="follow"))
    defined = follow.defined
    assert defined.sum() == len(rows) - 20
    np.testing.assert_array_equal(follow.index[defined], rows[defined])
    assert (follow.direction[defined] == 1).all()
    inside = stopped & constant.defined
    wrong = np.abs(constant.index[inside] - rows[inside]) > 2
    assert wrong.mean() > 0.3  # the constant-speed search loses the stopped vehicle


def test_the_registered_search_enhances_along_the_query_too_so_hub_rows_lose():
    """A map row low in every column (a "hub") wins every stop-shaped path under the row
    enhancement alone; the registered search's second enhancement, along the query,
    removes it."""
    rng = np.random.default_rng(5)
    rows = np.arange(20, 120)
    D = 1.0 + 0.3 * rng.random((150, 100))
    D[rows, np.arange(100)] = 0.3 * rng.random(100)
    D[5] = 0.2  # the hub: close to every query scan
    s = SearchConfig(W=20, R=10, direction="forward")
    rows_only = sequence_search(enhance_contrast(D, R=10), s.replace(method="follow"))
    assert (rows_only.index[rows_only.defined] == 5).mean() > 0.2
    both = search_difference(D, s, "seqslam-follow")
    assert not (both.index[both.defined] == 5).any()

    def right(m):
        return np.mean(np.abs(m.index[m.defined] - rows[m.defined]) <= 2)

    assert right(both) > right(rows_only) + 0.2


def test_a_stretch_driven_the_other_way_is_followed_backward():
    rng = np.random.default_rng(4)
    rows = np.concatenate([np.arange(0, 80), np.full(30, 80), np.arange(80, 20, -1)])
    D = 1.0 + 0.3 * rng.random((100, len(rows)))
    D[rows, np.arange(len(rows))] = 0.3 * rng.random(len(rows))
    m = sequence_search(enhance_contrast(D, R=10), W=10, method="follow", direction="both")
    back = (np.arange(len(rows)) >= 80 + 30 + 5) & m.defined
    assert (m.direction[back] == -1).all()
    np.testing.assert_array_equal(m.index[m.defined], rows[m.defined])


def test_step_penalty_prefers_steady_paths():
    """A path that changes its move pays for it: with a penalty larger than any saving the
    cheapest path is the steady one."""
    DD = np.ones((6, 5))
    DD[[0, 1, 2, 3, 4], range(5)] = 0.5  # steady: one row per scan, 2.5
    DD[2, 1] = 0.1  # rows 0, 2, 2, 3, 4 (moves 2, 0, 1, 1): 2.1 and two changes
    free = trajectory_costs(DD, W=4, method="follow", direction="forward", causal=True)
    steep = trajectory_costs(
        DD, W=4, method="follow", direction="forward", causal=True, step_penalty=10.0
    )
    assert free[4, 4] == pytest.approx(2.1)
    assert steep[4, 4] == pytest.approx(2.5)
    some = trajectory_costs(
        DD, W=4, method="follow", direction="forward", causal=True, step_penalty=0.1
    )
    assert some[4, 4] == pytest.approx(2.3)


def test_follow_searches_are_sequence_searches_run_by_name_only():
    for name in ("seqslam-follow", "lay-follow"):
        assert is_sequence_search(name) and name not in default_searches()
    assert SEARCHES["lay-follow"].direction == "both"
    with pytest.raises(InputError, match="needs settings"):
        search_difference(np.ones((5, 5)), None, "lay-follow")
    D = np.random.default_rng(0).random((40, 30))
    s = SearchConfig(W=6, R=5, direction="both")
    got = search_difference(D, s, "lay-follow")
    rows = enhance_contrast(D, R=5)
    both = np.ascontiguousarray(enhance_contrast(np.ascontiguousarray(rows.T), R=5).T)
    want = sequence_search(both, s.replace(method="follow"))
    np.testing.assert_array_equal(got.index, want.index)
    np.testing.assert_array_equal(got.score, want.score)


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"max_step": 0}, "max_step must be >= 1"),
        ({"step_penalty": -1.0}, "step_penalty must be finite and >= 0"),
        ({"step_penalty": np.nan}, "step_penalty must be finite and >= 0"),
        ({"step_penalty": "steep"}, "step_penalty must be finite and >= 0, got 'steep'"),
    ],
)
def test_bad_follow_settings_are_named(fields, message):
    with pytest.raises(InputError, match=message):
        SearchConfig(method="follow", **fields)


def test_a_path_may_stay_on_one_row_so_a_tiny_map_fits():
    SearchConfig(W=20, R=2, method="follow", rwindow=1).check_fits(2, 21)
    with pytest.raises(InputError, match="slowest trajectory"):
        SearchConfig(W=20, R=2, rwindow=1).check_fits(2, 21)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_map=st.integers(3, 20),
    n_query=st.integers(1, 20),
    W=st.integers(1, 8),
    direction=st.sampled_from(["forward", "backward", "both"]),
    causal=st.booleans(),
)
def test_partial_windows_sum_the_trajectories_over_the_columns_they_have(
    seed, n_map, n_query, W, direction, causal
):
    """The exact search with ``partial``: every column has a profile, the same trajectories
    summed over the window's columns inside the matrix; full windows are unchanged."""
    DD = np.random.default_rng(seed).random((n_map, n_query))
    s = SearchConfig(
        W=W, vmin=0.5, vmax=1.5, direction=direction, causal=causal, rwindow=min(10, n_map - 1)
    )
    full = trajectory_costs(DD, s)
    part = trajectory_costs(DD, s.replace(partial=True))
    assert not np.isnan(part).any()
    has_full = ~np.isnan(full[0])
    np.testing.assert_array_equal(part[:, has_full], full[:, has_full])
    offsets = s.anchor_offsets()
    first_step = -s.W if causal else -s.half
    for q in np.flatnonzero(~has_full):
        columns = q + first_step + np.arange(s.W + 1)
        used = (columns >= 0) & (columns < n_query)
        ref = np.full(n_map, np.inf)
        for r in range(n_map):
            for rows in r + offsets.reshape(-1, s.W + 1):
                if rows[used].min() >= 0 and rows[used].max() < n_map:
                    ref[r] = min(ref[r], DD[rows[used], columns[used]].sum())
        np.testing.assert_allclose(part[:, q], ref, rtol=1e-12)
    m = sequence_search(DD, s.replace(partial=True))
    # every column with an admissible trajectory inside the map is matched
    np.testing.assert_array_equal(m.defined, np.isfinite(part).any(axis=0))


def test_partial_windows_are_refused_by_the_lines_method_and_loosen_the_fit():
    with pytest.raises(InputError, match="partial windows need method"):
        SearchConfig(method="lines", partial=True)
    SearchConfig(W=20, R=2, partial=True).check_fits(40, 5)
    with pytest.raises(InputError, match="a window is W \\+ 1"):
        SearchConfig(W=20, R=2).check_fits(40, 5)
