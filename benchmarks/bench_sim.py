"""Simulator benchmark: scans per second of scan formation at 400 x 512, one process and
two, against the sensor's own rate (a Navtech turns at 4 Hz), measured in this run; with
``--baseline SRC`` also the same measurement of another checkout's ``src`` folder (e.g. the
code before a change), in alternating rounds (each round the two in turn, the first of
them alternating), and the ratio of the two: of their best rounds, and the median and range
of the rounds' own ratios, which a slow change of the machine's speed during the run
moves less.

Run: python benchmarks/bench_sim.py [--scans N] [--rounds R] [--baseline PATH/TO/src]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def measure(n_scans: int) -> dict[str, float]:
    """Scans per second with 1 and 2 worker processes, and CPU ms per scan in 1 process."""
    from lookaround.sim import SimulationConfig, simulate

    days = simulate(SimulationConfig(seed=0, n_days=8))
    day = days[1]
    n = min(n_scans, len(day))
    day.scan(0)  # compile the kernels and build the day's scene outside the timing
    out = {"total_scans": float(sum(len(d) for d in days))}
    for workers in (1, 2):
        start, cpu = time.perf_counter(), time.process_time()
        for _ in day.iter_scans(range(n), workers=workers):
            pass
        out[f"rate_{workers}"] = n / (time.perf_counter() - start)
        if workers == 1:
            out["cpu_ms"] = (time.process_time() - cpu) / n * 1e3
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--baseline", help="a src folder to measure the same way")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # a child run
    args = parser.parse_args()
    if args.json:
        print(json.dumps(measure(args.scans)))
        return
    code = {"this": os.path.join(os.path.dirname(__file__), "..", "src")}
    if args.baseline:
        code["baseline"] = args.baseline
    results: dict[str, list[dict]] = {name: [] for name in code}
    for k in range(args.rounds):
        order = list(code.items()) if k % 2 == 0 else list(code.items())[::-1]
        for name, src in order:  # in turn, so that both see the same load
            env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
            line = subprocess.run(
                [sys.executable, __file__, "--json", "--scans", str(args.scans)],
                env=env,
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            results[name].append(json.loads(line.splitlines()[-1]))
    print(f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; best of {args.rounds} rounds")
    best = {name: {k: max(r[k] for r in runs) if k.startswith("rate") else min(r[k] for r in runs)
                   for k in runs[0]} for name, runs in results.items()}  # fmt: skip
    for name, b in best.items():
        print(f"{name}: 1 process {b['rate_1']:6.1f} scans/s ({b['cpu_ms']:.2f} CPU ms a scan), "
              f"2 processes {b['rate_2']:6.1f} scans/s ({b['rate_2'] / 4.0:.0f}x the 4 Hz sensor; "
              f"{b['rate_2'] / b['rate_1']:.2f}x 1 process)")  # fmt: skip
    this = best["this"]
    if "baseline" in best:
        base = best["baseline"]
        print(
            f"this / baseline: {this['rate_1'] / base['rate_1']:.2f}x in 1 process, "
            f"{this['rate_2'] / base['rate_2']:.2f}x in 2, "
            f"{base['cpu_ms'] / this['cpu_ms']:.2f}x less CPU a scan"
        )
        pairs = list(zip(results["this"], results["baseline"], strict=True))
        medians = []
        for w in (1, 2):
            ratios = np.array([t[f"rate_{w}"] / b[f"rate_{w}"] for t, b in pairs])
            medians.append(
                f"median {np.median(ratios):.2f}x ({ratios.min():.2f}-{ratios.max():.2f}) in {w}"
            )
        print(f"per round, this / baseline: {medians[0]} process, {medians[1]}")
    total = this["total_scans"]
    print(
        f"the 8-day default benchmark ({total:.0f} scans) forms in ~{total / this['rate_2']:.0f} s"
    )


if __name__ == "__main__":
    main()
