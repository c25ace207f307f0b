"""The training loop: epochs of steps, each a batch of places, mined and minimised."""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from pytorch_metric_learning.losses import TripletMarginLoss
from pytorch_metric_learning.miners import TripletMarginMiner
from pytorch_metric_learning.reducers import MeanReducer
from torch.nn.parallel import DistributedDataParallel
from tqdm.auto import tqdm

from lookaround.core.errors import InputError
from lookaround.core.geometry import check_positions
from lookaround.represent.config import TrainConfig
from lookaround.represent.interface import IndexedScans, ScanSequence
from lookaround.represent.models import stack_scans
from lookaround.represent.netfile import read_checkpoint
from lookaround.represent.training.checkpoints import (
    HISTORY_COLUMNS,
    LAST,
    TrainingRun,
    start_run,
    training_data_key,
)
from lookaround.represent.training.distributed import mean_over_ranks, process_group
from lookaround.represent.training.sampling import ConcatenatedScans, PlaceBatches, ResizedScans
from lookaround.represent.training.validation import (
    ValidationScore,
    ValidationSet,
    as_validation_sets,
    gain_standard_error,
    validate,
)

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`: the last checkpoint, its model hash (rank 0; empty on the
    other ranks) and the history rows."""

    checkpoint: Path
    model_sha256: str
    history: list[dict[str, float]]


def train(
    scans: IndexedScans,
    positions: np.ndarray,
    out_dir: str | os.PathLike,
    config: TrainConfig | None = None,
    validation: ValidationSet | Sequence[ValidationSet] | None = None,
    resume: bool = True,
    progress: bool = True,
) -> TrainResult:
    """Train an :class:`~lookaround.represent.EmbeddingNet` on ``scans`` (``(N, n_az,
    n_bins)`` array or lazy indexable, float32 in [0, 1]) taken at ``positions`` (``(N, 2)``
    metres).

    Resumes from ``out_dir/last.safetensors`` when ``resume`` and the file exists (its
    config must equal ``config`` up to ``epochs``, its data key that of ``scans`` and
    ``positions``: :func:`~lookaround.represent.training.checkpoints.training_data_key`).
    Epoch 0 measures the untrained network; every epoch appends a history row and
    saves. ``validation`` (one map/query pair or several, their queries pooled) scores
    every epoch's recall@1 and its gain's standard error over epoch 0
    (:mod:`~lookaround.represent.training.validation`), from which
    ``best.safetensors`` is chosen (:func:`chosen_epoch`). Returns the last checkpoint.
    """
    config = config or TrainConfig()
    out_dir = Path(out_dir)
    xy = check_positions(positions, "positions")
    if len(xy) != len(scans):
        raise InputError(f"{len(scans)} scans but {len(xy)} positions")
    batches = PlaceBatches(xy, config)
    key = training_data_key(scans, xy)
    if not isinstance(scans, np.ndarray):  # lazy: each scan formed or read once, resized
        scans = ResizedScans(scans, config.net.input_size)
    validation = kept_at_input_size(as_validation_sets(validation), config.net.input_size)
    with process_group(config) as process:
        run = start_run(scans, config, out_dir, process, resume, key)
        step = Step.of(run, scans)
        for number in range(len(run.history), config.epochs + 1):
            row = epoch(run, step, batches, number, progress)
            finish_epoch(run, row, validation)
            run.save()
        digest = read_checkpoint(out_dir / LAST).model_sha256 if process.leads else ""
        return TrainResult(out_dir / LAST, digest, run.history)


@dataclass(frozen=True)
class Step:
    """One batch: embed, mine triplets, update (when asked), and measure the loss."""

    model: torch.nn.Module
    optimizer: torch.optim.Optimizer
    miner: TripletMarginMiner
    loss_fn: TripletMarginLoss
    monitor: TripletMarginLoss
    scans: IndexedScans
    device: torch.device

    @classmethod
    def of(cls, run: TrainingRun, scans: IndexedScans) -> Step:
        """The step of ``run`` over ``scans`` (its network wrapped in DDP when distributed)."""
        margin = run.config.margin
        return cls(
            model=run.net if run.process.world == 1 else DistributedDataParallel(run.net),
            optimizer=run.optimizer,
            miner=make_miner(run.config),
            loss_fn=TripletMarginLoss(margin=margin),
            monitor=TripletMarginLoss(margin=margin, reducer=MeanReducer()),
            scans=scans,
            device=run.process.device,
        )

    def __call__(self, index: np.ndarray, labels: np.ndarray, update: bool) -> tuple[float, int]:
        """``(mean loss over all valid triplets, mined triplets)`` of the scans ``index``
        with group ``labels`` (both ``(B,)``); one Adam step on the mined ones if
        ``update``."""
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


def epoch(
    run: TrainingRun, step: Step, batches: PlaceBatches, number: int, progress: bool
) -> dict[str, float]:
    """Epoch ``number`` on this rank: its batches drawn from ``(seed, number, rank)``, the
    network updated on each (except in epoch 0, the untrained network, only measured).

    Returns this rank's row: ``epoch``, mean ``loss``, mean ``mined_triplets`` per batch,
    ``seconds``.
    """
    update = number > 0
    rng = np.random.default_rng([run.config.seed, number, run.process.rank])
    step.model.train(update)
    start = time.perf_counter()
    losses, mined = [], []
    bar = tqdm(
        range(batches.per_rank(run.process.world)),
        desc=f"epoch {number}/{run.config.epochs}" + ("" if update else " (untrained)"),
        disable=not progress or not run.process.leads,
        leave=False,
    )
    for _ in bar:
        loss, n = step(*batches.draw(rng), update)
        losses.append(loss)
        mined.append(n)
        bar.set_postfix(loss=f"{loss:.4f}")
    return {
        "epoch": number,
        "loss": float(np.mean(losses)),
        "mined_triplets": float(np.mean(mined)),
        "seconds": time.perf_counter() - start,
    }


def kept_at_input_size(
    validation: Sequence[ValidationSet], input_size: tuple[int, int]
) -> list[ValidationSet]:
    """``validation`` with its lazy scans kept once read (:class:`ResizedScans`); scans
    shared by several pairs (the same object) stay shared."""
    kept: dict[int, ResizedScans] = {}

    def keep(scans: IndexedScans) -> IndexedScans:
        if isinstance(scans, np.ndarray):
            return scans
        return kept.setdefault(id(scans), ResizedScans(scans, input_size))

    return [
        ValidationSet(keep(v.map_scans), v.map_positions, keep(v.query_scans), v.query_positions)
        for v in validation
    ]


def make_miner(config: TrainConfig) -> TripletMarginMiner:
    """The online miner of ``config``: pytorch-metric-learning's triplet margin miner with
    its ``margin`` and ``triplets`` (``"all"``: every triplet violating the margin, those
    whose negative is closer than the positive included)."""
    return TripletMarginMiner(margin=config.margin, type_of_triplets=config.triplets)


def finish_epoch(
    run: TrainingRun, row: dict[str, float], validation: Sequence[ValidationSet]
) -> None:
    """Average ``row`` over the ranks, add the validation recall@1 (within
    ``validation_radius``) and the standard error of its gain over epoch 0 (rank 0; NaN
    without validation, at epoch 0 or on the other ranks), log it and append it to
    ``run.history`` (epoch 0's per-query scores to ``run.validation_start``)."""
    row["loss"], row["mined_triplets"] = mean_over_ranks(
        [row["loss"], row["mined_triplets"]], run.process
    )
    recall = gain_se = float("nan")
    if validation and run.process.leads:
        score = validate(run.net, validation, run.config.validation_radius)
        recall = score.recall
        if row["epoch"] == 0:
            run.validation_start = score
        elif isinstance(run.validation_start, ValidationScore):
            gain_se = gain_standard_error(run.validation_start, score)
    row["val_recall_at_1"], row["val_gain_se"] = recall, gain_se
    logger.info(
        "epoch %(epoch)d: loss %(loss).4f, val recall@1 %(val_recall_at_1).3f "
        "(gain SE %(val_gain_se).3f), %(mined_triplets).1f triplets/batch, %(seconds).1f s",
        row,
    )
    run.history.append({k: row[k] for k in HISTORY_COLUMNS})


def train_on_sequences(
    sequences: Sequence[ScanSequence],
    out_dir: str | os.PathLike,
    config: TrainConfig | None = None,
    positions: Sequence[np.ndarray] | None = None,
    validation: tuple[ScanSequence, ScanSequence] | None = None,
    progress: bool = True,
    validation_positions: tuple[np.ndarray, np.ndarray] | None = None,
) -> TrainResult:
    """Train on the scans of ``sequences`` (loaded or simulated), read lazily.

    Scans whose position is unknown (a NaN row, e.g. before the common point of
    ``lookaround align``'s aligned poses) are left out, of training and validation alike.

    Args:
        sequences: traversals whose poses share one world frame.
        out_dir: checkpoints and history (resumed when present).
        config: the settings (default :class:`TrainConfig`).
        positions: ``(N_k, 2)`` metres per sequence, replacing their own poses (e.g. the
            aligned poses written by ``lookaround align``).
        validation: ``(map, query)`` sequences for recall@1 after every epoch (each is
            also scored as the other's map: both directions, their queries pooled).
        progress: show a progress bar.
        validation_positions: ``(N, 2)`` metres of the validation map and query, replacing
            their own poses.
    """
    if not sequences:
        raise InputError("train needs at least one sequence")
    if positions is None:
        positions = [s.poses[:, :2] for s in sequences]
    scans, xy = known_scans(sequences, positions)
    val = None
    if validation is not None:
        if validation_positions is None:
            validation_positions = (validation[0].poses[:, :2], validation[1].poses[:, :2])
        map_scans, map_xy = known_scans([validation[0]], [validation_positions[0]])
        query_scans, query_xy = known_scans([validation[1]], [validation_positions[1]])
        val = [
            ValidationSet(map_scans, map_xy, query_scans, query_xy),
            ValidationSet(query_scans, query_xy, map_scans, map_xy),
        ]
    return train(scans, xy, out_dir, config, val, progress=progress)


def known_scans(
    sequences: Sequence[ScanSequence], positions: Sequence[np.ndarray]
) -> tuple[ConcatenatedScans, np.ndarray]:
    """The scans of ``sequences`` whose ``(N_k, 2)`` positions (metres) are finite, as one
    lazy :class:`ConcatenatedScans`, and their ``(n, 2)`` positions."""
    if len(positions) != len(sequences):
        raise InputError(f"{len(positions)} position sets for {len(sequences)} sequences")
    rows, known = [], []
    for seq, xy in zip(sequences, positions, strict=True):
        xy = np.asarray(xy, dtype=np.float64)[:, :2]
        if len(xy) != len(seq):
            raise InputError(f"{seq.name}: {len(seq)} scans but {len(xy)} positions")
        rows.append(np.flatnonzero(np.isfinite(xy).all(axis=1)))
        known.append(xy[rows[-1]])
        if len(rows[-1]) == 0:
            raise InputError(f"{seq.name}: no scan has a known position")
    every = all(len(r) == len(s) for r, s in zip(rows, sequences, strict=True))
    return ConcatenatedScans(sequences, None if every else rows), np.concatenate(known)
