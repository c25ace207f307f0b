"""Cost of the embedding cache's content check (``Sequence.fingerprint``) against reading
the scans whole (SHA-256 of every file) and against decoding them (``iter_scans``), the
least an embedding does. Page cache warm: from disk, the full hash costs a read of every
byte, the fingerprint three small reads a file.

A copy of the real Oxford sample (11 scans of 400 x 3779 bytes) repeated to ``--scans``
files in a temporary folder; page cache warm (each measured after one untimed pass).

Run: python benchmarks/bench_fingerprint.py [--scans 400]  (about 30 s)
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from lookaround.core.io import files_fingerprint
from lookaround.data import open_sequence, write_oxford

SAMPLE = Path(os.environ.get("LOOKAROUND_SHARED_DATA", "../shared/data")) / "oxford-tiny"


def timed(function) -> float:
    function()
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scans", type=int, default=400)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "seq"
        ts = 1_547_131_046_000_000 + np.arange(args.scans, dtype=np.int64) * 250_000
        source = sorted((SAMPLE / "radar").glob("*.png"))
        write_oxford(root, ts, (np.zeros((8, 20), np.uint8) for _ in ts))
        for i, t in enumerate(ts):  # the real files, under the new names
            shutil.copyfile(source[i % len(source)], root / "radar" / f"{t}.png")
        paths = sorted((root / "radar").glob("*.png"))
        size = sum(p.stat().st_size for p in paths) / 2**20

        def fingerprint():
            return files_fingerprint(paths, root)  # what Sequence.fingerprint computes

        def full_hash():
            return [hashlib.sha256(p.read_bytes()).hexdigest() for p in paths]

        def decode():
            for _ in open_sequence(root, poses="none").iter_scans():
                pass

        t_fp, t_hash, t_decode = timed(fingerprint), timed(full_hash), timed(decode)
        print(f"{len(paths)} scans, {size:.0f} MiB")
        print(f"fingerprint (size, mtime, 3 x 4 KiB): {t_fp * 1e3:8.1f} ms "
              f"({t_fp / len(paths) * 1e6:.0f} us a scan)")  # fmt: skip
        print(f"SHA-256 of every file:               {t_hash * 1e3:8.1f} ms "
              f"({t_hash / t_fp:.1f}x the fingerprint)")  # fmt: skip
        print(f"decoding every scan (iter_scans):    {t_decode * 1e3:8.1f} ms "
              f"({t_decode / t_fp:.1f}x the fingerprint)")  # fmt: skip


if __name__ == "__main__":
    main()
