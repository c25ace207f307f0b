"""Keyframes spaced by odometry and the spaced searches (lookaround.match.spacing)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lookaround.core.errors import InputError
from lookaround.match import SearchConfig, match_descriptors, search_difference
from lookaround.match.registry import (
    SEARCHES,
    SearchInfo,
    default_searches,
    is_spaced_search,
)
from lookaround.match.spacing import keyframes, spaced_search


def place_descriptors(s, codes, rng, noise=0.3):
    """``(n, d)`` descriptors of scans at arc lengths ``s`` (metres): the codes of the
    places every metre, linearly interpolated, plus noise."""
    i = np.floor(s).astype(int)
    f = (s - i)[:, None]
    return (1 - f) * codes[i] + f * codes[i + 1] + noise * rng.normal(size=(len(s), len(codes[0])))


@pytest.fixture(scope="module")
def stop_pair():
    """A map driven at 2 m a scan and a query that drives 2 m a scan, stops for 120 scans,
    crawls at 0.7 m a scan, then drives on; its odometry reads 1 % long."""
    rng = np.random.default_rng(0)
    codes = rng.normal(size=(800, 16))
    map_s = np.arange(0, 700, 2.0)
    steps = np.concatenate([np.full(100, 2.0), np.zeros(120), np.full(80, 0.7), np.full(80, 2.0)])
    query_s = 10 + np.concatenate([[0.0], np.cumsum(steps)])
    return (
        place_descriptors(map_s, codes, rng),
        place_descriptors(query_s, codes, rng),
        map_s,
        query_s,
    )


def test_a_keyframe_starts_every_interval_of_spacing_metres():
    travelled = np.array([0, 0.5, 1.0, 2.6, 2.6, 2.7, 5.0, 7.6, 10.1])
    keys = keyframes(travelled, 2.5)
    np.testing.assert_array_equal(keys.rows, [0, 3, 6, 7, 8])
    np.testing.assert_array_equal(keys.owner, [0, 0, 0, 1, 1, 1, 2, 3, 4])
    # a stop adds no keyframe; a step past several intervals adds one
    np.testing.assert_array_equal(keyframes(np.array([3.0, 3.0, 3.0, 20.0]), 2.5).rows, [0, 3])


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(0, 5), min_size=1, max_size=60),
    st.floats(0.1, 10),
)
def test_keyframes_properties(steps, spacing):
    travelled = np.cumsum(steps)
    keys = keyframes(travelled, spacing)
    assert keys.rows[0] == 0 and (np.diff(keys.rows) > 0).all()
    assert len(keys.owner) == len(travelled)
    assert (keys.rows[keys.owner] <= np.arange(len(travelled))).all()  # at or before
    # consecutive keyframes lie in different intervals, each scan in its keyframe's
    interval = np.floor(travelled / spacing)
    assert (np.diff(interval[keys.rows]) > 0).all()
    np.testing.assert_array_equal(interval[keys.rows][keys.owner], interval)


@pytest.mark.parametrize(("search", "direction"), [("seqslam", "forward"), ("lay", "both")])
def test_a_long_stop_the_constant_speed_search_loses_is_recovered_by_spacing(
    stop_pair, search, direction
):
    map_d, query_d, map_s, query_s = stop_pair
    s = SearchConfig(W=20, R=10, direction=direction)
    odometry = (map_s, query_s * 1.01)
    stop = np.arange(101, 221)
    plain = match_descriptors(map_d, query_d, s, search=search)
    spaced = match_descriptors(map_d, query_d, s, search=f"{search}-spaced", odometry=odometry)
    error = np.abs(map_s[spaced.index] - query_s)
    assert (np.abs(map_s[plain.index[stop]] - query_s[stop]) <= 15).sum() < 20  # lost
    assert spaced.defined[stop].all() and (error[stop] <= 5).all()  # the true rows
    assert spaced.defined.all()  # the ends too: partial windows
    assert (error <= 5).mean() > 0.98
    assert not plain.defined[:5].any() and not plain.defined[-5:].any()


def test_every_scan_takes_its_keyframes_match(stop_pair):
    map_d, query_d, map_s, query_s = stop_pair
    D = np.linalg.norm(map_d[:, None] - query_d[None], axis=2)
    s = SearchConfig(W=20, R=10, direction="forward", spacing=3.0)
    m = spaced_search(D, s, map_s, query_s, search_difference)
    mk, qk = keyframes(map_s, 3.0), keyframes(query_s, 3.0)
    on_keys = search_difference(np.ascontiguousarray(D[np.ix_(mk.rows, qk.rows)]), s)
    assert len(m) == len(query_s)
    expected = np.where(on_keys.defined, mk.rows[np.maximum(on_keys.index, 0)], -1)
    np.testing.assert_array_equal(m.index, expected[qk.owner])
    np.testing.assert_array_equal(m.score, on_keys.score[qk.owner])
    np.testing.assert_array_equal(m.direction, on_keys.direction[qk.owner])


def test_a_spacing_below_every_step_is_the_search_itself(stop_pair):
    map_d, query_d, map_s, _ = stop_pair
    query_s = np.arange(len(query_d)) * 1.0  # every scan moves 1 m
    s = SearchConfig(W=20, R=10, spacing=0.5)
    spaced = match_descriptors(map_d, query_d, s, search="lay-spaced", odometry=(map_s, query_s))
    plain = match_descriptors(map_d, query_d, s.replace(partial=True), search="lay")
    np.testing.assert_array_equal(spaced.index, plain.index)
    np.testing.assert_array_equal(spaced.score, plain.score)


def test_the_spaced_searches_cut_their_windows_at_the_ends_whatever_the_settings_say():
    """Registered with ``partial``: the settings they run with have partial windows; the
    paper's searches keep the settings as given."""
    s = SearchConfig(W=20, R=10)
    assert not s.partial
    assert SEARCHES["lay-spaced"].settings(s) == s.replace(partial=True)
    assert SEARCHES["seqslam-spaced"].settings(s).partial
    assert SEARCHES["lay"].settings(s) == s and SEARCHES["seqslam"].settings(s) == s


@pytest.mark.parametrize(("direction", "partial"), [(None, True), ("both", "yes"), ("forward", 1)])
def test_partial_is_a_sequence_searchs_bool(direction, partial):
    with pytest.raises(InputError, match="partial must be True or False"):
        SearchInfo("X", direction, partial=partial)


def test_the_spaced_searches_are_registered_by_name_only():
    assert SEARCHES["seqslam-spaced"].direction == "forward"
    assert SEARCHES["lay-spaced"].direction == "both"
    assert is_spaced_search("lay-spaced") and not is_spaced_search("lay")
    assert not {"seqslam-spaced", "lay-spaced"} & set(default_searches())


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, True, "2"])
def test_spacing_must_be_finite_and_positive(bad):
    with pytest.raises(InputError, match="spacing must be finite and > 0"):
        SearchConfig(spacing=bad)
    with pytest.raises(InputError, match="spacing must be finite and > 0"):
        keyframes(np.arange(3.0), bad)


def test_bad_odometry_is_an_error_naming_it(stop_pair):
    map_d, query_d, map_s, query_s = stop_pair
    s = SearchConfig(W=20, R=10)
    lost = np.where(np.arange(len(query_s)) == 3, np.nan, query_s)
    with pytest.raises(InputError, match="odometry: search 'lay-spaced' spaces"):
        match_descriptors(map_d, query_d, s, search="lay-spaced")
    cases = [
        ((map_s[:-1], query_s), "map_travelled has 349 distances for 350 scans"),
        ((map_s, query_s[::-1]), r"query_travelled\[1\] = .* is less than"),
        ((map_s, lost), r"query_travelled\[3\] is nan"),
        ((map_s / 100, query_s), "the map's 3 keyframes every 2.5 m: R = 10 exceeds"),
    ]
    for odometry, message in cases:
        with pytest.raises(InputError, match=message):
            match_descriptors(map_d, query_d, s, search="lay-spaced", odometry=odometry)
