"""The built-in demos.

- :func:`run_experiment_demo` (``lookaround demo``): the paper's experiment on the radar
  simulator, from simulation and training to Table II and the report.
- :func:`run_demo` (``lookaround demo --synthetic``): every search on a synthetic map/query
  pair of descriptors with a reversed stretch (:mod:`lookaround.sim.synthetic`), in seconds.
"""

from __future__ import annotations

import importlib.resources
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path, save_json
from lookaround.evaluate import (
    DEFAULT_RADIUS,
    Evaluation,
    PRSummary,
    evaluate_ball_search,
    evaluate_matches,
)
from lookaround.match import SearchConfig, difference_matrix, save_matches, search_difference
from lookaround.match.registry import SEQUENCE_SEARCHES, search_direction
from lookaround.report import metrics_table, new_figure, plot_pr_curves, save_figure
from lookaround.report.names import display_name
from lookaround.sim.synthetic import synthetic_pair

if TYPE_CHECKING:
    from lookaround.experiment.config import ExperimentConfig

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
    step("difference matrix")
    D = difference_matrix(pair.map_desc, pair.query_desc)
    settings = SearchConfig(W=W, R=R, rwindow=R)

    evaluations: dict[str, Evaluation] = {}
    files: list[Path] = []
    step("nearest-neighbour baselines")
    nn = display_name("nn")
    evaluations[f"{nn} top-1"] = evaluate_matches(
        search_difference(D, None), pair.map_xy, pair.query_xy, radius
    )
    evaluations[f"{nn} ball search"] = evaluate_ball_search(D, pair.map_xy, pair.query_xy, radius)
    for search in SEQUENCE_SEARCHES:
        name, direction = display_name(search), search_direction(search)
        step(
            f"{name}: contrast enhancement (R={R}) and sequence search (W={W}, "
            f"direction={direction})"
        )
        matches = search_difference(D, settings.replace(direction=direction))
        files.append(save_matches(matches, out / f"matches_{search}.csv", n_map=len(D)))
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


@dataclass(frozen=True)
class ExperimentDemoResult:
    """Table II of the simulated experiment and where its outputs are."""

    table: str
    report: Path
    checkpoints: dict[str, Path]


PRESETS = {False: "demo.toml", True: "demo-quick.toml"}
"""The experiment files ``lookaround demo`` runs (``--quick``: True), in ``experiments/``,
installed as the package ``lookaround.presets``."""


def preset_path(name: str) -> Path:
    """The installed experiment preset ``name`` (``"demo.toml"``); InputError if there is no
    such preset."""
    path = Path(str(importlib.resources.files("lookaround.presets") / name))
    if not path.is_file():
        raise InputError(f"no experiment preset named {name!r} (looked in {path.parent})")
    return path


def demo_experiment(quick: bool = False, seed: int = 0) -> ExperimentConfig:
    """The experiment :func:`run_experiment_demo` runs: ``experiments/demo.toml``
    (``demo-quick.toml`` if ``quick``) with every seed set to ``seed``
    (:meth:`~lookaround.experiment.config.ExperimentConfig.with_seed`)."""
    from lookaround.experiment.config import load_experiment

    return load_experiment(preset_path(PRESETS[quick])).with_seed(seed)


def run_experiment_demo(
    out_dir: str | os.PathLike,
    quick: bool = False,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    task_progress: Callable[[str, int, int], None] | None = None,
) -> ExperimentDemoResult:
    """The paper's experiment on the built-in simulator, end to end
    (:func:`demo_experiment`): simulation, training on the train region of the reserved
    days, the teach-and-repeat evaluation on the test region, Tables I-II, the figures and
    the report with the verdicts, all in ``out_dir/experiment`` and cached there, so a
    rerun reuses it. ``progress`` gets a message per stage, ``task_progress``
    ``(stage, done, total)`` while the experiment's tasks finish.
    """
    from lookaround.experiment import run_experiment

    step = progress or (lambda message: log.info(message))
    experiment = demo_experiment(quick, seed)
    step(
        f"running the experiment ({experiment.dataset.n_traversals} simulated days, "
        "training included) on a local Dask cluster"
    )
    results = run_experiment(experiment, Path(out_dir) / "experiment", progress=task_progress)
    return ExperimentDemoResult(
        results.files["table2"].read_text(),
        results.files["report"],
        {name: Path(trained.checkpoint) for name, trained in results.trained.items()},
    )
