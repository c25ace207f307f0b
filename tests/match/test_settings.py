"""SearchConfig: validation once, even W, derived offsets; the pipeline written once."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from lookaround.core.errors import InputError
from lookaround.match import (
    Direction,
    SearchConfig,
    difference_matrix,
    enhance_contrast,
    match_descriptors,
    nearest_neighbour,
    search_difference,
    sequence_search,
)
from lookaround.match.settings import trajectory_offsets


def test_defaults_and_even_W():
    s = SearchConfig()
    assert (s.W, s.R, s.vmin, s.vmax, s.rwindow) == (10, 10, 0.8, 1.2, 10)
    assert s.direction is Direction.BOTH and not s.causal
    assert SearchConfig(W=7).W == 8 and SearchConfig(W=7).half == 4
    assert SearchConfig(direction="forward").directions == (Direction.FORWARD,)
    np.testing.assert_array_equal(SearchConfig().signs, [1, -1])


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"W": 0}, "W must be >= 1"),
        ({"W": 2.5}, "W must be an integer"),
        ({"R": 1}, "R must be >= 2"),
        ({"rwindow": -1}, "rwindow must be >= 0"),
        ({"vmin": 1.5, "vmax": 1.0}, "vmin <= vmax"),
        ({"vmax": float("nan")}, "vmin <= vmax"),
        ({"direction": "sideways"}, "direction must be one of"),
        ({"method": "fast"}, "method must be one of"),
        ({"n_velocities": 0}, "n_velocities must be >= 1"),
    ],
)
def test_bad_settings_are_named(fields, message):
    with pytest.raises(InputError, match=message):
        SearchConfig(**fields)


def test_replace_checks_and_names_unknown_fields():
    s = SearchConfig().replace(W=5, direction="backward")
    assert s.W == 6 and s.direction is Direction.BACKWARD
    with pytest.raises(InputError, match=r"unknown search settings \['Wd'\]"):
        SearchConfig().replace(Wd=3)
    assert SearchConfig.from_dict(s.to_dict()) == s


@given(
    W=st.integers(1, 30),
    vmin=st.floats(0, 1.5),
    spread=st.floats(0, 1),
    direction=st.sampled_from(list(Direction)),
    causal=st.booleans(),
)
def test_anchor_offsets_are_trajectories_around_their_anchor(W, vmin, spread, direction, causal):
    s = SearchConfig(W=W, vmin=vmin, vmax=vmin + spread, direction=direction, causal=causal)
    base = trajectory_offsets(s.W, s.vmin, s.vmax)
    offsets = s.anchor_offsets()
    assert offsets.shape == (len(s.directions), *base.shape)
    for k, d in enumerate(s.directions):
        sign = 1 if d is Direction.FORWARD else -1
        # every trajectory is a shifted copy of the base trajectory, in its direction
        rel = sign * (offsets[k] - offsets[k][:, :1])
        np.testing.assert_array_equal(rel, base)
        if causal:  # the anchor is the row at the query, the newest column
            assert (offsets[k][:, -1] == 0).all()
        elif direction is Direction.BOTH:  # the centre row: start row + h forward
            np.testing.assert_array_equal(offsets[k][:, 0], np.full(len(base), -sign * s.half))
        else:  # the start row
            assert (offsets[k][:, 0] == 0).all()


def test_pipeline_equals_its_stages():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(60, 8)), rng.normal(size=(40, 8))
    s = SearchConfig(W=6, R=8, direction="both")
    D = difference_matrix(a, b)
    expected = sequence_search(enhance_contrast(D, R=8), W=6, direction="both")
    for got in (match_descriptors(a, b, s), search_difference(D, s)):
        np.testing.assert_array_equal(got.index, expected.index)
        np.testing.assert_array_equal(got.score, expected.score)
        np.testing.assert_array_equal(got.direction, expected.direction)
    nn = match_descriptors(a, b)  # no settings: nearest neighbour
    np.testing.assert_array_equal(nn.index, nearest_neighbour(D).index)


def test_search_takes_settings_with_overrides():
    DD = np.random.default_rng(1).random((50, 30))
    s = SearchConfig(W=8, direction="forward")
    a = sequence_search(DD, s, causal=True)
    b = sequence_search(DD, W=8, direction="forward", causal=True)
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_array_equal(a.score, b.score)
    with pytest.raises(InputError, match="settings must be a SearchConfig"):
        sequence_search(DD, {"W": 8})


@given(
    n_map=st.integers(3, 30), n_query=st.integers(2, 30), W=st.integers(1, 40),
    vmin=st.sampled_from([0.0, 0.5, 0.8, 1.0]), direction=st.sampled_from(list(Direction)),
    causal=st.booleans(), seed=st.integers(0, 2**16),
)  # fmt: skip
@example(n_map=3, n_query=7, W=5, vmin=0.0, direction=Direction.BOTH, causal=False, seed=0)
@settings(max_examples=300)
def test_a_search_that_fits_the_data_matches_some_query_and_one_that_does_not_none(
    n_map, n_query, W, vmin, direction, causal, seed
):
    s = SearchConfig(W=W, R=2, vmin=vmin, vmax=max(vmin, 1.2), rwindow=2,
                       direction=direction, causal=causal)  # fmt: skip
    DD = np.random.default_rng(seed).random((n_map, n_query))
    matches = sequence_search(DD, s)
    try:
        s.check_fits(n_map, n_query)
    except InputError as error:
        assert "W = " in str(error)
        # too long for the query: no window; too long for the map: no trajectory
        assert not matches.defined.any()
    else:
        assert matches.defined.any()


def test_check_fits_names_the_setting_and_the_data():
    s = SearchConfig(W=10, R=5, vmin=0.8, rwindow=8)
    s.check_fits(9, 11)  # floor(10 * 0.8) + 1 = 9 map rows, W + 1 = 11 scans: just fits
    with pytest.raises(InputError, match=r"^map: W = 10: its slowest trajectory \(vmin = 0.8\) "
                       "spans 9 map rows, more than the map's 8$"):  # fmt: skip
        s.check_fits(8, 11, where="map")
    with pytest.raises(InputError, match="W = 10: a window is W [+] 1 = 11 query scans, more "
                       "than the query's 10"):  # fmt: skip
        s.check_fits(9, 10)
    with pytest.raises(InputError, match="R = 5 exceeds the map's 4 rows"):
        SearchConfig(W=2, R=5).check_fits(4)
    with pytest.raises(InputError, match="R = 5 exceeds"):
        match_descriptors(np.eye(4), np.eye(4), SearchConfig(W=2, R=5))


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"causal": "no"}, "causal must be True or False, got 'no'"),
        ({"causal": 1}, "causal must be True or False"),
        ({"vmin": "a"}, "vmin must be a number, got 'a'"),
        ({"vmax": None}, "vmax must be a number"),
        ({"vmin": True}, "vmin must be a number"),
        ({"colour": "red"}, r"unknown search settings \['colour'\]"),
    ],
)
def test_search_settings_of_the_wrong_type_or_name_are_refused_naming_them(fields, message):
    with pytest.raises(InputError, match=message):
        SearchConfig(**fields)
    with pytest.raises(InputError, match=message):
        SearchConfig().replace(**fields)


def test_an_exclusion_window_covering_the_map_is_refused_before_matching():
    with pytest.raises(InputError, match=r"rwindow = 100000: .* cover the map's 30 rows"):
        SearchConfig(rwindow=100000).check_fits(30, 20)
    SearchConfig(rwindow=29).check_fits(30, 20)  # 2 * 14 rows excluded at most: fits
    with pytest.raises(InputError, match="rwindow = 30"):
        SearchConfig(rwindow=30).check_fits(30, 20)
    with pytest.raises(InputError, match="rwindow = 100000"):
        match_descriptors(np.eye(30), np.eye(30)[:20], SearchConfig(W=4, rwindow=100000))
