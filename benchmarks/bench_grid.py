"""Grid-search cost: one tuning pair's R x W grid, task by task vs one pair at a time.

The runner used to evaluate every grid point as its own task, each recomputing the pair's
difference matrix D and its enhanced matrix DD. It now evaluates the tasks of one
(representation, pair) together (:func:`lookaround.experiment.tasks.evaluate_pair`): D
once, DD once per R, every W and both sequence searches on them. Both ways run here
through ``evaluate_pair`` itself, sequentially in one process (no Dask), so the ratio
measures the work: the old way as one-task calls, which is what each old task did (read
the test rows, D, DD, search, evaluate, save its JSON). The results (PR summaries and
Recall@N) must be identical.

Setup: a map and a query of 2000 scans, 4 representations' worth of descriptors (synthetic
pairs, d = 4096, float32 as the embedder stores them), R and W 6 values each, SeqSLAM and
LAY: 4 x 2 x 36 = 288 tasks.

Run: python benchmarks/bench_grid.py [--quick]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from lookaround.core.geometry import travel_headings
from lookaround.experiment.tasks import EvaluationTask, evaluate_pair
from lookaround.match import SearchConfig, difference_matrix, enhance_contrast, sequence_search
from lookaround.match.registry import SEQUENCE_SEARCHES, search_direction
from lookaround.represent.registry import NETWORKS, RAW_SCANS
from lookaround.sim.synthetic import synthetic_pair

RADIUS = 15.0


def pair_tasks(folder: Path, representation: str, n: int, dim: int, seed: int, R, W):
    """The grid's tasks of one representation on a synthetic pair saved as descriptor files."""
    pair = synthetic_pair(n, dim=dim, seed=seed)
    map_file, query_file = folder / f"{representation}-map.npy", folder / f"{representation}.npy"
    np.save(map_file, pair.map_desc)
    np.save(query_file, pair.query_desc)
    rows = ((0, n),)
    tasks = [
        EvaluationTask(representation, search, "query", str(map_file), rows, str(query_file),
                       rows, RADIUS, SearchConfig(R=r, W=w, direction=search_direction(search)))
        for search in SEQUENCE_SEARCHES
        for r in R
        for w in W
    ]  # fmt: skip
    headings = {"map_heading": travel_headings(pair.map_xy),
                "query_heading": travel_headings(pair.query_xy)}  # fmt: skip
    return tasks, pair.map_xy, pair.query_xy, headings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes (smoke test)")
    args = parser.parse_args()
    if args.quick:
        n, dim, n_representations = 400, 256, 2
        R, W = (5, 10, 20), (10, 20, 30)
    else:
        n, dim, n_representations = 2000, 4096, 4
        R, W = (5, 10, 15, 20, 30, 40), (10, 20, 30, 40, 50, 60)
    representations = [*RAW_SCANS, *NETWORKS][:n_representations]  # the paper's four
    rng = np.random.default_rng(0)
    DD = enhance_contrast(rng.random((80, 80)), R=5)  # compile outside the timings
    for search in SEQUENCE_SEARCHES:
        sequence_search(DD, W=10, direction=search_direction(search))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        pairs = [pair_tasks(folder, rep, n, dim, seed, R, W)
                 for seed, rep in enumerate(representations)]  # fmt: skip
        n_tasks = sum(len(tasks) for tasks, *_ in pairs)
        print(
            f"## grid search of one tuning pair: {n} x {n} scans, d = {dim}, "
            f"{len(representations)} representations x {len(SEQUENCE_SEARCHES)} searches x "
            f"{len(R)} R x {len(W)} W = {n_tasks} tasks ({numba.get_num_threads()} threads)"
        )
        one = pairs[0][0][0]
        start = time.perf_counter()
        D = difference_matrix(np.load(one.map_descriptors), np.load(one.query_descriptors))
        t_difference = time.perf_counter() - start
        start = time.perf_counter()
        enhance_contrast(D, R=max(R))
        t_enhance = time.perf_counter() - start
        print(f"one difference matrix          {t_difference:8.2f} s")
        print(f"one enhancement, R={max(R):<3d}        {t_enhance:8.2f} s")

        start = time.perf_counter()
        old = [
            evaluate_pair(
                [task], map_xy, query_xy, [str(folder / f"old-{p}-{i}.json")], **headings
            )[0]
            for p, (tasks, map_xy, query_xy, headings) in enumerate(pairs)
            for i, task in enumerate(tasks)
        ]
        t_old = time.perf_counter() - start
        start = time.perf_counter()
        new = []
        for p, (tasks, map_xy, query_xy, headings) in enumerate(pairs):
            paths = [str(folder / f"new-{p}-{i}.json") for i in range(len(tasks))]
            new += evaluate_pair(tasks, map_xy, query_xy, paths, **headings)
        t_new = time.perf_counter() - start
    print(f"task by task (D and DD each)   {t_old:8.2f} s   {t_old / n_tasks:6.3f} s per task")
    print(f"pair at a time (D once, DD/R)  {t_new:8.2f} s   {t_new / n_tasks:6.3f} s per task")
    print(f"ratio                          {t_old / t_new:8.2f}x")
    print(f"identical results: {old == new}")


if __name__ == "__main__":
    main()
