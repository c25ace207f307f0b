"""Networks that ship trained: kRadar and vanilla, ready to embed without training.

They were trained by lookaround's own command on simulated traversals of a city that no
preset evaluates on (``experiments/pretrain.toml``) and exported by
:func:`lookaround.experiment.export.export_weights`:

.. code-block:: bash

    lookaround train --experiment experiments/pretrain.toml --out runs/pretrain
    lookaround weights export runs/pretrain --experiment experiments/pretrain.toml \\
        --out src/lookaround/represent/weights

The package folder ``lookaround/represent/weights/`` holds, per model, a
``lookaround-net/1`` checkpoint (:mod:`lookaround.represent.netfile`; the trunk in
float16, NetVLAD in float32) and its entry in ``cards.json`` (the file's SHA-256, the model
hash, the network config, what it was trained on and how, its validation numbers);
``MODEL_CARD.md`` says the same for people.

Use them by name, ``build_representation("kradar-pretrained")`` (or
``build_representation("kradar", weights="pretrained")``), or in an experiment file as
``[[representations]] name = "kradar-pretrained"``. Loading needs PyTorch and safetensors
only, none of the training extra's other parts (pytorch-metric-learning, faiss, tqdm);
every load checks the file against its card.
"""

from __future__ import annotations

import hashlib
import importlib.resources
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lookaround.core.errors import InputError
from lookaround.represent.models import EmbeddingNet, NetworkRepresentation
from lookaround.represent.netfile import load_weights, read_checkpoint

CARDS = "cards.json"
"""The machine-readable model cards, in the weights folder."""

MODEL_CARD = "MODEL_CARD.md"
"""The model cards for people, in the weights folder."""


def weights_folder() -> Path:
    """The installed package's folder of shipped weights."""
    return Path(str(importlib.resources.files("lookaround.represent") / "weights"))


@dataclass(frozen=True)
class ModelCard:
    """What a shipped model is, and how it came to be.

    Attributes:
        name: the representation's name (``"kradar-pretrained"``).
        variant: ``"kradar"`` or ``"vanilla"``.
        file: the checkpoint's file name in the weights folder.
        file_sha256: SHA-256 of that file's bytes, checked on every load.
        model_sha256: the checkpoint's hash of its (float16) weights.
        config: the :class:`~lookaround.represent.config.NetConfig`, as a dict.
        training: the training settings (:class:`~lookaround.represent.config.TrainConfig`)
            as a dict.
        data: what it was trained and validated on: the experiment file's dataset, split
            and traversals, the train and valid rows' counts, the simulator's scan model.
        validation: the chosen epoch, the epochs trained, validation recall@1 at epoch 0
            and at the chosen epoch, the standard error of the gain, the per-epoch history.
        command: the commands that reproduce it.
        versions: lookaround and PyTorch versions that trained and exported it.
    """

    name: str
    variant: str
    file: str
    file_sha256: str
    model_sha256: str
    config: dict[str, Any]
    training: dict[str, Any]
    data: dict[str, Any]
    validation: dict[str, Any]
    command: str
    versions: dict[str, str]

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelCard:
        """Inverse of :func:`dataclasses.asdict`; InputError on missing or unknown keys."""
        names = set(cls.__dataclass_fields__)
        if set(d) != names:
            raise InputError(f"model card: keys {sorted(set(d) ^ names)} missing or unknown")
        return cls(**d)


def model_cards(folder: str | os.PathLike | None = None) -> dict[str, ModelCard]:
    """``{name: card}`` of the weights in ``folder`` (default: the shipped ones); empty when
    the folder has no ``cards.json``."""
    path = Path(folder or weights_folder()) / CARDS
    if not path.is_file():
        return {}
    try:
        cards = json.loads(path.read_text())
        return {name: ModelCard.from_dict(card) for name, card in cards.items()}
    except (ValueError, TypeError, AttributeError) as error:
        raise InputError(f"{path}: not a readable model card file: {error}") from None


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of the bytes of ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def pretrained_file(name: str, folder: str | os.PathLike | None = None) -> Path:
    """The checkpoint of shipped model ``name``, checked against its card; InputError
    naming the file when it is missing or its bytes differ from the card's hash."""
    return _checked(name, folder)[0]


def _checked(name: str, folder: str | os.PathLike | None) -> tuple[Path, ModelCard]:
    """``(checkpoint path, card)`` of shipped model ``name``, the file's bytes checked."""
    cards = model_cards(folder)
    if name not in cards:
        raise InputError(f"no shipped weights named {name!r}; shipped: {sorted(cards) or 'none'}")
    card = cards[name]
    path = Path(folder or weights_folder()) / card.file
    if not path.is_file():
        raise InputError(f"{path}: the weights of {name} are missing from the package")
    digest = file_sha256(path)
    if digest != card.file_sha256:
        raise InputError(
            f"{path}: its SHA-256 {digest[:12]} differs from its model card's "
            f"{card.file_sha256[:12]} (file corrupt or replaced)"
        )
    return path, card


def load_pretrained(name: str, folder: str | os.PathLike | None = None) -> EmbeddingNet:
    """Shipped model ``name`` as an :class:`EmbeddingNet` (float32, eval mode)."""
    path, card = _checked(name, folder)
    checkpoint = read_checkpoint(path)
    if checkpoint.model_sha256 != card.model_sha256:
        raise InputError(f"{checkpoint.path}: its model hash differs from its model card's")
    net = EmbeddingNet(checkpoint.config)
    load_weights(net, checkpoint)
    return net.eval()


def build_pretrained(
    name: str, batch_size: int = 16, device: str = "cpu"
) -> NetworkRepresentation:
    """Shipped model ``name`` behind the representation interface."""
    return NetworkRepresentation(load_pretrained(name), batch_size=batch_size, device=device)


def build_kradar_pretrained(batch_size: int = 16, device: str = "cpu") -> NetworkRepresentation:
    """The shipped kRadar network (registered as ``kradar-pretrained``)."""
    return build_pretrained("kradar-pretrained", batch_size, device)


def build_vanilla_pretrained(batch_size: int = 16, device: str = "cpu") -> NetworkRepresentation:
    """The shipped vanilla network (registered as ``vanilla-pretrained``)."""
    return build_pretrained("vanilla-pretrained", batch_size, device)
