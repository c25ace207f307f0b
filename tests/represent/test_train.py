import csv
import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from represent_helpers import cluttered_places, place_dataset

from lookaround.core.errors import InputError
from lookaround.represent import NetConfig, make_net, read_checkpoint
from lookaround.represent.training import (
    BEST,
    START,
    PlaceBatches,
    ResizedScans,
    TrainConfig,
    ValidationScore,
    ValidationSet,
    chosen_epoch,
    gain_standard_error,
    make_miner,
    recall_at_1,
    train,
    validate,
)

SRC = Path(__file__).resolve().parents[2] / "src"
TINY_NET = NetConfig(width=0.125, input_size=(32, 32), descriptor_size=1024)


def tiny_run(epochs: int, **overrides) -> TrainConfig:
    options = dict(
        net=TINY_NET,
        epochs=epochs,
        places_per_batch=4,
        scans_per_place=2,
        batches_per_epoch=2,
        lr=3e-4,
        kmeans_scans=16,
    )
    return TrainConfig(**{**options, **overrides})


@pytest.fixture(scope="module")
def tiny():
    scans, xy, _ = place_dataset(8, 3, 32, 32, 0.5, 50.0, places_seed=0, scans_seed=1)
    return scans, xy


def test_training_raises_recall_on_places_it_never_saw(tmp_path):
    """64 places of small targets, 4 scans each under wide clutter of their own; validated
    on 24 other places, two traversals each the other's map: 60 steps lift recall@1 far
    beyond the untrained network's and beyond the gain's standard error."""
    scans, xy = cluttered_places(64, 4, 32, 64, places_seed=0, scans_seed=1)
    a, a_xy = cluttered_places(24, 1, 32, 64, places_seed=7, scans_seed=2)
    b, b_xy = cluttered_places(24, 1, 32, 64, places_seed=7, scans_seed=3)
    validation = [ValidationSet(a, a_xy, b, b_xy), ValidationSet(b, b_xy, a, a_xy)]
    config = TrainConfig(
        net=NetConfig(width=0.125, input_size=(32, 64), descriptor_size=256),
        epochs=4, batches_per_epoch=15, lr=3e-4, kmeans_scans=64, validation_radius=15.0,
    )  # fmt: skip
    result = train(scans, xy, tmp_path, config, validation, progress=False)
    history = result.history
    assert [row["epoch"] for row in history] == list(range(5))
    chosen = chosen_epoch(history)
    assert chosen > 0 and history[-1]["loss"] < 0.5 * history[0]["loss"]
    gain = history[chosen]["val_recall_at_1"] - history[0]["val_recall_at_1"]
    assert gain >= 0.3 and gain > 3 * history[chosen]["val_gain_se"]
    with open(tmp_path / "history.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 and float(rows[-1]["loss"]) == pytest.approx(history[-1]["loss"])
    assert (tmp_path / "history.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    best = read_checkpoint(tmp_path / BEST)
    assert len(best.train["history"]) == chosen + 1
    start = read_checkpoint(tmp_path / START).train["history"]
    assert [row["epoch"] for row in start] == [0]


class CountedScans:
    """An indexable of scans that counts how often each is read."""

    def __init__(self, scans):
        self.scans, self.reads = scans, np.zeros(len(scans), dtype=int)

    def __len__(self):
        return len(self.scans)

    def __getitem__(self, i):
        self.reads[i] += 1
        return self.scans[i]


def test_resized_scans_read_each_scan_once_and_give_what_the_network_sees():
    scans, _, _ = place_dataset(3, 2, 40, 70, 0.5, 50.0, places_seed=0, scans_seed=1)
    counted = CountedScans(scans)
    kept = ResizedScans(counted, (32, 48))
    net = make_net(NetConfig(width=0.125, input_size=(32, 48), descriptor_size=512))
    for _ in range(3):
        batch = np.stack([kept[i] for i in range(len(kept))])
    assert counted.reads.tolist() == [1] * 6 and batch.shape == (6, 32, 48)
    with torch.no_grad():
        torch.testing.assert_close(net(torch.from_numpy(batch)), net(torch.from_numpy(scans)))


def test_the_default_miner_keeps_triplets_whose_negative_is_closer_than_the_positive():
    """Unit descriptors at angles: anchor 0 and positive 1 (label 0) lie 1.0 apart;
    negative 2 (label 1) 0.35 from the anchor (hard: closer than the positive), negative 3
    1.05 from it (semihard: within the margin of 0.1)."""
    degrees = torch.tensor([0.0, 60.0, 20.0, -2 * math.degrees(math.asin(0.525))])
    emb = torch.stack([torch.cos(torch.deg2rad(degrees)), torch.sin(torch.deg2rad(degrees))], 1)
    labels = torch.tensor([0, 0, 1, 1])
    config = TrainConfig()

    def mined(miner) -> set[tuple[int, int, int]]:
        return set(zip(*(t.tolist() for t in miner(emb, labels)), strict=True))

    every = mined(make_miner(config))
    assert {(0, 1, 2), (0, 1, 3)} <= every
    semihard = mined(make_miner(dataclasses.replace(config, triplets="semihard")))
    assert (0, 1, 3) in semihard and (0, 1, 2) not in semihard


class FlatEmbedding:
    """A stand-in network whose descriptor of a scan is the scan itself, flattened."""

    def embed(self, scans, batch_size=16):
        return np.asarray(scans, dtype=np.float32).reshape(len(scans), -1)


def test_validation_pools_the_pairs_and_blocks_consecutive_queries():
    """Map scans at x = 0, 10, ..., 490 m (one-hot descriptors); the query traversal the
    same, its first 25 descriptors those of the place 100 m on (misses): 25/50 hits."""
    eye = np.eye(50, dtype=np.float32)
    xy = np.column_stack([np.arange(50) * 10.0, np.zeros(50)])
    moved = np.concatenate([eye[10:35], eye[25:]])
    pair = ValidationSet(eye, xy, moved, xy)
    score = validate(FlatEmbedding(), pair, 5.0)
    assert score.hits.tolist() == [False] * 25 + [True] * 25
    assert score.blocks.tolist() == [0] * 20 + [1] * 20 + [2] * 10
    both = validate(FlatEmbedding(), [pair, ValidationSet(moved, xy, eye, xy)], 5.0)
    assert len(both.hits) == 100 and both.blocks.max() == 5
    assert recall_at_1(FlatEmbedding(), pair, 5.0) == 0.5
    far = ValidationSet(eye, xy, eye, xy + [0.0, 100.0])
    with pytest.raises(InputError, match="no validation query has a map scan within"):
        validate(FlatEmbedding(), far, 5.0)


@pytest.mark.parametrize("seed", range(3))
def test_gain_standard_error_is_the_batch_means_estimate(seed):
    """Equal blocks: the standard error of the mean of the block means."""
    rng = np.random.default_rng(seed)
    blocks = np.repeat(np.arange(8), 20)
    start = ValidationScore(rng.random(160) < 0.6, blocks)
    later = ValidationScore(rng.random(160) < 0.7, blocks)
    means = (later.hits.astype(float) - start.hits).reshape(8, 20).mean(axis=1)
    expected = means.std(ddof=1) / math.sqrt(8)
    assert gain_standard_error(start, later) == pytest.approx(expected)
    assert gain_standard_error(start, start) == 0.0
    with pytest.raises(InputError, match="not of the same queries"):
        gain_standard_error(start, ValidationScore(later.hits[:-1], blocks[:-1]))


def test_a_trained_epoch_is_chosen_only_when_it_beats_epoch_0_by_more_than_its_error():
    def rows(*pairs):
        return [{"val_recall_at_1": r, "val_gain_se": se} for r, se in pairs]

    nan = math.nan
    # epoch 2 is the highest but within its error of epoch 0; 1 and 3 clear theirs
    assert chosen_epoch(rows((0.80, nan), (0.83, 0.02), (0.85, 0.06), (0.84, 0.01))) == 3
    assert chosen_epoch(rows((0.80, nan), (0.82, 0.03), (0.79, 0.01))) == 0
    assert chosen_epoch(rows((nan, nan), (nan, nan), (nan, nan))) == 2  # no validation


def test_resume_continues_exactly_as_an_uninterrupted_run(tiny, tmp_path):
    scans, xy = tiny
    straight = train(scans, xy, tmp_path / "a", tiny_run(2), progress=False)
    train(scans, xy, tmp_path / "b", tiny_run(1), progress=False)  # "interrupted" after 1
    resumed = train(scans, xy, tmp_path / "b", tiny_run(2), progress=False)
    assert resumed.model_sha256 == straight.model_sha256
    assert [r["loss"] for r in resumed.history] == [r["loss"] for r in straight.history]
    again = train(scans, xy, tmp_path / "b", tiny_run(2), progress=False)  # nothing left
    assert again.model_sha256 == straight.model_sha256


def test_resume_refuses_a_different_config(tiny, tmp_path):
    scans, xy = tiny
    train(scans, xy, tmp_path, tiny_run(1), progress=False)
    with pytest.raises(InputError, match="trained with another config"):
        train(scans, xy, tmp_path, tiny_run(2, lr=1e-3), progress=False)


def test_resume_refuses_other_scans_or_positions(tiny, tmp_path):
    scans, xy = tiny
    train(scans, xy, tmp_path, tiny_run(1), progress=False)
    changed = scans.copy()
    changed[5] = 1.0 - changed[5]
    with pytest.raises(InputError, match="trained on other scans or positions"):
        train(changed, xy, tmp_path, tiny_run(2), progress=False)
    with pytest.raises(InputError, match="trained on other scans or positions"):
        train(scans, xy + [1.0, 0.0], tmp_path, tiny_run(2), progress=False)
    assert len(train(scans, xy, tmp_path, tiny_run(2), progress=False).history) == 3


def test_batches_agree_with_the_radii():
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(0, 500, 400), rng.uniform(0, 20, 400)])
    config = TrainConfig(places_per_batch=6, scans_per_place=3, negative_radius=40.0)
    batches = PlaceBatches(xy, config)
    for seed in range(20):
        index, labels = batches.draw(np.random.default_rng(seed))
        assert len(index) == len(labels) and len(set(labels.tolist())) >= 2
        for i in range(len(index)):
            for j in range(len(index)):
                d = math.dist(xy[index[i]], xy[index[j]])
                if labels[i] == labels[j]:
                    assert d <= config.positive_radius
                else:
                    assert d > config.negative_radius


def test_batches_per_epoch_default_to_one_pass_and_split_between_ranks():
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(0, 500, 400), rng.uniform(0, 20, 400)])
    config = TrainConfig(places_per_batch=6, scans_per_place=3, negative_radius=40.0)
    batches = PlaceBatches(xy, config)  # 400 scans // (6 * 3) = 22 batches per epoch
    assert [batches.per_rank(world) for world in (1, 2, 3, 50)] == [22, 11, 8, 1]
    fixed = PlaceBatches(xy, dataclasses.replace(config, batches_per_epoch=5))
    assert [fixed.per_rank(world) for world in (1, 2)] == [5, 3]


def test_bad_training_inputs(tiny):
    scans, xy = tiny
    with pytest.raises(InputError, match="24 scans but 23 positions"):
        train(scans, xy[:-1], "unused", tiny_run(1))
    with pytest.raises(InputError, match="no two training scans lie within"):
        PlaceBatches(np.column_stack([np.arange(10) * 100.0, np.zeros(10)]), TrainConfig())
    with pytest.raises(InputError, match="span too little ground"):
        PlaceBatches(np.zeros((10, 2)), TrainConfig())
    with pytest.raises(InputError, match="negative_radius"):
        TrainConfig(positive_radius=15.0, negative_radius=10.0)
    with pytest.raises(InputError, match="triplets must be one of"):
        TrainConfig(triplets="random")
    with pytest.raises(InputError, match="radius"):
        TrainConfig(validation_radius=0.0)


def test_distributed_training_under_torchrun_with_two_cpu_processes(tiny, tmp_path):
    scans, xy = tiny
    np.save(tmp_path / "scans.npy", scans)
    np.save(tmp_path / "xy.npy", xy)
    env = {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"}
    command = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
        "-m", "lookaround.represent.training", "--scans", str(tmp_path / "scans.npy"),
        "--positions", str(tmp_path / "xy.npy"), "--out", str(tmp_path / "run"),
        "--epochs", "1", "--width", "0.125", "--input-size", "32", "32",
        "--descriptor-size", "1024",
        "--places-per-batch", "4", "--scans-per-place", "2", "--batches-per-epoch", "4",
        "--kmeans-scans", "16", "--no-progress",
    ]  # fmt: skip
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    ckpt = read_checkpoint(tmp_path / "run" / "last.safetensors")
    assert ckpt.train["world_size"] == 2
    assert [row["epoch"] for row in ckpt.train["history"]] == [0, 1]
    assert ckpt.config == TINY_NET
