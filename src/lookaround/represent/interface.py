"""The interfaces of the representation stage (torch-free).

- :class:`Representation`: what turns scans into descriptors (the raw thumbnails, the
  networks, or any object with the same four members).
- :class:`ScanSequence`: what embedding, training and map building read of a traversal
  (a loaded :class:`lookaround.data.Sequence` or a simulated
  :class:`lookaround.sim.SimulatedSequence`).
"""

from __future__ import annotations

from collections.abc import Iterator
from collections.abc import Sequence as SequenceABC
from typing import Any, Protocol

import numpy as np


class Representation(Protocol):
    """A scan representation: ``embed((N, n_az, n_bins)) -> (N, dim)`` float32.

    ``key`` identifies what it computes (its settings and, for networks, a hash of the
    weights): cached descriptors are reused only under the same key. A representation may
    also declare the distance its descriptors are compared with, as a ``distance``
    attribute naming a :class:`lookaround.match.difference.Distance` (Scan Context's
    ``"shift-cosine:60"``); without one it is ``"euclidean"`` (:func:`declared_distance`).
    """

    @property
    def name(self) -> str:
        """The registered name (:data:`lookaround.represent.registry.REPRESENTATIONS`)."""

    @property
    def dim(self) -> int:
        """Descriptor size ``d``."""

    @property
    def key(self) -> str:
        """What it computes: settings and, for networks, a hash of the weights."""

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` float32 power in [0, 1] -> ``(N, dim)`` float32."""


class ScanSequence(Protocol):
    """A traversal: its scans, when and where each was taken."""

    @property
    def name(self) -> str:
        """Identifies the traversal (names cache files)."""

    @property
    def timestamps(self) -> np.ndarray:
        """``(N,)`` int64 UNIX microseconds, one per scan."""

    @property
    def poses(self) -> np.ndarray:
        """``(N, 3)`` float64 x, y (metres), yaw (radians) per scan."""

    @property
    def range_resolution(self) -> float:
        """Metres per range bin of the scans."""

    @property
    def fingerprint(self) -> str:
        """A key of the scans' content (files, or what a simulator forms them from)."""

    def __len__(self) -> int:
        """Number of scans ``N``."""

    def scan(self, index: int, /) -> np.ndarray:
        """``(n_azimuths, n_bins)`` float32 power in [0, 1] of scan ``index``."""

    def iter_scans(
        self, indices: SequenceABC[int] | None = None, workers: int = 1
    ) -> Iterator[np.ndarray]:
        """The scans of ``indices`` (all by default) in order, read by ``workers`` processes."""


def declared_distance(representation: Any) -> str:
    """The name of the distance ``representation`` compares its descriptors with: its
    ``distance`` attribute, or ``"euclidean"`` when it declares none."""
    return str(getattr(representation, "distance", "euclidean"))


class IndexedScans(Protocol):
    """Scans by index, as training and validation read them: a list or array of
    ``(n_azimuths, n_range_bins)`` float32 scans, or a lazy view that forms or reads scan
    ``i`` on demand (:class:`lookaround.represent.training.ConcatenatedScans`)."""

    def __len__(self) -> int: ...

    def __getitem__(self, i: int, /) -> np.ndarray: ...
