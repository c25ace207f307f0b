"""Helpers for the network tests: structured random polar scans, real Oxford scans."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

_ROOT = Path(__file__).resolve().parents[1]
OXFORD_HEADER_COLUMNS = 11  # per row: int64 timestamp, uint16 encoder, uint8 valid flag


def shared_data() -> Path:
    """The shared real-data folder: $LOOKAROUND_SHARED_DATA or <project root>/../shared/data."""
    env = os.environ.get("LOOKAROUND_SHARED_DATA")
    return Path(env) if env else _ROOT.parent / "shared" / "data"


def oxford_scans(n: int) -> np.ndarray:
    """The first ``n`` real Oxford scans, ``(n, 400, 3768)`` float32 in [0, 1]; else skip."""
    from PIL import Image

    folder = shared_data() / "oxford-tiny" / "radar"
    files = sorted(folder.glob("*.png"))[:n] if folder.is_dir() else []
    if len(files) < n:
        pytest.skip(f"real Oxford scans not found in {folder}")
    rows = [np.asarray(Image.open(f))[:, OXFORD_HEADER_COLUMNS:] for f in files]
    return np.stack(rows).astype(np.float32) / 255.0


def place_pattern(rng: np.random.Generator, n_az: int, n_bins: int, n_targets: int = 12):
    """A random polar 'place': Gaussian targets of random size and power, ``(n_az, n_bins)``."""
    az = np.arange(n_az)[:, None]
    rb = np.arange(n_bins)[None, :]
    out = np.zeros((n_az, n_bins))
    for _ in range(n_targets):
        a0, r0 = rng.uniform(0, n_az), rng.uniform(0, n_bins)
        sa, sr = rng.uniform(1.0, n_az / 12), rng.uniform(1.0, n_bins / 10)
        da = (az - a0 + n_az / 2) % n_az - n_az / 2  # circular in azimuth
        out += rng.uniform(0.3, 1.0) * np.exp(-0.5 * ((da / sa) ** 2 + ((rb - r0) / sr) ** 2))
    return np.clip(out, 0.0, 1.0)


def random_scans(n: int, n_az: int, n_bins: int, seed: int) -> np.ndarray:
    """``(n, n_az, n_bins)`` float32 structured scans of ``n`` different places."""
    rng = np.random.default_rng(seed)
    return np.stack([place_pattern(rng, n_az, n_bins) for _ in range(n)]).astype(np.float32)


def place_dataset(
    n_places: int,
    per_place: int,
    n_az: int,
    n_bins: int,
    clutter: float,
    spacing: float,
    places_seed: int,
    scans_seed: int,
):
    """Scans of places on a line: each its place's pattern, randomly rotated, plus clutter.

    The places (patterns) come from ``places_seed``, the rotations, clutter and positions
    from ``scans_seed``: two ``scans_seed`` give two traversals of the same places.
    Returns ``(scans (N, n_az, n_bins) float32, positions (N, 2) metres, place (N,) int)``;
    place ``p`` is at ``x = p * spacing`` and its scans within 2 m of it.
    """
    place_rng = np.random.default_rng(places_seed)
    patterns = [place_pattern(place_rng, n_az, n_bins) for _ in range(n_places)]
    rng = np.random.default_rng(scans_seed)
    scans, xy, place = [], [], []
    for p, pattern in enumerate(patterns):
        for _ in range(per_place):
            scan = 0.6 * np.roll(pattern, rng.integers(n_az), axis=0)
            scan += clutter * place_pattern(rng, n_az, n_bins, n_targets=8)
            scans.append(np.clip(scan + 0.05 * rng.random(scan.shape), 0, 1))
            xy.append((p * spacing + rng.uniform(-2, 2), rng.uniform(-2, 2)))
            place.append(p)
    return np.stack(scans).astype(np.float32), np.asarray(xy), np.asarray(place)


def blob_field(
    rng: np.random.Generator,
    n_az: int,
    n_bins: int,
    n_blobs: int,
    size: tuple[float, float],
    power: tuple[float, float],
) -> np.ndarray:
    """``(n_az, n_bins)`` sum of ``n_blobs`` Gaussian blobs (circular in azimuth) of
    ``size`` = (azimuth, range) standard deviations in cells and power drawn from ``power``."""
    az = np.arange(n_az)[:, None]
    rb = np.arange(n_bins)[None, :]
    out = np.zeros((n_az, n_bins))
    for _ in range(n_blobs):
        a0, r0 = rng.uniform(0, n_az), rng.uniform(0, n_bins)
        da = (az - a0 + n_az / 2) % n_az - n_az / 2
        exponent = (da / size[0]) ** 2 + ((rb - r0) / size[1]) ** 2
        out += rng.uniform(*power) * np.exp(-0.5 * exponent)
    return out


def cluttered_places(
    n_places: int, per_place: int, n_az: int, n_bins: int, places_seed: int, scans_seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Places that only a trained network tells apart: each place is 10 small sharp
    targets, and every scan of it adds 4 wide blobs of clutter of its own (power up to the
    targets'), a random rotation and noise. Untrained features follow the clutter; what
    training learns (look at the small targets) carries over to places it never saw.

    ``places_seed`` draws the places, ``scans_seed`` the rotations, clutter and positions.
    Returns ``(scans (N, n_az, n_bins) float32 in [0, 1], positions (N, 2) metres)``;
    place ``p`` lies at ``x = 50 p`` m, its scans within 2 m of it.
    """
    place_rng = np.random.default_rng(places_seed)
    places = [blob_field(place_rng, n_az, n_bins, 10, (1.5, 1.5), (0.5, 1.0))
              for _ in range(n_places)]  # fmt: skip
    rng = np.random.default_rng(scans_seed)
    scans, xy = [], []
    for p, place in enumerate(places):
        for _ in range(per_place):
            scan = 0.5 * np.roll(place, rng.integers(n_az), axis=0)
            scan += blob_field(rng, n_az, n_bins, 4, (n_az / 8, n_bins / 6), (0.2, 0.5))
            scans.append(np.clip(scan + 0.05 * rng.random(scan.shape), 0, 1))
            xy.append((p * 50.0 + rng.uniform(-2, 2), rng.uniform(-2, 2)))
    return np.stack(scans).astype(np.float32), np.asarray(xy)


def assignment_gradient_share(config) -> float:
    """``|dL/dw| / |dL/dc|`` of a fresh ``config`` network (a NetConfig) after the k-means
    init on 16 structured scans (8 places, 2 rotated cluttered scans each) at its input
    size: the gradient of the triplet loss (every violating triplet) reaching NetVLAD's
    soft-assignment weights ``w``, relative to the one reaching its centroids ``c``. Near
    zero (1e-8 or less) when the assignment is frozen; InputError-free configs only."""
    import torch
    from pytorch_metric_learning.losses import TripletMarginLoss
    from pytorch_metric_learning.miners import TripletMarginMiner

    from lookaround.represent import make_net

    n_az, n_bins = config.input_size
    scans, _, place = place_dataset(8, 2, n_az, n_bins, 0.5, 50.0, places_seed=0, scans_seed=1)
    net = make_net(config)
    net.init_netvlad(scans, n_scans=16)
    emb, labels = net(torch.from_numpy(scans)), torch.from_numpy(place)
    triplets = TripletMarginMiner(margin=0.1, type_of_triplets="all")(emb, labels)
    TripletMarginLoss(margin=0.1)(emb, labels, triplets).backward()
    assign = float(net.netvlad.assign.weight.grad.norm())
    centroids = float(net.netvlad.centroids.grad.norm())
    return assign / centroids
