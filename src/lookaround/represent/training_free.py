"""Training-free place descriptors of polar scans (numpy and scipy only, no PyTorch).

- ``ring-key`` (:class:`RingKey`): the mean power of each range ring.
- ``vlad`` (:class:`VLAD`): VLAD over the scan's azimuth rows (range-resized power).
- ``fft-vlad`` (:class:`FFTVLAD`): VLAD over the magnitudes of each row's 1-D FFT along
  range, after Open-RadVLAD (Gadd and Newman, "Open-RadVLAD: Fast and Robust Radar Place
  Recognition", IEEE RadarConf 2024; code github.com/mttgdd/open-radvlad).
- ``scan-context`` (:class:`ScanContext`): the radar Scan Context of MulRan (Kim et al.,
  ICRA 2020), a ring x sector matrix compared under its own distance, the column-shift
  minimised cosine distance (``distance = "shift-cosine:<sectors>"``, computed by
  :func:`lookaround.match.difference.shift_cosine_matrix`).

A rotation of the vehicle circularly shifts the azimuth rows of a polar scan. Every
descriptor here is exactly invariant to any circular shift of the rows, so a shifted scan
gives a bit-identical descriptor. The ring key and the VLADs are invariant to any
permutation of the rows, by construction: every row is processed on its own, then the
rows are put into a canonical order (sorted by their bytes; for ring-key each ring's
values are sorted) before anything sums over them. Scan Context keeps the order of the
rows (its sectors are neighbouring azimuths): it starts them at a canonical row, the start
of the least circular rotation (:func:`least_rotation`).

The two VLADs need a vocabulary: :meth:`VLAD.fit` runs k-means on the local rows of the
MAP traversal only (never the queries) and returns a fitted copy; an unfitted one raises
:class:`~lookaround.core.errors.InputError` on ``embed`` and on ``key``. The vocabulary's hash
is part of ``key``, so the embedding cache never mixes descriptors of two vocabularies.

Near-range suppression is given in metres (``min_range``, default 2.592 m = the 60
Navtech bins of 4.32 cm that Open-RadVLAD zeroes), so every representation here takes
``range_resolution`` (metres per bin), like ``raw-cartesian``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import scipy.fft
import scipy.sparse

from lookaround.core.errors import InputError
from lookaround.represent.interface import ScanSequence
from lookaround.represent.raw import centre_and_normalise, check_scans

NAVTECH_MIN_RANGE = 60 * 0.0432
"""Open-RadVLAD's near-range suppression: the first 60 bins of 4.32 cm (metres)."""


def suppressed_bins(min_range: float, range_resolution: float) -> int:
    """How many leading range bins lie within ``min_range`` metres (rounded to a bin)."""
    return int(round(min_range / range_resolution))


def band_means(scans: np.ndarray, n_bands: int, start: int = 0, zero_below: int = 0) -> np.ndarray:
    """Mean of ``(N, A, B)`` over ``n_bands`` consecutive non-overlapping bands of bins.

    The bands split bins ``[start, B)``: band ``i`` covers
    ``[start + floor(i n / n_bands), start + floor((i + 1) n / n_bands))`` with
    ``n = B - start``. Bins below ``zero_below`` count as zero power (they stay in the
    bands' widths). Each row is reduced on its own (sequential float32 sums), so the
    result of a row does not depend on where it sits. Returns ``(N, A, n_bands)`` float32.
    """
    n = scans.shape[2] - start
    edges = start + (np.arange(n_bands + 1) * n) // n_bands
    sums = np.add.reduceat(scans, edges[:-1], axis=2)
    dead = int(np.searchsorted(edges[1:], zero_below, side="right"))  # bands all below
    sums[:, :, :dead] = 0.0
    if dead < n_bands and edges[dead] < zero_below:  # the band that zero_below cuts
        sums[:, :, dead] = scans[:, :, zero_below : edges[dead + 1]].sum(axis=2)
    sums /= np.diff(edges).astype(np.float32)
    return sums


def canonical_rows(rows: np.ndarray) -> np.ndarray:
    """``(N, A, D)`` rows of each scan sorted by their bytes: the same array for any
    permutation (circular shift included) of a scan's rows."""
    rows = np.ascontiguousarray(rows)
    n, n_rows, d = rows.shape
    as_bytes = rows.view(np.dtype((np.void, d * rows.itemsize)))[..., 0]
    order = np.argsort(as_bytes, axis=1, kind="stable") + (np.arange(n) * n_rows)[:, None]
    # whole rows gathered at once (7x faster than take_along_axis's element gather)
    return rows.reshape(n * n_rows, d)[order.ravel()].reshape(n, n_rows, d)


def cell_sums(rows: np.ndarray, cells: np.ndarray, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Per cell id in ``[0, n_cells)``: the sum of the ``(n, d)`` rows with that id (one
    sparse membership-matrix product) and their count. Returns ``((n_cells, d), (n_cells,)
    int)``."""
    ones = np.ones(len(cells), dtype=rows.dtype)
    shape = (n_cells, len(cells))
    member = scipy.sparse.csr_matrix((ones, (cells, np.arange(len(cells)))), shape=shape)
    return np.asarray(member @ rows), np.bincount(cells, minlength=n_cells)


def kmeans(data: np.ndarray, k: int, iterations: int, rng: np.random.Generator) -> np.ndarray:
    """``k`` float32 centroids ``(k, d)`` of ``(n, d)`` rows: k-means++ seeding (Arthur and
    Vassilvitskii, SODA 2007), then at most ``iterations`` Lloyd steps (stopping when the
    centroids stop moving); an empty cluster keeps its centroid. Distances come from
    float32 matrix products. The same ``rng`` state gives the same centroids."""
    data = np.ascontiguousarray(data, dtype=np.float32)
    norms = np.einsum("nd,nd->n", data, data)

    def distances_to(centre: np.ndarray) -> np.ndarray:
        return np.maximum(norms - 2 * (data @ centre) + centre @ centre, 0)

    centres = np.empty((k, data.shape[1]), dtype=np.float32)
    centres[0] = data[rng.integers(len(data))]
    closest = distances_to(centres[0]).astype(np.float64)
    for i in range(1, k):
        total = closest.sum()
        pick = rng.choice(len(data), p=closest / total) if total > 0 else rng.integers(len(data))
        centres[i] = data[pick]
        closest = np.minimum(closest, distances_to(centres[i]))
    for _ in range(iterations):
        scores = data @ centres.T - 0.5 * np.einsum("kd,kd->k", centres, centres)
        sums, counts = cell_sums(data, np.argmax(scores, axis=1), k)  # nearest centroid
        moved = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centres)
        if np.array_equal(moved, centres):
            break
        centres = moved.astype(np.float32)
    return centres


def in_threads(fn: Callable[[np.ndarray], np.ndarray], scans: Any, threads: int) -> np.ndarray:
    """``fn`` of ``(N, ...)`` scans, run on up to ``threads`` chunks of scans at once
    (numpy's loops release the GIL); the results concatenated along axis 0."""
    arr = np.asarray(scans)
    k = min(threads, len(arr)) if arr.ndim == 3 else 1
    if k <= 1:
        return fn(arr)
    with ThreadPoolExecutor(k) as pool:
        return np.concatenate(list(pool.map(fn, np.array_split(arr, k))))


def _check_settings(range_resolution: float, min_range: float, threads: int) -> None:
    if not range_resolution > 0:
        raise InputError(f"range_resolution must be > 0 metres, got {range_resolution}")
    if not min_range >= 0:
        raise InputError(f"min_range must be >= 0 metres, got {min_range}")
    if threads < 1:
        raise InputError(f"threads must be >= 1, got {threads}")


class RingKey:
    """Ring key: the mean power of each range ring, as a unit vector.

    Follows the ring key of Scan Context (Kim and Kim, IROS 2018), as Open-RadVLAD
    evaluates it on polar radar scans: the mean over azimuths of each range bin.
    Deviations: the bins beyond ``min_range`` are pooled into ``rings`` bands of
    consecutive bins (Open-RadVLAD resizes the scan to 512 bins and L2-normalises each
    azimuth row first; here each ring is the mean *power*), and the ring vector has its
    mean subtracted and is L2-normalised, so that Euclidean distances compare the
    ring *profiles* (a constant scan gives the zero vector).

    Invariance: each ring's values are sorted over azimuth before they are summed, so
    any circular shift of the rows gives the identical descriptor.

    ``threads`` chunks of a batch are processed at once; the result does not depend on it.
    """

    name = "ring-key"

    def __init__(
        self,
        range_resolution: float,
        rings: int = 128,
        min_range: float = NAVTECH_MIN_RANGE,
        threads: int = 2,
    ) -> None:
        _check_settings(range_resolution, min_range, threads)
        if rings < 2:
            raise InputError(f"rings must be >= 2, got {rings}")
        self.range_resolution = float(range_resolution)
        self.rings = int(rings)
        self.min_range = float(min_range)
        self.threads = int(threads)
        self.dim = self.rings
        self.key = f"{self.name}-{self.rings}-{self.min_range:g}m-{self.range_resolution:g}m"

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` power in [0, 1] -> ``(N, rings)`` unit (or zero) rows."""
        return centre_and_normalise(in_threads(self.profiles, scans, self.threads))

    def profiles(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` power in [0, 1] -> ``(N, rings)`` float32 mean power per
        ring (before centring and normalisation)."""
        x = check_scans(scans)
        first = suppressed_bins(self.min_range, self.range_resolution)
        if x.shape[2] - first < self.rings:
            raise InputError(
                f"rings: {self.rings} rings need as many range bins beyond min_range "
                f"({self.min_range:g} m = {first} bins); the scans have {x.shape[2]} bins"
            )
        rings = np.sort(band_means(x, self.rings, start=first), axis=1)
        return (rings.sum(axis=1, dtype=np.float64) / x.shape[1]).astype(np.float32)


def least_rotation(keys: list[Any]) -> int:
    """The start ``k`` of the lexicographically least circular rotation
    ``keys[k:] + keys[:k]`` of a sequence of comparable keys (Booth's algorithm, linear
    time; the lowest such ``k`` when several rotations are equal). A circular shift of
    ``keys`` shifts ``k`` alike, so rotating to ``k`` gives the same sequence for all."""
    doubled = keys + keys
    failure = [-1] * len(doubled)
    k = 0
    for j in range(1, len(doubled)):
        key, i = doubled[j], failure[j - k - 1]
        while i != -1 and key != doubled[k + i + 1]:
            if key < doubled[k + i + 1]:
                k = j - i - 1
            i = failure[i]
        if key != doubled[k + i + 1]:  # here i == -1
            if key < doubled[k]:
                k = j
            failure[j - k] = -1
        else:
            failure[j - k] = i + 1
    return k


class ScanContext:
    """Radar Scan Context: the ring x sector matrix of maxima, rotation-invariant distance.

    Follows the radar Scan Context of MulRan (Kim et al., "MulRan: Multimodal Range
    Dataset for Urban Place Recognition", ICRA 2020), which applies Scan Context (Kim and
    Kim, IROS 2018) to the polar radar scan: the range bins beyond ``min_range`` are split
    into ``rings`` bands of consecutive bins and the azimuths into ``sectors`` bands of
    consecutive azimuths; each cell holds the maximum power of its bins; two scans are
    compared by the mean cosine distance of their sector columns, minimised over the
    circular column shifts (a rotation of the vehicle), see
    :func:`lookaround.match.difference.shift_cosine_matrix`. The descriptor is the
    ``(rings, sectors)`` matrix flattened row by row; its :attr:`distance` names that
    distance for the searches.

    Deviations: the sectors start at a canonical azimuth row (the start of the least
    rotation of the rows' ring maxima, :func:`least_rotation`), so a scan rotated by any
    number of azimuths, not only whole sectors, gives the identical matrix; the near range
    is suppressed as Open-RadVLAD does (``min_range``; Scan Context has none); no ring-key
    retrieval stage (the whole difference matrix is computed exactly); an all-zero column
    counts as cosine 0 (the published code leaves empty columns out of the mean).
    """

    name = "scan-context"

    def __init__(
        self,
        range_resolution: float,
        rings: int = 20,
        sectors: int = 60,
        max_range: float | None = None,
        min_range: float = NAVTECH_MIN_RANGE,
        threads: int = 2,
    ) -> None:
        _check_settings(range_resolution, min_range, threads)
        if rings < 1 or sectors < 1:
            raise InputError(f"rings and sectors must be >= 1, got {rings} and {sectors}")
        if max_range is not None and not max_range > min_range:
            raise InputError(f"max_range must be > min_range ({min_range:g} m), got {max_range}")
        self.range_resolution = float(range_resolution)
        self.rings, self.sectors = int(rings), int(sectors)
        self.max_range = None if max_range is None else float(max_range)
        self.min_range = float(min_range)
        self.threads = int(threads)
        self.dim = self.rings * self.sectors
        self.distance = f"shift-cosine:{self.sectors}"

    @property
    def key(self) -> str:
        """The settings."""
        reach = "all" if self.max_range is None else f"{self.max_range:g}m"
        return (
            f"{self.name}-{self.rings}x{self.sectors}-{self.min_range:g}-{reach}-"
            f"{self.range_resolution:g}m"
        )

    def ring_maxima(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` power in [0, 1] -> ``(N, n_az, rings)`` float32: per
        azimuth row the maximum of each ring's bins, the rows rotated to start at the
        canonical row of each scan."""
        x = check_scans(scans)
        first = suppressed_bins(self.min_range, self.range_resolution)
        last = x.shape[2]
        if self.max_range is not None:
            last = min(last, suppressed_bins(self.max_range, self.range_resolution))
        if last - first < self.rings or x.shape[1] < self.sectors:
            raise InputError(
                f"scan-context: {self.rings} rings x {self.sectors} sectors need as many range "
                f"bins between min_range and max_range ({last - first} here) and azimuths "
                f"({x.shape[1]} here)"
            )
        edges = first + (np.arange(self.rings) * (last - first)) // self.rings
        rings = np.maximum.reduceat(x[:, :, :last], edges, axis=2)
        for scan in rings:
            as_bytes = np.ascontiguousarray(scan).view(np.dtype((np.void, 4 * self.rings)))
            scan[:] = np.roll(scan, -least_rotation(as_bytes[:, 0].tolist()), axis=0)
        return rings

    def matrices(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` -> ``(N, rings, sectors)`` float32 Scan Context matrices."""
        rows = self.ring_maxima(scans)
        edges = (np.arange(self.sectors) * rows.shape[1]) // self.sectors
        return np.maximum.reduceat(rows, edges, axis=1).transpose(0, 2, 1)

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` power in [0, 1] -> ``(N, rings * sectors)`` float32, each
        a :meth:`matrices` matrix flattened row by row."""
        matrices = in_threads(self.matrices, scans, self.threads)
        return np.ascontiguousarray(matrices).reshape(len(matrices), self.dim)


class VLAD:
    """VLAD of the azimuth rows of a polar scan, over a k-means vocabulary.

    Follows Open-RadVLAD's pipeline with the FFT left out (its "VLAD" baseline, as
    :class:`FFTVLAD` without the transform): near range (below ``min_range``) set to
    zero; each azimuth row resized to ``bins`` range bins; each row L2-normalised; each
    row assigned to its nearest centroid; per cluster the sum of residuals
    (row - centroid); flattened, signed square root, L2-normalised (no per-cluster
    intra-normalisation: the published code has none). Deviations: the range resize is
    an area mean over non-overlapping bands of bins (the code uses PIL's resize); the
    azimuth rows are kept as they come (the code resizes to 400, a no-op on Navtech); a
    zero row stays zero (instead of a division by zero); the vocabulary comes from a
    seeded k-means++ / Lloyd (:func:`kmeans`) on at most ``max_rows`` rows drawn from
    the map (the code: scikit-learn's k-means on every row of every 10th map scan).

    Build with a ``vocabulary`` (``(clusters, local_dim)`` float32) or call
    :meth:`fit` on the map traversal. ``threads`` chunks of a batch are turned into
    local rows at once; the result does not depend on it.
    """

    name = "vlad"
    fft = False

    def __init__(
        self,
        range_resolution: float,
        clusters: int = 64,
        bins: int = 512,
        min_range: float = NAVTECH_MIN_RANGE,
        vocabulary: np.ndarray | None = None,
        threads: int = 2,
    ) -> None:
        _check_settings(range_resolution, min_range, threads)
        if clusters < 1:
            raise InputError(f"clusters must be >= 1, got {clusters}")
        if bins < 2:
            raise InputError(f"bins must be >= 2, got {bins}")
        self.range_resolution = float(range_resolution)
        self.clusters = int(clusters)
        self.bins = int(bins)
        self.min_range = float(min_range)
        self.threads = int(threads)
        self.local_dim = self.bins // 2 + 1 if self.fft else self.bins
        self.dim = self.clusters * self.local_dim
        self.vocabulary: np.ndarray | None = None
        if vocabulary is not None:
            vocab = np.array(vocabulary, dtype=np.float32)
            if vocab.shape != (self.clusters, self.local_dim):
                raise InputError(
                    f"vocabulary must be (clusters, local_dim) = "
                    f"{(self.clusters, self.local_dim)}, got shape {vocab.shape}"
                )
            if not np.isfinite(vocab).all():
                raise InputError("vocabulary contains NaN or inf")
            vocab.setflags(write=False)
            self.vocabulary = vocab

    @property
    def settings(self) -> str:
        """The options, as they appear in :attr:`key`."""
        return (
            f"{self.name}-{self.clusters}x{self.local_dim}-{self.bins}b-"
            f"{self.min_range:g}m-{self.range_resolution:g}m"
        )

    @property
    def fitted(self) -> bool:
        """Whether it has a vocabulary."""
        return self.vocabulary is not None

    @property
    def key(self) -> str:
        """The settings and the first 16 hex digits of the vocabulary's SHA-256."""
        digest = hashlib.sha256(self._vocabulary("key").tobytes()).hexdigest()[:16]
        return f"{self.settings}-{digest}"

    def local_rows(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` power in [0, 1] -> ``(N, n_az, local_dim)`` float32 unit
        (or zero) rows, each scan's rows in canonical order (:func:`canonical_rows`)."""
        x = check_scans(scans)
        zero = suppressed_bins(self.min_range, self.range_resolution)
        if x.shape[2] < self.bins or zero >= x.shape[2]:
            raise InputError(
                f"bins: the scans have {x.shape[2]} range bins, fewer than bins={self.bins}; "
                f"give {self.name} a bins option of at most {x.shape[2]} (an experiment "
                f"file: bins = {x.shape[2]} in its [[representations]] table)"
                if x.shape[2] < self.bins
                else f"min_range: {self.min_range:g} m suppresses all {x.shape[2]} bins"
            )
        rows = canonical_rows(band_means(x, self.bins, zero_below=zero))
        if self.fft:
            rows = np.abs(scipy.fft.rfft(rows, axis=2)).astype(np.float32)
        norm = np.linalg.norm(rows, axis=2, keepdims=True)
        return np.divide(rows, norm, out=np.zeros_like(rows), where=norm > 0)

    def fit(
        self,
        map_scans: np.ndarray | ScanSequence,
        *,
        max_rows: int = 50_000,
        iterations: int = 20,
        seed: int = 0,
        batch_size: int = 32,
    ) -> VLAD:
        """A copy with a vocabulary fitted on the map traversal's rows.

        Args:
            map_scans: the map's scans, ``(N, n_az, n_bins)`` power in [0, 1], or a
                :class:`~lookaround.represent.interface.ScanSequence` (read lazily: only
                the evenly spaced scans that ``max_rows`` needs). Never the queries.
            max_rows: at most this many local rows, drawn without replacement (seeded).
            iterations: at most this many Lloyd iterations after k-means++ seeding.
            seed: the seed of the row draw and of k-means++ (same seed, same vocabulary).
            batch_size: scans turned into rows together.

        Raises:
            InputError: fewer rows than ``clusters``, or bad scans.
        """
        if max_rows < self.clusters:
            raise InputError(f"max_rows must be >= clusters ({self.clusters}), got {max_rows}")
        if iterations < 1:
            raise InputError(f"iterations must be >= 1, got {iterations}")
        rows = self._map_rows(map_scans, max_rows, batch_size)
        if len(rows) < self.clusters:
            raise InputError(
                f"map_scans: {len(rows)} azimuth rows cannot fit {self.clusters} clusters; "
                f"give more map scans or fewer clusters"
            )
        rng = np.random.default_rng(seed)
        if len(rows) > max_rows:
            rows = rows[np.sort(rng.choice(len(rows), max_rows, replace=False))]
        return type(self)(
            self.range_resolution,
            clusters=self.clusters,
            bins=self.bins,
            min_range=self.min_range,
            vocabulary=kmeans(rows, self.clusters, iterations, rng),
            threads=self.threads,
        )

    def _map_rows(self, map_scans: Any, max_rows: int, batch_size: int) -> np.ndarray:
        """The local rows of the map scans (all of an array; enough of a sequence)."""
        if not hasattr(map_scans, "iter_scans"):  # an array of scans
            local = in_threads(self.local_rows, map_scans, self.threads)
            return local.reshape(-1, self.local_dim)
        n = len(map_scans)
        if n == 0:
            raise InputError("map_scans: the map sequence has no scans")
        n_az = map_scans.scan(0).shape[0]
        wanted = min(n, -(-max_rows // n_az))
        indices = np.unique(np.linspace(0, n - 1, wanted).round().astype(int)).tolist()
        parts, batch = [], []
        for scan in map_scans.iter_scans(indices):
            batch.append(scan)
            if len(batch) == batch_size:
                parts.append(self._rows_of(batch))
                batch = []
        if batch:
            parts.append(self._rows_of(batch))
        return np.concatenate(parts)

    def _rows_of(self, scans: list[np.ndarray]) -> np.ndarray:
        local = in_threads(self.local_rows, np.stack(scans), self.threads)
        return local.reshape(-1, self.local_dim)

    def _vocabulary(self, argument: str) -> np.ndarray:
        if self.vocabulary is None:
            raise InputError(
                f"{argument}: {self.name} has no vocabulary: fit it on the map traversal "
                f"first ({type(self).__name__}(...).fit(map_scans))"
            )
        return self.vocabulary

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` power in [0, 1] -> ``(N, clusters * local_dim)`` unit rows."""
        vocab = self._vocabulary("embed")
        rows = in_threads(self.local_rows, scans, self.threads)
        n, n_az, _ = rows.shape
        flat = rows.reshape(-1, self.local_dim)
        scores = flat @ vocab.T - 0.5 * np.einsum("kd,kd->k", vocab, vocab)
        nearest = np.argmax(scores, axis=1)  # argmin |row - centroid|
        cells = nearest + self.clusters * np.repeat(np.arange(n), n_az)  # (scan, cluster)
        sums, counts = cell_sums(flat, cells, n * self.clusters)
        v = (sums - counts[:, None].astype(np.float32) * np.tile(vocab, (n, 1))).reshape(n, -1)
        v = np.sign(v) * np.sqrt(np.abs(v))
        norm = np.linalg.norm(v, axis=1, keepdims=True)
        return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


class FFTVLAD(VLAD):
    """Open-RadVLAD (Gadd and Newman, RadarConf 2024): VLAD over FFT magnitudes of rows.

    As :class:`VLAD`, with each resized row replaced by the magnitude of its 1-D discrete
    Fourier transform along range before the row normalisation. A range shift of the
    returns (a small translation of the vehicle along that azimuth) changes only the
    phase, so the magnitude is partly translation-invariant. Deviation: the real FFT's
    ``bins // 2 + 1`` non-redundant magnitudes are kept (the published code keeps all
    ``bins``, whose second half mirrors the first), halving the local dimension; the
    other deviations are :class:`VLAD`'s.
    """

    name = "fft-vlad"
    fft = True
