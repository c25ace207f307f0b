"""Simulator benchmark: scans per second of scan formation at 400 x 512, one process and
two, against the sensor's own rate (a Navtech turns at 4 Hz), measured in this run.

Run: python benchmarks/bench_sim.py [--scans N]
"""

from __future__ import annotations

import argparse
import os
import time

from lookaround.sim import SimulationConfig, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=400)
    args = parser.parse_args()
    start = time.perf_counter()
    days = simulate(SimulationConfig(seed=0, n_days=8))
    planning = time.perf_counter() - start
    day = days[1]
    n = min(args.scans, len(day))
    day.scan(0)  # compile the kernels and build the day's scene outside the timing
    print(
        f"city, route and 8 days planned in {planning:.2f} s "
        f"({sum(len(d) for d in days)} scans in all); load {os.getloadavg()[0]:.1f}"
    )
    rates = {}
    for workers in (1, 2):
        start = time.perf_counter()
        for _ in day.iter_scans(range(n), workers=workers):
            pass
        rates[workers] = n / (time.perf_counter() - start)
        print(
            f"{workers} process(es): {rates[workers]:7.1f} scans/s "
            f"({rates[workers] / 4.0:5.1f}x the 4 Hz sensor)"
        )
    print(f"2 processes vs 1: {rates[2] / rates[1]:.2f}x")
    total = sum(len(d) for d in days)
    print(f"the 8-day default benchmark ({total} scans) forms in ~{total / rates[2]:.0f} s")


if __name__ == "__main__":
    main()
