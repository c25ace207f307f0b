"""Validation during training: recall@1 of the network over one or more map/query pairs,
and the rule that chooses a checkpoint only when it beats the untrained network by more
than the validation's own standard error.

Every validation query that has a map scan within the radius scores 1 when its nearest
map descriptor lies within the radius, else 0; recall@1 is the mean over the queries of
all pairs. Consecutive queries of a traversal see nearly the same place, so their scores
are not independent: the standard error of an epoch's gain over epoch 0 is estimated by
batch means over blocks of :data:`SE_BLOCK` consecutive queries (of one pair), which
stays honest where neighbouring queries agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from lookaround.core.errors import InputError
from lookaround.core.geometry import check_positions
from lookaround.represent.interface import IndexedScans
from lookaround.represent.models import EmbeddingNet

SE_BLOCK = 20
"""Consecutive queries per block of the batch-means standard error (5 s of scans at 4 Hz)."""


@dataclass(frozen=True)
class ValidationSet:
    """A map and a query traversal for recall@1: ``(N, n_az, n_bins)`` scans (arrays or
    lazy indexables), ``(N, 2)`` positions in metres."""

    map_scans: IndexedScans
    map_positions: np.ndarray
    query_scans: IndexedScans
    query_positions: np.ndarray


@dataclass(frozen=True)
class ValidationScore:
    """One epoch's validation.

    Attributes:
        hits: ``(n,)`` bool, per scored query (every pair's queries with a map scan within
            the radius, pairs in order): its nearest map descriptor is within the radius.
        blocks: ``(n,)`` int, the block of :data:`SE_BLOCK` consecutive queries of one pair
            each query belongs to (for the standard error).
    """

    hits: np.ndarray
    blocks: np.ndarray

    @property
    def recall(self) -> float:
        """Recall@1 over every scored query."""
        return float(self.hits.mean())


def as_validation_sets(
    validation: ValidationSet | Sequence[ValidationSet] | None,
) -> tuple[ValidationSet, ...]:
    """``validation`` as a tuple of pairs (empty for None)."""
    if validation is None:
        return ()
    if isinstance(validation, ValidationSet):
        return (validation,)
    sets = tuple(validation)
    if not all(isinstance(v, ValidationSet) for v in sets):
        raise InputError("validation must be a ValidationSet or a sequence of them")
    return sets


def validate(
    net: EmbeddingNet,
    validation: ValidationSet | Sequence[ValidationSet],
    radius: float,
    batch_size: int = 16,
) -> ValidationScore:
    """Per-query recall@1 hits of ``net`` over every pair of ``validation``.

    Descriptors come from :meth:`EmbeddingNet.embed` (eval mode, no gradients, the
    network's device), ``batch_size`` scans at a time; scans shared by several pairs (the
    same object, e.g. one traversal as the map of one pair and the query of another) are
    embedded once. InputError when no query of any pair has a map scan within
    ``radius`` metres.
    """
    sets = as_validation_sets(validation)
    if not sets:
        raise InputError("validation needs at least one map/query pair")
    cache: dict[int, np.ndarray] = {}

    def embed(scans: IndexedScans) -> np.ndarray:
        if id(scans) not in cache:
            cache[id(scans)] = net.embed(scans, batch_size)
        return cache[id(scans)]

    hits: list[np.ndarray] = []
    blocks: list[np.ndarray] = []
    for k, v in enumerate(sets):
        map_xy = check_positions(v.map_positions, f"validation[{k}] map_positions")
        query_xy = check_positions(v.query_positions, f"validation[{k}] query_positions")
        if len(map_xy) != len(v.map_scans) or len(query_xy) != len(v.query_scans):
            raise InputError(f"validation[{k}]: as many positions as scans are needed")
        true = np.hypot(*(query_xy[:, None, :] - map_xy[None, :, :]).transpose(2, 0, 1))
        scored = (true <= radius).any(axis=1)
        if not scored.any():
            continue
        d_map, d_query = embed(v.map_scans), embed(v.query_scans)
        nearest = torch.cdist(torch.from_numpy(d_query), torch.from_numpy(d_map)).argmin(1)
        hit = true[np.arange(len(query_xy)), nearest.numpy()] <= radius
        hits.append(hit[scored])
        start = blocks[-1].max() + 1 if blocks else 0
        blocks.append(start + np.flatnonzero(scored) // SE_BLOCK)
    if not hits:
        raise InputError(f"no validation query has a map scan within {radius} m")
    return ValidationScore(np.concatenate(hits), np.concatenate(blocks))


def recall_at_1(
    net: EmbeddingNet,
    validation: ValidationSet | Sequence[ValidationSet],
    radius: float,
    batch_size: int = 16,
) -> float:
    """Share of the validation queries (with a map scan within ``radius`` metres) whose
    nearest map descriptor lies within ``radius`` of the query, over every pair of
    ``validation`` (:func:`validate`)."""
    return validate(net, validation, radius, batch_size).recall


def gain_standard_error(start: ValidationScore, score: ValidationScore) -> float:
    """Standard error of ``score.recall - start.recall`` (the same queries, paired), by
    batch means over their blocks: with ``d`` the per-query gains (-1, 0 or 1), ``S_b``
    and ``m_b`` their sum and count in block ``b`` of ``B``, and ``g`` the mean gain,
    ``sqrt(B / (B - 1) * sum_b (S_b - g m_b)^2) / n``. NaN with fewer than two blocks."""
    if start.hits.shape != score.hits.shape or not np.array_equal(start.blocks, score.blocks):
        raise InputError("the two validation scores are not of the same queries")
    diff = score.hits.astype(np.float64) - start.hits
    _, block = np.unique(start.blocks, return_inverse=True)
    n_blocks = int(block.max()) + 1
    if n_blocks < 2:
        return math.nan
    sums = np.bincount(block, weights=diff, minlength=n_blocks)
    sizes = np.bincount(block, minlength=n_blocks)
    mean = diff.mean()
    var = float(((sums - mean * sizes) ** 2).sum()) * n_blocks / (n_blocks - 1)
    return math.sqrt(var) / len(diff)


def chosen_epoch(history: Sequence[Mapping[str, float]]) -> int:
    """Index into ``history`` of the checkpoint to use: of epoch 0 (the untrained network)
    and the epochs whose validation recall@1 beats epoch 0's by more than their
    ``val_gain_se`` (a row without one never does), the one with the highest recall (the
    last of equals); the last row when there is no validation (NaN recall)."""
    if not history:
        raise InputError("no epoch to choose from")
    recalls = [float(row["val_recall_at_1"]) for row in history]
    if math.isnan(recalls[0]):
        return len(history) - 1
    eligible = [0] + [
        e
        for e in range(1, len(history))
        if recalls[e] - recalls[0] > float(history[e].get("val_gain_se", math.nan))
    ]
    return max(eligible, key=lambda e: (recalls[e], e))
