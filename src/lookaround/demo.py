"""The built-in demo: every search on a synthetic map/query pair with a reversed stretch.

Until the radar simulator and the networks land, the descriptors are synthetic (see
:mod:`lookaround.synthetic`); the matching and evaluation are the real pipeline.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from lookaround.evaluate import (
    DEFAULT_RADIUS,
    Evaluation,
    PRSummary,
    evaluate_ball_search,
    evaluate_matches,
)
from lookaround.io import atomic_path, save_json, save_matches
from lookaround.match import (
    difference_matrix,
    enhance_contrast,
    nearest_neighbour,
    sequence_search,
)
from lookaround.report import metrics_table, new_figure, plot_pr_curves, save_figure
from lookaround.synthetic import synthetic_pair

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoResult:
    """Summaries per method and the files written."""

    summaries: dict[str, PRSummary]
    table: str
    files: list[Path]


def run_demo(
    out_dir: str | os.PathLike,
    n_scans: int = 2000,
    seed: int = 0,
    W: int = 40,
    R: int = 10,
    radius: float = DEFAULT_RADIUS,
    progress: Callable[[str], None] | None = None,
) -> DemoResult:
    """Simulate a pair, match it with NN, SeqSLAM and LAY, evaluate and write a report.

    Writes ``metrics.json``, ``table.md``, ``pr_curves.png`` and one matches CSV per
    sequence search into ``out_dir``.
    """
    step = progress or (lambda message: log.info(message))
    out = Path(out_dir)
    step(f"simulating {n_scans} map and {n_scans} query descriptors (seed {seed})")
    pair = synthetic_pair(n_scans, seed=seed)
    step("difference matrix and contrast enhancement")
    D = difference_matrix(pair.map_desc, pair.query_desc)
    DD = enhance_contrast(D, R=R)

    evaluations: dict[str, Evaluation] = {}
    files: list[Path] = []
    step("nearest-neighbour baselines")
    evaluations["NN top-1"] = evaluate_matches(
        nearest_neighbour(D), pair.map_xy, pair.query_xy, radius
    )
    evaluations["NN ball search"] = evaluate_ball_search(D, pair.map_xy, pair.query_xy, radius)
    for name, direction in (("SeqSLAM", "forward"), ("LAY", "both")):
        step(f"{name}: sequence search (W={W}, direction={direction})")
        matches = sequence_search(DD, W=W, rwindow=R, direction=direction)
        files.append(save_matches(matches, out / f"matches_{name.lower()}.csv"))
        evaluations[name] = evaluate_matches(matches, pair.map_xy, pair.query_xy, radius)

    summaries = {name: e.summary for name, e in evaluations.items()}
    table = metrics_table(summaries)
    step("writing the report")
    config = {"n_scans": n_scans, "seed": seed, "W": W, "R": R, "radius": radius}
    files.append(
        save_json(
            {"config": config, "metrics": {k: s.to_dict() for k, s in summaries.items()}},
            out / "metrics.json",
        )
    )
    with atomic_path(out / "table.md") as tmp:
        tmp.write_text(table + "\n")
    files.append(out / "table.md")
    fig, ax = new_figure()
    plot_pr_curves(ax, {name: e.curve for name, e in evaluations.items()})
    ax.set_title(f"synthetic pair, {n_scans} scans, {radius:g} m ground truth")
    files.append(save_figure(fig, out / "pr_curves.png"))
    return DemoResult(summaries=summaries, table=table, files=files)
