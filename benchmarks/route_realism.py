"""Route realism: how the 27 real Oxford traversals and the simulator's default route
(seeds 0, 1, 4) drive (revisits, stops, speed, lateral and heading deviation, turn rate),
side by side, computed by one function (lookaround.sim.statistics.route_statistics); then the
cost of driving the real routes: growing the city around all 27, its memory, and scans
per second along one of them
against the default procedural route, both measured in this run.

Run: python benchmarks/route_realism.py [--seeds 0 1 4] [--scans 400]
Reads ../shared/data/oxford-routes/poses (or $LOOKAROUND_SHARED_DATA/oxford-routes/poses).
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

from lookaround.data import open_sequence
from lookaround.data.align import align_traversals
from lookaround.sim import SimulationConfig, simulate
from lookaround.sim.route import expand_routes
from lookaround.sim.statistics import (
    COMPARED,
    OXFORD_ROUTES,
    REPORTED,
    relative_errors,
    route_statistics,
)

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LOOKAROUND_SHARED_DATA", ROOT.parent / "shared" / "data"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 4])
    parser.add_argument("--scans", type=int, default=400)
    args = parser.parse_args()
    poses = SHARED / "oxford-routes" / "poses"
    if poses.is_dir():
        files = expand_routes([poses])
        trajectories = [open_sequence(f).trajectory for f in files]
        aligned = align_traversals(trajectories[0], trajectories[1:])
        real = route_statistics([aligned.map, *(a.aligned for a in aligned.alignments)])
        print(f"real: {len(files)} traversals from {poses}")
    else:
        files, real = [], OXFORD_ROUTES
        print(f"{poses} is absent: real column = OXFORD_ROUTES (recorded from those files)")
    sims = {s: route_statistics([d.trajectory for d in simulate(SimulationConfig(seed=s))])
            for s in args.seeds}  # fmt: skip
    print(f"{'statistic':<16}{'real':>9}" + "".join(f"{'seed ' + str(s):>16}" for s in sims))
    for name in ("length_km", *COMPARED, *REPORTED):
        row = f"{name:<16}{getattr(real, name):9.3g}"
        for stats in sims.values():
            error = relative_errors(stats, real, (*COMPARED, *REPORTED)).get(name)
            mark = "" if error is None else f" ({error:+.0%})"
            row += f"{getattr(stats, name):9.3g}{mark:>7}"
        print(row)
    for s, stats in sims.items():
        worst = max(relative_errors(stats, real).items(), key=lambda kv: abs(kv[1]))
        print(f"seed {s}: worst {worst[0]} {worst[1]:+.1%} (tolerance 25 %; "
              f"{', '.join(REPORTED)} reported, not yet matched)")  # fmt: skip
    if not files:
        return
    start = time.perf_counter()
    days = simulate(SimulationConfig(n_days=len(files), routes=files))
    grown = time.perf_counter() - start
    city = days[0].city
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(
        f"{len(files)} routes read, aligned and the city grown round them in {grown:.1f} s "
        f"({len(city.segments)} walls, {len(city.roads)} road pieces); peak RSS {rss:.2f} GiB"
    )
    procedural = simulate(SimulationConfig(seed=0, n_days=2))[1]  # the baseline, same run
    for day in (procedural, days[1]):
        day.scan(0)  # compile and build the day's scene outside the timing
        middle = range(len(day) // 2, len(day) // 2 + args.scans)
        start = time.perf_counter()
        for _ in day.iter_scans(middle, workers=2):
            pass
        rate = args.scans / (time.perf_counter() - start)
        print(f"2 processes: {rate:6.1f} scans/s at {day.n_azimuths} x {day.n_bins} along "
              f"{day.name} ({day.trajectory.distance_driven() / 1000:.1f} km); "
              f"load {os.getloadavg()[0]:.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
