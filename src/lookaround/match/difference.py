"""The difference matrix between map and query descriptors, under a :class:`Distance`.

Most representations are compared with the Euclidean distance (the paper's choice). A
representation may declare a distance of its own (its ``distance`` attribute, a name
:meth:`Distance.parse` reads): Scan Context's ``"shift-cosine:S"`` compares descriptors
that are ``(rings, S)`` matrices flattened row by row, by the mean column cosine distance
minimised over the ``S`` circular column shifts (:func:`shift_cosine_matrix`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np
import scipy.fft
from scipy.spatial.distance import cdist

from lookaround.core.checks import finite_matrix
from lookaround.core.errors import InputError
from lookaround.match.kernels import finish_squared


class Metric(str, Enum):
    """Distance between two descriptors."""

    EUCLIDEAN = "euclidean"  # the paper's choice
    COSINE = "cosine"  # 1 - cos(a, b), in [0, 2]
    L1 = "l1"  # sum |a - b|
    SHIFT_COSINE = "shift-cosine"  # Scan Context's; needs the sectors: see Distance


@dataclass(frozen=True)
class Distance:
    """A distance between descriptors: a :class:`Metric` and, for ``shift-cosine``, the
    number of columns (sectors) of each ``(rings, sectors)`` descriptor matrix.

    Its name (``str(distance)``) is ``"euclidean"``, ``"cosine"``, ``"l1"`` or
    ``"shift-cosine:<sectors>"``; :meth:`parse` reads it back.
    """

    metric: Metric = Metric.EUCLIDEAN
    sectors: int | None = None

    def __post_init__(self) -> None:
        metric = Metric(self.metric)
        object.__setattr__(self, "metric", metric)
        if metric is Metric.SHIFT_COSINE:
            if isinstance(self.sectors, bool) or not isinstance(self.sectors, int | np.integer):
                raise InputError(
                    f"shift-cosine needs the sectors of its descriptors, e.g. "
                    f"'shift-cosine:60', got sectors={self.sectors!r}"
                )
            if self.sectors < 1:
                raise InputError(f"shift-cosine sectors must be >= 1, got {self.sectors}")
            object.__setattr__(self, "sectors", int(self.sectors))
        elif self.sectors is not None:
            raise InputError(f"the {metric.value} distance takes no sectors")

    @classmethod
    def parse(cls, value: Distance | Metric | str) -> Distance:
        """``value`` as a Distance: a Distance, a Metric, or a name such as
        ``"euclidean"`` or ``"shift-cosine:60"``; InputError naming the choices otherwise."""
        if isinstance(value, Distance):
            return value
        if isinstance(value, Metric):
            return cls(value)
        name, colon, sectors = str(value).partition(":")
        try:
            metric = Metric(name)
        except ValueError:
            raise InputError(
                f"unknown distance {value!r}; choose from "
                f"{[m.value for m in Metric if m is not Metric.SHIFT_COSINE]} or "
                f"'shift-cosine:<sectors>'"
            ) from None
        if not colon:
            return cls(metric)
        if not sectors.strip().lstrip("-").isdigit():
            raise InputError(f"distance {value!r}: sectors must be an integer")
        return cls(metric, int(sectors))

    def __str__(self) -> str:
        if self.metric is Metric.SHIFT_COSINE:
            return f"{self.metric.value}:{self.sectors}"
        return self.metric.value

    @property
    def euclidean(self) -> bool:
        """Whether it is the Euclidean distance (the one faiss indexes and PCA preserve)."""
        return self.metric is Metric.EUCLIDEAN


EUCLIDEAN = Distance()
"""The default distance: Euclidean."""


def check_descriptors(desc: np.ndarray, name: str) -> np.ndarray:
    """Return ``desc`` as a finite float64 ``(N, d)`` array, or raise InputError naming it."""
    return finite_matrix(desc, name, "(N, d) descriptor")


def difference_matrix(
    map_desc: np.ndarray,
    query_desc: np.ndarray,
    metric: Distance | Metric | str = Metric.EUCLIDEAN,
) -> np.ndarray:
    """Distances between every map and query descriptor.

    Args:
        map_desc: ``(n_map, d)`` map (reference) descriptors.
        query_desc: ``(n_query, d)`` query (live) descriptors.
        metric: the :class:`Distance` or its name: ``"euclidean"`` (the paper),
            ``"cosine"`` (1 - cosine similarity), ``"l1"``, or ``"shift-cosine:S"``
            (:func:`shift_cosine_matrix`, in [0, 2]); a representation's own is its
            ``distance`` (:func:`lookaround.represent.interface.declared_distance`).

    Returns:
        ``D``: ``(n_map, n_query)`` float64, ``D[i, j]`` = distance(map i, query j) >= 0.
    """
    distance = Distance.parse(metric)
    metric = distance.metric
    a = check_descriptors(map_desc, "map_desc")
    b = check_descriptors(query_desc, "query_desc")
    if a.shape[1] != b.shape[1]:
        raise InputError(
            "map_desc and query_desc have different descriptor sizes: "
            f"{a.shape[1]} != {b.shape[1]}"
        )
    if metric is Metric.L1:
        return cdist(a, b, metric="cityblock")
    if metric is Metric.SHIFT_COSINE:
        assert distance.sectors is not None  # Distance requires them for shift-cosine
        return shift_cosine_matrix(a, b, distance.sectors)
    if metric is Metric.COSINE:
        a = _unit_rows(a, "map_desc")
        b = _unit_rows(b, "query_desc")
        sq = _squared_euclidean(a, b)
        sq *= 0.5  # |a - b|^2 / 2 = 1 - cos for unit vectors, without cancellation
        return np.minimum(sq, 2.0, out=sq)
    sq = _squared_euclidean(a, b)
    return np.sqrt(sq, out=sq)


def _unit_rows(x: np.ndarray, name: str) -> np.ndarray:
    norms = np.linalg.norm(x, axis=1)
    if (norms == 0).any():
        raise InputError(
            f"{name} row {int(np.flatnonzero(norms == 0)[0])} is all zeros: cosine is undefined"
        )
    return x / norms[:, None]


def _squared_euclidean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances ``(n_a, n_b)``: BLAS expansion, then exact recomputation of the
    entries where the expansion cancels (see ``kernels.CANCELLATION_LIMIT``)."""
    # Distances do not change under translation; centring shrinks the norms and hence the
    # cancellation of the expansion.
    centre = (a.sum(axis=0) + b.sum(axis=0)) / (len(a) + len(b))
    a = np.ascontiguousarray(a - centre)
    b = np.ascontiguousarray(b - centre)
    sq = a @ b.T
    finish_squared(sq, a, b, np.einsum("ij,ij->i", a, a), np.einsum("ij,ij->i", b, b))
    return sq


SHIFT_BLOCK_VALUES = 1 << 22
"""Complex values of the cross-spectra that :func:`shift_cosine_matrix` holds at once
(32 MiB of complex64): how many map rows it takes per block."""


def unit_columns(desc: np.ndarray, sectors: int) -> np.ndarray:
    """``(N, rings * sectors)`` descriptors as ``(N, rings, sectors)`` float64 matrices
    whose columns are unit vectors (an all-zero column stays zero)."""
    x = desc.reshape(len(desc), -1, sectors)
    norm = np.linalg.norm(x, axis=1, keepdims=True)
    return np.divide(x, norm, out=np.zeros_like(x), where=norm > 0)


def shift_cosine_matrix(map_desc: np.ndarray, query_desc: np.ndarray, sectors: int) -> np.ndarray:
    """Scan Context's distance between every map and query descriptor matrix.

    Each descriptor is a ``(rings, sectors)`` matrix flattened row by row. With
    ``a_s``, ``b_s`` the unit columns (sector ``s``) of map ``i`` and query ``j`` (an
    all-zero column counts as cosine 0),

        ``D[i, j] = min over n of  1 - (1/S) sum_s a_s . b_{(s + n) mod S}``,

    the mean column cosine distance under the best circular column shift (Kim and Kim,
    IROS 2018, eq. 6). For every pair the sums over ``s`` of all ``S`` shifts at once are
    a circular cross-correlation along the sector axis, summed over rings: by the
    correlation theorem ``irfft(sum_r conj(rfft(a_r)) * rfft(b_r))``, the sum over rings
    being one complex matrix product per frequency (map rows x rings x query rows). The
    spectra are complex64: entries are within about 1e-6 of the literal shift loop.

    Args:
        map_desc: ``(n_map, rings * sectors)`` descriptors.
        query_desc: ``(n_query, rings * sectors)`` descriptors.
        sectors: ``S``, columns per matrix.

    Returns:
        ``(n_map, n_query)`` float64 in [0, 2]; about 1e-6 or less for a matrix and any
        column shift of it.
    """
    return shift_cosine_of_spectra(
        sector_spectra(map_desc, sectors), sector_spectra(query_desc, sectors), sectors
    )


def sector_spectra(desc: np.ndarray, sectors: int) -> np.ndarray:
    """``(N, rings * sectors)`` descriptors -> ``(sectors // 2 + 1, rings, N)`` complex64:
    the real FFT along the sectors of each matrix with unit columns."""
    if desc.shape[1] % sectors:
        raise InputError(
            f"shift-cosine:{sectors}: descriptors of {desc.shape[1]} values are not "
            f"(rings, {sectors}) matrices"
        )
    spectra = scipy.fft.rfft(unit_columns(desc, sectors), axis=2)  # (N, rings, frequency)
    return np.ascontiguousarray(spectra.transpose(2, 1, 0), np.complex64)


def shift_cosine_of_spectra(
    map_spectra: np.ndarray, query_spectra: np.ndarray, sectors: int
) -> np.ndarray:
    """:func:`shift_cosine_matrix` from the :func:`sector_spectra` of the map
    ``(F, rings, n_map)`` and of the queries ``(F, rings, n_query)``, blocks of map rows
    at a time (:data:`SHIFT_BLOCK_VALUES`)."""
    fa = np.conj(map_spectra).transpose(0, 2, 1)  # (frequency, map, ring)
    n_freq, _, n_query = query_spectra.shape
    n_map = fa.shape[1]
    step = max(1, SHIFT_BLOCK_VALUES // (n_freq * n_query))
    out = np.empty((n_map, n_query))
    for first in range(0, n_map, step):
        spectra = np.matmul(np.ascontiguousarray(fa[:, first : first + step]), query_spectra)
        shifts = scipy.fft.irfft(spectra, n=sectors, axis=0)  # (S, block, n_query)
        out[first : first + step] = shifts.max(axis=0)
    np.subtract(1.0, out / sectors, out=out)
    return np.clip(out, 0.0, 2.0, out=out)


def prepared_difference(
    map_desc: np.ndarray, metric: Distance | Metric | str = Metric.EUCLIDEAN
) -> Callable[[np.ndarray], np.ndarray]:
    """``query_desc (n_query, d) -> difference_matrix(map_desc, query_desc, metric)``,
    with what depends on the map alone computed once (Scan Context's map spectra): for a
    stream of queries against one map (the online localiser)."""
    distance = Distance.parse(metric)
    a = check_descriptors(map_desc, "map_desc")
    if distance.metric is not Metric.SHIFT_COSINE:
        return lambda query_desc: difference_matrix(a, query_desc, distance)
    sectors = distance.sectors
    assert sectors is not None  # Distance requires them for shift-cosine
    spectra = sector_spectra(a, sectors)

    def against(query_desc: np.ndarray) -> np.ndarray:
        b = check_descriptors(query_desc, "query_desc")
        if b.shape[1] != a.shape[1]:
            raise InputError(
                f"map_desc and query_desc have different descriptor sizes: "
                f"{a.shape[1]} != {b.shape[1]}"
            )
        return shift_cosine_of_spectra(spectra, sector_spectra(b, sectors), sectors)

    return against
