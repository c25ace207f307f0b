"""Content hash of a network's weights: names the model in checkpoints and caches."""

from __future__ import annotations

import hashlib

import torch


def weights_sha256(state: dict[str, torch.Tensor]) -> str:
    """Hex SHA-256 over sorted tensor names, dtypes, shapes and little-endian bytes."""
    h = hashlib.sha256()
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()
