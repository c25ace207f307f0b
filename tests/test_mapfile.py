import json

import numpy as np
import pytest

from lookaround.cli import run
from lookaround.errors import InputError
from lookaround.match import load_matches
from lookaround.online import Localiser, load_map, save_map
from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, simulate
from lookaround.sim.traversal import write_simulated
from lookaround.synthetic import synthetic_pair


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(200, dim=32, seed=8)


def store(pair, path, **kwargs):
    poses = np.column_stack([pair.map_xy, np.zeros(len(pair.map_xy))])
    ts = np.arange(len(poses), dtype=np.int64) * 250_000
    return save_map(
        path,
        pair.map_desc,
        poses,
        ts,
        representation="synthetic",
        representation_key="synthetic-v1",
        sequence="teach",
        **kwargs,
    )


def test_round_trip_and_localise(pair, tmp_path):
    m = load_map(store(pair, tmp_path / "map"), expect_key="synthetic-v1")
    np.testing.assert_array_equal(m.descriptors, pair.map_desc.astype(np.float32))
    assert m.metadata["n_map"] == 200 and m.metadata["dim"] == 32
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


def test_refuses_other_models_corruption_and_truncation(pair, tmp_path):
    path = store(pair, tmp_path / "map")
    with pytest.raises(InputError, match="built with representation 'synthetic-v1'"):
        load_map(path, expect_key="kradar-0123")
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
    with pytest.raises(InputError, match="unreadable map file|disagree"):
        load_map(path, verify=False)
    (path / "map.json").write_text(json.dumps({"format_version": 1}))
    with pytest.raises(InputError, match="not a valid map description"):
        load_map(path)
    with pytest.raises(InputError, match="not a map"):
        load_map(tmp_path / "nothing")


def test_map_build_and_localise_commands(tmp_path, capsys):
    config = SimulationConfig(
        seed=6,
        n_days=2,
        city=CityConfig(blocks_x=2, blocks_y=2),
        route=RouteConfig(n_edges=2, retrace_edges=0),
    )
    teach, repeat = (write_simulated(d, tmp_path / d.name) for d in simulate(config))
    assert (
        run(
            [
                "map",
                "build",
                str(teach),
                "--out",
                str(tmp_path / "map"),
                "--representation",
                "raw-polar",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    out = tmp_path / "matches.csv"
    localise = ["localise", str(repeat), "--map", str(tmp_path / "map"), "--out", str(out)]
    assert run([*localise, "--representation", "raw-polar", "-W", "10", "-R", "10"]) == 0
    matches = load_matches(out)
    assert len(matches) == len(np.loadtxt(repeat / "radar.timestamps"))
    assert matches.defined[10:].all() and not matches.defined[:10].any()
    assert "latency p50" in capsys.readouterr().err
    # with the candidate stage
    near = tmp_path / "near.csv"
    many = ["--representation", "raw-polar", "-W", "10", "-R", "10", "--out", str(near)]
    for kind in ("ivf", "hnsw", "flat"):
        assert run([*localise[:-2], *many, "--candidates", "5", "--candidate-index", kind]) == 0
        near_matches = load_matches(near)
        np.testing.assert_array_equal(near_matches.defined, matches.defined)
        assert np.mean(near_matches.index == matches.index) > 0.6  # 0.85 measured
    assert run([*localise, "--representation", "raw-polar", "--candidates", "0"]) == 1
    assert "candidates must be >= 1" in capsys.readouterr().err
    # float32 arithmetic: nearly the same matches; a bad precision is named
    assert run([*localise[:-2], *many, "--precision", "float32"]) == 0
    assert np.mean(load_matches(near).index == matches.index) > 0.9
    assert run([*localise, "--representation", "raw-polar", "--precision", "half"]) == 1
    assert "precision must be 'float64' or 'float32'" in capsys.readouterr().err
    # a map built with another representation is refused with a clear message
    code = run([*localise, "--representation", "raw-cartesian"])
    assert code == 1 and "rebuild the map" in capsys.readouterr().err
