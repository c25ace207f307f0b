"""Scan representations: raw thumbnails, training-free descriptors (ring key, VLAD,
FFT-VLAD, Scan Context) and the VGG-16/NetVLAD networks (vanilla, kradar).

One interface everywhere (:class:`Representation`): ``embed((N, n_azimuths, n_range_bins)
float32 in [0, 1]) -> (N, d) float32``; names in
:data:`lookaround.represent.registry.REPRESENTATIONS`.
The raw thumbnails (:mod:`lookaround.represent.raw`), the training-free descriptors
(:mod:`lookaround.represent.training_free`) and the protocols
(:mod:`lookaround.represent.interface`) need numpy and scipy only; the networks, their
checkpoints and their training (:mod:`lookaround.represent.training`) need the ``net``
extra (PyTorch, faiss-cpu, pytorch-metric-learning, safetensors), imported on first use
of their names.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from lookaround.represent.config import TOTAL_STRIDE, NetConfig, TrainConfig, Variant
from lookaround.represent.interface import Representation, ScanSequence, declared_distance
from lookaround.represent.raw import RawCartesian, RawPolar
from lookaround.represent.registry import (
    REPRESENTATIONS,
    RepresentationSpec,
    build_representation,
)
from lookaround.represent.training_free import FFTVLAD, VLAD, RingKey, ScanContext

if TYPE_CHECKING:  # for type checkers; at run time these come from __getattr__
    from lookaround.represent.models import (
        EmbeddingNet,
        NetworkRepresentation,
        build_kradar,
        build_vanilla,
        make_net,
    )
    from lookaround.represent.netfile import (
        Checkpoint,
        load_model,
        load_weights,
        read_checkpoint,
        save_checkpoint,
    )

_TORCH_NAMES = {
    "Checkpoint": "netfile",
    "load_model": "netfile",
    "load_weights": "netfile",
    "read_checkpoint": "netfile",
    "save_checkpoint": "netfile",
    "EmbeddingNet": "models",
    "NetworkRepresentation": "models",
    "build_kradar": "models",
    "build_vanilla": "models",
    "make_net": "models",
}

__all__ = [
    "FFTVLAD",
    "REPRESENTATIONS",
    "RepresentationSpec",
    "TrainConfig",
    "build_representation",
    "TOTAL_STRIDE",
    "VLAD",
    "Checkpoint",
    "EmbeddingNet",
    "NetConfig",
    "NetworkRepresentation",
    "RawCartesian",
    "RawPolar",
    "Representation",
    "RingKey",
    "ScanContext",
    "ScanSequence",
    "Variant",
    "load_model",
    "load_weights",
    "build_kradar",
    "build_vanilla",
    "declared_distance",
    "make_net",
    "read_checkpoint",
    "save_checkpoint",
]


def __getattr__(name: str) -> Any:
    """The PyTorch-backed names, imported from their module on first access."""
    if name not in _TORCH_NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_TORCH_NAMES[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
