"""The simulator's odometry against its ground truth, and the moving step per scan that
the spaced searches' default spacing is chosen against.

Drift, as KITTI's translational error: over stretches of 100, 200, 400 and 800 m of true
path (one starting every 10th scan), the distance between the end points of the chained
odometry and of the ground truth, both taken relative to the stretch's first pose, over
the stretch's length. Beside it, the error of the distance travelled (what the spaced
searches read). Steps: the median and 90th percentile of the moving scans' steps (above
5 cm) of each simulated day and of the 27 real Oxford routes when
``../shared/data/oxford-routes/poses`` is present. With ``--scan-odometry K``, the same
drift of the odometry estimated from the scans themselves
(:mod:`lookaround.data.scan_odometry`, what ``lookaround odometry`` writes) on the first
K days, its time per scan, and what it gives the spaced search: each of days 1..K-1
against day 0 under LAY-spaced (raw polar descriptors, W = 20, R = 10 keyframes, 15 m)
with the simulator's odometry and with the scan odometry, beside constant-speed LAY
(W = 40, R = 20 scans).

Run: python benchmarks/odometry_drift.py [EXPERIMENT_FILE] [--scan-odometry K]
     (default experiments/demo.toml)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from lookaround.core.geometry import arc_length, compose, inverse
from lookaround.data import open_sequence
from lookaround.data.odometry import travelled
from lookaround.data.scan_odometry import estimate_poses
from lookaround.evaluate import evaluate_matches
from lookaround.experiment import load_experiment
from lookaround.experiment.traversals import open_traversals
from lookaround.match import SearchConfig, match_descriptors
from lookaround.represent.registry import build_representation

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


def summary(translation: list[float], distance: list[float]) -> str:
    """The drift and the distance error of ``stretches``, in per cent."""
    return (
        f"{len(translation)} stretches of {', '.join(f'{x:g}' for x in LENGTHS)} m: "
        f"translational drift mean {100 * np.mean(translation):.2f} %, median "
        f"{100 * np.median(translation):.2f} %; distance travelled error mean "
        f"{100 * np.mean(distance):.3f} %"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("experiment", nargs="?", default="experiments/demo.toml")
    parser.add_argument(
        "--scan-odometry", type=int, default=0, metavar="K",
        help="also estimate odometry from the scans of the first K days",
    )  # fmt: skip
    args = parser.parse_args()
    days = open_traversals(load_experiment(args.experiment).dataset)
    translation, distance = [], []
    for day in days:
        t, d = drift(day.poses, day.odometry_poses())
        translation += t
        distance += d
        print(f"{day.name}: {steps(day.poses)}")
    print(f"simulated odometry, {len(days)} days, {summary(translation, distance)}")
    translation, distance = [], []
    chosen = days[: args.scan_odometry]
    if not chosen:
        return
    represent = build_representation("raw-polar", range_resolution=chosen[0].range_resolution)
    descriptors, scan_odometry = [], []
    for day in chosen:
        embedded: list[np.ndarray] = []

        def scans(day=day, embedded=embedded):
            for i in range(len(day)):
                scan = day.scan(i)
                embedded.append(represent.embed(scan[None])[0])
                yield scan, day.azimuths(i)

        start = time.perf_counter()
        estimated = estimate_poses(scans(), day.range_resolution)
        seconds = time.perf_counter() - start
        descriptors.append(np.array(embedded))
        scan_odometry.append(travelled(estimated))
        t, d = drift(day.poses, estimated)
        translation += t
        distance += d
        print(f"{day.name}: scan odometry {1e3 * seconds / len(day):.1f} ms a scan "
              f"(forming and embedding it included), {summary(t, d)}")  # fmt: skip
    print(f"scan odometry, {len(chosen)} days, {summary(translation, distance)}")
    spaced, constant = SearchConfig(W=20, R=10), SearchConfig(W=40, R=20)
    xy = [day.poses[:, :2] for day in chosen]
    for k in range(1, len(chosen)):
        auc = {}
        for name, odometry in (
            ("simulated odometry", [travelled(chosen[0].odometry_poses()),
                                    travelled(chosen[k].odometry_poses())]),
            ("scan odometry", [scan_odometry[0], scan_odometry[k]]),
        ):  # fmt: skip
            m = match_descriptors(descriptors[0], descriptors[k], spaced, search="lay-spaced",
                                  odometry=(odometry[0], odometry[1]))  # fmt: skip
            auc[name] = evaluate_matches(m, xy[0], xy[k]).summary.auc
        m = match_descriptors(descriptors[0], descriptors[k], constant, search="lay")
        auc["constant speed LAY"] = evaluate_matches(m, xy[0], xy[k]).summary.auc
        print(f"{chosen[k].name} against {chosen[0].name}, raw polar, AUC: LAY-spaced "
              + ", ".join(f"{v:.3f} ({name})" for name, v in auc.items()))  # fmt: skip
    if ROUTES.is_dir():
        for route in sorted(ROUTES.glob("*.txt.gz")):
            print(f"{route.name[:19]}: {steps(open_sequence(route).poses)}")


if __name__ == "__main__":
    main()
