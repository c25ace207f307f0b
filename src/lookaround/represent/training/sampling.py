"""What training draws from: batches of places whose labels mean geometry, the lazy scans
of several sequences as one indexable, and lazy scans kept once formed."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial import cKDTree

from lookaround.core.errors import InputError
from lookaround.core.geometry import check_positions
from lookaround.core.io import array_fingerprint
from lookaround.represent.config import TrainConfig
from lookaround.represent.interface import IndexedScans, ScanSequence


class PlaceBatches:
    """Draws batches of (scan indices, group labels) whose labels agree with the radii.

    A batch holds up to P groups of M scans (``places_per_batch``, ``scans_per_place``);
    each group lies within ``positive_radius / 2`` of its centre scan and the centres are
    more than ``negative_radius + positive_radius`` apart.
    """

    def __init__(self, positions: np.ndarray, config: TrainConfig) -> None:
        self.xy = check_positions(positions, "positions")
        self.p, self.m = config.places_per_batch, config.scans_per_place
        self.batches_per_epoch = config.batches_per_epoch
        self.separation = config.negative_radius + config.positive_radius
        tree = cKDTree(self.xy)
        self.members = tree.query_ball_point(self.xy, config.positive_radius / 2)
        self.centres = np.flatnonzero([len(n) >= 2 for n in self.members])
        if len(self.centres) == 0:
            raise InputError(
                f"no two training scans lie within positive_radius / 2 = "
                f"{config.positive_radius / 2} m of each other: no positive pairs"
            )
        if len(self.pick_centres(np.random.default_rng(0))) < 2:
            raise InputError(
                f"training positions span too little ground: no two places are more than "
                f"{self.separation} m apart (negative_radius + positive_radius)"
            )

    def per_rank(self, world: int) -> int:
        """Batches each of ``world`` ranks draws per epoch: ``batches_per_epoch`` (default
        ``N // (P * M)``, at least 1) split between the ranks, at least 1 each."""
        total = max(1, (self.batches_per_epoch or len(self.xy) // (self.p * self.m)))
        return max(1, math.ceil(total / world))

    def pick_centres(self, rng: np.random.Generator) -> list[int]:
        """Up to P centre scans, pairwise more than ``separation`` metres apart."""
        chosen: list[int] = []
        for c in rng.permutation(self.centres)[: 64 * self.p]:
            if all(np.hypot(*(self.xy[c] - self.xy[o])) > self.separation for o in chosen):
                chosen.append(int(c))
                if len(chosen) == self.p:
                    break
        return chosen

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``(P' * M,)`` scan indices and their group labels (P' <= P groups)."""
        index: list[int] = []
        labels: list[int] = []
        for label, c in enumerate(self.pick_centres(rng)):
            near = self.members[c]
            index.extend(rng.choice(near, self.m, replace=len(near) < self.m))
            labels.extend([label] * self.m)
        return np.asarray(index), np.asarray(labels)


class ConcatenatedScans:
    """The scans of several sequences as one lazy indexable (scan ``i`` loads on demand).

    With ``rows`` (one increasing int array per sequence), only those scans of each
    sequence, in order: a view of row subsets that forms or reads no other scan.
    """

    def __init__(
        self, sequences: Sequence[ScanSequence], rows: Sequence[np.ndarray] | None = None
    ) -> None:
        self.sequences = list(sequences)
        if rows is None:
            self.rows = None
            lengths = [len(s) for s in self.sequences]
        else:
            if len(rows) != len(self.sequences):
                raise InputError(f"{len(rows)} row sets for {len(self.sequences)} sequences")
            self.rows = [np.asarray(r, dtype=np.int64) for r in rows]
            for seq, r in zip(self.sequences, self.rows, strict=True):
                if r.ndim != 1 or (len(r) and (r.min() < 0 or r.max() >= len(seq))):
                    raise InputError(f"{seq.name}: rows must be 1-D indices below {len(seq)}")
            lengths = [len(r) for r in self.rows]
        self.starts = np.cumsum([0] + lengths)

    def __len__(self) -> int:
        return int(self.starts[-1])

    @property
    def fingerprint(self) -> str:
        """A key of the scans' content: the sequences' fingerprints (and rows), in order."""
        if self.rows is None:
            return "+".join(s.fingerprint for s in self.sequences)
        return "+".join(
            f"{s.fingerprint}[{array_fingerprint(r)}]"
            for s, r in zip(self.sequences, self.rows, strict=True)
        )

    def __getitem__(self, i: int) -> np.ndarray:
        """``(n_az, n_bins)`` float32 scan ``i`` of the concatenation."""
        if not 0 <= i < len(self):
            raise IndexError(f"scan {i} out of range for {len(self)} scans")
        k = int(np.searchsorted(self.starts, i, side="right")) - 1
        j = int(i - self.starts[k])
        return self.sequences[k].scan(j if self.rows is None else int(self.rows[k][j]))


class ResizedScans:
    """Lazy scans kept in memory at the network's input size once formed or read.

    Training draws each scan many times (every batch, the k-means init, every epoch's
    validation); a simulated or stored scan costs milliseconds to form or read each time,
    the network's own area resize (:meth:`~lookaround.represent.EmbeddingNet.local_features`)
    a little more. Here scan ``i`` is read once, area-resized to ``input_size`` exactly as
    the network would (``adaptive_avg_pool2d``) and kept, so the network sees the same
    values. Memory: ``4 * n_az * n_bins`` bytes per distinct scan used (117 MB for the
    demo's 2374 training scans at 96 x 128).
    """

    def __init__(self, scans: IndexedScans, input_size: tuple[int, int]) -> None:
        self.scans = scans
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self._kept: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.scans)

    def __getitem__(self, i: int) -> np.ndarray:
        """``input_size`` float32 scan ``i``."""
        i = int(i)
        if i not in self._kept:
            scan = torch.from_numpy(np.asarray(self.scans[i], dtype=np.float32))
            if tuple(scan.shape) != self.input_size:
                scan = F.adaptive_avg_pool2d(scan[None, None], self.input_size)[0, 0]
            self._kept[i] = scan.numpy()
        return self._kept[i]
