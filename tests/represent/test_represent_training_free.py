"""The training-free descriptors: ring key, VLAD and FFT-VLAD (Open-RadVLAD).

Invariance to circular shifts of the azimuth rows is exact (bit-identical descriptors),
on random and on real Oxford scans; the numbers match slow literal implementations; the
vocabulary is fitted on map scans only, deterministically, and keys the cache.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from represent_helpers import place_dataset

from lookaround.core.errors import InputError
from lookaround.core.io import array_fingerprint
from lookaround.represent import FFTVLAD, VLAD, RingKey
from lookaround.represent.registry import (
    KINDS,
    NETWORKS,
    RAW_SCANS,
    REPRESENTATIONS,
    build_representation,
)
from lookaround.represent.training_free import (
    band_means,
    canonical_rows,
    kmeans,
    suppressed_bins,
)

TRAINING_FREE = ("ring-key", "vlad", "fft-vlad")


def scans_of(seed: int, n: int = 3, n_az: int = 24, n_bins: int = 64) -> np.ndarray:
    """Random power with some structure (a decaying profile plus speckle)."""
    rng = np.random.default_rng(seed)
    profile = np.exp(-np.arange(n_bins) / (n_bins / 3))
    return (0.5 * profile * rng.random((n, n_az, n_bins)) + 0.3 * rng.random((n, n_az, 1)))\
        .astype(np.float32)  # fmt: skip


def small(name: str, map_scans: np.ndarray, **options):
    """A small ``name`` through the registry (fitted on ``map_scans`` when it needs it)."""
    options |= {"rings": 8} if name == "ring-key" else {"clusters": 4, "bins": 16}
    rep = build_representation(name, range_resolution=1.0, min_range=2.0, **options)
    return rep.fit(map_scans) if REPRESENTATIONS[name].needs_fitting else rep


def test_registry_entries_form_a_third_kind():
    assert KINDS == ("raw", "network", "training-free")
    for name in TRAINING_FREE:
        info = REPRESENTATIONS[name]
        assert info.kind == "training-free" and info.needs_range_resolution
        assert name not in NETWORKS and name not in RAW_SCANS
        assert info.needs_fitting == (name != "ring-key")
    assert not any(REPRESENTATIONS[n].needs_fitting for n in RAW_SCANS + NETWORKS)
    built = [build_representation(n, range_resolution=0.0432) for n in TRAINING_FREE]
    assert [type(b) for b in built] == [RingKey, VLAD, FFTVLAD]
    assert [b.name for b in built] == list(TRAINING_FREE)
    assert [b.dim for b in built] == [128, 64 * 512, 64 * 257]


@pytest.mark.parametrize("name", TRAINING_FREE)
@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    n_az=st.integers(4, 40),
    n_bins=st.integers(20, 90),
    shift=st.integers(-100, 100),
)
def test_exactly_invariant_to_circular_shifts_of_the_rows(name, seed, n_az, n_bins, shift):
    scans = scans_of(seed, n_az=n_az, n_bins=n_bins)
    rep = small(name, scans_of(seed + 1, n=4, n_az=8, n_bins=n_bins))
    out = rep.embed(scans)
    assert out.shape == (3, rep.dim) and out.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, rtol=1e-5)
    assert np.array_equal(rep.embed(np.roll(scans, shift, axis=1)), out)
    permuted = scans[:, np.random.default_rng(seed).permutation(n_az)]
    assert np.array_equal(rep.embed(permuted), out)  # any reordering, in fact


@pytest.mark.parametrize("name", TRAINING_FREE)
def test_descriptors_tell_scans_apart(name):
    scans = scans_of(5, n=4)
    out = small(name, scans_of(6, n=4)).embed(scans)
    distances = np.linalg.norm(out[:, None] - out[None], axis=2)
    assert distances[~np.eye(4, dtype=bool)].min() > 1e-3


@pytest.fixture(scope="module")
def oxford(shared_data):
    from lookaround.data import open_sequence

    sequence = open_sequence(shared_data / "oxford-tiny")
    return sequence, np.stack(list(sequence.iter_scans()))


@pytest.mark.parametrize("name", TRAINING_FREE)
def test_real_oxford_scans_are_exactly_invariant(oxford, name):
    sequence, scans = oxford
    assert scans.shape == (11, 400, 3768)
    options = {} if name == "ring-key" else {"clusters": 16}
    rep = build_representation(name, range_resolution=sequence.range_resolution, **options)
    if REPRESENTATIONS[name].needs_fitting:
        rep = rep.fit(sequence, max_rows=2000)  # the map: the sequence itself, read lazily
    out = rep.embed(scans[:4])
    for shift in (1, 37, 200, 399):
        assert np.array_equal(rep.embed(np.roll(scans[:4], shift, axis=1)), out)
    assert np.linalg.norm(out[0] - out[3]) > 1e-3  # 0.75 s apart: close but not equal


def test_band_means_known_answer():
    x = scans_of(0, n=2, n_az=3, n_bins=23)
    for n_bands, start, zero_below in [(5, 0, 0), (5, 4, 0), (7, 0, 6), (3, 2, 9), (23, 0, 0)]:
        expected = np.zeros((2, 3, n_bands))
        n = 23 - start
        for i in range(n_bands):
            lo, hi = start + (i * n) // n_bands, start + ((i + 1) * n) // n_bands
            for b in range(lo, hi):
                if b >= zero_below:
                    expected[:, :, i] += x[:, :, b]
            expected[:, :, i] /= hi - lo
        got = band_means(x, n_bands, start=start, zero_below=zero_below)
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)
    assert suppressed_bins(60 * 0.0432, 0.0432) == 60


def test_canonical_rows_is_a_permutation_that_forgets_the_order():
    x = scans_of(1, n=2, n_az=9, n_bins=5)
    out = canonical_rows(x)
    for s in range(2):
        assert sorted(map(bytes, out[s])) == sorted(map(bytes, x[s]))
    assert np.array_equal(canonical_rows(x[:, ::-1]), out)


def test_ring_key_known_answer():
    x = scans_of(2, n=2, n_az=5, n_bins=30)
    rep = RingKey(range_resolution=0.5, rings=4, min_range=3.0)  # drops 6 bins, 24 left
    expected = np.zeros((2, 4))
    for s in range(2):
        for ring in range(4):
            bins = range(6 + 6 * ring, 12 + 6 * ring)
            expected[s, ring] = sum(x[s, a, b] for a in range(5) for b in bins) / (5 * 6)
        expected[s] -= expected[s].mean()
        expected[s] /= np.sqrt((expected[s] ** 2).sum())
    np.testing.assert_allclose(rep.embed(x), expected, rtol=1e-5, atol=1e-6)
    assert not RingKey(1.0, rings=4, min_range=0).embed(np.full((1, 3, 8), 0.4)).any()


def test_fft_rows_known_answer_with_an_explicit_dft():
    x = scans_of(3, n=1, n_az=6, n_bins=12)
    rep = FFTVLAD(range_resolution=1.0, clusters=2, bins=12, min_range=0.0)
    rows = canonical_rows(x)[0].astype(np.float64)  # bins == n_bins: no resizing
    expected = np.zeros((6, 7))
    for a in range(6):
        for k in range(7):  # the non-redundant half of a real signal's spectrum
            term = sum(rows[a, n] * np.exp(-2j * np.pi * k * n / 12) for n in range(12))
            expected[a, k] = abs(term)
        expected[a] /= np.sqrt((expected[a] ** 2).sum())
    np.testing.assert_allclose(rep.local_rows(x)[0], expected, rtol=1e-5, atol=1e-6)
    # a circular shift along range changes only the phases: the same magnitude rows
    shifted = rep.local_rows(np.roll(x, 5, axis=2))[0]
    np.testing.assert_allclose(np.sort(shifted, axis=0), np.sort(expected, axis=0), atol=1e-6)


@pytest.mark.parametrize("cls", [VLAD, FFTVLAD])
def test_vlad_known_answer_with_explicit_residual_loops(cls):
    x = scans_of(4, n=2, n_az=10, n_bins=40)
    unfitted = cls(range_resolution=1.0, clusters=3, bins=8, min_range=4.0)
    rows = unfitted.local_rows(x).astype(np.float64)
    vocabulary = rows[0, [0, 4, 8]] + 0.01  # three centroids near map rows
    rep = cls(1.0, clusters=3, bins=8, min_range=4.0, vocabulary=vocabulary)
    expected = np.zeros((2, 3, rows.shape[2]))
    for s in range(2):
        for a in range(10):
            d = [sum((rows[s, a, j] - vocabulary[k, j]) ** 2 for j in range(rows.shape[2]))
                 for k in range(3)]  # fmt: skip
            k = int(np.argmin(d))
            expected[s, k] += rows[s, a] - vocabulary[k]
    expected = expected.reshape(2, -1)
    expected = np.sign(expected) * np.sqrt(np.abs(expected))
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(rep.embed(x), expected, rtol=1e-5, atol=1e-6)


def test_fitting_is_deterministic_immutable_and_keys_the_vocabulary():
    map_scans, other_map = scans_of(7, n=4), scans_of(8, n=4)
    rep = VLAD(range_resolution=1.0, clusters=4, bins=16, min_range=2.0)
    fitted = rep.fit(map_scans, seed=1)
    again = rep.fit(map_scans, seed=1)
    assert not rep.fitted and fitted.fitted and fitted is not rep
    assert np.array_equal(fitted.vocabulary, again.vocabulary) and fitted.key == again.key
    assert fitted.key.startswith(rep.settings)
    assert rep.fit(map_scans, seed=2).key != fitted.key
    assert rep.fit(other_map, seed=1).key != fitted.key
    assert VLAD(1.0, clusters=4, bins=16, min_range=2.0, vocabulary=fitted.vocabulary).key == (
        fitted.key
    )
    assert (
        FFTVLAD(1.0, clusters=4, bins=16, min_range=2.0)
        .fit(map_scans)
        .key.startswith("fft-vlad-4x9-16b-2m-1m-")
    )
    with pytest.raises(ValueError):
        fitted.vocabulary[0, 0] = 1.0  # read-only: the key stays true


class ListSequence:
    """A ScanSequence of in-memory scans that records what was read."""

    name = "list"
    range_resolution = 1.0

    def __init__(self, scans: np.ndarray) -> None:
        self.scans = scans
        self.timestamps = np.arange(len(scans), dtype=np.int64) * 250_000
        self.read: list[int] = []

    def __len__(self) -> int:
        return len(self.scans)

    @property
    def fingerprint(self) -> str:
        return array_fingerprint(self.scans)

    def scan(self, index: int) -> np.ndarray:
        return self.scans[index]

    def iter_scans(self, indices=None, workers=1):
        for i in range(len(self)) if indices is None else indices:
            self.read.append(i)
            yield self.scans[i]


def test_fitting_on_a_sequence_reads_only_the_scans_it_needs():
    scans = scans_of(9, n=20, n_az=10)
    sequence = ListSequence(scans)
    rep = FFTVLAD(range_resolution=1.0, clusters=4, bins=16, min_range=2.0)
    fitted = rep.fit(sequence, max_rows=50, batch_size=2)
    assert sequence.read == [0, 5, 10, 14, 19]  # ceil(50 / 10) evenly spaced scans
    assert fitted.key == rep.fit(scans[[0, 5, 10, 14, 19]], max_rows=50).key


@pytest.mark.parametrize("name", TRAINING_FREE)
def test_bad_scans_raise_input_errors_naming_the_argument(name):
    rep = small(name, scans_of(0))
    with pytest.raises(InputError, match="scans must be a non-empty"):
        rep.embed(np.zeros((24, 64), np.float32))
    bad = scans_of(0)
    bad[0, 1, 2] = np.nan
    with pytest.raises(InputError, match="scans contains NaN"):
        rep.embed(bad)
    with pytest.raises(InputError, match="scans must be power in"):
        rep.embed(2 * scans_of(0) + 1)
    with pytest.raises(InputError, match="range_resolution"):
        build_representation(name, range_resolution=0.0)


def test_unfitted_and_unfittable_vocabularies_raise_input_errors():
    rep = FFTVLAD(range_resolution=1.0, clusters=8, bins=16, min_range=2.0)
    with pytest.raises(InputError, match="embed: fft-vlad has no vocabulary: fit it on the map"):
        rep.embed(scans_of(0))
    with pytest.raises(InputError, match="key: fft-vlad has no vocabulary"):
        _ = rep.key
    with pytest.raises(InputError, match="map_scans: 6 azimuth rows cannot fit 8 clusters"):
        rep.fit(scans_of(0, n=1, n_az=6))
    with pytest.raises(InputError, match="map_scans: the map sequence has no scans"):
        rep.fit(ListSequence(scans_of(0)[:0]))
    with pytest.raises(InputError, match="bins: the scans have 12 range bins"):
        rep.fit(scans_of(0, n_bins=12))
    with pytest.raises(InputError, match="min_range"):
        FFTVLAD(1.0, bins=4, min_range=70.0).fit(scans_of(0))
    with pytest.raises(InputError, match=r"vocabulary must be \(clusters, local_dim\)"):
        FFTVLAD(1.0, clusters=8, bins=16, vocabulary=np.zeros((8, 16)))
    with pytest.raises(InputError, match="vocabulary contains NaN"):
        VLAD(1.0, clusters=1, bins=2, vocabulary=np.full((1, 2), np.nan))
    with pytest.raises(InputError, match="max_rows must be >= clusters"):
        rep.fit(scans_of(0), max_rows=4)
    with pytest.raises(InputError, match="rings: 128 rings need"):
        RingKey(range_resolution=1.0).embed(scans_of(0))


@pytest.mark.parametrize("name", TRAINING_FREE)
def test_threads_do_not_change_the_descriptors(name):
    scans, map_scans = scans_of(10, n=5), scans_of(11, n=4)
    one, three = (small(name, map_scans, threads=t) for t in (1, 3))
    assert one.key == three.key
    assert np.array_equal(three.embed(scans), one.embed(scans))
    with pytest.raises(InputError, match="threads must be >= 1"):
        build_representation(name, range_resolution=1.0, threads=0)


def test_kmeans_finds_separated_clusters_and_is_seeded():
    rng = np.random.default_rng(0)
    means = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    data = np.concatenate([m + 0.1 * rng.standard_normal((40, 2)) for m in means])
    found = kmeans(data, 3, 20, np.random.default_rng(1))
    found = found[np.lexsort(np.round(found).T[::-1])]  # (0, 0), (0, 5), (5, 0)
    expected = np.array([data[i * 40 : (i + 1) * 40].mean(axis=0) for i in (0, 2, 1)])
    np.testing.assert_allclose(found, expected, atol=1e-6)
    again = kmeans(data, 3, 20, np.random.default_rng(1))
    assert np.array_equal(kmeans(data, 3, 20, np.random.default_rng(1)), again)
    assert np.array_equal(kmeans(np.ones((5, 2)), 2, 5, np.random.default_rng(0)), np.ones((2, 2)))


def test_the_embedding_cache_is_keyed_by_the_vocabulary(tmp_path):
    from lookaround.represent.embed import embed_sequence

    sequence = ListSequence(scans_of(12, n=6))
    rep = FFTVLAD(range_resolution=1.0, clusters=4, bins=16, min_range=2.0)
    with pytest.raises(InputError, match="fit it on the map traversal first"):
        embed_sequence(sequence, rep, tmp_path)
    fitted = rep.fit(sequence.scans, seed=0)
    first = embed_sequence(sequence, fitted, tmp_path, batch_size=4)
    assert not first.reused and first.descriptors.shape == (6, fitted.dim)
    np.testing.assert_allclose(first.descriptors, fitted.embed(sequence.scans), atol=1e-6)
    assert embed_sequence(sequence, rep.fit(sequence.scans, seed=0), tmp_path).reused
    other = embed_sequence(sequence, rep.fit(sequence.scans, seed=3), tmp_path)
    assert not other.reused and other.path != first.path


def test_places_are_recognised_under_random_rotations():
    """Two traversals of 16 synthetic places, every scan at a random rotation: the
    rotation-invariant descriptors find each query's place; the raw thumbnail does not."""

    def traversal(scans_seed):
        scans, _, place = place_dataset(16, 1, 64, 128, 0.1, 50.0, 0, scans_seed)
        return scans, place

    (map_scans, map_place), (query_scans, query_place) = traversal(1), traversal(2)

    def recall_at_1(rep) -> float:
        m, q = rep.embed(map_scans), rep.embed(query_scans)
        nearest = np.linalg.norm(q[:, None] - m[None], axis=2).argmin(axis=1)
        return float(np.mean(map_place[nearest] == query_place))

    options = {"range_resolution": 1.0, "min_range": 0.0}
    assert recall_at_1(build_representation("ring-key", rings=32, **options)) == 1.0
    for name in ("vlad", "fft-vlad"):
        rep = build_representation(name, clusters=16, bins=32, **options).fit(map_scans)
        assert recall_at_1(rep) == 1.0
    assert recall_at_1(build_representation("raw-polar", thumbnail=(16, 16))) <= 0.5


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("ring-key", {}, "ring-key needs range_resolution"),
        ("scan-context", {}, "scan-context needs range_resolution"),
        ("raw-polar", {"colour": "red"}, "'colour' is not an option of raw-polar"),
        ("raw-polar", {"thumbnail": 0}, "raw-polar options"),
        ("vlad", {"clusters": "a", "range_resolution": 0.5}, "vlad options"),
        ("kradar", {"colour": "red"}, "kradar options .* 'colour'"),
    ],
)
def test_build_representation_refuses_missing_unknown_or_mistyped_options(name, options, message):
    from lookaround.represent.registry import build_representation

    with pytest.raises(InputError, match=message):
        build_representation(name, **options)
