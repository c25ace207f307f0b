"""Scan Context (radar, MulRan) and its declared distance, the shift-minimised cosine.

The descriptor is bit-identical under any circular shift of the azimuth rows (random and
real Oxford scans); its matrices and the FFT distance equal literal slow loops.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from represent_helpers import place_dataset

from lookaround.core.errors import InputError
from lookaround.match import Distance, Metric, difference_matrix
from lookaround.match.difference import shift_cosine_matrix
from lookaround.represent import ScanContext, declared_distance
from lookaround.represent.registry import REPRESENTATIONS, build_representation
from lookaround.represent.training_free import least_rotation


def scans_of(seed: int, n: int = 3, n_az: int = 24, n_bins: int = 64) -> np.ndarray:
    rng = np.random.default_rng(seed)
    profile = np.exp(-np.arange(n_bins) / (n_bins / 3))
    return (0.6 * profile * rng.random((n, n_az, n_bins))).astype(np.float32)


def slow_shift_cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Literal Scan Context distance of two (rings, sectors) matrices: every shift, every
    column, the cosine of the two columns (0 where one is all zeros)."""
    rings, sectors = a.shape
    best = np.inf
    for n in range(sectors):
        total = 0.0
        for s in range(sectors):
            u, v = a[:, s], b[:, (s + n) % sectors]
            nu, nv = np.sqrt(sum(x * x for x in u)), np.sqrt(sum(x * x for x in v))
            dot = sum(x * y for x, y in zip(u, v, strict=True))
            cosine = 0.0 if nu == 0 or nv == 0 else dot / (nu * nv)
            total += 1.0 - cosine
        best = min(best, total / sectors)
    return best


def test_registered_with_its_own_distance():
    info = REPRESENTATIONS["scan-context"]
    assert info.kind == "training-free" and not info.needs_fitting
    rep = build_representation("scan-context", range_resolution=0.0432)
    assert isinstance(rep, ScanContext) and rep.dim == 20 * 60
    assert declared_distance(rep) == rep.distance == "shift-cosine:60"
    assert declared_distance(build_representation("ring-key", range_resolution=1.0)) == (
        "euclidean"
    )
    assert rep.key != ScanContext(0.0432, sectors=30).key


@settings(max_examples=200, deadline=None)
@given(keys=st.lists(st.integers(0, 3), min_size=1, max_size=12))
def test_least_rotation_is_the_least_of_all_rotations(keys):
    rotations = [keys[k:] + keys[:k] for k in range(len(keys))]
    k = least_rotation(keys)
    assert rotations[k] == min(rotations)
    assert k == rotations.index(min(rotations))  # the first of equal ones


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    n_az=st.integers(6, 40),
    n_bins=st.integers(20, 90),
    shift=st.integers(-100, 100),
)
def test_exactly_invariant_to_any_circular_shift_of_the_rows(seed, n_az, n_bins, shift):
    rep = ScanContext(range_resolution=1.0, rings=5, sectors=6, min_range=2.0)
    scans = scans_of(seed, n_az=n_az, n_bins=n_bins)
    out = rep.embed(scans)
    assert out.shape == (3, 30) and out.dtype == np.float32
    assert np.array_equal(rep.embed(np.roll(scans, shift, axis=1)), out)
    # a scan with repeated rows (a periodic sequence) is no exception
    periodic = np.tile(scans[:, :3], (1, 4, 1))
    assert np.array_equal(rep.embed(np.roll(periodic, shift, axis=1)), rep.embed(periodic))


def test_matrices_known_answer_with_literal_cell_loops():
    x = scans_of(1, n=2, n_az=10, n_bins=29)
    rep = ScanContext(range_resolution=0.5, rings=4, sectors=3, min_range=2.5, max_range=13.0)
    got = rep.matrices(x)
    first, last = 5, 26  # 2.5 m and 13 m at 0.5 m a bin
    for s in range(2):
        rows = [x[s, a, first:last] for a in range(10)]  # the ring maxima decide the start
        ring_rows = [
            tuple(max(x[s, a, first + (i * 21) // 4 : first + ((i + 1) * 21) // 4])
                  for i in range(4))
            for a in range(10)
        ]  # fmt: skip
        keys = [np.array(r, np.float32).tobytes() for r in ring_rows]
        rotations = [keys[k:] + keys[:k] for k in range(10)]
        start = rotations.index(min(rotations))
        expected = np.zeros((4, 3))
        for ring in range(4):
            lo, hi = first + (ring * 21) // 4, first + ((ring + 1) * 21) // 4
            for sector in range(3):
                azimuths = [
                    (start + a) % 10 for a in range((sector * 10) // 3, ((sector + 1) * 10) // 3)
                ]
                expected[ring, sector] = max(rows[a][b - first] for a in azimuths
                                             for b in range(lo, hi))  # fmt: skip
        np.testing.assert_array_equal(got[s], expected.astype(np.float32))
    assert np.array_equal(rep.embed(x), got.reshape(2, 12))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    rings=st.integers(1, 5),
    sectors=st.integers(1, 9),
    n_map=st.integers(1, 4),
    n_query=st.integers(1, 4),
    zero_column=st.booleans(),
)
def test_shift_cosine_equals_the_literal_shift_loop(
    seed, rings, sectors, n_map, n_query, zero_column
):
    rng = np.random.default_rng(seed)
    a = rng.random((n_map, rings, sectors))
    b = rng.standard_normal((n_query, rings, sectors))
    if zero_column:
        a[0, :, 0] = 0.0
    D = difference_matrix(a.reshape(n_map, -1), b.reshape(n_query, -1), f"shift-cosine:{sectors}")
    assert D.shape == (n_map, n_query)
    expected = [[slow_shift_cosine(a[i], b[j]) for j in range(n_query)] for i in range(n_map)]
    np.testing.assert_allclose(D, expected, atol=2e-6)


def test_shift_cosine_is_zero_under_column_shifts_and_symmetric():
    rng = np.random.default_rng(3)
    m = rng.random((5, 4, 12))
    shifted = np.roll(m, 5, axis=2)
    D = shift_cosine_matrix(m.reshape(5, -1), shifted.reshape(5, -1), 12)
    np.testing.assert_allclose(np.diag(D), 0.0, atol=2e-6)
    assert D[~np.eye(5, dtype=bool)].min() > 1e-3
    np.testing.assert_allclose(
        D, shift_cosine_matrix(shifted.reshape(5, -1), m.reshape(5, -1), 12).T, atol=2e-6
    )
    # blocks of map rows give the same matrix as one block
    many = rng.random((300, 4 * 12))
    whole = shift_cosine_matrix(many, many[:7], 12)
    from lookaround.match import difference

    original = difference.SHIFT_BLOCK_VALUES
    try:
        difference.SHIFT_BLOCK_VALUES = 7 * 7 * 3  # 3 map rows per block
        np.testing.assert_allclose(shift_cosine_matrix(many, many[:7], 12), whole, atol=1e-6)
    finally:
        difference.SHIFT_BLOCK_VALUES = original


def test_distance_names_round_trip_and_bad_ones_are_named():
    for name in ("euclidean", "cosine", "l1", "shift-cosine:60"):
        assert str(Distance.parse(name)) == name
    assert Distance.parse(Metric.COSINE) == Distance(Metric.COSINE)
    assert Distance.parse("shift-cosine:8").sectors == 8
    assert Distance.parse("euclidean").euclidean and not Distance.parse("l1").euclidean
    with pytest.raises(InputError, match="unknown distance 'manhattan'"):
        Distance.parse("manhattan")
    with pytest.raises(InputError, match="shift-cosine needs the sectors"):
        difference_matrix(np.ones((2, 4)), np.ones((2, 4)), "shift-cosine")
    with pytest.raises(InputError, match="sectors must be an integer"):
        Distance.parse("shift-cosine:six")
    with pytest.raises(InputError, match="sectors must be >= 1"):
        Distance.parse("shift-cosine:0")
    with pytest.raises(InputError, match="takes no sectors"):
        Distance.parse("euclidean:3")
    with pytest.raises(InputError, match=r"descriptors of 10 values are not \(rings, 4\)"):
        difference_matrix(np.ones((2, 10)), np.ones((2, 10)), "shift-cosine:4")


def test_bad_settings_and_scans_raise_input_errors():
    with pytest.raises(InputError, match="rings and sectors must be >= 1"):
        ScanContext(1.0, rings=0)
    with pytest.raises(InputError, match="max_range must be > min_range"):
        ScanContext(1.0, max_range=1.0, min_range=2.0)
    with pytest.raises(InputError, match="20 rings x 60 sectors need"):
        ScanContext(1.0).embed(scans_of(0))
    with pytest.raises(InputError, match="scans contains NaN"):
        bad = scans_of(0)
        bad[0, 0, 0] = np.nan
        ScanContext(1.0, rings=4, sectors=4).embed(bad)


def test_threads_do_not_change_the_descriptors():
    scans = scans_of(4, n=5)
    one, three = (ScanContext(1.0, rings=4, sectors=6, threads=t) for t in (1, 3))
    assert np.array_equal(one.embed(scans), three.embed(scans))


@pytest.fixture(scope="module")
def oxford(shared_data):
    from lookaround.data import open_sequence

    sequence = open_sequence(shared_data / "oxford-tiny")
    return sequence, np.stack(list(sequence.iter_scans()))


def test_real_oxford_scans_are_exactly_invariant(oxford):
    sequence, scans = oxford
    rep = build_representation("scan-context", range_resolution=sequence.range_resolution)
    out = rep.embed(scans[:4])
    for shift in (1, 37, 200, 399):
        assert np.array_equal(rep.embed(np.roll(scans[:4], shift, axis=1)), out)
    D = difference_matrix(out, out, rep.distance)
    assert np.diag(D).max() < 1e-5 and D[0, 3] > 1e-3  # 0.75 s apart: close, not equal


def test_places_are_recognised_under_random_rotations():
    """Two traversals of 16 synthetic places, every scan at a random rotation."""

    def traversal(seed):
        scans, _, place = place_dataset(16, 1, 64, 128, 0.1, 50.0, 0, seed)
        return scans, place

    (map_scans, map_place), (query_scans, query_place) = traversal(1), traversal(2)
    rep = ScanContext(range_resolution=1.0, rings=16, sectors=32, min_range=0.0)
    D = difference_matrix(rep.embed(map_scans), rep.embed(query_scans), rep.distance)
    assert np.mean(map_place[D.argmin(axis=0)] == query_place) == 1.0


@pytest.mark.parametrize("metric", ["euclidean", "cosine", "shift-cosine:12"])
def test_a_prepared_map_gives_the_difference_matrix(metric):
    from lookaround.match.difference import prepared_difference

    rng = np.random.default_rng(5)
    map_desc, queries = rng.random((40, 36)), rng.random((7, 36))
    against = prepared_difference(map_desc, metric)
    np.testing.assert_allclose(
        against(queries), difference_matrix(map_desc, queries, metric), atol=1e-6
    )
    np.testing.assert_allclose(
        against(queries[2:3])[:, 0], difference_matrix(map_desc, queries, metric)[:, 2], atol=1e-6
    )
    with pytest.raises(InputError, match="different descriptor sizes"):
        against(np.ones((1, 24)))
