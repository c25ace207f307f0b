"""The spaced localiser equals the batch causal spaced search (lookaround.online.spaced)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.match import SearchConfig, enhance_contrast, sequence_search
from lookaround.match.spacing import keyframes, spaced_search
from lookaround.online import SpacedLocaliser


@pytest.fixture(scope="module")
def pair():
    """Map and query descriptors of places along a route (a code per metre, interpolated,
    plus noise), the map driven at 1.5-2.5 m a scan, the query with a stop and a crawl;
    the query's odometry as increments per scan."""
    rng = np.random.default_rng(3)
    codes = rng.normal(size=(700, 12))
    map_s = np.cumsum(rng.uniform(1.5, 2.5, 260))
    steps = np.concatenate([rng.uniform(1.5, 2.5, 60), np.zeros(50), np.full(40, 0.6)])
    steps = np.concatenate([[0.0], steps, rng.uniform(1.5, 2.5, 60)])
    query_s = 20 + np.cumsum(steps)

    def describe(s):
        i = np.floor(s).astype(int)
        f = (s - i)[:, None]
        return (1 - f) * codes[i] + f * codes[i + 1] + 0.4 * rng.normal(size=(len(s), 12))

    return describe(map_s), describe(query_s), map_s, steps


def batch_causal(map_d, query_d, settings, map_s, query_s):
    """The batch causal spaced search with the localiser's bounded enhancement."""
    D = np.linalg.norm(map_d[:, None] - query_d[None], axis=2)

    def run(matrix, s):
        return sequence_search(enhance_contrast(matrix, R=s.R, shift="bound"), s)

    return spaced_search(D, settings.replace(causal=True), map_s, query_s, run)


@pytest.mark.parametrize("method", ["exact", "follow"])
def test_with_partial_windows_the_spaced_localiser_matches_from_its_first_scan(pair, method):
    """As the registered spaced searches run (partial windows): equal to the batch causal
    spaced search, and every scan matched."""
    map_d, query_d, map_s, steps = pair
    settings = SearchConfig(W=10, R=8, method=method, spacing=3.0, partial=True)
    loc = SpacedLocaliser(map_d, map_s, settings)
    online = [loc.update(d, step) for d, step in zip(query_d, steps, strict=True)]
    batch = batch_causal(map_d, query_d, settings, map_s, np.cumsum(steps))
    np.testing.assert_array_equal([r.index for r in online], batch.index)
    np.testing.assert_allclose([r.score for r in online], batch.score, rtol=0, atol=1e-9)
    assert batch.defined.all()


@pytest.mark.parametrize("direction", ["forward", "backward", "both"])
@pytest.mark.parametrize("method", ["exact", "lines", "follow"])
def test_the_spaced_localiser_equals_the_batch_causal_spaced_search(pair, direction, method):
    map_d, query_d, map_s, steps = pair
    settings = SearchConfig(W=10, R=8, direction=direction, method=method, spacing=3.0)
    poses = np.column_stack([map_s, np.zeros((len(map_s), 2))])
    loc = SpacedLocaliser(map_d, map_s, settings, map_poses=poses)
    online = [loc.update(d, step) for d, step in zip(query_d, steps, strict=True)]
    batch = batch_causal(map_d, query_d, settings, map_s, np.cumsum(steps))
    np.testing.assert_array_equal([r.index for r in online], batch.index)
    np.testing.assert_array_equal([r.direction for r in online], batch.direction)
    np.testing.assert_allclose([r.score for r in online], batch.score, rtol=0, atol=1e-9)
    assert batch.defined.sum() > len(batch) // 2
    for r in online:
        assert (r.pose is None) == (r.index < 0)
        if r.pose is not None:
            np.testing.assert_array_equal(r.pose, poses[r.index])


def test_only_keyframes_are_searched_and_the_others_repeat_their_match(pair):
    map_d, query_d, map_s, steps = pair
    loc = SpacedLocaliser(map_d, map_s, SearchConfig(W=10, R=8, method="exact", spacing=3.0))
    np.testing.assert_array_equal(loc.map_rows, keyframes(map_s, 3.0).rows)
    query_keys = keyframes(np.cumsum(steps), 3.0)
    results = [loc.update(d, step) for d, step in zip(query_d, steps, strict=True)]
    for j, owner in enumerate(query_keys.owner):
        key = results[query_keys.rows[owner]]
        assert (results[j].index, results[j].direction) == (key.index, key.direction)
    # the stop (50 scans of no movement) is one keyframe
    assert len(query_keys.rows) < len(steps) - 45


def test_a_dropped_keyframe_restarts_and_the_next_scan_takes_its_place(pair):
    map_d, query_d, map_s, steps = pair
    settings = SearchConfig(W=4, R=8, method="exact", spacing=3.0)
    loc = SpacedLocaliser(map_d, map_s, settings)
    for d, step in zip(query_d[:30], steps[:30], strict=True):
        loc.update(d, step)
    lost = loc.update(np.full(map_d.shape[1], np.nan), 5.0)  # a new interval: a keyframe
    assert lost.index == -1 and math.isnan(lost.score)
    assert loc.localiser._t == 0  # its window restarted
    loc.update(query_d[31], 0.0)  # the same interval, now its keyframe
    assert loc.localiser._t == 1


@pytest.mark.parametrize("moved", [-0.1, math.nan, math.inf, None, True])
def test_moved_must_be_finite_metres(pair, moved):
    map_d, query_d, map_s, _ = pair
    loc = SpacedLocaliser(map_d, map_s, SearchConfig(W=4, R=8))
    with pytest.raises(InputError, match="moved must be finite metres >= 0"):
        loc.update(query_d[0], moved)


def test_map_odometry_and_poses_must_match_the_map(pair):
    map_d, _, map_s, _ = pair
    with pytest.raises(InputError, match="map_travelled has 259 distances for 260 scans"):
        SpacedLocaliser(map_d, map_s[1:])
    with pytest.raises(InputError, match="map_poses must be"):
        SpacedLocaliser(map_d, map_s, map_poses=np.zeros((3, 3)))
    with pytest.raises(InputError, match="W = 60"):  # 260 scans, 17 keyframes of 30 m
        SpacedLocaliser(map_d, map_s, SearchConfig(W=60, R=8, spacing=30.0))
