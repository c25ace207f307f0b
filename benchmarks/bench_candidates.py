"""Candidate stage (faiss) of the online localiser against the exhaustive search.

Synthetic pairs of 100,000 (also with twice the descriptor noise, where HNSW candidates
cost recall) and 1,000,000 scans x 256-d; W=60, R=37, both directions,
``precision="float32"``, the "lines" search. The queries are stretches of the query run
(driven with and against the map), each starting from an empty window. For the exhaustive
search and for each index, K and number of votes (``candidate_votes``): p50 / p99 search
latency per update (full windows only) and its ratio to the exhaustive one, the fraction
of updates whose match equals the exhaustive one, AUC and recall at 80 % precision
(``evaluate_matches`` over the full windows), the anchor rows searched; per index its
build time and memory (serialised size). HNSW is not built at 1,000,000 scans: about ten
minutes on 2 cores; IVF is.

Run: python benchmarks/bench_candidates.py [--quick]  (about 5 minutes; --quick: 1)
"""

from __future__ import annotations

import argparse
import time

import faiss
import numpy as np

from lookaround.evaluate import evaluate_matches
from lookaround.match import Matches
from lookaround.online import Localiser, make_index
from lookaround.sim.synthetic import synthetic_pair

SETTINGS = {"W": 60, "R": 37, "direction": "both", "precision": "float32"}


def stream(loc: Localiser, queries: np.ndarray, parts: list[np.ndarray]):
    """Matches over the concatenated parts, full-window latencies (ms), rows searched."""
    results, latency, rows = [], [], []
    for part in parts:
        loc.reset()
        for q in part:
            r = loc.update(queries[q])
            results.append(r)
            if r.matched:
                latency.append(r.latency_s * 1e3)
                if loc.searched_rows is not None:
                    rows.append(int(np.diff(loc.searched_rows, axis=1).sum()))
    matches = Matches(np.array([r.index for r in results]), np.array([r.score for r in results]),
                      np.array([r.direction for r in results], dtype=np.int8))  # fmt: skip
    return matches, np.array(latency), (np.median(rows) if rows else np.nan)


def section(
    n_map: int,
    n_parts: int,
    part_length: int,
    plan: dict[str, list[tuple[int, int]]],
    noise: float = 1.25,
) -> None:
    """``plan``: per index kind, the (K, votes) to measure; ``noise``: of the descriptors
    (``synthetic_pair``'s default 1.25)."""
    start = time.perf_counter()
    pair = synthetic_pair(n_map, dim=256, noise=noise, seed=1)
    first = np.linspace(0, len(pair.query_desc) - part_length, n_parts).astype(int)
    parts = [np.arange(f, f + part_length) for f in first]
    query_xy = pair.query_xy[np.concatenate(parts)]
    full = np.concatenate([np.arange(part_length) >= SETTINGS["W"]] * n_parts)  # full windows
    print(f"\n{n_map} scans x 256-d, noise {noise}, {n_parts} stretches of {part_length} "
          f"scans ({time.perf_counter() - start:.0f} s to generate):")  # fmt: skip
    ref, ref_latency, _ = stream(Localiser(pair.map_desc, **SETTINGS), pair.query_desc, parts)
    ref_p50 = np.percentile(ref_latency, 50)

    def row(name: str, matches: Matches, latency: np.ndarray, searched: float) -> None:
        kept = Matches(matches.index[full], matches.score[full], matches.direction[full])
        s = evaluate_matches(kept, pair.map_xy, query_xy[full]).summary
        p50, p99 = np.percentile(latency, [50, 99])
        same = np.mean(matches.index[full] == ref.index[full])
        print(f"  {name:23s} p50 {p50:6.1f} ms ({p50 / ref_p50:4.2f}x) p99 {p99:6.1f} ms  "
              f"same match {same:5.3f}  AUC {s.auc:.3f}  R@P80 {s.recall_at_p80:.3f}  "
              f"rows {searched:9.0f}")  # fmt: skip

    row("exhaustive", ref, ref_latency, n_map)
    for kind, runs in plan.items():
        t = time.perf_counter()
        index = make_index(pair.map_desc, kind)
        print(f"  {kind} index: built in {time.perf_counter() - t:.1f} s, "
              f"{faiss.serialize_index(index).nbytes / 2**20:.0f} MiB")  # fmt: skip
        for K, votes in runs:
            loc = Localiser(pair.map_desc, candidates=K, candidate_votes=votes,
                            candidate_index=index, **SETTINGS)  # fmt: skip
            row(f"{kind} K={K} votes={votes}", *stream(loc, pair.query_desc, parts))
            del loc
        query_threads(kind, index, pair.query_desc[:200])
        del index
    print(f"  ({time.perf_counter() - start:.0f} s)")


def query_threads(kind: str, index, queries: np.ndarray) -> None:
    """One query at a time (as online) with 1 and with 2 faiss threads."""
    for q in queries[:20]:  # warm up
        index.search(q[None, :], 50)
    spent = {}
    for threads in (1, 2):
        faiss.omp_set_num_threads(threads)
        t = time.perf_counter()
        for q in queries:
            index.search(q[None, :], 50)
        spent[threads] = (time.perf_counter() - t) / len(queries) * 1e3
    print(f"  {kind} query, K=50: {spent[1]:.2f} ms with 1 faiss thread, {spent[2]:.2f} ms with 2")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    if args.quick:
        section(20_000, 2, 120, {"ivf": [(10, 1), (10, 2)], "hnsw": [(10, 2)]})
        return
    section(100_000, 3, 160, {"ivf": [(10, 1), (10, 2)]})
    section(100_000, 3, 160, {"ivf": [(10, 2), (50, 3)], "hnsw": [(10, 2)]}, noise=2.5)
    section(1_000_000, 2, 130, {"ivf": [(10, 1), (10, 2), (50, 3), (200, 3)]})


if __name__ == "__main__":
    main()
