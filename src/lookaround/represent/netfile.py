"""Network checkpoints: safetensors files with the config, a content hash and train state.

A checkpoint holds the model weights as tensors ``model.<name>``, optionally the optimiser
state as ``optim.<...>``, and string metadata:

- ``format``: ``lookaround-net/1``;
- ``config``: the :class:`~lookaround.represent.models.NetConfig` as JSON;
- ``model_sha256``: SHA-256 of the model weights (names, dtypes, shapes and bytes), which
  identifies the model (e.g. for cached embeddings) and is checked on every load;
- ``train``: optional JSON written by the training loop (epoch, history, settings).

Nothing is ever unpickled. Every failure to read raises :class:`InputError` naming the file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path
from lookaround.represent.config import NetConfig
from lookaround.represent.hashing import weights_sha256
from lookaround.represent.models import EmbeddingNet

FORMAT = "lookaround-net/1"
_MODEL = "model."
_OPTIM = "optim."


@dataclass(frozen=True)
class Checkpoint:
    """What a checkpoint file holds.

    Attributes:
        path: the file read.
        config: the network architecture.
        model_sha256: hash of the model weights (verified when read).
        model_state: ``state_dict`` of an :class:`EmbeddingNet` with that config.
        optimizer_state: ``torch.optim`` state dict, or None if the file has none.
        train: training metadata written by :func:`lookaround.represent.training.train`
            (may be empty).
    """

    path: Path
    config: NetConfig
    model_sha256: str
    model_state: dict[str, torch.Tensor]
    optimizer_state: dict[str, Any] | None = None
    train: dict[str, Any] = field(default_factory=dict)


def save_checkpoint(
    path: str | os.PathLike,
    net: EmbeddingNet,
    optimizer: torch.optim.Optimizer | None = None,
    train: dict[str, Any] | None = None,
) -> str:
    """Write ``net`` (and optionally the optimiser state) atomically; return the model hash."""
    model = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    digest = weights_sha256(model)
    tensors = {_MODEL + k: v for k, v in model.items()}
    meta = {"format": FORMAT, "config": json.dumps(net.config.to_dict()), "model_sha256": digest}
    if optimizer is not None:
        opt_tensors, opt_meta = _flatten_optimizer(optimizer.state_dict())
        tensors.update(opt_tensors)
        meta["optimizer"] = json.dumps(opt_meta)
    if train is not None:
        meta["train"] = json.dumps(train)
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)
    return digest


def read_checkpoint(path: str | os.PathLike) -> Checkpoint:
    """Read and verify a checkpoint; raise InputError naming ``path`` on any problem."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"checkpoint file not found: {path}")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError) as error:
        raise InputError(f"{path} is not a readable safetensors checkpoint: {error}") from None
    if meta.get("format") != FORMAT:
        raise InputError(
            f"{path}: not a lookaround network checkpoint (format "
            f"{meta.get('format')!r}, expected {FORMAT!r})"
        )
    try:
        config = NetConfig.from_dict(json.loads(meta["config"]))
        train = json.loads(meta.get("train", "{}"))
        opt_meta = json.loads(meta["optimizer"]) if "optimizer" in meta else None
        expected = meta["model_sha256"]
    except (KeyError, ValueError, TypeError) as error:
        raise InputError(f"{path}: corrupt checkpoint metadata: {error}") from None
    model = {k[len(_MODEL) :]: v for k, v in tensors.items() if k.startswith(_MODEL)}
    digest = weights_sha256(model)
    if digest != expected:
        raise InputError(
            f"{path}: weights do not match their hash (file corrupt): "
            f"{digest[:12]} != {expected[:12]}"
        )
    optim = None
    if opt_meta is not None:
        optim = _unflatten_optimizer(
            {k[len(_OPTIM) :]: v for k, v in tensors.items() if k.startswith(_OPTIM)}, opt_meta
        )
    return Checkpoint(path, config, digest, model, optim, train)


def load_weights(net: EmbeddingNet, checkpoint: Checkpoint) -> None:
    """Copy the checkpoint's weights into ``net``; every name and shape must match."""
    own = net.state_dict()
    missing = sorted(set(own) - set(checkpoint.model_state))
    extra = sorted(set(checkpoint.model_state) - set(own))
    if missing or extra:
        raise InputError(
            f"{checkpoint.path}: weights do not fit the network: missing "
            f"{missing[:3]}, unexpected {extra[:3]}"
        )
    for name, tensor in checkpoint.model_state.items():
        if tuple(tensor.shape) != tuple(own[name].shape):
            raise InputError(
                f"{checkpoint.path}: tensor {name!r} has shape {tuple(tensor.shape)}, the "
                f"network expects {tuple(own[name].shape)} (config {net.config.to_dict()})"
            )
    net.load_state_dict(checkpoint.model_state)


def load_model(path: str | os.PathLike) -> EmbeddingNet:
    """The network stored in ``path``, in eval mode."""
    ckpt = read_checkpoint(path)
    net = EmbeddingNet(ckpt.config)
    load_weights(net, ckpt)
    return net.eval()


def _flatten_optimizer(state: dict[str, Any]) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, dict[str, Any]] = {}
    for index, entry in state["state"].items():
        for key, value in entry.items():
            if isinstance(value, torch.Tensor):
                tensors[f"{_OPTIM}{index}.{key}"] = value.detach().cpu().contiguous()
            else:
                scalars.setdefault(str(index), {})[key] = value
    return tensors, {"param_groups": state["param_groups"], "scalars": scalars}


def _unflatten_optimizer(tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> dict:
    state: dict[int, dict[str, Any]] = {}
    for name, value in tensors.items():
        index, key = name.split(".", 1)
        state.setdefault(int(index), {})[key] = value
    for index, entries in meta["scalars"].items():
        state.setdefault(int(index), {}).update(entries)
    return {"state": dict(sorted(state.items())), "param_groups": meta["param_groups"]}
