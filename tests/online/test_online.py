import numpy as np
import pytest
from online_helpers import stream

from lookaround.core.errors import InputError
from lookaround.match import SearchConfig, difference_matrix, enhance_contrast, sequence_search
from lookaround.match.settings import DEFAULT_RWINDOW
from lookaround.online import LOCALISER_SETTINGS, Localiser
from lookaround.sim.synthetic import synthetic_pair


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(300, seed=5)


def batch(pair, W, R, direction, method, queries=slice(None)):
    D = difference_matrix(pair.map_desc, pair.query_desc[queries])
    DD = enhance_contrast(D, R, shift="bound")
    return sequence_search(DD, W=W, rwindow=R, direction=direction, causal=True, method=method)


@pytest.mark.parametrize("method", ["exact", "lines", "follow"])
@pytest.mark.parametrize("direction", ["forward", "backward", "both"])
def test_streaming_equals_the_batch_causal_search(pair, method, direction):
    loc = Localiser(pair.map_desc, W=16, R=10, direction=direction, method=method)
    index, score, dirs = stream(loc, pair.query_desc)
    ref = batch(pair, 16, 10, direction, method)
    np.testing.assert_array_equal(index, ref.index)
    np.testing.assert_array_equal(dirs, ref.direction)
    np.testing.assert_allclose(score, ref.score, rtol=1e-9, equal_nan=True)


@pytest.mark.parametrize("method", ["exact", "follow"])
def test_partial_windows_match_from_the_first_scan_as_the_batch_search(pair, method):
    loc = Localiser(pair.map_desc, W=16, R=10, direction="both", method=method, partial=True)
    index, score, dirs = stream(loc, pair.query_desc[:60])
    D = difference_matrix(pair.map_desc, pair.query_desc[:60])
    ref = sequence_search(
        enhance_contrast(D, 10, shift="bound"),
        W=16,
        rwindow=10,
        direction="both",
        causal=True,
        method=method,
        partial=True,
    )
    assert (index >= 0).all()
    np.testing.assert_array_equal(index, ref.index)
    np.testing.assert_array_equal(dirs, ref.direction)
    np.testing.assert_allclose(score, ref.score, rtol=1e-9, equal_nan=True)


def test_window_fills_before_matching_and_poses_are_reported(pair):
    poses = np.column_stack([pair.map_xy, np.zeros(len(pair.map_xy))])
    loc = Localiser(pair.map_desc, W=10, R=10, map_poses=poses)
    results = [loc.update(d) for d in pair.query_desc[:15]]
    assert not any(r.matched for r in results[:10]) and all(r.matched for r in results[10:])
    r = results[-1]
    np.testing.assert_array_equal(r.pose, poses[r.index])
    assert r.latency_s > 0 and r.direction in (-1, 1)


def test_dropped_scan_restarts_the_window(pair):
    loc = Localiser(pair.map_desc, W=10, R=10)
    q = pair.query_desc
    for d in q[:40]:
        loc.update(d)
    gap = loc.update(np.full(q.shape[1], np.nan))
    assert not gap.matched and np.isnan(gap.score)
    after = [loc.update(d) for d in q[41:80]]
    assert not any(r.matched for r in after[:10])
    # after the restart it behaves like a localiser started at scan 41
    fresh = Localiser(pair.map_desc, W=10, R=10)
    again = [fresh.update(d) for d in q[41:80]]
    assert [r.index for r in after] == [r.index for r in again]


def test_finds_the_reversed_stretch(pair):
    loc = Localiser(pair.map_desc, W=30, R=20, direction="both")
    results = [loc.update(d) for d in pair.query_desc]
    reversed_ok = [
        np.linalg.norm(pair.map_xy[r.index] - pair.query_xy[k]) < 15
        for k, r in enumerate(results)
        if r.matched and pair.query_reversed[k]
    ]
    assert np.mean(reversed_ok) > 0.6
    assert (
        np.mean(
            [
                r.direction == -1
                for k, r in enumerate(results)
                if r.matched and pair.query_reversed[k]
            ]
        )
        > 0.6
    )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"W": 0}, "W must be >= 1"),
        ({"R": 1}, "R must be >= 2"),
        ({"vmin": 2.0}, "vmin <= vmax"),
        ({"direction": "up"}, "up"),
        ({"map_poses": np.zeros((3, 3))}, "map_poses must be"),
        (
            {"W": 1_000_000},
            r"the localiser: W = 1000000: its slowest trajectory \(vmin = 0.8\) "
            r"spans 800001 map rows, more than the map's \d+",
        ),
        ({"R": 100_000}, "R = 100000 exceeds the map's"),
        ({"method": "follow", "candidates": 5}, "candidates: the follow method searches"),
        ({"max_step": 0}, "max_step must be >= 1"),
        ({"partial": True, "method": "exact", "candidates": 5}, "candidates: partial windows"),
    ],
)
def test_bad_settings(pair, kwargs, message):
    with pytest.raises(ValueError, match=message):
        Localiser(pair.map_desc, **kwargs)


def test_a_window_larger_than_memory_is_refused_before_it_is_allocated(pair, monkeypatch):
    import lookaround.core.checks

    held = Localiser(pair.map_desc, W=40, R=4).memory_bytes
    monkeypatch.setattr(lookaround.core.checks, "physical_memory", lambda: held - 1)
    with pytest.raises(InputError, match=r"W = 40 over a map of \d+ rows would need .* GiB, "
                       "more than this machine's"):  # fmt: skip
        Localiser(pair.map_desc, W=40, R=4)
    monkeypatch.setattr(lookaround.core.checks, "physical_memory", lambda: 2 * held)
    Localiser(pair.map_desc, W=40, R=4)


def test_a_map_too_large_to_copy_is_refused_by_the_memory_check_not_a_memory_error():
    huge = np.broadcast_to(np.float32(0), (10**7, 10**5))  # 4 TB as float32, held as one value
    with pytest.raises(InputError, match="over a map of 10000000 rows would need .* more than"):
        Localiser(huge, W=4, R=4)


@pytest.mark.parametrize("dtype", [str, object, bool, complex])
def test_a_descriptor_that_is_not_real_numbers_is_refused(pair, dtype):
    loc = Localiser(pair.map_desc, W=4, R=4)
    with pytest.raises(InputError, match="descriptor must hold real numbers"):
        loc.update(np.zeros(64).astype(dtype))
    loc.update(pair.query_desc[0].astype(np.float32))


def test_bad_descriptor(pair):
    loc = Localiser(pair.map_desc, W=4, R=4)
    with pytest.raises(InputError, match="descriptor must have 64 values"):
        loc.update(np.zeros(10))
    with pytest.raises(InputError, match="map_descriptors contains NaN"):
        Localiser(np.full((5, 3), np.nan))


def test_float32_map_matches_float64_almost_everywhere(pair):
    exact = stream(Localiser(pair.map_desc, W=16, R=10), pair.query_desc)
    single = stream(Localiser(pair.map_desc, W=16, R=10, precision="float32"), pair.query_desc)
    assert np.mean(exact[0] == single[0]) > 0.97
    ok = ~np.isnan(exact[1])
    np.testing.assert_allclose(single[1][ok], exact[1][ok], rtol=1e-3)
    with pytest.raises(InputError, match="precision"):
        Localiser(pair.map_desc, precision="float8")


def test_settings_given_keywords_override_and_the_search_is_always_causal(pair):
    default = Localiser(pair.map_desc).settings
    assert default == LOCALISER_SETTINGS and default.causal
    assert default == SearchConfig(W=60, R=37, method="lines", direction="both", causal=True)
    assert default.rwindow == DEFAULT_RWINDOW == 10  # no longer R
    batch_settings = SearchConfig(W=15, R=10, direction="forward", method="exact")
    loc = Localiser(pair.map_desc, batch_settings, direction="backward")
    assert loc.settings == batch_settings.replace(W=16, direction="backward", causal=True)
    by_keywords = Localiser(pair.map_desc, W=16, R=10, direction="backward", method="exact")
    got, ref = stream(loc, pair.query_desc[:60]), stream(by_keywords, pair.query_desc[:60])
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="settings must be a SearchConfig, got dict"):
        Localiser(pair.map_desc, {"W": 10})
