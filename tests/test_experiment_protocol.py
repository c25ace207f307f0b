"""The teach-and-repeat protocol: map, queries, tuning pairs, test portions."""

from __future__ import annotations

import numpy as np
import pytest

from lookaround.errors import InputError
from lookaround.experiment.protocol import (
    choose_map,
    choose_tuning_pairs,
    cut_test_portion,
    final_pairs,
    query_traversals,
    region_portion,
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
