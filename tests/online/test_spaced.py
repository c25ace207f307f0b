"""The spaced localiser equals the batch causal spaced search (lookaround.online.spaced);
maps store the teach run's odometry for it, and `lookaround localise --spacing` runs it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from online_helpers import store_synthetic

from lookaround.app.cli import console, run
from lookaround.core.errors import InputError
from lookaround.data import open_sequence
from lookaround.data.odometry import sequence_travelled
from lookaround.match import SearchConfig, enhance_contrast, load_matches, sequence_search
from lookaround.match.spacing import keyframes, spaced_search
from lookaround.online import SpacedLocaliser, load_map, map_representation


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


def test_a_stored_map_keeps_its_odometry_and_the_spaced_localiser_reads_it(pair, tmp_path):
    """travelled.npy round trips, checksummed; a map without it is refused by name."""
    map_d, query_d, map_s, steps = pair
    xy = np.column_stack([map_s, np.zeros(len(map_s))])
    stored = load_map(store_synthetic(tmp_path / "map", map_d, xy, travelled=map_s))
    np.testing.assert_array_equal(stored.travelled, map_s)
    settings = SearchConfig(W=10, R=8, method="exact", spacing=3.0, partial=True)
    from_map = SpacedLocaliser.from_map(stored, settings)
    direct = SpacedLocaliser(map_d, map_s, settings)
    for d, step in zip(query_d, steps, strict=True):
        a, b = from_map.update(d, step), direct.update(d, step)
        assert (a.index, a.direction) == (b.index, b.direction)
        np.testing.assert_array_equal(a.pose, [map_s[a.index], 0.0, 0.0])
    bare = load_map(store_synthetic(tmp_path / "bare", map_d, xy))
    assert bare.travelled is None
    with pytest.raises(InputError, match=r"bare stores no odometry \(travelled.npy\)"):
        SpacedLocaliser.from_map(bare, settings)
    with pytest.raises(InputError, match=r"travelled\[1\] = .* m is less than travelled\[0\]"):
        store_synthetic(tmp_path / "back", map_d, xy, travelled=map_s[::-1])
    (tmp_path / "map" / "travelled.npy").write_bytes(
        (tmp_path / "bare" / "descriptors.npy").read_bytes()
    )
    with pytest.raises(InputError, match="travelled.npy fails its checksum"):
        load_map(tmp_path / "map")


def test_map_build_and_localise_spaced_by_odometry(runs, tmp_path, capsys, monkeypatch):
    """The map stores the teach run's odometry; localise --spacing equals the spaced
    localiser fed the same descriptors and odometry, and matches every scan."""
    monkeypatch.setattr(console, "width", 10_000)  # messages on one line
    teach, repeat = runs
    build = ["map", "build", str(teach), "--out", str(tmp_path / "map"), "--workers", "1"]
    assert run([*build, "--representation", "raw-polar"]) == 0
    assert "m of odometry" in capsys.readouterr().err
    stored = load_map(tmp_path / "map")
    np.testing.assert_array_equal(stored.travelled, sequence_travelled(open_sequence(teach)))
    out = tmp_path / "matches.csv"
    localise = ["localise", str(repeat), "--map", str(tmp_path / "map"), "--out", str(out)]
    assert run([*localise, "-W", "6", "-R", "8", "--spacing", "2.5"]) == 0
    matches = load_matches(out)
    live = open_sequence(repeat)
    descriptors = map_representation(stored).embed(np.stack(list(live.iter_scans(workers=1))))
    along = sequence_travelled(live)
    settings = SearchConfig(W=6, R=8, method="exact", spacing=2.5, partial=True)
    loc = SpacedLocaliser.from_map(stored, settings)
    moved = np.diff(along, prepend=0.0)
    expected = [loc.update(d, m) for d, m in zip(descriptors, moved, strict=True)]
    np.testing.assert_array_equal(matches.index, [r.index for r in expected])
    assert matches.defined.all()
    # the live run's odometry from a file gives the same; without --spacing it is refused
    positions = tmp_path / "odometry.npy"
    np.save(positions, np.column_stack([along, np.zeros(len(along))]))
    again = tmp_path / "again.csv"
    spaced = ["-W", "6", "-R", "8", "--spacing", "2.5", "--odometry", str(positions)]
    assert run([*localise[:-2], "--out", str(again), *spaced]) == 0
    np.testing.assert_array_equal(load_matches(again).index, matches.index)
    assert run([*localise, "--odometry", str(positions)]) == 1
    assert "--odometry: the live run's odometry spaces keyframes; give --spacing" in (
        capsys.readouterr().err
    )
    np.save(positions, np.zeros((3, 2)))
    assert run([*localise[:-2], "--out", str(tmp_path / "x.csv"), *spaced]) == 1
    assert f"--odometry: {positions} has odometry for 3 scans, not {len(live)}" in (
        capsys.readouterr().err
    )
