"""Training-free descriptors benchmark: embedding rate in scans per second, on this machine.

Input: polar scans of 400 azimuths x 3768 range bins, decoded beforehand (the 11 real
Oxford scans of ../shared/data/oxford-tiny, repeated, when present; random ones otherwise,
which the output says). Each representation embeds them in batches of 32 (as
``lookaround.embed.embed_sequence`` does); the rate is scans / the fastest of ``--repeats``
passes. The VLADs are first fitted on the 11 scans (the fit's time is printed too). The
default kRadar network (``build_representation("kradar")``, width 0.25, needs PyTorch)
runs in the same process on only 8 scans, for comparison.

Run: python benchmarks/bench_training_free.py [--scans 64] [--repeats 3] [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from lookaround.registry import REPRESENTATIONS, build_representation

N_AZ, N_BINS, RANGE_RESOLUTION = 400, 3768, 0.0432
BATCH = 32


def load_scans(n: int) -> tuple[np.ndarray, str]:
    """``(n, 400, 3768)`` float32 scans: the real Oxford ones (repeated), else random."""
    root = Path(
        os.environ.get("LOOKAROUND_SHARED_DATA", Path(__file__).parents[2] / "shared/data")
    )
    if (root / "oxford-tiny" / "radar").is_dir():
        from lookaround.data import open_sequence

        real = list(open_sequence(root / "oxford-tiny").iter_scans())
        stack = np.stack([real[i % len(real)] for i in range(n)])
        return stack, f"real Oxford scans ({len(real)} decoded, repeated to {n})"
    rng = np.random.default_rng(0)
    scans = rng.integers(0, 256, (n, N_AZ, N_BINS)).astype(np.float32) / 255
    return scans, f"random scans ({n}; no real data found)"


def rate(rep, scans: np.ndarray, repeats: int) -> float:
    """Scans per second of ``rep.embed`` over ``scans`` in batches of 32 (fastest pass)."""
    best = np.inf
    for _ in range(repeats + 1):  # the first pass warms up
        start = time.perf_counter()
        for i in range(0, len(scans), BATCH):
            rep.embed(scans[i : i + BATCH])
        best = min(best, time.perf_counter() - start)
    return len(scans) / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=64, help="scans embedded per pass")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes (best kept)")
    parser.add_argument("--threads", type=int, default=2, help="threads per representation")
    parser.add_argument("--no-kradar", action="store_true", help="skip the network")
    args = parser.parse_args()
    scans, what = load_scans(args.scans)
    print(f"input: {what}, {scans.shape[1]} x {scans.shape[2]}; batches of {BATCH}")
    print(f"{'representation':<16} {'d':>6} {'scans/s':>9}  notes")
    for name, info in REPRESENTATIONS.items():
        if info.kind != "training-free":
            continue
        rep = build_representation(name, range_resolution=RANGE_RESOLUTION, threads=args.threads)
        note = f"{args.threads} threads"
        if info.needs_fitting:
            fit_on = scans[:11]
            start = time.perf_counter()
            rep = rep.fit(fit_on)
            seconds = time.perf_counter() - start
            rows = len(fit_on) * scans.shape[1]
            note += f"; fit on {len(fit_on)} scans ({rows} rows) in {seconds:.1f} s"
        print(f"{name:<16} {rep.dim:>6} {rate(rep, scans, args.repeats):>9.1f}  {note}")
    if not args.no_kradar:
        rep = build_representation("kradar")
        few = scans[:8]
        print(f"{'kradar':<16} {rep.dim:>6} {rate(rep, few, 1):>9.1f}  8 scans, untrained")


if __name__ == "__main__":
    main()
