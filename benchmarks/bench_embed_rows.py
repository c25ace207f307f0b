"""The experiment's embedding stage: whole traversals per (representation, traversal)
against the rows it uses, each scan formed once for all representations.

Input: the simulated dataset of ``lookaround demo --quick`` (seed 0, 4 days of a 2 x 2
block city, 4 route edges, 1 retraced; day 3 reserved for training, so days 0-2 are the
map and the queries), representations raw-polar, raw-cartesian, FFT-VLAD (fitted on the
map day) and Scan Context. Two splits: the demo's (every row, thinned to 2 m apart) and a
region split (``by = "region"``, the map's last 30 %). For each split, in one process,
one after the other, each into an empty cache folder:

- ``before``: what the runner did until now, one ``embed_sequence`` of the whole
  traversal per (representation, traversal), every scan formed once per representation;
- ``form once``: :func:`lookaround.experiment.tasks.embed_traversal` of whole traversals;
- ``after``: :func:`embed_traversal` of the test rows only (what the runner does now).

Prints each wall time and its ratio to ``before``; then a rerun of ``after`` (nothing to
compute) and a rerun of ``before``'s rows on ``after``'s cache (only the missing rows).
Serial, no Dask: the CPU work that the runner's two workers share.

Run: python benchmarks/bench_embed_rows.py [--days 4] [--split both|demo|region]
(about 6 minutes per split on 2 idle cores; 13 under the load of five helpers)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from lookaround.experiment.config import parse_experiment
from lookaround.experiment.protocol import (
    choose_map,
    query_traversals,
)
from lookaround.experiment.split import (
    select_portions,
)
from lookaround.experiment.tasks import embed_traversal
from lookaround.experiment.traversals import (
    open_traversal,
    open_traversals,
)
from lookaround.represent.embed import embed_sequence
from lookaround.represent.registry import REPRESENTATIONS, build_representation

REPRESENTATIONS_USED = ["raw-polar", "raw-cartesian", "fft-vlad", "scan-context"]


def experiment(days: int, split: dict) -> dict:
    """An experiment file (as a dict) on the demo's quick dataset with ``split``."""
    return {
        "dataset": {"kind": "simulated", "seed": 0, "days": days,
                    "city": {"blocks_x": 2, "blocks_y": 2},
                    "route": {"n_edges": 4, "retrace_edges": 1}},
        "split": split,
        "traversals": {"training": [days - 1]},
        "representations": [{"name": name} for name in REPRESENTATIONS_USED],
        "tuning_pairs": 1,
        "grid": {"R": [10], "W": [10]},
    }  # fmt: skip


def before(config, indices: list[int], map_index: int, cache: str) -> None:
    """The former runner: one whole-traversal embedding per (representation, traversal)."""
    for spec in config.representations:
        for i in indices:
            sequence = open_traversal(config.dataset, i)
            rep = build_representation(spec, range_resolution=sequence.range_resolution)
            if REPRESENTATIONS[spec.name].needs_fitting:
                fit = sequence if i == map_index else open_traversal(config.dataset, map_index)
                rep = rep.fit(fit, seed=spec.seed)
            embed_sequence(sequence, rep, cache)


def timed(step) -> float:
    start = time.perf_counter()
    step()
    return time.perf_counter() - start


def measure(title: str, config) -> None:
    """Print the three wall times of ``config``'s embedding stage and the two reruns."""
    sequences = open_traversals(config.dataset)
    map_index = choose_map(len(sequences), config.training, config.map)
    queries = query_traversals(len(sequences), config.training, map_index)
    portions = select_portions(config, sequences, map_index, queries)
    indices, specs = list(portions), list(config.representations)
    used = sum(len(p.xy) for p in portions.values())
    total = sum(len(sequences[i]) for i in indices)
    print(f"\n{title}: traversals {indices}, {used} of {total} rows used, "
          f"{len(specs)} representations")  # fmt: skip

    def embed(folder: str, rows: bool) -> None:
        for i in indices:
            embed_traversal(config.dataset, i, specs, folder, map_index,
                            portions[i].runs if rows else None)  # fmt: skip

    with tempfile.TemporaryDirectory() as root:
        folders = {name: str(Path(root) / name) for name in ("before", "once", "after")}
        times = {
            "before": timed(lambda: before(config, indices, map_index, folders["before"])),
            "form once": timed(lambda: embed(folders["once"], rows=False)),
            "after": timed(lambda: embed(folders["after"], rows=True)),
        }
        for name, seconds in times.items():
            print(f"  {name:<10} {seconds:7.1f} s   x{times['before'] / seconds:5.2f} "
                  "faster than before")  # fmt: skip
        rerun = timed(lambda: embed(folders["after"], rows=True))
        print(f"  rerun of after (nothing to compute): {rerun:.2f} s")
        complete = timed(lambda: embed(folders["after"], rows=False))
        print(f"  then every row on after's cache (only the missing ones): {complete:.1f} s"
              f" = {complete / times['before']:.0%} of before")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--days", type=int, default=4, help="simulated days (>= 3)")
    parser.add_argument("--split", choices=("demo", "region", "both"), default="both")
    args = parser.parse_args()
    splits = {
        "demo (all rows, 2 m apart)": {"train": 0.0, "valid": 0.0, "test": 1.0,
                                       "min_spacing": 2.0},
        "region (map's last 30 %)": {"by": "region", "train": 0.6, "valid": 0.1,
                                     "test": 0.3},
    }  # fmt: skip
    for title, split in splits.items():
        if args.split in ("both", title.split()[0]):
            measure(title, parse_experiment(experiment(args.days, split)))


if __name__ == "__main__":
    main()
