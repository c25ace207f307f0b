"""Training the embedding network: triplet loss with online mining from ground-truth positions.

Batches are built so that labels mean geometry (the paper's graph-structured database):
each batch holds ``places_per_batch`` groups of ``scans_per_place`` scans, each group
within ``positive_radius / 2`` of its centre scan (so any two of its scans are at most
``positive_radius`` apart: positives), and centres more than
``negative_radius + positive_radius`` apart (so scans of different groups are more than
``negative_radius`` apart: negatives). Scans between the two radii never meet as a pair.
pytorch-metric-learning's :class:`TripletMarginMiner` mines triplets of each batch online
and :class:`TripletMarginLoss` (FaceNet) is minimised.

Every epoch (rank 0 under torchrun) writes atomically into ``out_dir``:
``last.safetensors`` (weights, optimiser, history; resumed from when present),
``best.safetensors`` (highest validation recall@1), ``history.csv`` and ``history.png``.
Row ``epoch 0`` is the network before training (after the k-means NetVLAD init).
The randomness of epoch ``e`` on rank ``r`` comes from ``(seed, e, r)`` alone, so a resumed
run continues exactly as an uninterrupted one would.

Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in DistributedDataParallel
(gloo on CPU, nccl on GPU), each rank draws its own batches and ``batches_per_epoch`` is
split between the ranks. ``python -m lookaround.train`` is the entry point for torchrun.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from pytorch_metric_learning.losses import TripletMarginLoss
from pytorch_metric_learning.miners import TripletMarginMiner
from pytorch_metric_learning.reducers import MeanReducer
from scipy.spatial import cKDTree
from torch.nn.parallel import DistributedDataParallel
from tqdm.auto import tqdm

from lookaround.checks import positive_int
from lookaround.errors import InputError
from lookaround.geometry import check_positions, check_radius
from lookaround.io import atomic_path
from lookaround.represent.checkpoint import (
    load_weights,
    read_checkpoint,
    save_checkpoint,
)
from lookaround.represent.models import EmbeddingNet, NetConfig, make_net, stack_scans

logger = logging.getLogger(__name__)

TRIPLET_TYPES = ("all", "hard", "semihard", "easy")
HISTORY_COLUMNS = ("epoch", "loss", "val_recall_at_1", "mined_triplets", "seconds")
LAST, BEST = "last.safetensors", "best.safetensors"


@dataclass(frozen=True)
class TrainConfig:
    """Training settings (stored in every checkpoint; a resumed run must use the same).

    Attributes:
        net: the architecture.
        epochs: total number of epochs (a resumed run trains up to this many).
        places_per_batch: groups (places) per batch, P.
        scans_per_place: scans per group, M; a batch holds P * M scans.
        batches_per_epoch: default ``max(1, N // (P * M))``, split between ranks.
        positive_radius: metres; scans this close are positives (15 m in the paper).
        negative_radius: metres; scans farther apart are negatives (> positive_radius).
        margin: triplet margin on L2 distances of unit descriptors (range 0 to 2).
        triplets: which triplets the miner keeps: all, hard, semihard or easy (violating
            the margin; see pytorch-metric-learning's TripletMarginMiner).
        lr: Adam learning rate.
        weight_decay: Adam weight decay.
        seed: fixes weights, k-means and batches.
        kmeans_scans: training scans whose trunk features initialise NetVLAD.
        device: "cpu", "cuda", or "auto" (cuda when available).
    """

    net: NetConfig = field(default_factory=NetConfig)
    epochs: int = 10
    places_per_batch: int = 8
    scans_per_place: int = 4
    batches_per_epoch: int | None = None
    positive_radius: float = 15.0
    negative_radius: float = 30.0
    margin: float = 0.1
    triplets: str = "semihard"
    lr: float = 1e-4
    weight_decay: float = 0.0
    seed: int = 0
    kmeans_scans: int = 256
    device: str = "auto"

    def __post_init__(self) -> None:
        positive_int(self.epochs, "epochs", minimum=0)
        positive_int(self.places_per_batch, "places_per_batch", minimum=2)
        positive_int(self.scans_per_place, "scans_per_place", minimum=2)
        if self.batches_per_epoch is not None:
            positive_int(self.batches_per_epoch, "batches_per_epoch")
        check_radius(self.positive_radius)
        if not self.negative_radius > self.positive_radius:
            raise InputError(
                f"negative_radius ({self.negative_radius} m) must exceed positive_radius "
                f"({self.positive_radius} m)"
            )
        if self.triplets not in TRIPLET_TYPES:
            raise InputError(f"triplets must be one of {TRIPLET_TYPES}, got {self.triplets!r}")
        if not (self.margin > 0 and self.lr > 0 and self.weight_decay >= 0):
            raise InputError("margin and lr must be > 0 and weight_decay >= 0")
        if self.device not in ("auto", "cpu", "cuda"):
            raise InputError(f"device must be auto, cpu or cuda, got {self.device!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        d = asdict(self)
        d["net"] = self.net.to_dict()
        return d


@dataclass(frozen=True)
class ValidationSet:
    """A map and a query traversal for recall@1: ``(N, n_az, n_bins)`` scans, ``(N, 2)`` m."""

    map_scans: Sequence[np.ndarray] | np.ndarray
    map_positions: np.ndarray
    query_scans: Sequence[np.ndarray] | np.ndarray
    query_positions: np.ndarray


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`: the last checkpoint, its model hash and the history rows."""

    checkpoint: Path
    model_sha256: str
    history: list[dict[str, float]]


class PlaceBatches:
    """Draws batches of (scan indices, group labels) whose labels agree with the radii."""

    def __init__(self, positions: np.ndarray, config: TrainConfig) -> None:
        self.xy = check_positions(positions, "positions")
        self.p, self.m = config.places_per_batch, config.scans_per_place
        self.separation = config.negative_radius + config.positive_radius
        tree = cKDTree(self.xy)
        self.members = tree.query_ball_point(self.xy, config.positive_radius / 2)
        self.centres = np.flatnonzero([len(n) >= 2 for n in self.members])
        if len(self.centres) == 0:
            raise InputError(
                f"no two training scans lie within positive_radius / 2 = "
                f"{config.positive_radius / 2} m of each other: no positive pairs"
            )
        if len(self.pick_centres(np.random.default_rng(0))) < 2:
            raise InputError(
                f"training positions span too little ground: no two places are more than "
                f"{self.separation} m apart (negative_radius + positive_radius)"
            )

    def pick_centres(self, rng: np.random.Generator) -> list[int]:
        """Up to P centre scans, pairwise more than ``separation`` metres apart."""
        chosen: list[int] = []
        for c in rng.permutation(self.centres)[: 64 * self.p]:
            if all(np.hypot(*(self.xy[c] - self.xy[o])) > self.separation for o in chosen):
                chosen.append(int(c))
                if len(chosen) == self.p:
                    break
        return chosen

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``(P' * M,)`` scan indices and their group labels (P' <= P groups)."""
        index, labels = [], []
        for label, c in enumerate(self.pick_centres(rng)):
            near = self.members[c]
            index.extend(rng.choice(near, self.m, replace=len(near) < self.m))
            labels.extend([label] * self.m)
        return np.asarray(index), np.asarray(labels)


def recall_at_1(
    net: EmbeddingNet,
    validation: ValidationSet,
    positive_radius: float,
    device: torch.device,
    batch_size: int = 16,
) -> float:
    """Share of queries (with a map scan within ``positive_radius``) whose nearest map
    descriptor lies within ``positive_radius`` of the query."""
    map_xy = check_positions(validation.map_positions, "validation map_positions")
    query_xy = check_positions(validation.query_positions, "validation query_positions")
    true = np.hypot(*(query_xy[:, None, :] - map_xy[None, :, :]).transpose(2, 0, 1))
    has_match = (true <= positive_radius).any(axis=1)
    if not has_match.any():
        raise InputError(f"no validation query has a map scan within {positive_radius} m")
    d_map = embed_all(net, validation.map_scans, device, batch_size)
    d_query = embed_all(net, validation.query_scans, device, batch_size)
    nearest = torch.cdist(torch.from_numpy(d_query), torch.from_numpy(d_map)).argmin(1).numpy()
    hit = true[np.arange(len(query_xy)), nearest] <= positive_radius
    return float(hit[has_match].mean())


def embed_all(
    net: EmbeddingNet, scans: Sequence[np.ndarray] | np.ndarray, device: torch.device, batch: int
) -> np.ndarray:
    """``(N, d)`` float32 descriptors of an array or lazy indexable of scans, in eval mode."""
    was_training = net.training
    net.eval()
    out = []
    with torch.no_grad():
        for top in range(0, len(scans), batch):
            x = stack_scans(scans, np.arange(top, min(top + batch, len(scans))))
            out.append(net(torch.from_numpy(x).to(device)).cpu().numpy())
    net.train(was_training)
    return np.concatenate(out)


def train(
    scans: Sequence[np.ndarray] | np.ndarray,
    positions: np.ndarray,
    out_dir: str | os.PathLike,
    config: TrainConfig | None = None,
    validation: ValidationSet | None = None,
    resume: bool = True,
    progress: bool = True,
) -> TrainResult:
    """Train an :class:`EmbeddingNet` on ``scans`` (``(N, n_az, n_bins)`` array or lazy
    indexable, float32 in [0, 1]) taken at ``positions`` (``(N, 2)`` metres).

    Resumes from ``out_dir/last.safetensors`` when ``resume`` and the file exists (its
    config must equal ``config`` up to ``epochs``). Returns the last checkpoint.
    """
    config = config or TrainConfig()
    out_dir = Path(out_dir)
    xy = check_positions(positions, "positions")
    if len(xy) != len(scans):
        raise InputError(f"{len(scans)} scans but {len(xy)} positions")
    batches = PlaceBatches(xy, config)
    rank, world, local_rank, owns_group = _init_distributed(config)
    device = _device(config, local_rank)
    try:
        net, optimizer, history = _start(scans, config, out_dir, resume, rank)
        net.to(device)
        model = net if world == 1 else DistributedDataParallel(net)
        miner = TripletMarginMiner(margin=config.margin, type_of_triplets=config.triplets)
        loss_fn = TripletMarginLoss(margin=config.margin)
        monitor = TripletMarginLoss(margin=config.margin, reducer=MeanReducer())
        n_batches = max(1, (config.batches_per_epoch or len(xy) // (batches.p * batches.m)))
        n_batches = max(1, math.ceil(n_batches / world))
        step = _Step(model, optimizer, miner, loss_fn, monitor, scans, device)
        if not history:  # epoch 0: the untrained network
            row = _epoch(step, batches, config, 0, rank, n_batches, False, progress)
            history.append(_finish_row(row, net, validation, config, device, rank, world))
            _save(out_dir, net, optimizer, config, history, rank, world)
        for epoch in range(len(history), config.epochs + 1):
            row = _epoch(step, batches, config, epoch, rank, n_batches, True, progress)
            history.append(_finish_row(row, net, validation, config, device, rank, world))
            _save(out_dir, net, optimizer, config, history, rank, world)
        digest = read_checkpoint(out_dir / LAST).model_sha256 if rank == 0 else ""
        return TrainResult(out_dir / LAST, digest, history)
    finally:
        if owns_group:
            dist.destroy_process_group()


@dataclass
class _Step:
    model: torch.nn.Module
    optimizer: torch.optim.Optimizer
    miner: TripletMarginMiner
    loss_fn: TripletMarginLoss
    monitor: TripletMarginLoss
    scans: Sequence[np.ndarray] | np.ndarray
    device: torch.device

    def __call__(self, index: np.ndarray, labels: np.ndarray, update: bool) -> tuple[float, int]:
        x = torch.from_numpy(stack_scans(self.scans, index)).to(self.device)
        y = torch.from_numpy(labels).to(self.device)
        with torch.set_grad_enabled(update):
            emb = self.model(x)
            mined = self.miner(emb, y)
            if update:
                loss = self.loss_fn(emb, y, mined)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
        with torch.no_grad():
            observed = float(self.monitor(emb.detach(), y))  # mean over all valid triplets
        return observed, len(mined[0])


def _epoch(step, batches, config, epoch, rank, n_batches, update, progress) -> dict[str, float]:
    rng = np.random.default_rng([config.seed, epoch, rank])
    step.model.train(update)
    start = time.perf_counter()
    losses, mined = [], []
    bar = tqdm(
        range(n_batches),
        desc=f"epoch {epoch}/{config.epochs}" + ("" if update else " (untrained)"),
        disable=not progress or rank != 0,
        leave=False,
    )
    for _ in bar:
        loss, n = step(*batches.draw(rng), update)
        losses.append(loss)
        mined.append(n)
        bar.set_postfix(loss=f"{loss:.4f}")
    return {
        "epoch": epoch,
        "loss": float(np.mean(losses)),
        "mined_triplets": float(np.mean(mined)),
        "seconds": time.perf_counter() - start,
    }


def _finish_row(row, net, validation, config, device, rank, world) -> dict[str, float]:
    if world > 1:  # average the loss and triplet counts over the ranks
        t = torch.tensor([row["loss"], row["mined_triplets"]], dtype=torch.float64)
        dist.all_reduce(t.to(device) if device.type == "cuda" else t)
        row["loss"], row["mined_triplets"] = (t / world).tolist()
    recall = float("nan")
    if validation is not None and rank == 0:
        recall = recall_at_1(net, validation, config.positive_radius, device)
    row["val_recall_at_1"] = recall
    logger.info(
        "epoch %d: loss %.4f, val recall@1 %.3f, %.1f triplets/batch, %.1f s",
        row["epoch"], row["loss"], recall, row["mined_triplets"], row["seconds"],
    )  # fmt: skip
    return {k: row[k] for k in HISTORY_COLUMNS}


def _start(scans, config, out_dir, resume, rank):
    """Fresh network (k-means init) or the state of ``out_dir/last.safetensors``."""
    last = out_dir / LAST
    if resume and last.is_file():
        ckpt = read_checkpoint(last)
        stored = ckpt.train.get("config", {})
        if {**stored, "epochs": config.epochs} != config.to_dict():
            raise InputError(
                f"{last} was trained with another config; pass resume=False or use a new "
                f"out_dir (stored {stored}, now {config.to_dict()})"
            )
        net = EmbeddingNet(ckpt.config)
        load_weights(net, ckpt)
        optimizer = _optimizer(net, config)
        if ckpt.optimizer_state is not None:
            optimizer.load_state_dict(ckpt.optimizer_state)
        history = [dict(row) for row in ckpt.train["history"]]
        logger.info("resuming %s after epoch %d", last, history[-1]["epoch"])
        return net, optimizer, history
    net = make_net(config.net, seed=config.seed)
    net.init_netvlad(scans, n_scans=config.kmeans_scans, seed=config.seed)
    return net, _optimizer(net, config), []


def _optimizer(net: EmbeddingNet, config: TrainConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)


def _save(out_dir, net, optimizer, config, history, rank, world) -> None:
    if rank == 0:
        meta = {"config": config.to_dict(), "history": history, "world_size": world}
        save_checkpoint(out_dir / LAST, net, optimizer, train=meta)
        recalls = [row["val_recall_at_1"] for row in history]
        if not math.isnan(recalls[-1]) and recalls[-1] >= np.nanmax(recalls):
            save_checkpoint(out_dir / BEST, net, train=meta)
        write_history(history, out_dir / "history.csv")
        plot_history(history, out_dir / "history.png")
    if world > 1:
        dist.barrier()


def write_history(history: list[dict[str, float]], path: str | os.PathLike) -> Path:
    """Write the per-epoch rows as CSV (columns :data:`HISTORY_COLUMNS`), atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=HISTORY_COLUMNS)
        writer.writeheader()
        writer.writerows(history)
    return Path(path)


def plot_history(history: list[dict[str, float]], path: str | os.PathLike) -> Path:
    """Loss and validation recall@1 against epoch, as a PNG (no display needed)."""
    from lookaround.report.plots import new_figure, save_figure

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


def _init_distributed(config: TrainConfig) -> tuple[int, int, int, bool]:
    """``(rank, world_size, local_rank, initialised_here)``; joins torchrun's group if any."""
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size(), local_rank, False
    if int(os.environ.get("WORLD_SIZE", 1)) > 1:
        backend = "nccl" if _device(config, local_rank).type == "cuda" else "gloo"
        dist.init_process_group(backend)
        return dist.get_rank(), dist.get_world_size(), local_rank, True
    return 0, 1, 0, False


def _device(config: TrainConfig, local_rank: int) -> torch.device:
    if config.device == "cuda" or (config.device == "auto" and torch.cuda.is_available()):
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


class ConcatenatedScans:
    """The scans of several sequences as one lazy indexable (scan ``i`` loads on demand)."""

    def __init__(self, sequences: Sequence[Any]) -> None:
        self.sequences = list(sequences)
        self.starts = np.cumsum([0] + [len(s) for s in self.sequences])

    def __len__(self) -> int:
        return int(self.starts[-1])

    def __getitem__(self, i: int) -> np.ndarray:
        if not 0 <= i < len(self):
            raise IndexError(f"scan {i} out of range for {len(self)} scans")
        k = int(np.searchsorted(self.starts, i, side="right")) - 1
        return self.sequences[k].scan(int(i - self.starts[k]))


def train_on_sequences(
    sequences: Sequence[Any],
    out_dir: str | os.PathLike,
    config: TrainConfig | None = None,
    positions: Sequence[np.ndarray] | None = None,
    validation: tuple[Any, Any] | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train on the scans of ``sequences`` (loaded or simulated), read lazily.

    Args:
        sequences: traversals whose poses share one world frame.
        positions: ``(N_k, 2)`` metres per sequence, replacing their own poses (e.g. the
            aligned poses written by ``lookaround align``).
        validation: ``(map, query)`` sequences for recall@1 after every epoch.
    """
    if not sequences:
        raise InputError("train needs at least one sequence")
    if positions is None:
        positions = [s.poses[:, :2] for s in sequences]
    if len(positions) != len(sequences):
        raise InputError(f"{len(positions)} position sets for {len(sequences)} sequences")
    for seq, xy in zip(sequences, positions, strict=True):
        if len(xy) != len(seq):
            raise InputError(f"{seq.name}: {len(seq)} scans but {len(xy)} positions")
    val = None
    if validation is not None:
        map_seq, query_seq = validation
        val = ValidationSet(
            ConcatenatedScans([map_seq]), map_seq.poses[:, :2],
            ConcatenatedScans([query_seq]), query_seq.poses[:, :2],
        )  # fmt: skip
    xy = np.concatenate([np.asarray(p, dtype=np.float64)[:, :2] for p in positions])
    return train(ConcatenatedScans(sequences), xy, out_dir, config, val, progress=progress)


def main(argv: list[str] | None = None) -> int:
    """Entry point for ``torchrun ... -m lookaround.train``: arrays from ``.npy`` files."""
    parser = argparse.ArgumentParser(prog="python -m lookaround.train", description=__doc__)
    parser.add_argument("--scans", required=True, help="(N, n_az, n_bins) float32 .npy")
    parser.add_argument("--positions", required=True, help="(N, 2) metres .npy")
    parser.add_argument("--out", required=True, help="output folder (resumed if present)")
    parser.add_argument("--epochs", type=int, default=TrainConfig.epochs)
    parser.add_argument("--variant", default=NetConfig.variant)
    parser.add_argument("--width", type=float, default=NetConfig.width)
    parser.add_argument("--input-size", type=int, nargs=2, default=NetConfig.input_size)
    parser.add_argument("--descriptor-size", type=int, default=NetConfig.descriptor_size)
    parser.add_argument("--places-per-batch", type=int, default=TrainConfig.places_per_batch)
    parser.add_argument("--scans-per-place", type=int, default=TrainConfig.scans_per_place)
    parser.add_argument("--batches-per-epoch", type=int, default=None)
    parser.add_argument("--lr", type=float, default=TrainConfig.lr)
    parser.add_argument("--seed", type=int, default=TrainConfig.seed)
    parser.add_argument("--kmeans-scans", type=int, default=TrainConfig.kmeans_scans)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    local_world = int(os.environ.get("LOCAL_WORLD_SIZE", 1))
    if local_world > 1 and not torch.cuda.is_available():
        torch.set_num_threads(max(1, (os.cpu_count() or 1) // local_world))
    net = NetConfig(
        variant=args.variant,
        width=args.width,
        input_size=tuple(args.input_size),
        descriptor_size=args.descriptor_size,
    )
    config = TrainConfig(
        net=net,
        epochs=args.epochs,
        places_per_batch=args.places_per_batch,
        scans_per_place=args.scans_per_place,
        batches_per_epoch=args.batches_per_epoch,
        lr=args.lr,
        seed=args.seed,
        kmeans_scans=args.kmeans_scans,
    )
    scans = np.load(args.scans, mmap_mode="r", allow_pickle=False)
    positions = np.load(args.positions, allow_pickle=False)
    train(scans, positions, args.out, config, progress=not args.no_progress)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
