"""``python -m lookaround.represent.training``: training from ``.npy`` arrays, the entry
point for ``torchrun --nproc_per_node K -m lookaround.represent.training ...``."""

from __future__ import annotations

import argparse
import logging

import numpy as np

import lookaround.represent.training as training
from lookaround.represent.config import NetConfig
from lookaround.represent.training import TrainConfig, train


def main(argv: list[str] | None = None) -> int:
    """Train on ``--scans`` ``(N, n_az, n_bins)`` float32 at ``--positions`` ``(N, 2)``
    metres into ``--out``; under torchrun each process is one rank. Returns 0."""
    parser = argparse.ArgumentParser(
        prog="python -m lookaround.represent.training", description=training.__doc__
    )
    parser.add_argument("--scans", required=True, help="(N, n_az, n_bins) float32 .npy")
    parser.add_argument("--positions", required=True, help="(N, 2) metres .npy")
    parser.add_argument("--out", required=True, help="output folder (resumed if present)")
    parser.add_argument("--epochs", type=int, default=TrainConfig.epochs)
    parser.add_argument("--variant", default=NetConfig.variant)
    parser.add_argument("--width", type=float, default=NetConfig.width)
    parser.add_argument("--input-size", type=int, nargs=2, default=NetConfig.input_size)
    parser.add_argument("--descriptor-size", type=int, default=NetConfig.descriptor_size)
    parser.add_argument("--places-per-batch", type=int, default=TrainConfig.places_per_batch)
    parser.add_argument("--scans-per-place", type=int, default=TrainConfig.scans_per_place)
    parser.add_argument("--batches-per-epoch", type=int, default=None)
    parser.add_argument("--lr", type=float, default=TrainConfig.lr)
    parser.add_argument("--seed", type=int, default=TrainConfig.seed)
    parser.add_argument("--kmeans-scans", type=int, default=TrainConfig.kmeans_scans)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    net = NetConfig(
        variant=args.variant,
        width=args.width,
        input_size=tuple(args.input_size),
        descriptor_size=args.descriptor_size,
    )
    config = TrainConfig(
        net=net,
        epochs=args.epochs,
        places_per_batch=args.places_per_batch,
        scans_per_place=args.scans_per_place,
        batches_per_epoch=args.batches_per_epoch,
        lr=args.lr,
        seed=args.seed,
        kmeans_scans=args.kmeans_scans,
    )
    scans = np.load(args.scans, mmap_mode="r", allow_pickle=False)
    positions = np.load(args.positions, allow_pickle=False)
    train(scans, positions, args.out, config, progress=not args.no_progress)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
