"""Training-free descriptors benchmark: embedding rate in scans per second, on this machine.

Input: polar scans of 400 azimuths x 3768 range bins, decoded beforehand (the 11 real
Oxford scans of ../shared/data/oxford-tiny, repeated, when present; random ones otherwise,
which the output says). Each representation embeds them in batches of 32 (as
``lookaround.represent.embed.embed_sequence`` does); the rate is scans / the fastest of
``--repeats`` passes. The VLADs are first fitted on the 11 scans (the fit's time is
printed too). The default kRadar network (``build_representation("kradar")``, width 0.25,
needs PyTorch) runs in the same process on only 8 scans, for comparison: each rate is
printed against it. A representation with a declared distance (Scan Context's
``shift-cosine``) also has its ``--matrix`` x ``--matrix`` difference matrix timed, against
the time kRadar takes to embed as many scans.

Run: python benchmarks/bench_training_free.py [--scans 64] [--repeats 3] [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from lookaround.represent.registry import REPRESENTATIONS, build_representation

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


def difference_seconds(rep, scans: np.ndarray, n: int, repeats: int) -> float:
    """Seconds (fastest of ``repeats``) of the ``n x n`` difference matrix of ``rep``'s
    declared distance, over ``n`` descriptors: those of ``scans`` with their sector columns
    rolled by random amounts plus 1 % noise (the FFT's cost does not depend on them)."""
    from lookaround.match import difference_matrix

    base = rep.embed(scans[:BATCH]).reshape(-1, rep.rings, rep.sectors)
    rng = np.random.default_rng(0)
    desc = np.stack([np.roll(base[i % len(base)], rng.integers(rep.sectors), axis=1)
                     for i in range(n)]).reshape(n, -1)  # fmt: skip
    desc = desc * (1 + 0.01 * rng.random(desc.shape, dtype=np.float32))
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        difference_matrix(desc, desc, rep.distance)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=64, help="scans embedded per pass")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes (best kept)")
    parser.add_argument("--threads", type=int, default=2, help="threads per representation")
    parser.add_argument("--matrix", type=int, default=2000, help="Scan Context D is N x N")
    parser.add_argument("--no-kradar", action="store_true", help="skip the network")
    args = parser.parse_args()
    scans, what = load_scans(args.scans)
    print(f"input: {what}, {scans.shape[1]} x {scans.shape[2]}; batches of {BATCH}")
    kradar = None
    if not args.no_kradar:
        network = build_representation("kradar")
        kradar = rate(network, scans[:8], 1)
        print(f"kradar (untrained, default): {kradar:.1f} scans/s on 8 scans")
    print(f"{'representation':<16} {'d':>6} {'scans/s':>9} {'x kradar':>9}  notes")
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
        scans_per_s = rate(rep, scans, args.repeats)
        ratio = f"{scans_per_s / kradar:>9.1f}" if kradar else f"{'-':>9}"
        print(f"{name:<16} {rep.dim:>6} {scans_per_s:>9.1f} {ratio}  {note}")
        if hasattr(rep, "distance"):
            n = args.matrix
            seconds = difference_seconds(rep, scans, n, args.repeats)
            versus = f"; kRadar embeds {n} scans in {n / kradar:.1f} s" if kradar else ""
            print(f"  {n} x {n} difference matrix ({rep.distance}): {seconds:.2f} s{versus}")


if __name__ == "__main__":
    main()
