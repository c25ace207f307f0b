import numpy as np
import pytest

from lookaround.cli import run
from lookaround.embed import embed_sequence
from lookaround.errors import InputError
from lookaround.registry import build_representation
from lookaround.represent import RawCartesian, RawPolar
from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, simulate
from lookaround.sim.traversal import write_simulated


@pytest.fixture(scope="module")
def day():
    config = SimulationConfig(
        seed=4,
        n_days=1,
        city=CityConfig(blocks_x=2, blocks_y=2),
        route=RouteConfig(n_edges=2, retrace_edges=0),
    )
    return simulate(config)[0]


class Counting:
    """A representation that counts the scans it embeds."""

    name, dim, key = "counting", 3, "counting-v1"

    def __init__(self):
        self.seen = 0

    def embed(self, scans):
        self.seen += len(scans)
        return np.stack(
            [scans.mean(axis=(1, 2)), scans.max(axis=(1, 2)), scans[:, 0].mean(axis=1)], axis=1
        ).astype(np.float32)


def test_cache_is_written_then_reused(day, tmp_path):
    rep = Counting()
    first = embed_sequence(day, rep, tmp_path, batch_size=7)
    assert not first.reused and first.descriptors.shape == (len(day), 3)
    assert rep.seen == len(day)
    np.testing.assert_allclose(first.descriptors[5], rep.embed(day.scan(5)[None])[0])
    again = embed_sequence(day, rep, tmp_path)
    assert again.reused and again.path == first.path
    assert rep.seen == len(day) + 1  # only the check above, nothing re-embedded
    np.testing.assert_array_equal(again.descriptors, first.descriptors)


def test_changed_representation_or_scans_recompute(day, tmp_path):
    a = embed_sequence(day, RawPolar((16, 16)), tmp_path)
    b = embed_sequence(day, RawPolar((8, 8)), tmp_path)
    assert a.path != b.path and b.descriptors.shape[1] == 64
    net_a = embed_sequence(day, build_representation("kradar", seed=0, width=0.0625,
                                                    input_size=(64, 32), descriptor_size=256),
                           tmp_path)  # fmt: skip
    net_b = embed_sequence(day, build_representation("kradar", seed=1, width=0.0625,
                                                    input_size=(64, 32), descriptor_size=256),
                           tmp_path)  # fmt: skip
    assert net_a.path != net_b.path  # different weights, different key
    assert not np.allclose(net_a.descriptors, net_b.descriptors)


def test_interrupted_embedding_leaves_no_cache(day, tmp_path):
    class Failing(Counting):
        def embed(self, scans):
            if self.seen > 10:
                raise RuntimeError("interrupted")
            return super().embed(scans)

    with pytest.raises(RuntimeError):
        embed_sequence(day, Failing(), tmp_path, batch_size=8)
    assert list(tmp_path.iterdir()) == []
    assert not embed_sequence(day, Counting(), tmp_path).reused


def test_raw_cartesian_is_rotation_aware_and_normalised(day):
    rep = RawCartesian(day.range_resolution, thumbnail=32)
    scan = day.scan(3)
    d = rep.embed(np.stack([scan, np.roll(scan, 100, axis=0)]))
    assert d.shape == (2, 1024)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-5)
    # a quarter turn of the scan turns the Cartesian thumbnail by 90 degrees
    a, b = d[0].reshape(32, 32), d[1].reshape(32, 32)
    best = min(np.abs(np.rot90(a, k) - b).mean() for k in range(4))
    assert best < 0.5 * np.abs(a - b).mean()
    with pytest.raises(InputError, match="range_resolution"):
        RawCartesian(0.0)


@pytest.fixture(scope="module")
def folder(day, tmp_path_factory):
    return write_simulated(day, tmp_path_factory.mktemp("written") / "seq")


def test_embed_command(folder, tmp_path, capsys):
    args = ["embed", str(folder), "--cache", str(tmp_path / "cache"), "--representation",
            "raw-polar", "--workers", "1"]  # fmt: skip
    assert run(args) == 0
    assert "wrote" in capsys.readouterr().err
    assert run(args) == 0
    assert "reused" in capsys.readouterr().err


def test_train_command_on_simulated_folders(day, folder, tmp_path, capsys):
    truth = folder / "gt" / "ground_truth_kitti.txt"
    out = tmp_path / "run"
    args = [
        "train",
        str(folder),
        "--poses",
        str(truth),
        "--out",
        str(out),
        "--width",
        "0.0625",
        "--input-size",
        "64",
        "32",
        "--descriptor-size",
        "256",
        "--epochs",
        "1",
        "--batches-per-epoch",
        "2",
        "--validate",
        str(folder),
        str(folder),
    ]
    assert run(args) == 0
    assert (out / "last.safetensors").is_file() and (out / "history.csv").is_file()
    rows = (out / "history.csv").read_text().splitlines()
    assert len(rows) == 3  # header, untrained, epoch 1
    assert "recall@1" in capsys.readouterr().err
    # the trained model embeds through the cache
    assert (
        run(
            [
                "embed",
                str(folder),
                "--cache",
                str(tmp_path / "c"),
                "--model",
                str(out / "last.safetensors"),
                "--workers",
                "1",
            ]
        )
        == 0
    )
    cached = sorted((tmp_path / "c").glob("*.npy"))
    assert len(cached) == 1 and np.load(cached[0]).shape == (len(day), 256)


def test_train_rejects_mismatched_poses(day, folder, tmp_path, capsys):
    np.savetxt(tmp_path / "short.txt", np.zeros((5, 2)))
    code = run(
        [
            "train",
            str(folder),
            "--poses",
            str(tmp_path / "short.txt"),
            "--out",
            str(tmp_path / "run"),
        ]
    )
    assert code == 1
    assert f"{len(day)} scans but 5 positions" in capsys.readouterr().err
