"""Scans per second for reading + downsampling Oxford scans: 2 worker processes versus a
single-process Pillow baseline, measured in the same run.

    python benchmarks/bench_data.py [--data ../shared/data] [--scans 1056]

Reads the 11 real Oxford scans of ``oxford-tiny`` over and over (the files sit in the page
cache, so this measures decoding, not the disk). Without the real data it writes 11
synthetic scans of the same size with :func:`lookaround.data.write_oxford` and reads those.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from lookaround.data import open_sequence, write_oxford

DOWNSAMPLE = 4


def baseline(paths: list[Path]) -> float:
    """Plain Pillow decode + mean pooling of the power bins, one process: scans/s."""
    start = time.perf_counter()
    for p in paths:
        power = np.asarray(Image.open(p))[:, 11:]
        n = power.shape[1] // DOWNSAMPLE * DOWNSAMPLE
        power[:, :n].reshape(len(power), -1, DOWNSAMPLE).mean(axis=2, dtype=np.float32)
    return len(paths) / (time.perf_counter() - start)


def lookaround_rate(seq, indices: list[int], workers: int) -> float:
    start = time.perf_counter()
    count = sum(1 for _ in seq.iter_scans(indices, workers=workers))
    return count / (time.perf_counter() - start)


def synthetic(folder: Path) -> Path:
    rng = np.random.default_rng(0)
    ts = 1_547_131_046_353_776 + np.arange(11, dtype=np.int64) * 250_000
    # radar-like content: mostly low noise, sparse bright returns (compresses like real data)
    scans = (rng.gamma(1.0, 12.0, (11, 400, 3768)).clip(0, 255)).astype(np.uint8)
    return write_oxford(folder / "synthetic", ts, iter(scans))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data", type=Path, default=Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
    )
    parser.add_argument("--scans", type=int, default=1056, help="scans read per measurement")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    data = Path(os.environ.get("LOOKAROUND_SHARED_DATA", args.data))
    with tempfile.TemporaryDirectory() as tmp:
        root = data / "oxford-tiny"
        source = "real oxford-tiny scans"
        if not (root / "radar.timestamps").is_file():
            root, source = synthetic(Path(tmp)), "synthetic scans (real data not found)"
        seq = open_sequence(root, downsample=DOWNSAMPLE)
        indices = [i % len(seq) for i in range(args.scans)]
        paths = [seq.path(i) for i in indices]
        baseline(paths[:11])  # warm the page cache
        base = baseline(paths)
        single = lookaround_rate(seq, indices, workers=1)
        multi = lookaround_rate(seq, indices, workers=args.workers)
    print(f"source: {source}; {args.scans} scans of 400 x 3768, mean-pooled by {DOWNSAMPLE}")
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(
        f"cpu cores available: {len(os.sched_getaffinity(0))}; load average {load} "
        "(other processes on the machine slow every line alike)"
    )
    print(f"baseline, Pillow, 1 process     : {base:7.1f} scans/s")
    print(f"lookaround, 1 process           : {single:7.1f} scans/s")
    print(
        f"lookaround, {args.workers} processes         : {multi:7.1f} scans/s "
        f"({multi / base:.2f}x baseline; goal >= 120)"
    )


if __name__ == "__main__":
    main()
