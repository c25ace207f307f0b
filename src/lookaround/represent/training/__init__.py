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
``start.safetensors`` (epoch 0), ``best.safetensors`` (the chosen epoch: the highest
validation recall@1 among epoch 0 and the epochs that beat it by more than the standard
error of the gain, :func:`chosen_epoch`), ``history.csv`` and ``history.png``. Row
``epoch 0`` is the network before training (after the k-means NetVLAD init).
The randomness of epoch ``e`` on rank ``r`` comes from ``(seed, e, r)`` alone, so a resumed
run continues exactly as an uninterrupted one would.

Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in DistributedDataParallel
(gloo on CPU, nccl on GPU), each rank draws its own batches and ``batches_per_epoch`` is
split between the ranks. ``python -m lookaround.represent.training`` is the entry point
for torchrun.

The settings, :class:`TrainConfig`, are in :mod:`lookaround.represent.config` (torch-free).
Modules: :mod:`~.sampling` (:class:`PlaceBatches`, :class:`ConcatenatedScans`,
:class:`ResizedScans`),
:mod:`~.loop` (:func:`train`, :func:`train_on_sequences`, the epoch and the step),
:mod:`~.checkpoints` (:class:`TrainingRun`, resume and save, the history files),
:mod:`~.validation` (:func:`validate`, :func:`recall_at_1`, :func:`gain_standard_error`,
:func:`chosen_epoch`), :mod:`~.distributed` (the process group) and ``__main__`` (the
command line).
"""

from lookaround.represent.config import TRIPLET_TYPES, TrainConfig
from lookaround.represent.training.checkpoints import (
    BEST,
    HISTORY_COLUMNS,
    LAST,
    START,
    TrainingRun,
    plot_history,
    start_run,
    write_history,
)
from lookaround.represent.training.distributed import Process
from lookaround.represent.training.loop import (
    TrainResult,
    known_scans,
    make_miner,
    train,
    train_on_sequences,
)
from lookaround.represent.training.sampling import (
    ConcatenatedScans,
    PlaceBatches,
    ResizedScans,
)
from lookaround.represent.training.validation import (
    ValidationScore,
    ValidationSet,
    chosen_epoch,
    gain_standard_error,
    recall_at_1,
    validate,
)

__all__ = [
    "BEST",
    "HISTORY_COLUMNS",
    "LAST",
    "START",
    "TRIPLET_TYPES",
    "ConcatenatedScans",
    "PlaceBatches",
    "Process",
    "ResizedScans",
    "TrainConfig",
    "TrainResult",
    "TrainingRun",
    "ValidationScore",
    "ValidationSet",
    "chosen_epoch",
    "gain_standard_error",
    "plot_history",
    "known_scans",
    "make_miner",
    "recall_at_1",
    "start_run",
    "train",
    "train_on_sequences",
    "validate",
    "write_history",
]
