"""The experiment's training stage: each network trained on the reserved traversals' train
rows, its checkpoint chosen on their valid rows, cached under the run folder.

With a ``[training]`` section, every network of ``representations`` without an explicit
``checkpoint`` is trained (:func:`lookaround.represent.training.train`) on the train rows
of the traversals in ``traversals.training``, as
:func:`lookaround.experiment.split.training_portions` gives them, with triplets from
their ground-truth positions. Only those rows' scans are formed or read
(:class:`~lookaround.represent.training.ConcatenatedScans` over row subsets). After every
epoch the network's recall@1 is measured on the valid rows of every training traversal
that has some, each as the query against every other as the map (all ordered pairs,
their queries pooled). A trained epoch is chosen only when its recall beats the untrained
network's (epoch 0, NetVLAD initialised by k-means) by more than the standard error of
that gain (:func:`lookaround.represent.training.chosen_epoch`); its checkpoint
(``best.safetensors``) embeds the traversals, and the report says when no trained epoch
did and epoch 0 was kept. Without valid rows in two training traversals there is no
validation and the last epoch's checkpoint is used (the report says so).

Before anything is trained, :func:`check_training_region` refuses a split that lets a
train or valid scan lie within ``radius`` of a test place of the map or of a query.

Cache: ``<folder>/<representation>-<key>/`` holds the checkpoints, the history and
``training.json``, the record of what the network saw. The key covers the training
settings, the traversals' fingerprints, their train and valid rows and those rows'
positions, so a rerun trains nothing and a change of any of them trains anew (an
interrupted training resumes from ``last.safetensors``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from lookaround.core.errors import InputError
from lookaround.core.io import array_fingerprint, save_json
from lookaround.data.outputs import claim_output_folder
from lookaround.experiment.config import ExperimentConfig, train_config
from lookaround.experiment.protocol import (
    choose_map,
    query_traversals,
)
from lookaround.experiment.split import (
    TrainingPortion,
    TraversalPortion,
    select_portions,
    training_portions,
)
from lookaround.experiment.traversals import (
    open_traversals,
    runs_to_rows,
)
from lookaround.represent.config import TrainConfig
from lookaround.represent.interface import ScanSequence
from lookaround.represent.registry import NETWORKS, REPRESENTATIONS, TRAINABLE, RepresentationSpec

logger = logging.getLogger(__name__)

TRAINING_VERSION = 2
"""Version of the training stage's record; part of every training folder's key."""

RECORD = "training.json"
"""The record of a finished training, in its folder."""

NOT_CONTROLLED = "the experiment did not control what it was trained on"


@dataclass(frozen=True)
class TrainedNetwork:
    """A network the experiment trained, and what it saw.

    Attributes:
        name: the representation (network variant).
        checkpoint: the chosen checkpoint, ``best.safetensors`` or ``last.safetensors``.
        selected: ``"best"`` (chosen on the validation) or ``"last"`` (no validation).
        epoch: the chosen checkpoint's epoch; ``epochs`` the epochs trained.
        val_recall_at_1: its validation recall@1 (NaN without validation).
        start_recall_at_1: epoch 0's validation recall@1 (NaN without validation).
        val_gain_se: the standard error of the chosen epoch's gain over epoch 0 (NaN at
            epoch 0 or without validation).
        traversals: per training traversal, ``index``, ``name`` and its ``train`` and
            ``valid`` rows as ``[first, last)`` runs.
        validation: the training traversals whose valid rows validate (two or more,
            every ordered pair a map and a query), or None.
        n_train, n_valid: train and valid scans, over all training traversals.
        min_test_distance: metres from the nearest train or valid scan to the nearest test
            place (test row of the map or a query).
        reused: True when loaded from the cache, nothing trained.
    """

    name: str
    checkpoint: Path
    selected: str
    epoch: int
    epochs: int
    val_recall_at_1: float
    start_recall_at_1: float
    val_gain_se: float
    traversals: tuple[dict[str, Any], ...]
    validation: tuple[int, ...] | None
    n_train: int
    n_valid: int
    min_test_distance: float
    reused: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``reused`` left out: it is of this run, not of the training)."""
        out = dataclasses.asdict(self)
        out["checkpoint"] = str(self.checkpoint)
        for key in ("val_recall_at_1", "start_recall_at_1", "val_gain_se"):
            out[key] = None if math.isnan(out[key]) else out[key]
        del out["reused"]
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], reused: bool = True) -> TrainedNetwork:
        """Inverse of :meth:`to_dict`."""

        def number(key: str) -> float:
            return math.nan if d[key] is None else float(d[key])

        return cls(
            name=d["name"],
            checkpoint=Path(d["checkpoint"]),
            selected=d["selected"],
            epoch=int(d["epoch"]),
            epochs=int(d["epochs"]),
            val_recall_at_1=number("val_recall_at_1"),
            start_recall_at_1=number("start_recall_at_1"),
            val_gain_se=number("val_gain_se"),
            traversals=tuple(d["traversals"]),
            validation=None if d["validation"] is None else tuple(d["validation"]),
            n_train=int(d["n_train"]),
            n_valid=int(d["n_valid"]),
            min_test_distance=float(d["min_test_distance"]),
            reused=reused,
        )


def to_train(config: ExperimentConfig) -> list[RepresentationSpec]:
    """The networks of ``representations`` the experiment trains: all without an explicit
    checkpoint when there is a ``[training]`` section, else none."""
    if config.train is None:
        return []
    return [s for s in config.representations if s.name in TRAINABLE and s.checkpoint is None]


def nearest_test_place(
    portions: Mapping[int, TrainingPortion], tests: Mapping[int, TraversalPortion]
) -> tuple[float, int, int, int]:
    """``(metres, training traversal, its row, test traversal)`` of the train or valid
    scan nearest to a test place (a test row of any traversal of ``tests``); ``inf`` and
    -1 when there are no train or valid rows."""
    best = (math.inf, -1, -1, -1)
    for t_index, test in tests.items():
        tree = cKDTree(test.xy)
        for index, portion in portions.items():
            rows = _rows(portion.train + portion.valid)
            if len(rows) == 0:
                continue
            distance, _ = tree.query(portion.xy[rows])
            k = int(np.argmin(distance))
            if distance[k] < best[0]:
                best = (float(distance[k]), index, int(rows[k]), t_index)
    return best


def check_training_region(
    portions: Mapping[int, TrainingPortion],
    tests: Mapping[int, TraversalPortion],
    radius: float,
) -> float:
    """The metres from the nearest train or valid scan to a test place (of ``tests``);
    InputError when that is within ``radius``: the network would see a test place."""
    distance, index, row, t_index = nearest_test_place(portions, tests)
    if distance <= radius:
        raise InputError(
            f"training: scan {row} of training traversal {index} ({portions[index].name}) "
            f"lies {distance:.1f} m from a test place of traversal {t_index} "
            f"({tests[t_index].name}), within radius {radius:g} m: the split lets the "
            "networks see the test places (split by place, or move the split's fractions)"
        )
    return distance


def train_networks(
    config: ExperimentConfig,
    sequences: Sequence[ScanSequence],
    tests: Mapping[int, TraversalPortion],
    folder: str | os.PathLike,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, TrainedNetwork]:
    """Train (or load from ``folder``) every network :func:`to_train` names.

    Args:
        config: the experiment.
        sequences: every traversal of the dataset, by index.
        tests: the test portions of the map and the queries
            (:func:`~lookaround.experiment.split.select_portions`).
        folder: the training cache, ``<run>/training``.
        progress: called as ``progress("training", done, total)`` per network.
    Returns ``{representation: TrainedNetwork}``.
    """
    specs = to_train(config)
    if not specs:
        return {}
    portions = training_portions(config, sequences)
    if not any(p.train for p in portions.values()):
        raise InputError("training: the training traversals have no train rows (split.train)")
    distance = check_training_region(portions, tests, config.radius)
    with_valid = tuple(i for i in config.training if portions[i].valid)
    validation = with_valid if len(with_valid) >= 2 else None
    trained = {}
    if progress is not None:
        progress("training", 0, len(specs))
    for done, spec in enumerate(specs, 1):
        trained[spec.name] = _train_one(
            config, spec.name, sequences, portions, validation, distance, Path(folder)
        )
        if progress is not None:
            progress("training", done, len(specs))
    return trained


def _rows(runs: tuple[tuple[int, int], ...]) -> np.ndarray:
    return runs_to_rows(runs) if runs else np.zeros(0, dtype=np.int64)


def _train_one(
    config: ExperimentConfig,
    name: str,
    sequences: Sequence[ScanSequence],
    portions: Mapping[int, TrainingPortion],
    validation: tuple[int, ...] | None,
    distance: float,
    folder: Path,
) -> TrainedNetwork:
    """One network: loaded from its cache folder when its record is there, else trained."""
    from lookaround.represent.training import (
        BEST,
        LAST,
        ConcatenatedScans,
        ValidationSet,
        chosen_epoch,
        train,
    )
    from lookaround.represent.training.distributed import is_rank_0

    if config.train is None:
        raise InputError(f"{name}: the experiment has no [training] section to train it with")
    settings = train_config(config.train, name)
    order = list(config.training)
    train_rows = {i: _rows(portions[i].train) for i in order}
    valid_rows = {i: _rows(portions[i].valid) for i in order}
    record: dict[str, Any] = {
        "version": TRAINING_VERSION,
        "config": settings.to_dict(),
        "traversals": [
            {
                "index": i,
                "name": portions[i].name,
                "fingerprint": sequences[i].fingerprint,
                "train": [list(r) for r in portions[i].train],
                "valid": [list(r) for r in portions[i].valid],
                "positions": array_fingerprint(
                    portions[i].xy[train_rows[i]], portions[i].xy[valid_rows[i]]
                ),
            }
            for i in order
        ],
        "validation": None if validation is None else list(validation),
    }
    key = hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:16]
    out = folder / f"{name}-{key}"
    cached = _load_record(out / RECORD, record)
    if cached is not None:
        logger.info("training %s: reusing %s", name, cached.checkpoint)
        return cached
    used = [i for i in order if len(train_rows[i])]
    scans = ConcatenatedScans([sequences[i] for i in used], [train_rows[i] for i in used])
    xy = np.concatenate([portions[i].xy[train_rows[i]] for i in used])
    val = None
    if validation is not None:
        valid = {
            i: (ConcatenatedScans([sequences[i]], [valid_rows[i]]), portions[i].xy[valid_rows[i]])
            for i in validation
        }
        val = [
            ValidationSet(*valid[m], *valid[q]) for m in validation for q in validation if m != q
        ]
    logger.info("training %s on %d scans of traversals %s into %s", name, len(xy), used, out)
    try:
        result = train(scans, xy, out, settings, val, progress=False)
    except InputError as error:
        raise InputError(f"training {name}: {error}") from None
    history = result.history
    epoch = chosen_epoch(history)
    checkpoint, selected = (out / BEST, "best") if val is not None else (out / LAST, "last")
    trained = TrainedNetwork(
        name=name,
        checkpoint=checkpoint,
        selected=selected,
        epoch=int(history[epoch]["epoch"]),
        epochs=settings.epochs,
        val_recall_at_1=float(history[epoch]["val_recall_at_1"]),
        start_recall_at_1=float(history[0]["val_recall_at_1"]),
        val_gain_se=float(history[epoch]["val_gain_se"]),
        traversals=tuple(
            {"index": t["index"], "name": t["name"], "train": t["train"], "valid": t["valid"]}
            for t in record["traversals"]
        ),
        validation=validation,
        n_train=int(sum(len(r) for r in train_rows.values())),
        n_valid=int(sum(len(r) for r in valid_rows.values())),
        min_test_distance=distance,
    )
    if is_rank_0():
        save_json({"key": record, "trained": trained.to_dict()}, out / RECORD)
    return trained


def _load_record(path: Path, record: Mapping[str, Any]) -> TrainedNetwork | None:
    """The finished training recorded in ``path`` for ``record``, or None if absent,
    stale or broken (its checkpoint missing included)."""
    try:
        data = json.loads(path.read_text())
        if data["key"] != json.loads(json.dumps(record)):
            return None
        trained = TrainedNetwork.from_dict(data["trained"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return trained if trained.checkpoint.is_file() else None


def with_checkpoints(
    specs: Sequence[RepresentationSpec], trained: Mapping[str, TrainedNetwork]
) -> tuple[RepresentationSpec, ...]:
    """``specs`` with each trained network's chosen checkpoint filled in."""
    return tuple(
        dataclasses.replace(s, checkpoint=str(trained[s.name].checkpoint))
        if s.name in trained
        else s
        for s in specs
    )


def network_notes(
    specs: Sequence[RepresentationSpec], trained: Mapping[str, TrainedNetwork], radius: float
) -> list[str]:
    """The report's lines on where each network of ``specs`` came from."""
    lines = []
    for spec in specs:
        if spec.name not in NETWORKS:
            continue
        if spec.name in trained:
            t = trained[spec.name]
            seen = "; ".join(
                f"traversal {s['index']} ({s['name']}) train rows {_runs_text(s['train'])}, "
                f"valid rows {_runs_text(s['valid'])}"
                for s in t.traversals
            )
            if t.selected == "best":
                days = ", ".join(str(i) for i in t.validation or ())
                chosen = (
                    f"best.safetensors, epoch {t.epoch} of {t.epochs}, validation "
                    f"recall@1 {t.val_recall_at_1:.3f} (valid rows of traversals "
                    f"{days}, each the query against every other)"
                )
                if t.epoch == 0:
                    chosen += (
                        ": the network before any training step (NetVLAD "
                        "initialised by k-means); no trained epoch beat it on the "
                        "valid rows by more than the standard error"
                    )
                else:
                    chosen += (
                        f", {t.val_recall_at_1 - t.start_recall_at_1:+.3f} over the "
                        f"untrained epoch 0 ({t.start_recall_at_1:.3f}; standard error "
                        f"{t.val_gain_se:.3f})"
                    )
            else:
                chosen = (
                    f"last.safetensors, epoch {t.epochs}: NO VALIDATION (fewer than "
                    "two training traversals have valid rows)"
                )
            origin = (
                f"trained by this experiment on {t.n_train} train scans ({seen}), "
                f"validated on {t.n_valid} valid scans; checkpoint {chosen}; the nearest "
                f"train or valid scan lies {t.min_test_distance:.1f} m from a test place "
                f"(radius {radius:g} m)"
            )
        elif REPRESENTATIONS[spec.name].pretrained:
            origin = (
                "shipped trained weights, trained on a simulated city no preset evaluates "
                "on (lookaround/represent/weights/MODEL_CARD.md); not trained by this "
                "experiment"
            )
        elif spec.checkpoint is not None:
            origin = f"trained checkpoint {spec.checkpoint} ({NOT_CONTROLLED})"
        else:
            origin = f"UNTRAINED network, weights initialised with seed {spec.seed}"
        lines.append(f"- {spec.name}: {origin}.")
    return lines


def _runs_text(runs: Sequence[Sequence[int]]) -> str:
    return ", ".join(f"[{a}, {b})" for a, b in runs) if runs else "none"


def train_experiment(
    config: ExperimentConfig,
    out_dir: str | os.PathLike,
    progress: Callable[[str, int, int], None] | None = None,
    force: bool = False,
) -> dict[str, TrainedNetwork]:
    """The training stage of the experiment alone (``lookaround train --experiment``):
    the networks it would train, trained into ``out_dir/training``, where
    :func:`lookaround.experiment.run_experiment` into ``out_dir`` finds them (``out_dir``
    is claimed as a ``run`` output folder, :func:`lookaround.data.outputs.claim_output_folder`).

    Under ``torchrun`` every process runs this; they form one process group for all the
    networks, rank 0 claims the folder and writes, the ranks share each network's batches
    (:func:`lookaround.represent.training.train`)."""
    specs = to_train(config)
    if not specs:
        claim_output_folder(out_dir, "run", force=force)
        return {}
    from lookaround.represent.training.distributed import first_on_rank_0, process_group

    settings = train_config(config.train, specs[0].name) if config.train else TrainConfig()
    with process_group(settings) as process:  # once for every network: torchrun's group
        first_on_rank_0(process, lambda: claim_output_folder(out_dir, "run", force=force))
        sequences = open_traversals(config.dataset)
        map_index = choose_map(len(sequences), config.training, config.map)
        queries = query_traversals(len(sequences), config.training, map_index)
        tests = select_portions(config, sequences, map_index, queries)
        return train_networks(config, sequences, tests, Path(out_dir) / "training", progress)
