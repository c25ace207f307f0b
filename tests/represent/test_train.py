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
from represent_helpers import place_dataset

from lookaround.core.errors import InputError
from lookaround.represent import NetConfig, read_checkpoint
from lookaround.represent.training import PlaceBatches, TrainConfig, ValidationSet, train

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


def test_training_lowers_loss_and_raises_recall_over_untrained(tmp_path):
    """24 places 50 m apart, 12 scans each (random rotation + clutter); validation: a new
    traversal of the same places (new rotations and clutter), map and query one scan each."""
    torch.set_num_threads(2)
    scans, xy, _ = place_dataset(24, 12, 64, 64, 0.5, 50.0, places_seed=0, scans_seed=1)
    v_scans, v_xy, _ = place_dataset(24, 2, 64, 64, 0.5, 50.0, places_seed=0, scans_seed=2)
    validation = ValidationSet(v_scans[0::2], v_xy[0::2], v_scans[1::2], v_xy[1::2])
    config = TrainConfig(
        net=NetConfig(width=0.125, input_size=(64, 64), descriptor_size=1024),
        epochs=5,
        places_per_batch=8,
        scans_per_place=4,
        batches_per_epoch=20,
        margin=0.2,
        triplets="all",
        lr=3e-4,
        kmeans_scans=64,
    )
    result = train(scans, xy, tmp_path, config, validation, progress=False)
    untrained, last = result.history[0], result.history[-1]
    assert [row["epoch"] for row in result.history] == list(range(6))
    assert last["loss"] < 0.5 * untrained["loss"]
    assert last["val_recall_at_1"] >= untrained["val_recall_at_1"] + 0.25
    with open(tmp_path / "history.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6 and float(rows[-1]["loss"]) == pytest.approx(last["loss"])
    assert (tmp_path / "history.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    best = read_checkpoint(tmp_path / "best.safetensors")
    assert max(r["val_recall_at_1"] for r in best.train["history"]) == max(
        r["val_recall_at_1"] for r in result.history
    )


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
