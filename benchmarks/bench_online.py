"""Online localiser latency: p50 / p99 per update (descriptor in, match out) on 2 cores.

Maps of 10,000 and 100,000 scans (synthetic descriptors along a route), W=60, R=37, both
directions; the "lines" search (cost independent of W) and, at 10,000, the exact one.
Each figure is set against the 250 ms a 4 Hz sensor allows, measured in this run.

Run: python benchmarks/bench_online.py [--quick]
"""

from __future__ import annotations

import argparse

import numpy as np

from lookaround.online import Localiser
from lookaround.synthetic import synthetic_pair

SENSOR_PERIOD_S = 0.25


def measure(n_map: int, dim: int, method: str, n_updates: int) -> None:
    pair = synthetic_pair(n_map, dim=dim, seed=1)
    loc = Localiser(pair.map_desc, W=60, R=37, direction="both", method=method)
    queries = pair.query_desc[: n_updates + 61]
    for d in queries[:61]:  # fill the window (and compile) outside the timing
        loc.update(d)
    latency = np.array([loc.update(d).latency_s for d in queries[61:]])
    p50, p99 = np.percentile(latency, [50, 99]) * 1e3
    state = (loc._map.nbytes + loc._columns.nbytes + loc._sums.nbytes) / 2**20
    print(f"{n_map:>7} scans x {dim:>4}-d, {method:5}: p50 {p50:7.2f} ms, p99 {p99:7.2f} ms "
          f"({SENSOR_PERIOD_S * 1e3 / p50:5.1f}x faster than 4 Hz), state {state:7.1f} MiB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 40 if args.quick else 200
    measure(10_000, 256, "lines", n)
    measure(10_000, 256, "exact", n // 4)
    measure(10_000, 4096, "lines", n // 2)
    if not args.quick:
        measure(100_000, 256, "lines", n)


if __name__ == "__main__":
    main()
