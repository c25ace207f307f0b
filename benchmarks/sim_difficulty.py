"""How hard is the default simulated benchmark? NN, SeqSLAM and LAY on raw polar scans.

Map: day 0; queries: a day driven the same way and a day driven the other way round
(whole-day reversal, off by default, switched on here with reverse_probability 0.3). The
descriptor is the paper's "radar scan directly": the polar scan mean-pooled to a 100 x 64
thumbnail, centred and L2-normalised.

Run: python benchmarks/sim_difficulty.py
"""

from __future__ import annotations

import numpy as np

from lookaround.evaluate import evaluate_matches
from lookaround.match import (
    difference_matrix,
    enhance_contrast,
    nearest_neighbour,
    sequence_search,
)
from lookaround.report import metrics_table
from lookaround.sim import DriveConfig, SimulationConfig, simulate


def thumbnails(day) -> np.ndarray:
    out = np.stack([s.reshape(100, 4, 64, 8).mean(axis=(1, 3)).ravel()
                    for s in day.iter_scans(workers=2)])  # fmt: skip
    out -= out.mean(axis=1, keepdims=True)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def main() -> None:
    days = simulate(SimulationConfig(seed=0, n_days=8, drive=DriveConfig(reverse_probability=0.3)))
    same = next(d for d in days[1:] if not d.reversed_route)
    other = next(d for d in days[1:] if d.reversed_route)
    map_desc = thumbnails(days[0])
    for query in (same, other):
        D = difference_matrix(map_desc, thumbnails(query))
        rows = {"NN": evaluate_matches(nearest_neighbour(D), days[0].poses, query.poses).summary}
        for R, W in ((10, 10), (37, 60)):
            DD = enhance_contrast(D, R=R)
            for name, direction in (("SeqSLAM", "forward"), ("LAY", "both")):
                m = sequence_search(DD, W=W, rwindow=R, direction=direction)
                key = f"{name} W={W} R={R}"
                rows[key] = evaluate_matches(m, days[0].poses, query.poses).summary
        way = "reversed" if query.reversed_route else "same direction"
        print(
            f"\n{days[0].name} (map, {len(days[0])} scans) vs {query.name} "
            f"({way}, {len(query)} scans), raw polar 100 x 64"
        )
        print(metrics_table(rows))


if __name__ == "__main__":
    main()
