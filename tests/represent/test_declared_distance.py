"""A representation's declared distance (Scan Context's shift-cosine) reaches every search:
the embedding sidecar, ``lookaround match``, the experiment's tasks, stored maps and the
online localiser; fitted vocabularies travel with stored maps."""

from __future__ import annotations

import json

import numpy as np
import pytest
from online_helpers import stream

from lookaround.app.cli import run
from lookaround.core.errors import InputError
from lookaround.core.io import array_fingerprint
from lookaround.data import open_sequence
from lookaround.experiment.tasks import EvaluationTask, evaluate_pair
from lookaround.match import (
    SearchConfig,
    difference_matrix,
    enhance_contrast,
    load_matches,
    match_descriptors,
    sequence_search,
)
from lookaround.online import (
    Localiser,
    build_map,
    load_map,
    localise_sequence,
    map_representation,
    open_live,
)
from lookaround.represent import RingKey, ScanContext
from lookaround.represent.embed import descriptor_distance, embed_sequence
from lookaround.represent.registry import RepresentationSpec
from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, simulate
from lookaround.sim.traversal import write_simulated

RINGS, SECTORS = 6, 16
DISTANCE = f"shift-cosine:{SECTORS}"


def rotated_route(n: int = 120, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Map descriptors of a smooth route of ``n`` places (``(rings, sectors)`` matrices)
    and a repeat run of the same places, each matrix at a random column rotation plus
    noise: the shift-minimised distance sees the places, the Euclidean one barely."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.random((n, RINGS, SECTORS)), axis=0) / 3
    places = np.abs(np.sin(walk)) + 0.05
    rolls = rng.integers(SECTORS, size=n)
    repeat = np.stack([np.roll(p, r, axis=1) for p, r in zip(places, rolls, strict=True)])
    repeat = repeat + 0.02 * rng.random(repeat.shape)
    return places.reshape(n, -1), repeat.reshape(n, -1)


def accuracy(index: np.ndarray, defined: np.ndarray | None = None) -> float:
    rows = np.arange(len(index))
    keep = np.ones(len(index), bool) if defined is None else defined
    return float(np.mean(np.abs(index[keep] - rows[keep]) <= 2))


def test_match_descriptors_with_the_declared_distance_finds_rotated_places():
    map_desc, query_desc = rotated_route()
    settings = SearchConfig(W=10, R=10, direction="both")
    for search in (None, settings, settings.replace(direction="forward")):
        shifted = match_descriptors(map_desc, query_desc, search, DISTANCE)
        plain = match_descriptors(map_desc, query_desc, search)
        assert accuracy(shifted.index, shifted.defined) >= (1.0 if search is None else 0.9)
        assert accuracy(plain.index, plain.defined) < 0.5


class Scans:
    """A ScanSequence of in-memory scans."""

    range_resolution = 1.0

    def __init__(self, name: str, scans: np.ndarray) -> None:
        self.name, self.scans = name, scans
        self.timestamps = np.arange(len(scans), dtype=np.int64) * 250_000
        self.poses = np.zeros((len(scans), 3))

    def __len__(self) -> int:
        return len(self.scans)

    def scan(self, index: int) -> np.ndarray:
        return self.scans[index]

    def iter_scans(self, indices=None, workers=1):
        for i in range(len(self)) if indices is None else indices:
            yield self.scans[i]

    @property
    def fingerprint(self) -> str:
        return array_fingerprint(self.scans)


def test_the_sidecar_records_the_distance_and_lookaround_match_uses_it(tmp_path, capsys):
    rng = np.random.default_rng(1)
    places = (0.5 * rng.random((30, 32, 40))).astype(np.float32)
    rotated = np.stack([np.roll(p, int(rng.integers(32)), axis=0) for p in places])
    rotated += 0.05 * rng.random(rotated.shape, dtype=np.float32)  # new canonical rows
    rep = ScanContext(range_resolution=1.0, rings=RINGS, sectors=8, min_range=0.0)
    teach = embed_sequence(Scans("teach", places), rep, tmp_path)
    repeat = embed_sequence(Scans("repeat", rotated), rep, tmp_path)
    assert descriptor_distance(teach.path) == "shift-cosine:8"
    ring = embed_sequence(Scans("teach", places), RingKey(1.0, rings=8, min_range=0.0), tmp_path)
    assert descriptor_distance(ring.path) == "euclidean"
    assert "distance" not in json.loads(ring.path.with_suffix(".json").read_text())
    alone = tmp_path / "alone.npy"
    np.save(alone, teach.descriptors)
    assert descriptor_distance(alone) == "euclidean"  # no sidecar

    out = tmp_path / "nn.csv"
    command = ["match", str(teach.path), str(repeat.path), "--out", str(out), "--search", "nn"]
    assert run(command) == 0
    expected = match_descriptors(teach.descriptors, repeat.descriptors, None, "shift-cosine:8")
    np.testing.assert_array_equal(load_matches(out).index, expected.index)
    assert run([*command, "--metric", "euclidean"]) == 0
    plain = match_descriptors(teach.descriptors, repeat.descriptors)
    np.testing.assert_array_equal(load_matches(out).index, plain.index)
    assert (plain.index != expected.index).any()  # the two distances disagree here
    assert run([*command, "--metric", "shift-cosine"]) == 1
    assert "shift-cosine needs the sectors" in capsys.readouterr().err


@pytest.mark.parametrize("method", ["lines", "exact"])
def test_the_online_localiser_computes_its_columns_with_the_distance(method):
    map_desc, query_desc = rotated_route(150, seed=2)
    W, R = 12, 10
    localiser = Localiser(map_desc, W=W, R=R, rwindow=R, direction="both", method=method,
                          distance=DISTANCE)  # fmt: skip
    index, score, direction = stream(localiser, query_desc)
    DD = enhance_contrast(difference_matrix(map_desc, query_desc, DISTANCE), R, shift="bound")
    batch = sequence_search(DD, W=W, rwindow=R, direction="both", causal=True, method=method)
    np.testing.assert_array_equal(index, batch.index)
    np.testing.assert_allclose(score, batch.score, rtol=1e-6)
    assert accuracy(index, index >= 0) > 0.9
    euclidean = stream(Localiser(map_desc, W=W, R=R, method=method), query_desc)[0]
    assert accuracy(euclidean, euclidean >= 0) < 0.5
    with pytest.raises(InputError, match="candidate indexes and PCA are Euclidean"):
        Localiser(map_desc, distance=DISTANCE, candidates=5)
    with pytest.raises(InputError, match="candidate indexes and PCA are Euclidean"):
        Localiser(map_desc, distance=DISTANCE,
                  projection=(np.zeros(4), np.zeros((map_desc.shape[1], 4))))  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A simulated teach and repeat run in the Oxford layout (400 x 512 scans)."""
    config = SimulationConfig(
        seed=3, n_days=2, city=CityConfig(blocks_x=2, blocks_y=2),
        route=RouteConfig(n_edges=2, retrace_edges=0),
    )  # fmt: skip
    root = tmp_path_factory.mktemp("runs")
    return [write_simulated(d, root / d.name) for d in simulate(config)]


def test_maps_store_the_distance_and_localise_with_it(runs, tmp_path):
    teach, repeat = runs
    seq = open_sequence(teach)
    stored = build_map(seq, RepresentationSpec("scan-context"), tmp_path / "map")
    assert stored.distance == "shift-cosine:60" and stored.vocabulary is None
    assert load_map(tmp_path / "map").distance == "shift-cosine:60"
    rep = map_representation(stored)
    matches, _ = localise_sequence(open_live(repeat, stored), rep, stored, W=10, R=10)
    live = rep.embed(np.stack(list(open_sequence(repeat).iter_scans())))
    DD = enhance_contrast(difference_matrix(stored.descriptors, live, stored.distance), 10,
                          shift="bound")  # fmt: skip
    batch = sequence_search(DD, W=10, R=10, causal=True, direction="both", method="lines")
    assert np.mean(matches.index == batch.index) > 0.95  # float32 storage: near ties move
    with pytest.raises(InputError, match="candidate indexes and PCA are Euclidean"):
        build_map(seq, RepresentationSpec("scan-context"), tmp_path / "pca", pca_dim=4)
    with pytest.raises(InputError, match="candidate indexes and PCA are Euclidean"):
        Localiser.from_map(stored, W=10, R=10, candidates=5)


def test_maps_store_a_fitted_vocabulary_that_localise_embeds_with(runs, tmp_path):
    teach, repeat = runs
    seq = open_sequence(teach)
    spec = RepresentationSpec("fft-vlad", seed=4)
    stored = build_map(seq, spec, tmp_path / "map")
    assert stored.vocabulary.shape == (64, 257) and stored.distance == "euclidean"
    assert "vocabulary.npy" in stored.metadata["sha256"]
    rebuilt = map_representation(load_map(tmp_path / "map"))
    assert rebuilt.key == stored.representation_key  # the vocabulary's hash included
    np.testing.assert_array_equal(rebuilt.vocabulary, stored.vocabulary)
    np.testing.assert_allclose(rebuilt.embed(np.stack([seq.scan(0)]))[0], stored.descriptors[0],
                               atol=1e-6)  # fmt: skip
    other = build_map(seq, RepresentationSpec("fft-vlad", seed=5), tmp_path / "other")
    assert other.representation_key != stored.representation_key
    vocabulary = tmp_path / "map" / "vocabulary.npy"
    np.save(vocabulary, np.zeros((64, 257), np.float32))
    with pytest.raises(InputError, match="vocabulary.npy fails its checksum"):
        load_map(tmp_path / "map")


def test_evaluate_pair_computes_the_matrix_with_the_tasks_distance(tmp_path):
    map_desc, query_desc = rotated_route(100, seed=3)
    np.save(tmp_path / "map.npy", map_desc.astype(np.float32))
    np.save(tmp_path / "query.npy", query_desc.astype(np.float32))
    xy = np.column_stack([np.arange(100) * 3.0, np.zeros(100)])
    rows = ((0, 100),)

    def nn(distance: str) -> EvaluationTask:
        return EvaluationTask("scan-context", "nn", "q", str(tmp_path / "map.npy"), rows,
                              str(tmp_path / "query.npy"), rows, 4.0, None, distance)  # fmt: skip

    shifted, plain = (nn(d) for d in (DISTANCE, "euclidean"))
    assert shifted.to_dict()["distance"] == DISTANCE and shifted.pair != plain.pair
    heading = {"map_heading": np.zeros(100), "query_heading": np.zeros(100)}
    [with_distance] = evaluate_pair([shifted], xy, xy, [str(tmp_path / "a.json")], **heading)
    [without] = evaluate_pair([plain], xy, xy, [str(tmp_path / "b.json")], **heading)
    assert with_distance["recall"]["1"] == 1.0 > without["recall"]["1"]
    with pytest.raises(InputError, match="test rows or distances differ"):
        evaluate_pair([shifted, plain], xy, xy, ["c.json", "d.json"], **heading)
    with pytest.raises(InputError, match="unknown distance"):
        nn("manhattan")


def test_lookaround_embed_fits_a_vlad_on_the_first_sequence(runs, tmp_path, capsys):
    teach, repeat = runs
    cache = tmp_path / "cache"
    command = ["embed", str(teach), str(repeat), "--cache", str(cache), "--workers", "1"]
    assert run([*command, "--representation", "fft-vlad"]) == 0
    assert f"fitting fft-vlad on {teach.name}" in capsys.readouterr().err
    files = sorted(cache.glob("*.npy"))
    keys = {json.loads(f.with_suffix(".json").read_text())["representation_key"] for f in files}
    assert len(files) == 2 and len(keys) == 1  # the map's vocabulary embeds both
    from lookaround.represent.registry import build_representation

    rep = build_representation("fft-vlad", range_resolution=0.3024).fit(open_sequence(teach))
    assert keys == {rep.key}
