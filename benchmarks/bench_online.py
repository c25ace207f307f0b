"""Online localiser latency: p50 / p99 per update (descriptor in, match out) on 2 cores.

Maps of 10,000 and 100,000 scans (synthetic descriptors along a route), W=60, R=37, both
directions; the "lines" search (cost independent of W), and the exact one and the
speed-following one (``method="follow"``, moves of 0-2 rows per scan) at 10,000 (follow
at 100,000 too).
Each figure is set against the 250 ms a 4 Hz sensor allows, measured in this run.

Then the accuracy and memory of maps stored as float16 or PCA-reduced, against float32.

Run: python benchmarks/bench_online.py [--quick]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from lookaround.data.scan import ScanConfig
from lookaround.evaluate import evaluate_matches
from lookaround.match import Matches
from lookaround.online import Localiser, ScanRecipe, load_map, save_map
from lookaround.represent.registry import RepresentationSpec
from lookaround.sim.synthetic import synthetic_pair

SENSOR_PERIOD_S = 0.25
SYNTHETIC_SCANS = ScanRecipe(ScanConfig(), range_resolution=0.3024, n_azimuths=400, n_bins=512)
"""The recipe recorded for maps of synthetic descriptors (no scans were read)."""


def measure(n_map: int, dim: int, method: str, n_updates: int, precision: str = "float64") -> None:
    pair = synthetic_pair(n_map, dim=dim, seed=1)
    loc = Localiser(pair.map_desc, W=60, R=37, direction="both", method=method,
                    precision=precision)  # fmt: skip
    queries = pair.query_desc[: n_updates + 61]
    for d in queries[:61]:  # fill the window (and compile) outside the timing
        loc.update(d)
    latency = np.array([loc.update(d).latency_s for d in queries[61:]])
    p50, p99 = np.percentile(latency, [50, 99]) * 1e3
    state = loc.memory_bytes / 2**20
    print(
        f"{n_map:>7} scans x {dim:>4}-d, {method:6} {precision}: "
        f"p50 {p50:7.2f} ms, p99 {p99:7.2f} ms "
        f"({SENSOR_PERIOD_S * 1e3 / p50:5.1f}x faster than 4 Hz), state {state:7.1f} MiB"
    )


def storage(n_map: int, dim: int, tmp: Path) -> None:
    """Accuracy and memory of float16 and PCA-reduced maps against float32."""
    pair = synthetic_pair(n_map, dim=dim, seed=2)
    poses = np.column_stack([pair.map_xy, np.zeros(n_map)])
    ts = np.arange(n_map, dtype=np.int64) * 250_000
    print(f"\nstored maps, {n_map} scans x {dim}-d synthetic descriptors, W=60, R=37, both:")
    for name, kwargs in (("float32", {}), ("float16", {"dtype": "float16"}),
                         ("PCA 128, float32", {"pca_dim": 128}),
                         ("PCA 64, float16", {"pca_dim": 64, "dtype": "float16"})):  # fmt: skip
        path = save_map(tmp / name.replace(" ", "_").replace(",", ""), pair.map_desc, poses, ts,
                        representation=RepresentationSpec("raw-polar"), representation_key="s",
                        scans=SYNTHETIC_SCANS, sequence="teach", **kwargs)  # fmt: skip
        stored = load_map(path)
        loc = Localiser.from_map(stored, W=60, R=37, direction="both")
        results = [loc.update(d) for d in pair.query_desc]
        matches = Matches(np.array([r.index for r in results]),
                          np.array([r.score for r in results]),
                          np.array([r.direction for r in results], dtype=np.int8))  # fmt: skip
        s = evaluate_matches(matches, pair.map_xy, pair.query_xy).summary
        size = stored.descriptors.nbytes / 2**20
        print(
            f"  {name:18s}: descriptors {size:6.2f} MiB, AUC {s.auc:.3f}, "
            f"R@P80 {s.recall_at_p80:.3f}"
        )


def end_to_end(n_map: int, n_updates: int) -> None:
    """Scan in, match out: the default kRadar embeds each live scan, then the update."""
    from lookaround.represent.registry import build_representation

    rep = build_representation("kradar")
    rng = np.random.default_rng(0)
    scans = rng.random((n_updates + 61, 400, 512), dtype=np.float32) * 0.2
    map_desc = synthetic_pair(n_map, dim=rep.dim, seed=3).map_desc
    loc = Localiser(map_desc, W=60, R=37, direction="both")
    times = []
    for k, scan in enumerate(scans):
        start = time.perf_counter()
        loc.update(rep.embed(scan[None])[0])
        if k >= 61:
            times.append(time.perf_counter() - start)
    p50, p99 = np.percentile(times, [50, 99]) * 1e3
    print(
        f"\nend to end (kRadar width 0.25 on a 400 x 512 scan, then the update), "
        f"{n_map} scans x {rep.dim}-d: p50 {p50:.1f} ms, p99 {p99:.1f} ms "
        f"({SENSOR_PERIOD_S * 1e3 / p50:.1f}x faster than 4 Hz)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 40 if args.quick else 200
    measure(10_000, 256, "lines", n)
    measure(10_000, 256, "exact", n // 4)
    measure(10_000, 256, "follow", n // 4)
    measure(10_000, 4096, "lines", n // 2)
    if not args.quick:
        measure(100_000, 256, "lines", n)
        measure(100_000, 256, "lines", n, precision="float32")
        measure(100_000, 256, "follow", n // 4)
    end_to_end(10_000, 20 if args.quick else 60)
    with tempfile.TemporaryDirectory() as tmp:
        storage(1000 if args.quick else 3000, 512, Path(tmp))


if __name__ == "__main__":
    main()
