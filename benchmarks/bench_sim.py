"""Simulator benchmark: scans per second of scan formation at 400 x 512, one process and
two, against the sensor's own rate (a Navtech turns at 4 Hz), measured in this run; with
``--baseline SRC`` also the same measurement of another checkout's ``src`` folder (e.g. the
code before a change), and the ratio of the two.

Each code runs in a process of its own that builds its day once and then forms the same
scans round after round; the two take turns (the first of them alternating), so that each
pair of measurements sees the same state of the machine. Printed: the median rate of each,
and the median and quartiles of the pairs' own ratios, which a machine whose speed drifts
or jumps during the run moves little.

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


def serve(n_scans: int) -> None:
    """A child: build the 8 default days, then answer each line ``1`` or ``2`` on stdin
    with one JSON line: the scans per second of forming ``n_scans`` scans of day 1 in that
    many processes, and the CPU ms a scan of this process."""
    import lookaround
    from lookaround.sim import SimulationConfig, simulate

    days = simulate(SimulationConfig(seed=0, n_days=8))
    day = days[1]
    n = min(n_scans, len(day))
    day.scan(0)  # compile the kernels and build the day's scene outside the timing
    total = sum(len(d) for d in days)
    print(json.dumps({"total_scans": total, "package": lookaround.__file__}), flush=True)
    for line in sys.stdin:
        workers = int(line)
        start, cpu = time.perf_counter(), time.process_time()
        for _ in day.iter_scans(range(n), workers=workers):
            pass
        rate = n / (time.perf_counter() - start)
        cpu_ms = (time.process_time() - cpu) / n * 1e3
        print(json.dumps({"rate": rate, "cpu_ms": cpu_ms}), flush=True)


def reply(child: subprocess.Popen, name: str) -> dict:
    """The next JSON line of a child, or a clear error if it ended (its stderr is shown)."""
    line = child.stdout.readline()
    if not line:
        raise RuntimeError(f"the {name} code's process ended early, exit code {child.wait()}")
    return json.loads(line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline", help="a src folder to measure the same way")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)  # a child
    args = parser.parse_args()
    if args.serve:
        serve(args.scans)
        return
    code = {"this": os.path.join(os.path.dirname(__file__), "..", "src")}
    if args.baseline:
        code["baseline"] = args.baseline
    children = {}
    for name, src in code.items():
        env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
        children[name] = subprocess.Popen(
            [sys.executable, __file__, "--serve", "--scans", str(args.scans)],
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
    total = {name: reply(child, name) for name, child in children.items()}
    for name, src in code.items():  # not an installed copy found in place of a wrong path
        package, folder = os.path.realpath(total[name]["package"]), os.path.realpath(src)
        if os.path.commonpath([package, folder]) != folder:
            raise SystemExit(f"{src} holds no lookaround package: it ran {total[name]['package']}")
    rates: dict[tuple[str, int], list[float]] = {(n, w): [] for n in code for w in (1, 2)}
    cpu_ms: dict[str, list[float]] = {name: [] for name in code}
    for k in range(args.rounds):
        for workers in (1, 2):
            order = list(children) if k % 2 == 0 else list(children)[::-1]
            for name in order:  # in turn, so that both see the same load
                child = children[name]
                child.stdin.write(f"{workers}\n")
                child.stdin.flush()
                result = reply(child, name)
                rates[name, workers].append(result["rate"])
                if workers == 1:
                    cpu_ms[name].append(result["cpu_ms"])
    for child in children.values():
        child.stdin.close()
        child.wait()
    print(f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {args.rounds} rounds")
    for name in code:
        one, two = np.median(rates[name, 1]), np.median(rates[name, 2])
        print(f"{name}: 1 process {one:6.1f} scans/s ({np.median(cpu_ms[name]):.2f} CPU ms a "
              f"scan), 2 processes {two:6.1f} scans/s ({two / 4.0:.0f}x the 4 Hz sensor; "
              f"{two / one:.2f}x 1 process), medians of the rounds")  # fmt: skip
    if "baseline" in code:
        parts = []
        for w in (1, 2):
            ratios = np.array(rates["this", w]) / np.array(rates["baseline", w])
            q1, median, q3 = np.percentile(ratios, [25, 50, 75])
            parts.append(
                f"{median:.2f}x in {w} (quartiles {q1:.2f}-{q3:.2f}, "
                f"range {ratios.min():.2f}-{ratios.max():.2f})"
            )
        print(f"this / baseline, the median of the rounds' ratios: {parts[0]}; {parts[1]}")
    scans = total["this"]["total_scans"]
    print(
        f"the 8-day default benchmark ({scans} scans) forms in "
        f"~{scans / np.median(rates['this', 2]):.0f} s"
    )


if __name__ == "__main__":
    main()
