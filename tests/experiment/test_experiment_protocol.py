"""The teach-and-repeat protocol: map, queries, tuning pairs, test portions, the place split."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length, travel_headings
from lookaround.experiment.protocol import (
    choose_map,
    choose_tuning_pairs,
    final_pairs,
    query_traversals,
)
from lookaround.experiment.split import (
    Region,
    assign_regions,
    cut_test_portion,
    densest_stretch,
    in_polygon,
    map_regions,
    opposite_driving,
    segment_starts,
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


def polyline(*corners, step=1.0):
    """``(N, 2)`` points every ``step`` metres along straight legs between the corners."""
    points = [np.asarray(corners[0], dtype=float)[None]]
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        n = round(np.hypot(*(b - a)) / step)
        points.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(points)


# east 1000 m along y = 0, a U-turn 4 m north, west 400 m back along y = 4 (the same road,
# the other way), then 1000 m north: the east pass from x = 600 - sqrt(15^2 - 4^2) = 585.5
# on and the whole west pass are driven both ways
ROUTE = polyline((0, 0), (1000, 0), (1000, 4), (600, 4), (600, 1004))


def test_opposite_driving_marks_the_stretch_driven_both_ways():
    opposite = opposite_driving(ROUTE, travel_headings(ROUTE), 15.0)
    east, west = ROUTE[:, 1] == 0, (ROUTE[:, 1] == 4) & (ROUTE[:, 0] < 1000)
    np.testing.assert_array_equal(opposite[east], ROUTE[east, 0] >= 586)
    assert opposite[west].all()
    north = ROUTE[:, 1] > 20
    assert not opposite[north].any()  # a right-angle crossing is not opposite driving
    straight = polyline((0, 0), (500, 0))
    assert not opposite_driving(straight, travel_headings(straight), 15.0).any()


def test_the_densest_stretch_is_the_one_driven_both_ways():
    along = arc_length(ROUTE)
    opposite = opposite_driving(ROUTE, travel_headings(ROUTE), 15.0)
    # the east pass from x = 586 to the turn (arc 586-1000) and the way back (1004-1404)
    # hold every opposite row: a window of 800 m fits from arc 586 on, the earliest tie
    assert densest_stretch(along, opposite, 800.0) == (586.0, 1386.0)
    s0, s1 = densest_stretch(along, opposite, 300.0)
    assert 586 <= s0 and s1 <= 1404 and s0 == 586.0  # all-opposite windows tie: earliest
    assert densest_stretch(along, np.zeros(len(along), bool), 300.0) == (0.0, 300.0)
    assert densest_stretch(along, along > 2000, 1000.0) == (along[-1] - 1000.0, along[-1])
    with pytest.raises(InputError, match="does not fit the map's 2404 m"):
        densest_stretch(along, opposite, 2500.0)


def test_map_regions_put_buffers_between_test_valid_and_train():
    along = np.arange(1000.0)  # one map scan a metre
    labels = map_regions(along, (along >= 400) & (along < 600), buffer=15.0, valid_length=100)
    expected = np.full(1000, Region.TRAIN)
    expected[400:600] = Region.TEST
    expected[386:400] = expected[600:614] = Region.NONE  # closer than 15 m to a test row
    expected[614:715] = Region.VALID  # 100 m starting 15 m after the last test row (599)
    expected[715:729] = Region.NONE
    np.testing.assert_array_equal(labels, expected)
    # no room after the test region: the valid stretch ends 15 m before it
    labels = map_regions(along, along >= 900, buffer=15.0, valid_length=100)
    np.testing.assert_array_equal(np.flatnonzero(labels == Region.VALID), np.arange(785, 886))
    assert (labels[886:900] == Region.NONE).all() and (labels[771:785] == Region.NONE).all()
    assert (labels[:771] == Region.TRAIN).all()
    no_valid = map_regions(along, along >= 900, buffer=30.0, valid_length=0)
    assert not (no_valid == Region.VALID).any() and (no_valid[871:900] == Region.NONE).all()
    with pytest.raises(InputError, match=r"split.valid_length = 600 m does not fit"):
        map_regions(along, (along >= 400) & (along < 600), buffer=15.0, valid_length=600)
    with pytest.raises(InputError, match="holds no map scan"):
        map_regions(along, np.zeros(1000, bool), buffer=15.0, valid_length=0)


def test_scans_take_the_region_of_their_nearest_map_place_buffers_held_by_distance():
    along = arc_length(ROUTE)
    test = (along >= 300) & (along <= 500)  # a stretch of the east pass
    labels = map_regions(along, test, 15.0, 0.0)
    own = assign_regions(ROUTE, labels, ROUTE, 15.0, 30.0)
    np.testing.assert_array_equal(own[test], Region.TEST)
    # the map drives the test places again on the way back (x 600-1000 is outside them)
    # and the east pass near them: no TRAIN scan lies within 15 m of a test place
    train = ROUTE[own == Region.TRAIN]
    test_xy = ROUTE[test]
    gaps = np.hypot(*(train[:, None] - test_xy[None]).transpose(2, 0, 1)).min(axis=1)
    assert gaps.min() > 15.0
    # a query driving west 1 m north of the east pass: the test region at the same places
    query = polyline((1000, 1), (0, 1))
    regions = assign_regions(ROUTE, labels, query, 15.0, 30.0)
    beside = (query[:, 0] >= 300) & (query[:, 0] <= 500)
    np.testing.assert_array_equal(regions == Region.TEST, beside)
    # more test places to keep clear of (another traversal's test scan 14 m south of
    # x = 700): the train scans within 15 m of it, x = 695..705, are in no region
    more = np.concatenate([ROUTE[test], [[700.0, -14.0]]])
    cleared = assign_regions(ROUTE, labels, ROUTE, 15.0, 30.0, test_places=more)
    np.testing.assert_array_equal(np.flatnonzero(cleared != own), np.arange(695, 706))
    assert (own[695:706] == Region.TRAIN).all() and (cleared[695:706] == Region.NONE).all()
    # far from the route, or unknown: no region
    far = assign_regions(ROUTE, labels, np.array([[0, -40.0], [np.nan, 0], [450, -20]]), 15, 30)
    np.testing.assert_array_equal(far, [Region.NONE, Region.NONE, Region.TEST])


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    test_start=st.floats(0, 0.8),
    buffer_over=st.floats(0, 20),
    valid_length=st.floats(0, 100),
)
def test_no_train_or_valid_scan_of_any_traversal_lies_within_radius_of_a_test_place(
    seed, test_start, buffer_over, valid_length
):
    rng = np.random.default_rng(seed)
    # a random walk of 1-2 m steps that turns, crosses and doubles back on itself
    turns = np.cumsum(rng.normal(0, 0.4, 600))
    steps = rng.uniform(1, 2, 600)
    route = np.cumsum(np.column_stack([np.cos(turns), np.sin(turns)]) * steps[:, None], axis=0)
    along = arc_length(route)
    radius = 10.0
    buffer = radius + buffer_over
    test = (along >= test_start * along[-1]) & (along <= (test_start + 0.15) * along[-1])
    try:
        labels = map_regions(along, test, buffer, valid_length)
    except InputError:
        return  # the valid stretch fits on neither side
    others = route + rng.normal(0, 3, route.shape)  # another traversal near the route
    test_places = route[test]
    for xy in (route, others, rng.uniform(route.min(0), route.max(0), (300, 2))):
        regions = assign_regions(route, labels, xy, buffer, 2 * radius)
        kept = xy[(regions == Region.TRAIN) | (regions == Region.VALID)]
        if len(kept):
            gaps = np.hypot(*(kept[:, None] - test_places[None]).transpose(2, 0, 1))
            assert gaps.min() > buffer >= radius


def test_in_polygon():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]])
    xy = np.array([[5, 5], [15, 5], [-1, -1], [np.nan, 5], [9.9, 0.1]])
    np.testing.assert_array_equal(in_polygon(xy, square), [True, False, False, False, True])


def test_segment_starts_follow_the_runs_before_thinning():
    contiguous = np.r_[0:10, 20:30]
    assert segment_starts(contiguous, contiguous) == (0, 10)
    assert segment_starts(contiguous, contiguous[::3]) == (0, 4)  # rows 0 3 6 9 | 22 25 28
    assert segment_starts(contiguous, np.r_[0:10]) == (0,)  # the second run thinned away
    assert segment_starts(np.r_[5:15], np.r_[5:15:2]) == (0,)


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
