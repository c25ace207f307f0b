"""Do the demo's networks learn? Held-out test-place recall at epoch 0 and at the chosen epoch.

Trains vanilla and kRadar exactly as the demo's experiment does (its file, its split, its
``[training]`` budget, :func:`lookaround.experiment.training.train_networks`: train rows
of the reserved days, validation recall@1 within ``validation_radius`` on all their valid
rows, a trained epoch chosen only when it beats epoch 0 by more than the standard error of
that gain), then scores
nearest-neighbour search on the *test places* (the map's test rows against every query
day's, places no network saw) for each network's epoch 0 (``start.safetensors``) and its
chosen checkpoint, beside the experiment's raw and training-free representations and
the shipped networks (``kradar-pretrained``, ``vanilla-pretrained``) it names:

- R@1: share of queries with a map scan within the radius whose nearest map descriptor
  is within it;
- R@P80: recall at 80 % precision of the top-1 matches ranked by descriptor distance
  (it equals R@1 when R@1 >= 0.8 and every query has a true match);
- rev. R@1: over the reverse-revisit queries (a map scan within the radius driven the
  other way), the share whose top match is such a scan;
- opp. R@1: over the same queries, the share whose nearest map scan *among those driven
  the other way* is within the radius: what rotation invariance buys.

Intervals: 95 % block-bootstrap intervals over queries (blocks of 20 consecutive queries of
one day, resampled, 1000 times); ``gain`` rows give the paired interval of the chosen
checkpoint minus epoch 0 on the same resamples. Prints the history of each network too.

Run: python benchmarks/bench_training.py [--experiment experiments/demo.toml]
     [--set training.epochs=8 ...] [--queries 6] [--out DIR]

The networks train with the experiment file's ``[training]`` section (the demo's preset by
default); ``--set`` overrides one key of it.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import tomllib
import torch

from lookaround.evaluate.reverse import opposed_headings, opposite_matches
from lookaround.experiment import parse_experiment
from lookaround.experiment.protocol import choose_map, query_traversals
from lookaround.experiment.split import select_portions
from lookaround.experiment.training import train_networks
from lookaround.experiment.traversals import open_traversals
from lookaround.represent import NetworkRepresentation, load_model
from lookaround.represent.registry import NETWORKS, REPRESENTATIONS, build_representation
from lookaround.represent.training import START

ROOT = Path(__file__).resolve().parents[1]
BLOCK = 20
RESAMPLES = 1000
METRICS = ("R@1", "R@P80", "rev. R@1", "opp. R@1")


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "demo.toml")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key of the file, e.g. training.lr=1e-4 (TOML value)",
    )
    parser.add_argument(
        "--queries",
        type=int,
        default=None,
        help="score only the first N query days (default: all)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="training folder, reused when rerun (default: a temporary one)",
    )
    return parser.parse_args()


def load(path: Path, overrides: list[str]):
    """The experiment of ``path`` with ``section.key=value`` overrides applied."""
    data = tomllib.loads(path.read_text())
    for item in overrides:
        key, _, value = item.partition("=")
        *sections, name = key.strip().split(".")
        table = data
        for section in sections:
            table = table.setdefault(section, {})
        table[name] = tomllib.loads(f"v = {value}")["v"]
    return parse_experiment(data, path.parent)


def top_matches(map_desc: np.ndarray, query_desc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(n_map, n_query)`` Euclidean distances and the nearest map row per query."""
    D = torch.cdist(torch.from_numpy(map_desc), torch.from_numpy(query_desc)).numpy()
    return D, D.argmin(axis=0)


def query_outcomes(D, top, map_xy, map_heading, query_xy, query_heading, radius):
    """Per-query arrays for the metrics of one map/query pair."""
    columns = np.arange(D.shape[1])
    true = np.hypot(*(query_xy[None] - map_xy[:, None]).transpose(2, 0, 1))
    opposite = opposite_matches(map_xy, map_heading, query_xy, query_heading, radius)
    other_way = opposed_headings(map_heading, query_heading)
    top_other = np.where(other_way, D, np.inf).argmin(axis=0)
    return {
        "score": D[top, columns],
        "correct": true[top, columns] <= radius,
        "has": (true <= radius).any(axis=0),
        "reverse": opposite.any(axis=0),
        "reverse_hit": opposite[top, columns],
        "other_way_hit": true[top_other, columns] <= radius,
    }


def recall_at_precision(score, correct, n_positive, precision=0.8) -> float:
    order = np.argsort(score, kind="stable")
    tp = np.cumsum(correct[order])
    ok = tp / np.arange(1, len(tp) + 1) >= precision
    return float((tp[ok] / n_positive).max()) if ok.any() and n_positive else 0.0


def metrics(q: dict[str, np.ndarray], index: np.ndarray) -> np.ndarray:
    has, rev = q["has"][index], q["reverse"][index]
    return np.array([
        q["correct"][index][has].mean(),
        recall_at_precision(q["score"][index], q["correct"][index], int(has.sum())),
        q["reverse_hit"][index][rev].mean() if rev.any() else math.nan,
        q["other_way_hit"][index][rev].mean() if rev.any() else math.nan,
    ])  # fmt: skip


def main() -> None:
    args = parse_args()
    start = time.perf_counter()
    config = load(args.experiment, args.set)
    sequences = open_traversals(config.dataset)
    map_index = choose_map(len(sequences), config.training, config.map)
    queries = query_traversals(len(sequences), config.training, map_index)[: args.queries]
    tests = select_portions(config, sequences, map_index, queries)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        trained = train_networks(config, sequences, tests, folder / "training")
        trained_s = time.perf_counter() - start
        reps: dict[str, object] = {}
        resolution = sequences[map_index].range_resolution
        for spec in config.representations:
            if spec.name in trained:
                t = trained[spec.name]
                reps[f"{spec.name} epoch 0"] = NetworkRepresentation(
                    load_model(t.checkpoint.parent / START)
                )
                reps[f"{spec.name} epoch {t.epoch} (chosen)"] = NetworkRepresentation(
                    load_model(t.checkpoint))  # fmt: skip
            elif spec.name not in NETWORKS or REPRESENTATIONS[spec.name].pretrained:
                rep = build_representation(spec, range_resolution=resolution)
                if REPRESENTATIONS[spec.name].needs_fitting:
                    rep = rep.fit(sequences[map_index], seed=spec.seed)
                reps[spec.name] = rep
        # every test scan is formed once and embedded by every representation
        desc = {name: {} for name in reps}
        for index, portion in tests.items():
            rows = portion.rows
            parts = {name: [] for name in reps}
            for top in range(0, len(rows), 64):
                scans = np.stack([sequences[index].scan(int(r)) for r in rows[top : top + 64]])
                for name, rep in reps.items():
                    parts[name].append(rep.embed(scans).astype(np.float32))
            for name in reps:
                desc[name][index] = np.concatenate(parts[name])
        outcomes = {}
        for name in reps:
            pairs = []
            for q in queries:
                D, top = top_matches(desc[name][map_index], desc[name][q])
                m, qp = tests[map_index], tests[q]
                pairs.append(query_outcomes(D, top, m.xy, m.heading, qp.xy, qp.heading,
                                            config.radius))  # fmt: skip
            outcomes[name] = {k: np.concatenate([p[k] for p in pairs]) for k in pairs[0]}
        sizes = [len(tests[q].rows) for q in queries]
        blocks = np.concatenate([
            offset + np.arange(n) // BLOCK
            for offset, n in zip(np.cumsum([0] + [-(-n // BLOCK) for n in sizes[:-1]]), sizes,
                                 strict=True)
        ])  # fmt: skip
        members = [np.flatnonzero(blocks == b) for b in range(blocks.max() + 1)]
        rng = np.random.default_rng(0)
        samples = [np.concatenate([members[b] for b in rng.integers(0, len(members),
                                                                    len(members))])
                   for _ in range(RESAMPLES)]  # fmt: skip
        boot = {name: np.array([metrics(q, s) for s in samples]) for name, q in outcomes.items()}
        point = {name: metrics(q, np.arange(len(blocks))) for name, q in outcomes.items()}

        n_rev = int(next(iter(outcomes.values()))["reverse"].sum())
        print(
            f"{args.experiment.name} {' '.join(args.set)}: test places of map traversal "
            f"{map_index} against query traversals {queries}: {len(blocks)} queries "
            f"({n_rev} reverse revisits), radius {config.radius:g} m; 95 % block-bootstrap "
            f"intervals ({BLOCK} consecutive queries a block, {RESAMPLES} resamples)"
        )
        print(f"{'representation':32s}" + "".join(f"{m:>22s}" for m in METRICS))

        def line(label: str, values: np.ndarray, samples_: np.ndarray) -> str:
            lo, hi = np.nanpercentile(samples_, [2.5, 97.5], axis=0)
            return f"{label:32s}" + "".join(
                f"{v:8.3f} [{a:5.3f}, {b:5.3f}]" if not math.isnan(v) else f"{'-':>22s}"
                for v, a, b in zip(values, lo, hi, strict=True))  # fmt: skip

        for name in reps:
            print(line(name, point[name], boot[name]))
        for net, t in trained.items():
            first, chosen = f"{net} epoch 0", f"{net} epoch {t.epoch} (chosen)"
            print(line(f"{net} gain (chosen - epoch 0)", point[chosen] - point[first],
                       boot[chosen] - boot[first]))  # fmt: skip
        for net, t in trained.items():
            history = (t.checkpoint.parent / "history.csv").read_text().strip().splitlines()
            print(
                f"\n{net}: chosen epoch {t.epoch} of {t.epochs}; validation recall@1 "
                f"{t.start_recall_at_1:.3f} at epoch 0, {t.val_recall_at_1:.3f} chosen "
                f"(gain SE {t.val_gain_se:.3f}) over {t.n_valid} valid scans"
            )
            print("  " + "\n  ".join(history))
    print(
        f"\ntraining {trained_s:.0f} s, all {time.perf_counter() - start:.0f} s "
        f"({torch.get_num_threads()} threads)"
    )


if __name__ == "__main__":
    main()
