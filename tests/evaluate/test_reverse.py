"""Reverse-revisit metrics on hand-made tracks with known answers."""

import math

import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.evaluate.reverse import (
    opposed_headings,
    opposite_direction_recall,
    opposite_matches,
    reverse_revisits_of_ball_search,
    reverse_revisits_of_matches,
)
from lookaround.match import Matches

EAST, WEST = 0.0, math.pi


def out_and_back():
    """The map drives east along y = 0 (rows 0-9, x = 0..90 m), back west over the same
    places (rows 10-19, x = 90..0), then east along y = 500 (rows 20-24, x = 0..40).

    The query drives west along y = 0 (queries 0-4 at x = 90, 70, 50, 30, 10), then east
    along y = 500 (queries 5-6 at x = 0, 20: only same-direction map scans there), then
    far from the map (query 7).
    """
    east = np.column_stack([np.arange(10) * 10.0, np.zeros(10)])
    west = east[::-1]
    side = np.column_stack([np.arange(5) * 10.0, np.full(5, 500.0)])
    map_xy = np.vstack([east, west, side])
    map_heading = np.array([EAST] * 10 + [WEST] * 10 + [EAST] * 5)
    query_xy = np.array([[90.0, 0], [70, 0], [50, 0], [30, 0], [10, 0], [0, 500], [20, 500],
                         [0, 9000]])  # fmt: skip
    query_heading = np.array([WEST] * 5 + [EAST] * 3)
    return map_xy, map_heading, query_xy, query_heading


def matches(index, score):
    index = np.asarray(index, dtype=np.int64)
    return Matches(index, np.asarray(score, dtype=np.float64), np.zeros(len(index), np.int8))


def same_place(rows_of_x, x):
    return [rows_of_x[int(v)] for v in x]


EAST_ROW = {10 * k: k for k in range(10)}  # x -> the eastbound map row there
WEST_ROW = {10 * k: 19 - k for k in range(10)}  # x -> the westbound map row there
QUERY_X = (90, 70, 50, 30, 10)


def test_the_opposite_matches_are_the_map_scans_driven_the_other_way_within_the_radius():
    opposite = opposite_matches(*out_and_back(), radius=15.0)
    assert opposite.shape == (25, 8)
    for q, x in enumerate(QUERY_X):  # westbound queries: eastbound rows within 15 m
        assert set(np.flatnonzero(opposite[:, q])) == {
            k for k in range(10) if abs(10 * k - x) <= 15
        }
    assert not opposite[:, 5:].any()  # eastbound on an eastbound-only road; far away


def test_forward_matches_to_the_same_direction_count_as_wrong():
    """A forward search matches each westbound query to the westbound map scan at its
    place: the right place, the wrong direction; over the reverse revisits it scores 0."""
    opposite = opposite_matches(*out_and_back(), radius=15.0)
    forward = matches(same_place(WEST_ROW, QUERY_X) + [20, 22, -1], [0.1] * 7 + [np.nan])
    got = reverse_revisits_of_matches(forward, opposite)
    assert (got.n_queries, got.recall, got.auc) == (5, 0.0, 0.0)


def test_mirrored_matches_to_the_opposite_direction_count_as_right():
    opposite = opposite_matches(*out_and_back(), radius=15.0)
    mirrored = matches(same_place(EAST_ROW, QUERY_X) + [20, 22, -1], [0.1] * 7 + [np.nan])
    got = reverse_revisits_of_matches(mirrored, opposite)
    assert (got.n_queries, got.recall, got.auc) == (5, 1.0, 1.0)


def test_a_mixed_search_has_the_hand_computed_recall_and_auc():
    """Queries 0, 1 matched the opposite way (scores 0.1, 0.3), query 2 the same way (0.2),
    query 3 unmatched, query 4 far off (0.4). Sorted: right, wrong, right, wrong; 5
    positives: points (R, P) = (0.2, 1), (0.2, 1/2), (0.4, 2/3), (0.4, 1/2)."""
    opposite = opposite_matches(*out_and_back(), radius=15.0)
    index = [
        EAST_ROW[90],
        EAST_ROW[70],
        WEST_ROW[50],
        -1,
        EAST_ROW[90],
        20,
        22,
        -1,
    ]  # q4: 80 m off
    got = reverse_revisits_of_matches(matches(index, [0.1, 0.3, 0.2, np.nan, 0.4, 0, 0, 0]),
                                      opposite)  # fmt: skip
    expected_auc = 0.2 * 1.0 + 0.2 * (0.5 + 2 / 3) / 2
    assert got.n_queries == 5 and got.recall == pytest.approx(2 / 5)
    assert got.auc == pytest.approx(expected_auc)


def test_no_reverse_revisit_gives_undefined_metrics():
    map_xy, _, query_xy, _ = out_and_back()
    heading_east = np.zeros(len(map_xy)), np.zeros(len(query_xy))
    opposite = opposite_matches(map_xy, heading_east[0], query_xy, heading_east[1], 15.0)
    got = reverse_revisits_of_matches(matches([0] * 8, [0.1] * 8), opposite)
    assert got.n_queries == 0 and not got.defined
    assert math.isnan(got.recall) and math.isnan(got.auc)


def test_nan_headings_are_never_opposite():
    map_xy, map_heading, query_xy, query_heading = out_and_back()
    query_heading[:] = np.nan
    assert not opposite_matches(map_xy, map_heading, query_xy, query_heading, 15.0).any()


def test_the_ball_search_counts_only_opposite_pairs_of_the_reverse_queries():
    """Two map scans at one place, driven east (row 0) and west (row 1); query 0 drives west
    there, query 1 east at a place only driven east (row 2)."""
    map_xy = np.array([[0.0, 0.0], [0.0, 0.0], [300.0, 0.0]])
    map_heading = np.array([EAST, WEST, EAST])
    query_xy = np.array([[0.0, 0.0], [300.0, 0.0]])
    opposite = opposite_matches(map_xy, map_heading, query_xy, np.array([WEST, EAST]), 15.0)
    assert opposite.tolist() == [[True, False], [False, False], [False, False]]
    # query 0: the same-direction row 1 is nearest in descriptors, the opposite row 0 next
    D = np.array([[0.2, 0.9], [0.1, 0.9], [0.8, 0.0]])
    got = reverse_revisits_of_ball_search(D, opposite)
    # top match row 1: wrong; ball search over column 0: 0.1 wrong, 0.2 right, 0.8 wrong:
    # points (R, P) = (0, 0), (1, 1/2), (1, 1/3); AUC = the trapezoid 0 -> 1 from 0 to 1/2
    assert (got.n_queries, got.recall) == (1, 0.0)
    assert got.auc == pytest.approx(0.25)
    D[0, 0] = 0.05  # now the opposite row is nearest: top match right, AUC 1
    got = reverse_revisits_of_ball_search(D, opposite)
    assert (got.recall, got.auc) == (1.0, 1.0)


def test_opposite_direction_recall_looks_only_among_the_map_scans_driven_the_other_way():
    """The westbound queries 0-4 of :func:`out_and_back`: a same-direction map pass (the
    westbound rows) lies at each place too, and plain NN prefers it; among the eastbound
    rows, the nearest in descriptors decides."""
    map_xy, map_heading, query_xy, query_heading = out_and_back()
    opposite = opposite_matches(map_xy, map_heading, query_xy, query_heading, 15.0)
    opposed = opposed_headings(map_heading, query_heading)
    assert opposed.shape == (25, 8) and not (opposite & ~opposed).any()
    D = np.ones((25, 8))
    for q, x in enumerate(QUERY_X):
        D[WEST_ROW[x], q] = 0.1  # the same-direction pass: plain NN's top match
        D[EAST_ROW[x], q] = 0.2  # the opposite pass at the same place
    D[EAST_ROW[10], 4] = 0.9  # query 4: an eastbound row far away is nearer than its own
    D[EAST_ROW[90], 4] = 0.3
    assert opposite_direction_recall(D, opposite, opposed) == pytest.approx(4 / 5)
    got = reverse_revisits_of_ball_search(D, opposite, opposed)
    assert (got.n_queries, got.recall) == (5, 0.0)  # NN always finds the westbound pass
    assert got.opposite_recall == pytest.approx(4 / 5)
    assert math.isnan(reverse_revisits_of_ball_search(D, opposite).opposite_recall)
    assert math.isnan(opposite_direction_recall(D, np.zeros_like(opposite), opposed))
    with pytest.raises(InputError, match="not the same pair"):
        opposite_direction_recall(D, opposite, np.zeros_like(opposed))
    with pytest.raises(InputError, match="opposed"):
        opposite_direction_recall(D, opposite, opposed[:3])


@pytest.mark.parametrize(
    "call, argument",
    [
        (lambda m, mh, q, qh: opposite_matches(m, mh[:3], q, qh, 15.0), "map_heading"),
        (
            lambda m, mh, q, qh: opposite_matches(m, mh, q, np.full_like(qh, np.inf), 15.0),
            "query_heading",
        ),
        (lambda m, mh, q, qh: opposite_matches(m, mh, q, qh, -1.0), "radius"),
        (
            lambda m, mh, q, qh: reverse_revisits_of_matches(
                matches([0], [0.1]), opposite_matches(m, mh, q, qh, 15.0)
            ),
            "matches has 1 queries",
        ),
        (
            lambda m, mh, q, qh: reverse_revisits_of_ball_search(
                np.zeros((2, 2)), opposite_matches(m, mh, q, qh, 15.0)
            ),
            "D has shape",
        ),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(InputError, match=argument):
        call(*out_and_back())
