"""Shipped weights from an experiment's training: :func:`export_weights` stores the networks
that ``lookaround train --experiment`` trained as :mod:`lookaround.represent.pretrained`
reads them (``lookaround weights export``), with their model cards."""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import torch

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path, save_json
from lookaround.experiment.config import load_experiment
from lookaround.experiment.training import RECORD
from lookaround.represent.models import EmbeddingNet
from lookaround.represent.netfile import load_weights, read_checkpoint, save_checkpoint
from lookaround.represent.pretrained import (
    CARDS,
    MODEL_CARD,
    ModelCard,
    file_sha256,
    model_cards,
)
from lookaround.represent.training import LAST
from lookaround.sim.radar import SCAN_MODEL


def training_records(run: str | os.PathLike) -> dict[str, Path]:
    """``{network: its training folder}`` under the run folder of ``lookaround train
    --experiment`` (or a network's training folder itself); InputError when there is none
    or one network has two (say which folder to export)."""
    run = Path(run)
    folders = (
        [run]
        if (run / RECORD).is_file()
        else sorted(p.parent for p in (run / "training").glob(f"*/{RECORD}"))
    )
    if not folders:
        raise InputError(f"{run}: no finished training ({RECORD}) found in it")
    found: dict[str, Path] = {}
    for folder in folders:
        name = json.loads((folder / RECORD).read_text())["trained"]["name"]
        if name in found:
            raise InputError(
                f"{run}: two trainings of {name} ({found[name].name}, {folder.name}): give "
                "the folder of the one to export"
            )
        found[name] = folder
    return found


def export_weights(
    run: str | os.PathLike,
    experiment: str | os.PathLike,
    out: str | os.PathLike,
    command: str,
) -> dict[str, ModelCard]:
    """Export the networks trained in ``run`` by ``experiment`` as shipped weights.

    Each network's chosen checkpoint (``best.safetensors``) is stored, its VGG-16 trunk in
    float16 and its NetVLAD layer in float32, as
    ``<variant>-pretrained.safetensors`` in ``out``, with its card in ``out/cards.json`` and
    ``out/MODEL_CARD.md`` (cards of other models already there are kept). Every file is
    written atomically. Returns the new cards.
    """
    import lookaround

    config = load_experiment(experiment)
    experiment_text = Path(experiment).read_text()
    out = Path(out)
    cards = model_cards(out)
    new: dict[str, ModelCard] = {}
    for variant, folder in training_records(run).items():
        record = json.loads((folder / RECORD).read_text())
        trained = record["trained"]
        checkpoint = read_checkpoint(folder / Path(trained["checkpoint"]).name)
        history = read_checkpoint(folder / LAST).train.get("history", [])
        name = f"{variant}-pretrained"
        file = f"{name}.safetensors"
        net = EmbeddingNet(checkpoint.config)
        load_weights(net, checkpoint)
        net.trunk.half()  # NetVLAD stays float32: its sharp soft assignment amplifies rounding
        model_sha256 = save_checkpoint(out / file, net)
        dataset = config.to_dict()["dataset"]
        new[name] = ModelCard(
            name=name,
            variant=variant,
            file=file,
            file_sha256=file_sha256(out / file),
            model_sha256=model_sha256,
            config=checkpoint.config.to_dict(),
            training=record["key"]["config"],
            data={
                "experiment": Path(experiment).name,
                "experiment_sha256": hashlib.sha256(experiment_text.encode()).hexdigest(),
                "dataset": dataset,
                "split": config.to_dict()["split"],
                "traversals": [
                    {k: t[k] for k in ("index", "name", "train", "valid")}
                    for t in trained["traversals"]
                ],
                "train_scans": trained["n_train"],
                "valid_scans": trained["n_valid"],
                "scan_model": SCAN_MODEL,
            },
            validation={
                "selected": trained["selected"],
                "epoch": trained["epoch"],
                "epochs": trained["epochs"],
                "start_recall_at_1": trained["start_recall_at_1"],
                "recall_at_1": trained["val_recall_at_1"],
                "gain_se": trained["val_gain_se"],
                "radius": record["key"]["config"]["validation_radius"],
                "history": [
                    {
                        k: (None if isinstance(v, float) and math.isnan(v) else v)
                        for k, v in row.items()
                    }
                    for row in history
                ],
            },
            command=command,
            versions={"lookaround": lookaround.__version__, "torch": torch.__version__},
        )
    cards.update(new)
    save_json({name: asdict(card) for name, card in sorted(cards.items())}, out / CARDS)
    with atomic_path(out / MODEL_CARD) as tmp:
        tmp.write_text(model_card_text(list(cards.values())))
    return new


def model_card_text(cards: Sequence[ModelCard]) -> str:
    """``MODEL_CARD.md``: each card for people."""
    lines = ["# Shipped networks", ""]
    lines += [
        "Trained by lookaround's own command on simulated radar traversals of a city that no "
        "preset evaluates on; `lookaround weights list` checks each file against this card.",
        "",
    ]
    for card in cards:
        c, v, d = card.config, card.validation, card.data
        sim = d["dataset"].get("simulation", d["dataset"])
        rows = [
            ("representation", f"`{card.name}`"),
            (
                "architecture",
                f"{c['variant']}, width {c['width']}, input {c['input_size'][0]} x "
                f"{c['input_size'][1]} (azimuths x range bins), {c['descriptor_size']}-d",
            ),
            (
                "file",
                f"`{card.file}` (trunk float16, NetVLAD float32), SHA-256 `{card.file_sha256}`",
            ),
            ("model hash", f"`{card.model_sha256}`"),
            (
                "trained on",
                f"{d['train_scans']} scans of days "
                f"{[t['index'] for t in d['traversals']]} of `{d['experiment']}` (simulated city "
                f"seed {sim.get('seed')}, {sim.get('n_days')} days, rainy probability "
                f"{sim.get('rainy_probability')}, scan model {d['scan_model']})",
            ),
            (
                "training",
                f"{card.training['epochs']} epochs x "
                f"{card.training['batches_per_epoch']} batches of "
                f"{card.training['places_per_batch']} x {card.training['scans_per_place']} scans, "
                f"Adam {card.training['lr']}, triplets {card.training['triplets']!r}, margin "
                f"{card.training['margin']}",
            ),
            (
                "validation",
                f"recall@1 within {v['radius']} m over {d['valid_scans']} valid "
                f"scans (every training day the query against every other): epoch 0 "
                f"{_number(v['start_recall_at_1'])}, chosen epoch {v['epoch']} of {v['epochs']} "
                f"{_number(v['recall_at_1'])} (gain SE {_number(v['gain_se'])})",
            ),
            ("reproduce", f"`{card.command}`"),
            ("versions", ", ".join(f"{k} {val}" for k, val in card.versions.items())),
        ]
        lines += [f"## {card.name}", "", "| | |", "|---|---|"]
        lines += [f"| {key} | {value} |" for key, value in rows]
        lines.append("")
    return "\n".join(lines)


def _number(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"
