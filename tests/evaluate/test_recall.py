"""Recall@N against known answers and a literal ranking loop."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lookaround.core.errors import InputError
from lookaround.evaluate import recall_at_1_of_matches, recall_at_n
from lookaround.match import Matches


def hand_made_pair():
    """Five map scans 10 m apart on a line; four queries, the answer known for each N.

    Query 0 sits at map scan 0, its nearest descriptor: a hit from N = 1.
    Query 1 sits at map scan 4 (true scans 3, 4); scans 0 and 1 are nearer in descriptor
    space, scan 4 ranks third: a hit from N = 3.
    Query 2 sits at map scan 2 (true scans 1-3); scans 0 and 4 are nearer, scan 1 ranks
    third: a hit from N = 3.
    Query 3 is 100 m from every map scan: not eligible, never counted.
    """
    map_xy = np.column_stack([np.arange(5) * 10.0, np.zeros(5)])
    query_xy = np.array([[0.0, 0.0], [40.0, 0.0], [20.0, 0.0], [20.0, 100.0]])
    D = np.array(
        [
            # q0   q1   q2   q3
            [0.1, 0.1, 0.1, 0.5],
            [0.5, 0.2, 0.9, 0.5],
            [0.6, 0.9, 0.95, 0.5],
            [0.7, 0.9, 0.99, 0.5],
            [0.8, 0.3, 0.2, 0.5],
        ]
    )
    return D, map_xy, query_xy


def test_known_answers():
    D, map_xy, query_xy = hand_made_pair()
    got = recall_at_n(D, map_xy, query_xy, radius=15.0, ns=(1, 2, 3, 4, 25))
    assert got == {1: 1 / 3, 2: 1 / 3, 3: 3 / 3, 4: 1.0, 25: 1.0}


def test_ties_rank_the_lower_row_first():
    map_xy = np.array([[0.0, 0.0], [100.0, 0.0]])
    query_xy = np.array([[100.0, 0.0]])
    D = np.array([[1.0], [1.0]])  # tie: row 0 (wrong) ranks ahead of row 1 (right)
    assert recall_at_n(D, map_xy, query_xy, 15.0, ns=(1, 2)) == {1: 0.0, 2: 1.0}


def test_no_eligible_query_gives_nan():
    got = recall_at_n(np.ones((2, 1)), np.zeros((2, 2)), np.array([[99.0, 0.0]]), 15.0)
    assert all(np.isnan(v) for v in got.values())


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), n_map=st.integers(1, 12), n_query=st.integers(1, 8),
       levels=st.integers(1, 4))  # fmt: skip
def test_equals_a_literal_ranking(seed, n_map, n_query, levels):
    rng = np.random.default_rng(seed)
    D = rng.integers(0, levels, size=(n_map, n_query)).astype(float)  # many ties
    map_xy = rng.uniform(0, 60, size=(n_map, 2))
    query_xy = rng.uniform(0, 60, size=(n_query, 2))
    ns = (1, 2, 5, 25)
    got = recall_at_n(D, map_xy, query_xy, 15.0, ns=ns)
    hits = {n: [] for n in ns}
    for q in range(n_query):
        near = [np.hypot(*(map_xy[i] - query_xy[q])) <= 15.0 for i in range(n_map)]
        if not any(near):
            continue
        order = sorted(range(n_map), key=lambda i: (D[i, q], i))
        first = min(k for k, i in enumerate(order) if near[i])
        for n in ns:
            hits[n].append(first < n)
    for n in ns:
        expected = float(np.mean(hits[n])) if hits[n] else float("nan")
        assert got[n] == pytest.approx(expected, nan_ok=True)


def test_recall_at_1_of_matches():
    D, map_xy, query_xy = hand_made_pair()
    m = Matches(
        index=np.array([0, 2, -1, 4]),  # right, wrong, none, ineligible
        score=np.zeros(4),
        direction=np.array([1, 1, 0, 1], dtype=np.int8),
    )
    assert recall_at_1_of_matches(m, map_xy, query_xy, 15.0) == pytest.approx(1 / 3)


def test_bad_inputs_are_named():
    D, map_xy, query_xy = hand_made_pair()
    with pytest.raises(InputError, match=r"D is \(5, 4\) but map_xy has 4"):
        recall_at_n(D, map_xy[:4], query_xy, 15.0)
    with pytest.raises(InputError, match=r"ns\[1\] must be >= 1"):
        recall_at_n(D, map_xy, query_xy, 15.0, ns=(1, 0))
    with pytest.raises(InputError, match="D contains NaN"):
        recall_at_n(np.full((5, 4), np.nan), map_xy, query_xy, 15.0)
    bad = Matches(np.array([9, 0, 0, 0]), np.zeros(4), np.ones(4, dtype=np.int8))
    with pytest.raises(InputError, match="map row 9"):
        recall_at_1_of_matches(bad, map_xy, query_xy, 15.0)
