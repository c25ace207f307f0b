"""The teach-and-repeat protocol: map, queries, tuning pairs, test portions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lookaround.errors import InputError
from lookaround.experiment.protocol import (
    choose_map,
    choose_tuning_pairs,
    cut_test_portion,
    final_pairs,
    query_traversals,
    region_portion,
    spaced_rows,
    time_portion,
)


def test_map_is_first_traversal_not_used_for_training():
    assert choose_map(6, training=[0, 1]) == 2
    assert choose_map(6, training=[1, 3]) == 0
    assert choose_map(6, training=[1], map_index=4) == 4
    with pytest.raises(InputError, match="training"):
        choose_map(6, training=[1], map_index=1)
    with pytest.raises(InputError, match="no map"):
        choose_map(2, training=[0, 1])


def test_queries_are_all_but_map_and_training():
    assert query_traversals(6, training=[0, 1], map_index=2) == [3, 4, 5]


def test_tuning_pairs_are_seeded_and_excluded_from_the_final_pairs():
    queries = list(range(3, 32))  # 32 traversals, 2 training, 1 map: 29 queries as the paper
    tuning = choose_tuning_pairs(queries, 2, seed=7)
    assert tuning == choose_tuning_pairs(queries, 2, seed=7)
    assert len(set(tuning)) == 2 and set(tuning) <= set(queries) and tuning == sorted(tuning)
    final = final_pairs(queries, tuning)
    assert len(final) == 27 and not set(final) & set(tuning)
    assert sorted(final + tuning) == queries
    draws = {tuple(choose_tuning_pairs(queries, 2, seed=s)) for s in range(20)}
    assert len(draws) > 1  # the seed matters
    with pytest.raises(InputError, match="at least one"):
        choose_tuning_pairs([3, 4], 2, seed=0)


def test_time_portions_cut_by_fraction_of_duration():
    t = np.arange(11) * 100  # 0 .. 1000
    assert time_portion(t, 0.0, 0.5) == (0, 5)
    assert time_portion(t, 0.5, 1.0) == (5, 11)
    assert cut_test_portion(t, train=0.6, valid=0.1) == (7, 11)
    assert cut_test_portion(t, train=0.0, valid=0.0) == (0, 11)
    with pytest.raises(InputError):
        time_portion(t, 0.5, 0.5)


def test_region_portion_follows_the_map_whichever_way_a_traversal_drives():
    map_xy = np.column_stack([np.arange(100.0), np.zeros(100)])  # 0 .. 99 m along x
    map_test = cut_test_portion(np.arange(100), train=0.7, valid=0.0)
    assert map_test == (70, 100)
    backwards = map_xy[::-1] + [0.3, 1.0]  # the same road the other way, 1 m to the side
    rows = region_portion(map_xy, map_test, backwards)
    np.testing.assert_array_equal(rows, np.arange(0, 30))  # its first 30 scans, not its last
    forwards_slow = np.column_stack([np.arange(0, 100, 0.5) + 0.1, np.zeros(200)])
    np.testing.assert_array_equal(
        region_portion(map_xy, map_test, forwards_slow), np.arange(139, 200)
    )
    with pytest.raises(InputError, match="finite"):
        region_portion(map_xy, map_test, np.full((3, 2), np.nan))


def test_spaced_rows_drops_a_stop_and_keeps_the_driving():
    # 1 m steps, a stop of five scans at x = 3, then 1 m steps again
    x = np.r_[0.0, 1, 2, 3, 3, 3, 3, 3, 4, 5]
    xy = np.column_stack([x, np.zeros_like(x)])
    np.testing.assert_array_equal(spaced_rows(xy, 1.0), [0, 1, 2, 3, 8, 9])
    np.testing.assert_array_equal(spaced_rows(xy, 2.0), [0, 2, 8])
    np.testing.assert_array_equal(spaced_rows(xy, 0.0), np.arange(10))


def test_spaced_rows_never_keeps_unknown_positions():
    xy = np.array([[np.nan, 0], [0, 0], [np.nan, np.nan], [5, 0], [5, np.inf], [10, 0]])
    np.testing.assert_array_equal(spaced_rows(xy, 0.0), [1, 3, 5])
    np.testing.assert_array_equal(spaced_rows(xy, 6.0), [1, 5])


@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(st.floats(0, 5, allow_nan=False), min_size=1, max_size=60),
    spacing=st.floats(0, 8, allow_nan=False),
)
def test_spaced_rows_spacing_properties(steps, spacing):
    xy = np.column_stack([np.cumsum(steps), np.zeros(len(steps))])
    kept = spaced_rows(xy, spacing)
    assert kept[0] == 0 and (np.diff(kept) > 0).all()
    # kept rows are at least `spacing` apart, and every dropped row is closer than
    # `spacing` to the last row kept before it
    assert (np.diff(xy[kept, 0]) >= spacing).all()
    last = kept[np.searchsorted(kept, np.arange(len(xy)), side="right") - 1]
    dropped = np.setdiff1d(np.arange(len(xy)), kept)
    assert (xy[dropped, 0] - xy[last[dropped], 0] < spacing).all()


def test_spaced_rows_rejects_bad_input():
    with pytest.raises(InputError, match="min_spacing"):
        spaced_rows(np.zeros((3, 2)), -1.0)
    with pytest.raises(InputError, match="min_spacing"):
        spaced_rows(np.zeros((3, 2)), float("nan"))
    with pytest.raises(InputError, match=r"\(N, 2\)"):
        spaced_rows(np.zeros((3, 3)), 1.0)
