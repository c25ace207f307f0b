"""End-to-end localiser latency when another process competes for the CPU.

Scan in, match out (the default kRadar embeds a 400 x 512 scan, then the update against a
10,000-scan map of 4096-d descriptors, W=60, R=37, both directions), p50 / p99 / max over
the updates, on a quiet machine and with one competing CPU-bound process, for these
OpenMP settings (each in a fresh process, since OpenMP reads them at start-up):

- spinning: OpenMP's own default (``OMP_WAIT_POLICY`` empty, so lookaround leaves it):
  idle threads of PyTorch's and numba's OpenMP pools spin before they sleep;
- spinning, 1 thread: the same with ``torch.set_num_threads(1)``;
- passive: ``OMP_WAIT_POLICY=PASSIVE``, what importing lookaround sets: idle threads sleep.

Run: python benchmarks/bench_contention.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

SETTINGS = {
    "spinning": ({"OMP_WAIT_POLICY": ""}, None),
    "spinning, 1 thread": ({"OMP_WAIT_POLICY": ""}, 1),
    "passive": ({"OMP_WAIT_POLICY": "PASSIVE"}, None),
}


def measure(n_updates: int, threads: int | None) -> dict[str, list[float]]:
    """Latencies (s) of ``n_updates`` embed + update steps, in this process."""
    import numpy as np
    import torch

    from lookaround.online import Localiser
    from lookaround.represent.registry import build_representation
    from lookaround.sim.synthetic import synthetic_pair

    if threads is not None:
        torch.set_num_threads(threads)
    rep = build_representation("kradar")
    pair = synthetic_pair(10_000, dim=rep.dim, seed=3)
    loc = Localiser(pair.map_desc, W=60, R=37, direction="both")
    for d in pair.query_desc[:61]:  # fill the window (and compile) outside the timing
        loc.update(d)
    scans = np.random.default_rng(0).random((n_updates + 3, 400, 512), dtype=np.float32) * 0.2
    times = []
    for k, scan in enumerate(scans):
        start = time.perf_counter()
        loc.update(rep.embed(scan[None])[0])
        if k >= 3:  # the first embeddings warm PyTorch up
            times.append(time.perf_counter() - start)
    return {"latency_s": times}


def _spin(stop) -> None:  # pragma: no cover - the competing process
    while not stop.is_set():
        sum(range(10_000))


def run_setting(env: dict[str, str], threads: int | None, n_updates: int, busy: bool) -> list:
    """Run :func:`measure` in a fresh interpreter (with ``env``), optionally under load."""
    stop = multiprocessing.Event()
    competitor = multiprocessing.Process(target=_spin, args=(stop,), daemon=True)
    if busy:
        competitor.start()
    try:
        code = (
            f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            "import bench_contention as b; "
            f"print(json.dumps(b.measure({n_updates}, {threads!r})))"
        )
        done = subprocess.run(
            [sys.executable, "-c", code], env={**os.environ, **env}, check=True,
            capture_output=True, text=True,
        )  # fmt: skip
    finally:
        stop.set()
        if busy:
            competitor.join()
    return json.loads(done.stdout.strip().splitlines()[-1])["latency_s"]


def main() -> None:
    import numpy as np

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 15 if args.quick else 40
    print(f"end to end, {n} updates each, {os.cpu_count()} CPUs; ms (ratio: p50 / quiet spinning)")
    baseline = None
    for busy in (False, True):
        for name, (env, threads) in SETTINGS.items():
            latency = np.array(run_setting(env, threads, n, busy)) * 1e3
            p50, p99 = np.percentile(latency, [50, 99])
            baseline = baseline or p50
            print(
                f"  {'1 competing process' if busy else 'quiet':19s} {name:8s}: "
                f"p50 {p50:7.1f} ({p50 / baseline:5.1f}x), p99 {p99:7.1f}, "
                f"max {latency.max():7.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
