"""How hard a same-route day is, against a published real-world number: Open-RadVLAD's
Recall@1 on the Oxford Radar RobotCar traversals, rerun on simulated scans along them.

Gadd and Newman (Open-RadVLAD, IEEE RadarConf 2024) report for FFT-RadVLAD on the real
scans of 30 Oxford traversals of January 2019 a median Recall@1 of 91.52 % over all 870
ordered pairs (RaPlace: 69.55 %). Their protocol, read from their published code: every
10th scan of each traversal; the vocabulary (64 k-means clusters) fitted on the rows of
the reference traversal; the nearest reference descriptor is correct when its (GPS)
position lies within 25 m of the query's; every query counts.

This script simulates one day along each of the chosen real traversals (the 27 ground
truth files of ../shared/data/oxford-routes/poses, aligned to the first, one city grown
round all of them: docs/simulator.md, "Recorded routes") and runs that protocol with
lookaround's `fft-vlad` (the same descriptor, docs/represent.md) and, for reference, the
other training-free descriptor and the raw polar scans. A simulated Recall@1 well above
the published one would say the simulated days are more alike than real ones; well
below, less alike. Positions are the true poses (the published numbers used GPS, whose
metres of error can only lower their recall), and the real traversals drive ~23 % of
their scans past places they also pass the other way, as the simulated ones do.

`--procedural` runs the same on days of the default procedural benchmark (seed 0) instead,
the city of `lookaround demo`. The table gives the median over all ordered pairs, over
the pairs of two dry days and over the pairs with a rainy day (Weather.wet).

`--hold` keeps some of what changes from day to day as it is on the first day, to measure
what each costs: `scene` (every day sees the first day's parked cars and trees), `traffic`
(no moving traffic), `weather` (every day dry, at the nominal receiver noise).

Run: python benchmarks/oxford_recall.py [--routes 6] [--every 10] [--radius 25] [--procedural]
     [--descriptors fft-vlad ...] [--hold scene traffic weather]
Reads ../shared/data/oxford-routes/poses (or $LOOKAROUND_SHARED_DATA/oxford-routes/poses).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from lookaround.evaluate import recall_at_n
from lookaround.evaluate.ground_truth import nearest_distance
from lookaround.match import difference_matrix
from lookaround.represent import declared_distance
from lookaround.represent.registry import REPRESENTATIONS, build_representation
from lookaround.sim import SimulationConfig, Weather, simulate
from lookaround.sim.route import expand_routes

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LOOKAROUND_SHARED_DATA", ROOT.parent / "shared" / "data"))
PUBLISHED = {"fft-vlad": 0.9152}  # median Recall@1, 870 pairs of real Oxford traversals
DESCRIPTORS = ("fft-vlad", "scan-context", "raw-polar")


def day_scans(day, every: int, workers: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``every``-th scan of a simulated day as ``(N, A, B)`` uint8 (a quarter of the
    memory of float32; a pooled bin is the mean of 7 8-bit values, so rounding it moves it
    by at most 1/510) and their ``(N, 2)`` true positions in metres."""
    indices = list(range(0, len(day), every))
    scans = np.stack([np.rint(s * 255).astype(np.uint8)
                      for s in day.iter_scans(indices, workers=workers)])  # fmt: skip
    return scans, day.poses[indices, :2]


def unit(scans: np.ndarray) -> np.ndarray:
    """uint8 scans back to the float32 powers in [0, 1] that the descriptors take."""
    return scans.astype(np.float32) / 255


def held(days: list, hold: list[str]) -> list:
    """The days with what ``hold`` names kept as on the first day (see the docstring)."""
    out = []
    for day in days:
        changes = {}
        if "traffic" in hold:
            changes["traffic_rate"] = 0.0
        if "weather" in hold:
            changes["weather"] = Weather()
        moved = dataclasses.replace(day, **changes)
        if "scene" in hold:  # the cached scene (a cached_property) is the first day's
            moved.__dict__["scene"] = days[0].scene
        out.append(moved)
    return out


def recall_at_1(D: np.ndarray, map_xy: np.ndarray, query_xy: np.ndarray, radius: float):
    """Recall@1 over every query (the published protocol) and over the queries that have
    a map position within ``radius`` metres (:func:`lookaround.evaluate.recall_at_n`; the
    others can only miss). ``D``: ``(n_map, n_query)``."""
    eligible = recall_at_n(D, map_xy, query_xy, radius, ns=(1,))[1]
    share = float(np.mean(nearest_distance(map_xy, query_xy) <= radius))
    return eligible * share, eligible


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--routes", type=int, default=6, help="traversals, spread over the 27")
    parser.add_argument("--every", type=int, default=10, help="keep every n-th scan")
    parser.add_argument("--radius", type=float, default=25.0, help="metres")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--descriptors", nargs="+", choices=DESCRIPTORS, default=DESCRIPTORS)
    parser.add_argument(
        "--procedural", action="store_true", help="days of the default benchmark instead"
    )
    parser.add_argument(
        "--hold", nargs="+", default=[], choices=("scene", "traffic", "weather"),
        help="keep these as on the first day",
    )  # fmt: skip
    args = parser.parse_args()
    start = time.perf_counter()
    if args.procedural:
        days = simulate(SimulationConfig(seed=0, n_days=args.routes))
        where = "of the default procedural benchmark (seed 0)"
    else:
        poses = SHARED / "oxford-routes" / "poses"
        if not poses.is_dir():
            raise SystemExit(f"{poses} is absent: this benchmark needs the real Oxford routes")
        files = expand_routes([poses])
        spread = np.linspace(0, len(files) - 1, args.routes).round().astype(int)
        chosen = [files[i] for i in spread]
        days = simulate(SimulationConfig(seed=0, n_days=len(chosen), routes=tuple(chosen)))
        where = f"along real Oxford traversals ({', '.join(Path(f).name[:19] for f in chosen)})"
    if args.hold:
        days = held(days, args.hold)
        where += f", holding {', '.join(args.hold)} as on the first day"
    data = [day_scans(day, args.every, args.workers) for day in days]
    total = sum(len(s) for s, _ in data)
    took = time.perf_counter() - start
    print(f"{len(days)} simulated days {where}, every {args.every}th scan: {total} scans "
          f"in {took:.0f} s")  # fmt: skip
    resolution = days[0].range_resolution
    dry = [not day.weather.wet for day in days]
    results = {}
    for name in args.descriptors:
        base = build_representation(name, range_resolution=resolution)
        metric = declared_distance(base)
        fitting = REPRESENTATIONS[name].needs_fitting
        # a fitted descriptor embeds every day with each map's vocabulary; the others once
        once = None if fitting else [base.embed(unit(s)) for s, _ in data]
        pairs = []
        for m, (map_scans, map_xy) in enumerate(data):
            if fitting:
                rep = base.fit(unit(map_scans))
                map_desc = rep.embed(unit(map_scans))
            else:
                map_desc = once[m]
            for q, (query_scans, query_xy) in enumerate(data):
                if q == m:
                    continue
                query_desc = rep.embed(unit(query_scans)) if fitting else once[q]
                D = difference_matrix(map_desc, query_desc, metric)
                pairs.append((*recall_at_1(D, map_xy, query_xy, args.radius), dry[m] and dry[q]))
        results[name] = np.array(pairs)
        print(f"{name}: {len(pairs)} ordered pairs done ({time.perf_counter() - start:.0f} s)",
              flush=True)  # fmt: skip
    print(f"\nRecall@1 within {args.radius:g} m, nearest neighbour, ordered pairs of days")
    print(f"{sum(dry)} of the {len(days)} days are dry: the pairs of two dry days and the "
          "pairs with a rainy day are also shown apart")  # fmt: skip
    print("| representation | median (all queries) | min - max | median (queries with a "
          "map scan within the radius) | median, dry pairs | median, wet pairs | "
          "real, published |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for name, pairs in results.items():
        published = f"{PUBLISHED[name]:.3f}" if name in PUBLISHED else "-"
        everyone, eligible, both_dry = pairs[:, 0], pairs[:, 1], pairs[:, 2] == 1
        dry_median = f"{np.median(everyone[both_dry]):.3f}" if both_dry.any() else "-"
        wet_median = f"{np.median(everyone[~both_dry]):.3f}" if (~both_dry).any() else "-"
        print(f"| {name} | {np.median(everyone):.3f} | {everyone.min():.3f} - "
              f"{everyone.max():.3f} | {np.median(eligible):.3f} | {dry_median} | "
              f"{wet_median} | {published} |")  # fmt: skip


if __name__ == "__main__":
    main()
