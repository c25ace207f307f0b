"""Sequence-search benchmark: prints times and ratios measured in this one run.

1. Exact forward search vs the plain-numpy shift-and-add formulation kept in
   tests/reference.py, on a 2000 x 2000 matrix (W=10, v 0.8-1.2); both directions vs forward.
2. The speed-following search (``method="follow"``, moves 0..max_step rows per scan) vs
   the exact constant-speed search, both at W=60 on a 2000 x 2000 matrix, forward and
   both directions.
3. On a structured 9000 x 9000 matrix (a synthetic traversal pair, about one Oxford
   traversal each) at W=60: the exact forward search against the straightforward loop
   below (one query at a time, each trajectory summed over the whole map column by
   column: the kernel the blocked one replaced), the same matches required; the
   W-independent "lines" method in both directions, and its difference from the exact
   method on a slice of 600 queries against the full map.

Run: python benchmarks/bench_search.py [--quick]
"""

from __future__ import annotations

import argparse
import importlib.util
import resource
import time
from pathlib import Path

import numba
import numpy as np

from lookaround.evaluate import evaluate_matches
from lookaround.match import difference_matrix, enhance_contrast, kernels, sequence_search
from lookaround.match.settings import trajectory_offsets
from lookaround.sim.synthetic import synthetic_pair

# tests/reference.py, loaded from its file: tests/ is not a package and stays off sys.path
_REFERENCE = importlib.util.spec_from_file_location(
    "reference", Path(__file__).resolve().parents[1] / "tests" / "reference.py"
)
reference = importlib.util.module_from_spec(_REFERENCE)
_REFERENCE.loader.exec_module(reference)


def best_of(repeats: int, fn, *args, **kwargs):
    """(fastest wall time in seconds, result of the last call)."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, result


@numba.njit(cache=True, parallel=True)
def straightforward_forward(ddt, offsets, rwindow):  # pragma: no cover - compiled
    """The exact centred forward search of ``(n_query, n_map)`` ``ddt`` = ``DD.T`` with
    ``(n_velocities, W + 1)`` ``offsets``, one query at a time in parallel: each
    trajectory's sums over the whole map, column by column. Returns (index, score)."""
    n_query, n_map = ddt.shape
    W = offsets.shape[1] - 1
    h = W // 2
    index = np.full(n_query, -1)
    score = np.full(n_query, np.nan)
    whole = np.zeros(1, dtype=np.int64)
    for q in numba.prange(h, n_query - h):
        profile = np.full(n_map, np.inf)
        total = np.empty(n_map)
        for v in range(offsets.shape[0]):
            o = offsets[v]
            n = n_map - o[W]  # the anchors whose trajectory stays in the map
            total[:n] = ddt[q - h, o[0] : o[0] + n]
            for k in range(1, W + 1):
                column = ddt[q - h + k, o[k] : o[k] + n]
                for r in range(n):
                    total[r] += column[r]
            for r in range(n):
                profile[r] = min(profile[r], total[r])
        direction = np.ones(n_map, dtype=np.int8)
        row, s, _ = kernels.select(profile, direction, whole, whole + n_map, whole, n_map, rwindow)
        if row >= 0:
            index[q], score[q] = min(row + h, n_map - 1), s
    return index, score


def exact_vs_straightforward(DD: np.ndarray, W: int) -> None:
    n_map, n_query = DD.shape
    sequence_search(DD[:300, :300], W=W, direction="forward")  # compile
    offsets = trajectory_offsets(W, 0.8, 1.2)
    straightforward_forward(np.ascontiguousarray(DD[:300, :300].T), offsets, 10)
    t_new, new = best_of(1, sequence_search, DD, W=W, direction="forward")
    start = time.perf_counter()
    index, score = straightforward_forward(kernels.transpose(DD), offsets, 10)
    t_old = time.perf_counter() - start
    same = np.array_equal(new.index, index) and np.array_equal(new.score, score, equal_nan=True)
    print(f"## exact forward, structured {n_map} x {n_query}, W={W}, v 0.8-1.2")
    print(f"straightforward loop (baseline) {t_old:7.2f} s")
    print(f"exact forward                   {t_new:7.2f} s   {t_old / t_new:6.1f}x faster")
    print(f"same indices and scores: {same}\n")


def exact_vs_numpy(n: int, repeats: int) -> None:
    rng = np.random.default_rng(0)
    DD = enhance_contrast(rng.random((n, n)), R=10)
    for direction in ("forward", "both"):  # compile outside the timing
        sequence_search(DD[:60, :60], W=10, direction=direction)
    t_numpy, (ref_index, ref_score) = best_of(repeats, reference.search_shift_add, DD, W=10)
    t_fwd, fwd = best_of(repeats, sequence_search, DD, W=10, direction="forward")
    t_both, _ = best_of(repeats, sequence_search, DD, W=10, direction="both")
    same = np.array_equal(fwd.index, ref_index)
    ok = ~np.isnan(ref_score)
    err = float(np.max(np.abs(fwd.score[ok] - ref_score[ok])))
    print(f"## exact search, {n} x {n}, W=10, v 0.8-1.2 ({numba.get_num_threads()} threads)")
    print(f"numpy shift-and-add (baseline) {t_numpy:8.3f} s")
    print(f"exact forward                  {t_fwd:8.3f} s   {t_numpy / t_fwd:6.1f}x faster")
    print(f"exact both                     {t_both:8.3f} s   {t_both / t_fwd:6.2f}x forward")
    print(f"forward equals baseline: indices {same}, max score difference {err:.1e}\n")


def follow_vs_exact(n: int, W: int, repeats: int) -> None:
    rng = np.random.default_rng(1)
    DD = enhance_contrast(rng.random((n, n)), R=10)
    print(f"## speed-following vs exact constant-speed, {n} x {n}, W={W}")
    for direction in ("forward", "both"):
        for method in ("exact", "follow"):  # compile outside the timing
            sequence_search(DD[:100, :100], W=W, direction=direction, method=method)
        t_exact, _ = best_of(repeats, sequence_search, DD, W=W, direction=direction)
        t_follow, _ = best_of(
            repeats, sequence_search, DD, W=W, direction=direction, method="follow"
        )
        print(
            f"{direction:8s} exact {t_exact:7.3f} s, follow (max_step 2) {t_follow:7.3f} s: "
            f"{t_follow / t_exact:5.2f}x exact"
        )
    print()


def lines_on_structured(n: int, W: int, R: int, n_compare: int, repeats: int) -> None:
    start = time.perf_counter()
    pair = synthetic_pair(n, seed=0)
    D = difference_matrix(pair.map_desc, pair.query_desc)
    t_diff = time.perf_counter() - start
    t_enh, DD = best_of(1, enhance_contrast, D, R=R)
    exact_vs_straightforward(DD, W)
    sequence_search(DD[:300, :300], W=W, direction="both", method="lines")  # compile
    t_lines, lines = best_of(repeats, sequence_search, DD, W=W, direction="both", method="lines")
    print(f"## lines method, structured {n} x {n} (synthetic pair), W={W}, R={R}, both")
    print(f"difference matrix (64-d)       {t_diff:8.3f} s")
    print(f"contrast enhancement           {t_enh:8.3f} s")
    print(f"lines search, 5 slopes         {t_lines:8.3f} s")

    # exact vs lines on a slice of queries against the full map
    lo = n // 3
    cols = slice(lo, lo + n_compare)
    sub = np.ascontiguousarray(DD[:, cols])
    sequence_search(sub[:100, :100], W=W, direction="both")  # compile
    t_exact, exact = best_of(1, sequence_search, sub, W=W, direction="both")
    t_sub, sub_lines = best_of(1, sequence_search, sub, W=W, direction="both", method="lines")
    both = exact.defined & sub_lines.defined
    diff = np.abs(exact.index[both] - sub_lines.index[both])
    n_moves = int(1.2 * W) - int(0.8 * W) + 1
    print(
        f"exact vs lines on {n_compare} queries x {n} map rows "
        f"(exact: {n_moves} velocities per direction)"
    )
    print(f"  exact {t_exact:.2f} s, lines {t_sub:.2f} s ({t_exact / t_sub:.0f}x)")
    print(
        f"  same index {np.mean(diff == 0):.3f}, within 2 rows {np.mean(diff <= 2):.3f}, "
        f"same direction {np.mean(exact.direction[both] == sub_lines.direction[both]):.3f}"
    )
    q_xy = pair.query_xy[cols]
    for name, m in (("exact", exact), ("lines", sub_lines)):
        s = evaluate_matches(m, pair.map_xy, q_xy).summary
        print(f"  {name}: AUC {s.auc:.3f}, max F1 {s.max_f1:.3f}, R@P80 {s.recall_at_p80:.3f}")
    full = evaluate_matches(lines, pair.map_xy, pair.query_xy).summary
    print(
        f"lines on all {n} queries: AUC {full.auc:.3f}, max F1 {full.max_f1:.3f}, "
        f"R@P80 {full.recall_at_p80:.3f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes (smoke test)")
    args = parser.parse_args()
    if args.quick:
        exact_vs_numpy(500, repeats=2)
        follow_vs_exact(500, W=60, repeats=1)
        lines_on_structured(1500, W=60, R=37, n_compare=200, repeats=1)
    else:
        exact_vs_numpy(2000, repeats=3)
        follow_vs_exact(2000, W=60, repeats=2)
        lines_on_structured(9000, W=60, R=37, n_compare=600, repeats=2)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak resident memory of this process: {peak:.0f} MiB")


if __name__ == "__main__":
    main()
