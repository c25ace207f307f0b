"""The built-in demos.

- :func:`run_experiment_demo` (``lookaround demo``): the paper's experiment on the radar
  simulator, from simulation and training to Table II and the report.
- :func:`run_demo` (``lookaround demo --synthetic``): every search on a synthetic map/query
  pair of descriptors with a reversed stretch (:mod:`lookaround.sim.synthetic`), in seconds.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from lookaround.core.io import atomic_path, save_json
from lookaround.evaluate import (
    DEFAULT_RADIUS,
    Evaluation,
    PRSummary,
    evaluate_ball_search,
    evaluate_matches,
)
from lookaround.match import SearchSettings, difference_matrix, save_matches, search_difference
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
    settings = SearchSettings(W=W, R=R, rwindow=R)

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
        step(f"{name}: contrast enhancement (R={R}) and sequence search (W={W}, "
             f"direction={direction})")  # fmt: skip
        matches = search_difference(D, settings.replace(direction=direction))
        files.append(save_matches(matches, out / f"matches_{search}.csv"))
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


def demo_experiment(quick: bool = False, seed: int = 0) -> ExperimentConfig:
    """The experiment :func:`run_experiment_demo` runs: the paper's protocol on the
    simulator.

    Full: the Oxford-like default route (:class:`lookaround.sim.RouteConfig`, about 3.3 km,
    every day the same way round with stretches retraced the other way) driven on 9 days;
    the last two are reserved for training, the first is the map, one query tunes R and W
    and five are final. The route is split by place: the test region is the 900 m of the
    map with the most opposite-direction driving, a 300 m valid region lies beyond a
    15 m buffer, the rest trains. Vanilla and kRadar (width 0.125, input 96 x 64,
    d = 1024) are trained on the train region of the two reserved days and chosen on
    the valid region; raw polar and Cartesian scans (patch-normalised), FFT-VLAD and Scan
    Context are the baselines; NN, SeqSLAM and LAY search every test scan at 4 Hz, stops
    included, as the paper does (no ``min_spacing``: thinning by ground truth would
    drop the stops, which SeqSLAM's constant-speed search cannot follow). Quick: a
    3 x 3-block city, a route of 8 edges, 5 days (1 tuning and 1 final query), a 400 m
    test region, one epoch.
    """
    from lookaround.experiment.config import (
        ExperimentConfig,
        Grid,
        RepresentationSpec,
        SimulatedDataset,
        Split,
        TrainingOptions,
    )
    from lookaround.sim import CityConfig, RouteConfig, SimulationConfig

    n_days = 5 if quick else 9
    simulation = SimulationConfig(
        seed=seed,
        n_days=n_days,
        **(
            {"city": CityConfig(blocks_x=3, blocks_y=3),
             "route": RouteConfig(n_edges=8, retrace_edges=2)}
            if quick else {}
        ),
    )  # fmt: skip
    training = TrainingOptions(
        net=(("width", 0.125), ("input_size", (96, 64)), ("descriptor_size", 1024)),
        train=(("epochs", 1 if quick else 6), ("batches_per_epoch", 6 if quick else 20),
               ("kmeans_scans", 64), ("lr", 3e-4), ("seed", seed)),
    )  # fmt: skip
    return ExperimentConfig(
        dataset=SimulatedDataset(simulation),
        split=Split(
            by="place",
            test_length=400.0 if quick else 900.0,
            valid_length=100.0 if quick else 300.0,
        ),  # fmt: skip
        training=(n_days - 2, n_days - 1),
        representations=(
            RepresentationSpec("raw-polar"),
            RepresentationSpec("raw-cartesian"),
            RepresentationSpec("fft-vlad"),
            RepresentationSpec("scan-context"),
            RepresentationSpec("vanilla"),
            RepresentationSpec("kradar"),
        ),
        grid=Grid(R=(10, 20) if quick else (10, 20, 40), W=(20,) if quick else (20, 40, 60)),
        train=training,
        tuning_pairs=1,
        seed=seed,
    )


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
    step(f"running the experiment ({experiment.dataset.n_traversals} simulated days, "
         "training included) on a local Dask cluster")  # fmt: skip
    results = run_experiment(experiment, Path(out_dir) / "experiment", progress=task_progress)
    return ExperimentDemoResult(
        results.files["table2"].read_text(), results.files["report"],
        {name: Path(trained.checkpoint) for name, trained in results.trained.items()},
    )  # fmt: skip
