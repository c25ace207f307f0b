"""The simulator's odometry against its ground truth, and the moving step per scan that
the spaced searches' default spacing is chosen against.

Drift, as KITTI's translational error: over stretches of 100, 200, 400 and 800 m of true
path (one starting every 10th scan), the distance between the end points of the chained
odometry and of the ground truth, both taken relative to the stretch's first pose, over
the stretch's length. Beside it, the error of the distance travelled (what the spaced
searches read). Steps: the median and 90th percentile of the moving scans' steps (above
5 cm) of each simulated day and of the 27 real Oxford routes when
``../shared/data/oxford-routes/poses`` is present.

Run: python benchmarks/odometry_drift.py [EXPERIMENT_FILE]   (default experiments/demo.toml)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from lookaround.core.geometry import arc_length, compose, inverse
from lookaround.data import open_sequence
from lookaround.experiment import load_experiment
from lookaround.experiment.traversals import open_traversals

ROUTES = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "oxford-routes" / "poses"
LENGTHS = (100.0, 200.0, 400.0, 800.0)


def drift(truth: np.ndarray, odometry: np.ndarray) -> tuple[list[float], list[float]]:
    """Translational errors and distance-travelled errors (fractions) of every stretch."""
    s_true, s_odometry = arc_length(truth), arc_length(odometry)
    translation, distance = [], []
    for length in LENGTHS:
        for a in range(0, len(truth), 10):
            b = int(np.searchsorted(s_true, s_true[a] + length))
            if b >= len(truth):
                break
            true_step = compose(inverse(truth[a]), truth[b])
            odometry_step = compose(inverse(odometry[a]), odometry[b])
            metres = s_true[b] - s_true[a]
            translation.append(float(np.hypot(*(true_step[:2] - odometry_step[:2]))) / metres)
            distance.append(abs((s_odometry[b] - s_odometry[a]) - metres) / metres)
    return translation, distance


def steps(xy: np.ndarray) -> str:
    """Median and 90th percentile of the moving steps, metres per scan."""
    step = np.hypot(*np.diff(xy[:, :2], axis=0).T)
    moving = step[step > 0.05]
    return f"moving step median {np.median(moving):.2f} m, p90 {np.percentile(moving, 90):.2f} m"


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else "experiments/demo.toml"
    days = open_traversals(load_experiment(path).dataset)
    translation, distance = [], []
    for day in days:
        t, d = drift(day.poses, day.odometry_poses())
        translation += t
        distance += d
        print(f"{day.name}: {steps(day.poses)}")
    print(
        f"{len(days)} days, {len(translation)} stretches of {', '.join(f'{x:g}' for x in LENGTHS)}"
        f" m: translational drift mean {100 * np.mean(translation):.2f} %, median "
        f"{100 * np.median(translation):.2f} %; distance travelled error mean "
        f"{100 * np.mean(distance):.3f} %"
    )
    if ROUTES.is_dir():
        for route in sorted(ROUTES.glob("*.txt.gz")):
            print(f"{route.name[:19]}: {steps(open_sequence(route).poses)}")


if __name__ == "__main__":
    main()
