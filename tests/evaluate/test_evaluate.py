import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.evaluate import evaluate_ball_search, evaluate_matches
from lookaround.match import Matches, nearest_neighbour

MAP_XY = np.stack([np.arange(0.0, 100.0, 10.0), np.zeros(10)], axis=1)  # x = 0, 10, ..., 90


def matches(index, score):
    index = np.asarray(index)
    return Matches(
        index=index,
        score=np.asarray(score, float),
        direction=np.where(index >= 0, 1, 0).astype(np.int8),
    )


def test_per_query_correctness_and_recall_denominator():
    query_xy = np.array([[0.0, 3.0], [41.0, 0.0], [70.0, 0.0], [500.0, 0.0], [20.0, 0.0]])
    m = matches([0, 2, 7, 3, -1], [0.1, 0.2, 0.3, 0.4, np.nan])
    e = evaluate_matches(m, MAP_XY, query_xy, radius=15.0)
    # q1 matched x=20 but sits at x=41 (21 m away); q3 has no map position within 15 m
    np.testing.assert_array_equal(e.correct, [True, False, True, False, False])
    assert e.curve.n_positives == 4  # q0, q1, q2, q4
    np.testing.assert_allclose(e.curve.precision, [1, 1 / 2, 2 / 3, 2 / 4])
    np.testing.assert_allclose(e.curve.recall, [1 / 4, 1 / 4, 2 / 4, 2 / 4])


def test_radius_changes_correctness():
    query_xy = np.array([[0.0, 12.0]])
    m = matches([0], [1.0])
    assert evaluate_matches(m, MAP_XY, query_xy, radius=15).correct[0]
    with pytest.raises(InputError, match="no query position lies within radius=10"):
        evaluate_matches(m, MAP_XY, query_xy, radius=10)


def test_nearest_neighbour_and_ball_search():
    D = np.array([[0.1, 0.9], [0.5, 0.2], [0.3, 0.4]])
    nn = nearest_neighbour(D)
    np.testing.assert_array_equal(nn.index, [0, 1])
    np.testing.assert_allclose(nn.score, [0.1, 0.2])
    map_xy = np.array([[0.0, 0], [100, 0], [5, 0]])
    query_xy = np.array([[0.0, 0], [100, 0]])
    e = evaluate_ball_search(D, map_xy, query_xy, radius=15)
    # positives: (0,0), (2,0), (1,1); sorted pairs 0.1 T, 0.2 T, 0.3 T, 0.4 F, 0.5 F, 0.9 F
    assert e.curve.n_positives == 3
    np.testing.assert_allclose(e.curve.precision, [1, 1, 1, 3 / 4, 3 / 5, 3 / 6])
    np.testing.assert_allclose(e.curve.recall, [1 / 3, 2 / 3, 1, 1, 1, 1])
    assert e.summary.auc == pytest.approx(1.0)


def test_mismatched_lengths_and_indices_are_named():
    with pytest.raises(InputError, match="matches has 2 queries but query_xy has 3"):
        evaluate_matches(matches([0, 1], [1, 2]), MAP_XY, np.zeros((3, 2)))
    with pytest.raises(InputError, match="map row 12 but map_xy has 10"):
        evaluate_matches(matches([12], [1]), MAP_XY, np.zeros((1, 2)))
    with pytest.raises(InputError, match=r"D has shape \(2, 2\)"):
        evaluate_ball_search(np.ones((2, 2)), MAP_XY, np.zeros((2, 2)))


@pytest.mark.parametrize(
    "xy, message",
    [
        (np.zeros((0, 2)), "query_xy is empty"),
        (np.zeros((3, 4)), r"query_xy must be \(N, 2\) positions"),
        (np.array([[0.0, np.nan]]), "query_xy has NaN or inf positions"),
    ],
)
def test_bad_positions(xy, message):
    with pytest.raises(InputError, match=message):
        evaluate_matches(matches([0] * max(len(xy), 1), [1] * max(len(xy), 1)), MAP_XY, xy)


def test_bad_radius():
    with pytest.raises(InputError, match="radius must be a finite distance > 0"):
        evaluate_matches(matches([0], [1]), MAP_XY, np.zeros((1, 2)), radius=-1)
