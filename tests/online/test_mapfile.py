import json
import shutil

import numpy as np
import pytest
from online_helpers import SYNTHETIC_SCANS, store_synthetic, stream

from lookaround.app.cli import console, run
from lookaround.core.errors import InputError
from lookaround.data import open_sequence
from lookaround.match import load_matches
from lookaround.online import (
    Localiser,
    build_map,
    load_map,
    localise_sequence,
    make_index,
    map_representation,
    open_live,
)
from lookaround.represent.registry import RepresentationSpec, build_representation
from lookaround.sim.synthetic import synthetic_pair


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(200, dim=32, seed=8)


def store(pair, path, **kwargs):
    return store_synthetic(path, pair.map_desc, pair.map_xy, **kwargs)


def test_round_trip_and_localise(pair, tmp_path):
    m = load_map(store(pair, tmp_path / "map"))
    np.testing.assert_array_equal(m.descriptors, pair.map_desc.astype(np.float32))
    assert m.metadata["n_map"] == 200 and m.metadata["dim"] == 32
    assert m.metadata["format_version"] == 2 and m.root == tmp_path / "map"
    assert m.representation == RepresentationSpec("raw-polar")
    assert m.representation_key == "synthetic-v1" and m.scans == SYNTHETIC_SCANS
    stored = [Localiser.from_map(m, W=10, R=10).update(d).index for d in pair.query_desc]
    direct = [Localiser(pair.map_desc, W=10, R=10).update(d).index for d in pair.query_desc]
    # float32 storage of float32 descriptors changes nothing
    assert stored == direct


def test_pca_and_float16_storage(pair, tmp_path):
    m = load_map(store(pair, tmp_path / "pca", pca_dim=8, dtype="float16"))
    assert m.descriptors.shape == (200, 8) and m.descriptors.dtype == np.float16
    assert m.project(pair.query_desc).shape == (200, 8)
    loc = Localiser.from_map(m, W=10, R=10)
    result = [loc.update(d) for d in pair.query_desc][-1]  # takes full-size descriptors
    assert result.matched
    with pytest.raises(InputError, match="pca_dim"):
        store(pair, tmp_path / "bad", pca_dim=100)


def test_refuses_old_versions_corruption_and_truncation(pair, tmp_path):
    path = store(pair, tmp_path / "map")
    raw = bytearray((path / "poses.npy").read_bytes())
    raw[-1] ^= 0xFF
    (path / "poses.npy").write_bytes(bytes(raw))
    with pytest.raises(InputError, match="poses.npy fails its checksum"):
        load_map(path)
    path = store(pair, tmp_path / "map2")
    data = (path / "descriptors.npy").read_bytes()
    (path / "descriptors.npy").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="checksum"):
        load_map(path)
    with pytest.raises(InputError, match="not a readable .npy array|disagree"):
        load_map(path, verify=False)
    meta = json.loads((path / "map.json").read_text())
    (path / "map.json").write_text(json.dumps({**meta, "format_version": 1}))
    with pytest.raises(InputError, match="version 1, this lookaround reads version 2: rebuild it "
                       "with lookaround map build"):  # fmt: skip
        load_map(path)
    for key in ("scans", "n_map"):
        (path / "map.json").write_text(json.dumps({k: v for k, v in meta.items() if k != key}))
        with pytest.raises(InputError, match=f"map.json is not a valid map description: '{key}'"):
            load_map(path)
    del meta["representation"]["key"]
    (path / "map.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="map.json is not a valid map description: 'key'"):
        load_map(path)
    (path / "map.json").write_text("{")
    with pytest.raises(InputError, match="not a valid map description"):
        load_map(path)
    with pytest.raises(InputError, match="not a map"):
        load_map(tmp_path / "nothing")


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda sums: sums.pop("timestamps.npy"),
         r"no checksum for the required file\(s\) \['timestamps.npy'\]"),
        (lambda sums: sums.update({"../elsewhere.npy": "0" * 64}),
         r"checksums of files a map does not have: \['../elsewhere.npy'\]"),
    ],
)  # fmt: skip
def test_checksums_must_cover_the_required_files_and_only_a_map_s(pair, tmp_path, change,
                                                                    message):  # fmt: skip
    path = store(pair, tmp_path / "map")
    meta = json.loads((path / "map.json").read_text())
    change(meta["sha256"])
    (path / "map.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match=message):
        load_map(path)


def test_a_stored_candidate_index_round_trips_and_is_checksummed(pair, tmp_path, caplog):
    path = store(pair, tmp_path / "map", candidate_indices=["ivf", "flat"], dtype="float16")
    stored = load_map(path)
    entry = stored.metadata["candidate_indices"]["ivf"]
    assert entry["file"] == "candidates.ivf.faiss" and entry["parameters"]["n_lists"] == 5
    queries = np.asarray(pair.query_desc, dtype=np.float32)
    for kind in ("ivf", "flat"):
        index = stored.candidate_index(kind)
        fresh = make_index(np.asarray(stored.descriptors, dtype=np.float64), kind)
        assert type(index) is type(fresh) and index.ntotal == 200
        np.testing.assert_array_equal(index.search(queries, 8)[1], fresh.search(queries, 8)[1])
    assert stored.candidate_index("hnsw") is None  # not stored
    # the localiser reads it (and says nothing), or builds one in memory (and says so)
    settings = {"W": 10, "R": 10, "candidates": 5}
    with caplog.at_level("WARNING"):
        from_map = stream(Localiser.from_map(stored, candidate_index="ivf", **settings),
                          pair.query_desc)  # fmt: skip
        assert not caplog.records
        built = stream(Localiser(stored.descriptors, candidate_index=fresh, **settings),
                       pair.query_desc)  # fmt: skip
        Localiser.from_map(stored, candidate_index="hnsw", **settings)
        assert "stores no hnsw candidate index" in caplog.text
    for a, b in zip(from_map, built, strict=True):
        np.testing.assert_array_equal(a, b)
    # another index kind's parameters: rebuilt, not read
    meta = json.loads((path / "map.json").read_text())
    meta["candidate_indices"]["ivf"]["parameters"]["nprobe"] = 1
    (path / "map.json").write_text(json.dumps(meta))
    assert load_map(path).candidate_index("ivf") is None
    raw = bytearray((path / "candidates.flat.faiss").read_bytes())
    raw[-3] ^= 0xFF
    (path / "candidates.flat.faiss").write_bytes(bytes(raw))
    stored = load_map(path)  # the index is checked when it is read
    with pytest.raises(InputError, match="candidates.flat.faiss fails its checksum"):
        stored.candidate_index("flat")
    with pytest.raises(InputError, match="candidates.flat.faiss fails its checksum"):
        Localiser.from_map(stored, candidate_index="flat", **settings)
    (path / "candidates.flat.faiss").unlink()
    with pytest.raises(InputError, match="candidates.flat.faiss is missing"):
        stored.candidate_index("flat")


def test_localise_sequence_refuses_other_scans_and_models(runs, tmp_path):
    teach, repeat = runs
    seq = open_sequence(teach, downsample=2, pooling="max")
    stored = build_map(seq, RepresentationSpec("raw-cartesian"), tmp_path / "map", workers=1)
    scans = stored.scans
    assert (scans.options.downsample, scans.options.pooling.value) == (2, "max")
    assert (scans.n_azimuths, scans.n_bins, scans.range_resolution) == (
        seq.n_azimuths, seq.n_bins, seq.range_resolution,
    )  # fmt: skip
    rep = map_representation(stored)  # raw-cartesian: built at the map's resolution
    assert rep.key == stored.representation_key and "0.6048m" in rep.key
    live = open_live(repeat, stored)  # read as the map was
    matches, latency = localise_sequence(live, rep, stored, W=10, R=10)
    assert len(matches) == len(live) == len(latency) and matches.defined[10:].all()
    assert (latency > 0).all()
    as_is = open_sequence(repeat)  # not downsampled: other options, resolution, bins
    with pytest.raises(InputError, match=r"downsample 1 \(the map: 2\).*pooling.*range "
                       r"resolution \(m\) 0.3024 \(the map: 0.6048\).*n_bins 512 \(the map: "
                       r"256\)"):  # fmt: skip
        localise_sequence(as_is, rep, stored)
    other = build_representation("raw-cartesian", range_resolution=0.3024)
    with pytest.raises(InputError, match="representation key 'raw-cartesian-64-0.6048m-None-pn8'.*"
                       "'raw-cartesian-64-0.3024m-None-pn8': rebuild the map"):  # fmt: skip
        localise_sequence(live, other, stored)
    with pytest.raises(InputError, match="not a checkpoint: no --model to give"):
        map_representation(stored, tmp_path / "w.safetensors")


def test_open_live_refuses_a_corrupt_scan_unless_min_valid_is_lowered(runs, tmp_path):
    from lookaround.data import DataError
    from lookaround.data.png import read_gray_png, write_gray_png

    teach, repeat = runs
    stored = build_map(open_sequence(teach), RepresentationSpec("raw-polar"), tmp_path / "map",
                       workers=1)  # fmt: skip
    live = shutil.copytree(repeat, tmp_path / "live")
    path = open_sequence(live).path(3)
    image = read_gray_png(path)
    write_gray_png(image[: len(image) // 2], path)  # half the rows lost
    with pytest.raises(DataError, match=rf"{path.name}: only \d+ of the \d+ azimuths are valid"):
        open_live(live, stored).read(3)
    assert open_live(live, stored, min_valid=0.5).read(3).valid.mean() == 0.5


@pytest.mark.parametrize(
    "storage, message",
    [
        ({"dtype": "float8"}, "dtype must be one of"),
        ({"pca_dim": 0}, "pca_dim must be >= 1"),
        ({"pca_dim": 10**6}, r"pca_dim must be in \[1, \d+\]"),
    ],
)
def test_map_build_checks_its_storage_before_embedding(runs, tmp_path, storage, message):
    seq = open_sequence(runs[0])
    with pytest.raises(InputError, match=message):
        build_map(seq, RepresentationSpec("raw-polar"), tmp_path / "map", **storage)
    assert not (tmp_path / "map").exists()  # nothing embedded, nothing cached


def errors(capsys):
    """What the commands wrote to stderr since the last call."""
    return capsys.readouterr().err


def test_map_build_and_localise_commands(runs, tmp_path, capsys, caplog, monkeypatch):
    monkeypatch.setattr(console, "width", 10_000)  # messages on one line
    teach, repeat = runs
    build = ["map", "build", str(teach), "--out", str(tmp_path / "map"), "--workers", "1"]
    ivf = ["--candidate-index", "ivf"]
    assert run([*build, "--representation", "raw-polar", *ivf, "--candidate-index", "flat"]) == 0
    assert "flat index, ivf index" in errors(capsys)
    meta = json.loads((tmp_path / "map" / "map.json").read_text())
    assert meta["representation"] == {"name": "raw-polar", "checkpoint": None, "seed": 0,
                                      "key": "raw-polar-64x64-pn8"}  # fmt: skip
    assert meta["scans"] == {
        "max_range": None, "downsample": 1, "pooling": "mean", "range_resolution": 0.3024,
        "n_azimuths": 400, "n_bins": 512,
    }  # fmt: skip
    out = tmp_path / "matches.csv"
    localise = ["localise", str(repeat), "--map", str(tmp_path / "map"), "--out", str(out)]
    assert run([*localise, "-W", "10", "-R", "10"]) == 0  # the recipe comes from the map
    matches = load_matches(out)
    assert len(matches) == len(np.loadtxt(repeat / "radar.timestamps"))
    assert matches.defined[10:].all() and not matches.defined[:10].any()
    assert "latency p50" in errors(capsys)
    # with the candidate stage: the map's ivf and flat indices, an hnsw built in memory
    near = tmp_path / "near.csv"
    many = ["-W", "10", "-R", "10", "--out", str(near)]
    for kind in ("ivf", "hnsw", "flat"):
        assert run([*localise[:-2], *many, "--candidates", "5", "--candidate-index", kind]) == 0
        near_matches = load_matches(near)
        np.testing.assert_array_equal(near_matches.defined, matches.defined)
        assert np.mean(near_matches.index == matches.index) > 0.6  # 0.85 measured
        assert ("stores no hnsw candidate index" in caplog.text) == (kind == "hnsw")
        caplog.clear()
    assert run([*localise, "--candidates", "0"]) == 1
    assert "candidates must be >= 1" in errors(capsys)
    # float32 arithmetic: nearly the same matches; a bad precision is named
    assert run([*localise[:-2], *many, "--precision", "float32"]) == 0
    assert np.mean(load_matches(near).index == matches.index) > 0.9
    assert run([*localise, "--precision", "half"]) == 1
    assert "precision must be 'float64' or 'float32'" in errors(capsys)
    # options that contradict the map's recipe are gone
    assert run([*localise, "--representation", "raw-cartesian"]) == 2
    assert run([*localise, "--downsample", "2"]) == 2
    capsys.readouterr()
    # a live run at another range resolution is refused, naming both
    other = tmp_path / "other"
    shutil.copytree(repeat, other)
    (other / "radar_config.json").write_text(json.dumps({"range_resolution": 0.25}))
    assert run(["localise", str(other), *localise[2:]]) == 1
    err = errors(capsys)
    assert "range resolution (m) 0.25 (the map: 0.3024)" in err
    # a corrupt stored index fails its checksum
    index_file = tmp_path / "map" / "candidates.ivf.faiss"
    index_file.write_bytes(index_file.read_bytes()[:-8])
    assert run([*localise, "--candidates", "5"]) == 1
    assert "candidates.ivf.faiss fails its checksum" in errors(capsys)
    # a map built with another model is refused with a clear message
    meta["representation"]["key"] = "raw-polar-32x32"
    (tmp_path / "map" / "map.json").write_text(json.dumps(meta))
    assert run(localise) == 1
    err = errors(capsys)
    assert "'raw-polar-32x32', the live scans would be embedded with 'raw-polar-64x64-pn8'" in err
    assert "rebuild the map" in err
    # a map of the previous format
    (tmp_path / "map" / "map.json").write_text(json.dumps({**meta, "format_version": 1}))
    assert run(localise) == 1
    assert "rebuild it with lookaround map build" in errors(capsys)
