"""A training run's state, its checkpoints and its history.

``out_dir/last.safetensors`` holds the weights, the optimiser, the history, epoch 0's
per-query validation scores and the key of the training data (:func:`training_data_key`;
a run resumes from it only under the same config, up to ``epochs``, and the same data);
``start.safetensors`` the untrained network of epoch 0 (NetVLAD initialised by k-means);
``best.safetensors`` the chosen epoch's weights
(:func:`~lookaround.represent.training.validation.chosen_epoch`: the highest validation
recall@1 among epoch 0 and the epochs that beat it by more than the standard error);
``history.csv`` and ``history.png`` the per-epoch rows. Rank 0 writes, atomically.
"""

from __future__ import annotations

import csv
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from lookaround.core.errors import InputError
from lookaround.core.io import array_fingerprint, atomic_path
from lookaround.represent.config import TrainConfig
from lookaround.represent.interface import IndexedScans
from lookaround.represent.models import EmbeddingNet, make_net
from lookaround.represent.netfile import load_weights, read_checkpoint, save_checkpoint
from lookaround.represent.training.distributed import Process, barrier
from lookaround.represent.training.validation import ValidationScore, chosen_epoch

logger = logging.getLogger(__name__)

HISTORY_COLUMNS = (
    "epoch",
    "loss",
    "val_recall_at_1",
    "val_gain_se",
    "mined_triplets",
    "seconds",
)
LAST, BEST, START = "last.safetensors", "best.safetensors", "start.safetensors"


@dataclass(eq=False)
class TrainingRun:
    """One process's training run: what it trains, how, where it writes, and its rows.

    The fields are fixed for the run, but ``history`` grows by one row per epoch and
    ``validation_start`` is set once, by epoch 0's validation.

    Attributes:
        net: the network (not wrapped for DDP), on ``process.device``.
        optimizer: Adam over the parameters of ``net``.
        config: the settings.
        out_dir: where the checkpoints and the history go.
        process: this process's rank, the world size and its device.
        history: one row per finished epoch (:data:`HISTORY_COLUMNS`), epoch 0 first.
        data_key: :func:`training_data_key` of the scans and positions (None: unknown).
        validation_start: epoch 0's per-query validation scores (None: no validation),
            against which every later epoch's gain is measured.
    """

    net: EmbeddingNet
    optimizer: torch.optim.Optimizer
    config: TrainConfig
    out_dir: Path
    process: Process
    history: list[dict[str, float]]
    data_key: str | None = None
    validation_start: ValidationScore | None = None

    def save(self) -> None:
        """Rank 0 writes ``last`` (``start`` at epoch 0; ``best`` when the epoch just
        finished is the chosen one), ``history.csv`` and ``history.png``; every rank then
        waits for the others."""
        if self.process.leads:
            meta = {
                "config": self.config.to_dict(),
                "history": self.history,
                "world_size": self.process.world,
                "data": self.data_key,
            }
            if self.validation_start is not None:
                meta["validation_start"] = {
                    "hits": self.validation_start.hits.astype(int).tolist(),
                    "blocks": self.validation_start.blocks.tolist(),
                }
            save_checkpoint(self.out_dir / LAST, self.net, self.optimizer, train=meta)
            if len(self.history) == 1:
                save_checkpoint(self.out_dir / START, self.net, train=meta)
            if chosen_epoch(self.history) == len(self.history) - 1:
                save_checkpoint(self.out_dir / BEST, self.net, train=meta)
            write_history(self.history, self.out_dir / "history.csv")
            plot_history(self.history, self.out_dir / "history.png")
        barrier(self.process)


def start_run(
    scans: IndexedScans,
    config: TrainConfig,
    out_dir: Path,
    process: Process,
    resume: bool = True,
    data_key: str | None = None,
) -> TrainingRun:
    """The run of ``out_dir/last.safetensors`` when ``resume`` and it exists (trained with
    ``config`` up to ``epochs`` on data of ``data_key``), else a fresh network whose
    NetVLAD is initialised by k-means on trunk features of ``scans`` (``(N, n_az,
    n_bins)`` array or indexable). A checkpoint of another config or data is refused."""
    last = out_dir / LAST
    if resume and last.is_file():
        ckpt = read_checkpoint(last)
        stored = ckpt.train.get("config", {})
        if {**stored, "epochs": config.epochs} != config.to_dict():
            raise InputError(
                f"{last} was trained with another config; pass resume=False or use a new "
                f"out_dir (stored {stored}, now {config.to_dict()})"
            )
        stored_data = ckpt.train.get("data")
        if data_key is not None and stored_data is not None and stored_data != data_key:
            raise InputError(
                f"{last} was trained on other scans or positions (data key {stored_data}, "
                f"now {data_key}); pass resume=False or use a new out_dir"
            )
        net = EmbeddingNet(ckpt.config)
        load_weights(net, ckpt)
        net.to(process.device)  # before the optimiser state, which follows its parameters
        optimizer = _adam(net, config)
        if ckpt.optimizer_state is not None:
            optimizer.load_state_dict(ckpt.optimizer_state)
        history = [dict(row) for row in ckpt.train["history"]]
        start = ckpt.train.get("validation_start")
        if start is not None:
            start = ValidationScore(
                np.asarray(start["hits"], dtype=bool), np.asarray(start["blocks"], dtype=np.int64)
            )
        logger.info("resuming %s after epoch %d", last, history[-1]["epoch"])
        return TrainingRun(net, optimizer, config, out_dir, process, history, data_key, start)
    net = make_net(config.net, seed=config.seed)
    net.init_netvlad(scans, n_scans=config.kmeans_scans, seed=config.seed)
    net.to(process.device)
    return TrainingRun(net, _adam(net, config), config, out_dir, process, [], data_key)


def training_data_key(scans: IndexedScans, positions: np.ndarray) -> str | None:
    """A key of the training data: the positions' bytes and the scans' content (an array's
    bytes, or the ``fingerprint`` of a lazy indexable such as
    :class:`~lookaround.represent.training.sampling.ConcatenatedScans`); None when the
    scans have neither."""
    content: str | None
    if isinstance(scans, np.ndarray):
        content = array_fingerprint(scans)
    else:
        content = getattr(scans, "fingerprint", None)
        if content is None:
            return None
    return array_fingerprint(np.frombuffer(content.encode(), np.uint8), positions)


def _adam(net: EmbeddingNet, config: TrainConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)


def write_history(history: list[dict[str, float]], path: str | os.PathLike) -> Path:
    """Write the per-epoch rows as CSV (columns :data:`HISTORY_COLUMNS`), atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=HISTORY_COLUMNS)
        writer.writeheader()
        writer.writerows(history)
    return Path(path)


def plot_history(history: list[dict[str, float]], path: str | os.PathLike) -> Path:
    """Loss and validation recall@1 against epoch, as a PNG (no display needed)."""
    from lookaround.core.plotting import new_figure, save_figure

    fig, ax = new_figure(6.0, 3.5)
    epochs = [row["epoch"] for row in history]
    ax.plot(epochs, [row["loss"] for row in history], "o-", color="C0")
    ax.set_xlabel("epoch")
    ax.set_ylabel("triplet loss (all triplets)", color="C0")
    ax.grid(True, alpha=0.3)
    recall = ax.twinx()
    recall.plot(epochs, [row["val_recall_at_1"] for row in history], "s-", color="C1")
    recall.set_ylabel("validation recall@1", color="C1")
    recall.set_ylim(0, 1.02)
    return save_figure(fig, path)
