"""Scan representations: raw thumbnails and the VGG-16/NetVLAD networks (vanilla, kradar).

Needs the ``net`` extra (PyTorch, faiss-cpu, pytorch-metric-learning, safetensors).
One interface everywhere: ``embed((N, n_azimuths, n_range_bins) float32 in [0, 1])
-> (N, d) float32``; see :mod:`lookaround.represent.models`.
"""

from lookaround.represent.checkpoint import (
    Checkpoint,
    load_model,
    load_weights,
    read_checkpoint,
    save_checkpoint,
)
from lookaround.represent.models import (
    EmbeddingNet,
    NetConfig,
    NetworkRepresentation,
    RawCartesian,
    RawPolar,
    Representation,
    build_kradar,
    build_vanilla,
    make_net,
)
from lookaround.represent.vgg import TOTAL_STRIDE, Variant

__all__ = [
    "TOTAL_STRIDE",
    "Checkpoint",
    "EmbeddingNet",
    "NetConfig",
    "NetworkRepresentation",
    "RawCartesian",
    "RawPolar",
    "Representation",
    "Variant",
    "load_model",
    "load_weights",
    "build_kradar",
    "build_vanilla",
    "make_net",
    "read_checkpoint",
    "save_checkpoint",
]
