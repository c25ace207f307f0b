"""Validation recall@1 of a network during training."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from lookaround.core.errors import InputError
from lookaround.core.geometry import check_positions
from lookaround.represent.models import EmbeddingNet


@dataclass(frozen=True)
class ValidationSet:
    """A map and a query traversal for recall@1: ``(N, n_az, n_bins)`` scans (arrays or
    lazy indexables), ``(N, 2)`` positions in metres."""

    map_scans: Sequence[np.ndarray] | np.ndarray
    map_positions: np.ndarray
    query_scans: Sequence[np.ndarray] | np.ndarray
    query_positions: np.ndarray


def recall_at_1(
    net: EmbeddingNet, validation: ValidationSet, positive_radius: float, batch_size: int = 16
) -> float:
    """Share of queries (with a map scan within ``positive_radius`` metres) whose nearest
    map descriptor lies within ``positive_radius`` of the query; descriptors from
    :meth:`EmbeddingNet.embed` on the network's device, ``batch_size`` scans at a time."""
    map_xy = check_positions(validation.map_positions, "validation map_positions")
    query_xy = check_positions(validation.query_positions, "validation query_positions")
    true = np.hypot(*(query_xy[:, None, :] - map_xy[None, :, :]).transpose(2, 0, 1))
    has_match = (true <= positive_radius).any(axis=1)
    if not has_match.any():
        raise InputError(f"no validation query has a map scan within {positive_radius} m")
    d_map = net.embed(validation.map_scans, batch_size)
    d_query = net.embed(validation.query_scans, batch_size)
    nearest = torch.cdist(torch.from_numpy(d_query), torch.from_numpy(d_map)).argmin(1).numpy()
    hit = true[np.arange(len(query_xy)), nearest] <= positive_radius
    return float(hit[has_match].mean())
