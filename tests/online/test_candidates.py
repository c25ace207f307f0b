import faiss
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from online_helpers import store_synthetic, stream

from lookaround.core.errors import InputError
from lookaround.match import difference_matrix, enhance_contrast, trajectory_costs
from lookaround.match.settings import trajectory_offsets
from lookaround.online import Localiser, load_map
from lookaround.sim.synthetic import synthetic_pair

W, R = 16, 10


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(300, seed=5)


def assert_same(a, b):
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[2], b[2])
    np.testing.assert_allclose(a[1], b[1], rtol=1e-9, equal_nan=True)


def inside(row, region):
    return bool(np.any((region[:, 0] <= row) & (row < region[:, 1])))


@pytest.mark.parametrize(
    "method, direction", [("exact", "both"), ("lines", "both"), ("exact", "backward")]
)
def test_every_row_a_candidate_gives_the_exhaustive_search(pair, method, direction):
    settings = {"W": W, "R": R, "method": method, "direction": direction}
    full = stream(Localiser(pair.map_desc, **settings), pair.query_desc)
    # K above n_map means every row
    loc = Localiser(pair.map_desc, candidates=1000, candidate_index="flat", **settings)
    assert_same(stream(loc, pair.query_desc), full)
    assert (full[0] >= 0).sum() == len(pair.query_desc) - W


def test_equal_to_the_exhaustive_search_where_the_region_holds_best_and_second(pair):
    """The exhaustive profile (batch causal search) says which rows must be searched."""
    DD = enhance_contrast(difference_matrix(pair.map_desc, pair.query_desc), R, shift="bound")
    profiles = trajectory_costs(DD, W=W, direction="both", causal=True)
    full = stream(Localiser(pair.map_desc, W=W, R=R, method="exact"), pair.query_desc)
    loc = Localiser(pair.map_desc, W=W, R=R, method="exact", candidates=2, candidate_votes=1,
                    candidate_index="flat")  # fmt: skip
    held = 0
    for q, d in enumerate(pair.query_desc):
        result = loc.update(d)
        if q < W:
            continue
        region = loc.searched_rows
        assert inside(result.index, region)
        profile = profiles[:, q]
        best = int(np.argmin(profile))
        outside = np.ones(len(profile), dtype=bool)
        outside[max(0, best - R // 2) : best + R // 2] = False
        second = int(np.flatnonzero(outside)[np.argmin(profile[outside])])
        if inside(best, region) and inside(second, region):
            held += 1
            assert (result.index, result.direction) == (full[0][q], full[2][q])
            assert result.score == pytest.approx(full[1][q], rel=1e-9)
    assert 0.2 < held / (len(pair.query_desc) - W) < 1  # neither vacuous nor trivial


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_map=st.integers(30, 120),
    K=st.integers(1, 8),
    votes=st.integers(1, 3),
    method=st.sampled_from(["exact", "lines"]),
    direction=st.sampled_from(["forward", "backward", "both"]),
)
def test_the_region_is_the_anchors_with_enough_votes_and_holds_the_match(
    seed, n_map, K, votes, method, direction
):
    """An anchor row gets a vote from each candidate cell one of its trajectories (any
    velocity) passes; those with ``votes`` in one direction are searched, with
    ``rwindow // 2 + 1`` rows either side (here ``rwindow = R``)."""
    w, r = 6, 4
    rng = np.random.default_rng(seed)
    map_desc = rng.normal(size=(n_map, 8))
    queries = map_desc[rng.integers(0, n_map, 40)] + rng.normal(scale=0.5, size=(40, 8))
    loc = Localiser(map_desc, W=w, R=r, rwindow=r, method=method, direction=direction,
                    candidates=K, candidate_votes=votes, candidate_index="flat")  # fmt: skip
    flat = faiss.IndexFlatL2(8)  # the candidates, asked one scan at a time as online
    flat.add(map_desc.astype(np.float32))
    nearest = [flat.search(q[None].astype(np.float32), K)[1][0] for q in queries]
    base = trajectory_offsets(w, 0.8, 1.2)  # (n_velocities, w + 1), exact trajectories
    signs = {"forward": [1], "backward": [-1], "both": [1, -1]}[direction]
    for q, d in enumerate(queries):
        result = loc.update(d)
        if q < w:
            assert not result.matched and len(loc.searched_rows) == 0
            continue
        region = loc.searched_rows
        assert (np.diff(region, axis=1) > 0).all() and (region[1:, 0] > region[:-1, 1]).all()
        if result.matched:
            assert inside(result.index, region)
        if method == "lines":
            continue
        searched = np.zeros(n_map, dtype=bool)
        for sign in signs:
            count = np.zeros(n_map + 2 * w + 4, dtype=int)  # anchors may lie off the map
            for k in range(w + 1):
                for c in nearest[q - w + k]:
                    count[np.unique(c + sign * (base[:, w] - base[:, k])) + w + 2] += 1
            for anchor in np.flatnonzero(count >= votes) - w - 2:
                searched[max(0, anchor - r // 2 - 1) : max(0, anchor + r // 2 + 2)] = True
        rows = np.concatenate([np.arange(a, b) for a, b in region]) if len(region) else []
        np.testing.assert_array_equal(np.flatnonzero(searched), rows)


def test_dropped_scans_restart_the_window_as_without_candidates(pair):
    queries = pair.query_desc.copy()
    queries[[40, 41, 150]] = np.nan
    full = stream(Localiser(pair.map_desc, W=W, R=R, method="exact"), queries)
    loc = Localiser(pair.map_desc, W=W, R=R, method="exact", candidates=300,
                    candidate_index="flat")  # fmt: skip
    got = stream(loc, queries)
    assert_same(got, full)
    assert (got[0][150 : 150 + W + 1] == -1).all() and got[0][151 + W] >= 0  # refilling


def test_stored_pca_float16_map_and_an_own_index(pair, tmp_path):
    path = store_synthetic(tmp_path / "map", pair.map_desc, pair.map_xy, pca_dim=16,
                           dtype="float16")  # fmt: skip
    stored = load_map(path)
    full = stream(Localiser.from_map(stored, W=W, R=R, method="exact"), pair.query_desc)
    flat = Localiser.from_map(stored, W=W, R=R, method="exact", candidates=300,
                              candidate_index="flat")  # fmt: skip
    assert_same(stream(flat, pair.query_desc), full)
    own = faiss.IndexFlatL2(16)
    own.add(np.asarray(stored.descriptors, dtype=np.float32))
    mine = Localiser.from_map(stored, W=W, R=R, method="exact", candidates=300,
                              candidate_index=own)  # fmt: skip
    assert_same(stream(mine, pair.query_desc), full)
    # approximate indices with a few candidates: the same matches almost everywhere
    for kind in ("hnsw", "ivf"):
        loc = Localiser.from_map(stored, W=W, R=R, method="exact", candidates=10,
                                 candidate_index=kind)  # fmt: skip
        got = stream(loc, pair.query_desc)
        assert np.mean(got[0][W:] == full[0][W:]) > 0.9


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"candidates": 0}, "candidates must be >= 1"),
        ({"candidates": -5}, "candidates must be >= 1"),
        ({"candidates": 2.5}, "candidates must be an integer"),
        ({"candidates": True}, "candidates must be an integer"),
        ({"candidates": "10"}, "candidates must be an integer"),
        ({"candidates": 5, "candidate_index": "pq"}, "candidate_index must be 'hnsw'"),
        ({"candidates": 5, "candidate_votes": 0}, "candidate_votes must be >= 1"),
        ({"candidates": 5, "W": 10, "candidate_votes": 12}, "candidate_votes must be <= W"),
    ],
)
def test_bad_candidate_settings(pair, kwargs, message):
    with pytest.raises(InputError, match=message):
        Localiser(pair.map_desc, **kwargs)


def test_an_index_of_other_descriptors_is_refused(pair):
    other = faiss.IndexFlatL2(64)
    other.add(pair.map_desc[:100])
    with pytest.raises(InputError, match="faiss index of the 300 map descriptors of size 64"):
        Localiser(pair.map_desc, candidates=5, candidate_index=other)
