"""Per-day AUC of the constant-speed and the speed-following searches on a demo run's
descriptors, at one grid point (not the run's tuned one): map day 0, the days given.

Run: python benchmarks/follow_days.py RUN_FOLDER REPRESENTATION DAYS [R W]
e.g. python benchmarks/follow_days.py runs/demo kradar 1,2,3,4 20 60
(RUN_FOLDER is a finished or partial `lookaround run experiments/demo.toml` output).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

from lookaround.evaluate import evaluate_matches
from lookaround.experiment import load_experiment
from lookaround.experiment.split import map_places, select_portions
from lookaround.experiment.tasks import load_rows, search_segments
from lookaround.experiment.traversals import open_traversals
from lookaround.match import SearchConfig, difference_matrix, enhance_contrast
from lookaround.match.pipeline import search_follow
from lookaround.represent.registry import build_representation


def representation_key(run: Path, config, name: str, range_resolution: float) -> str:
    """The key of representation ``name`` as the run embedded it: with the checkpoint the
    run chose where it trained the network (the shipped weights share the variant's
    name, so the key tells them apart)."""
    (spec,) = [s for s in config.representations if s.name == name]
    trained = json.loads((run / "config.json").read_text())["training"]
    if name in trained:
        spec = dataclasses.replace(spec, checkpoint=trained[name]["checkpoint"])
    return build_representation(spec, range_resolution=range_resolution).key


def descriptors(run: Path, day: int, key: str) -> str:
    """The run's cached descriptor file of one day and representation key."""
    (path,) = (run / "embeddings").glob(f"sim-seed0-day{day:02d}.{key}.*.npy")
    return str(path)


def main() -> None:
    run, representation, days = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
    R, W = (int(sys.argv[4]), int(sys.argv[5])) if len(sys.argv) > 5 else (20, 60)
    config = load_experiment(Path(__file__).resolve().parents[1] / "experiments/demo.toml")
    sequences = open_traversals(config.dataset)
    queries = [int(d) for d in days.split(",")]
    portions = select_portions(config, sequences, 0, queries, map_places(config, sequences, 0))
    m = portions[0]
    key = representation_key(run, config, representation, sequences[0].range_resolution)
    for day in queries:
        q = portions[day]
        D = difference_matrix(
            load_rows(descriptors(run, 0, key), m.runs),
            load_rows(descriptors(run, day, key), q.runs),
        )
        DD = enhance_contrast(D, R=R)
        line = [f"{representation} day {day} ({D.shape[1]} scans), R={R} W={W}:"]
        for name, direction in (("SeqSLAM", "forward"), ("LAY", "both")):
            s = SearchConfig(R=R, W=W, direction=direction)
            for label, matrix, run_search in (
                (name, DD, None),
                (f"{name}-follow", D, search_follow),
            ):
                start = time.perf_counter()
                if run_search is None:
                    matches = search_segments(matrix, s, q.segments)
                else:
                    matches = search_segments(matrix, s, q.segments, run_search)
                took = time.perf_counter() - start
                auc = evaluate_matches(matches, m.xy, q.xy, config.radius).summary.auc
                line.append(f"{label} AUC {auc:.3f} ({took:.1f} s)")
        print("  ".join(line), flush=True)


if __name__ == "__main__":
    main()
