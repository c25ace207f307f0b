"""The experiment runner: embed, grid-search R and W on the tuning pairs, evaluate the rest.

Stages and their caches under ``out_dir``:

- ``training/``: with a ``[training]`` section, each network without a checkpoint trained
  on the reserved traversals' train rows, chosen on their valid rows
  (:mod:`lookaround.experiment.training`), before anything is embedded.
- ``embeddings/``: descriptors of the map and query traversals per representation, only
  their test rows filled (:func:`lookaround.represent.embed.embed_rows`: each scan formed once for
  every representation; a rerun with more rows computes only those).
- ``tasks/<hash>.json``: one file per evaluation task (representation, search, pair, grid
  point), named by a hash of everything the result depends on (descriptor files, rows,
  positions, search settings, radius). A rerun loads finished tasks instead of computing.

The traversals and their test portions are :mod:`lookaround.experiment.traversals`; the
Dask tasks and their cache :mod:`lookaround.experiment.tasks`: the evaluation tasks of one
(representation, map/query pair) run as one Dask task, which computes the pair's
difference matrix once and each enhanced matrix once per R. Tasks run on
dask.distributed: a :class:`~distributed.LocalCluster` of two one-thread worker processes
unless a :class:`~distributed.Client` or a scheduler address is given.

``out_dir`` carries the marker of a ``run`` output folder (:mod:`lookaround.data.outputs`): a
non-empty folder without it is refused unless ``force``.

Outputs: ``config.json`` (resolved config, command line, traversal roles),
``pairs.csv`` (final per-pair metrics, Recall@N and the reverse-revisit metrics),
``grid.csv`` (every tuning task), ``table1.*``, ``table2.*`` (with Recall@N and
reverse-revisit columns), ``table2_paper.*``, ``figures/`` and ``report.md``.
"""

from __future__ import annotations

import csv
import functools
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
from distributed import Client

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path, save_json
from lookaround.data.outputs import claim_output_folder
from lookaround.evaluate import (
    RECALL_NS,
    Coverage,
    GridChoice,
    PRSummary,
    ReverseRevisits,
    select_grid_points,
)
from lookaround.experiment.config import ExperimentConfig, Split
from lookaround.experiment.pair_figures import write_pair_figures
from lookaround.experiment.protocol import (
    choose_map,
    choose_tuning_pairs,
    final_pairs,
    query_traversals,
)
from lookaround.experiment.split import (
    Places,
    TraversalPortion,
    map_places,
    select_portions,
)
from lookaround.experiment.tasks import (
    EvaluationTask,
    Progress,
    TaskCache,
    TaskResult,
    check_scheduler_address,
    connect,
    coverage_from_record,
    embed_all,
    reverse_from_record,
)
from lookaround.experiment.training import (
    TrainedNetwork,
    network_notes,
    train_networks,
    with_checkpoints,
)
from lookaround.experiment.traversals import (
    load_rows,
    open_traversals,
)
from lookaround.match.registry import (
    SEARCHES,
    is_sequence_search,
    is_spaced_search,
    search_direction,
)
from lookaround.match.spacing import keyframes
from lookaround.report import (
    average_coverage,
    average_recalls,
    average_reverse,
    average_summaries,
    write_report,
)
from lookaround.represent.embed import descriptor_distance

_METRICS = tuple(f.name for f in fields(PRSummary))

Key = tuple[str, str, int, int | None, int | None]
"""An evaluation: (representation, search, query traversal, R, W); R and W None for NN."""


@dataclass(frozen=True)
class PairResult:
    """Metrics of one (representation, search) on one map/query pair.

    Attributes:
        query: the query traversal's index; ``query_name`` its name.
        role: ``"tuning"`` (grid search) or ``"final"`` (the reported numbers).
        R, W: the grid point in scans; None for NN.
        summary: the PR summary.
        recall: ``{N: Recall@N}``; every N of :data:`~lookaround.evaluate.RECALL_NS` for NN,
            only N = 1 (of the top match) for a sequence search.
        reverse: the reverse-revisit recall and AUC (:mod:`lookaround.evaluate.reverse`).
        coverage: the share of query scans matched and the precision of those
            (:class:`~lookaround.evaluate.Coverage`; NN: of its top-1 match).
    """

    representation: str
    search: str
    query: int
    query_name: str
    role: str
    R: int | None
    W: int | None
    summary: PRSummary
    recall: Mapping[int, float]
    reverse: ReverseRevisits
    coverage: Coverage


@dataclass(frozen=True)
class Results:
    """What :func:`run_experiment` produced.

    Attributes:
        rows: Table II, mean final summary per (representation, search).
        recall: Table II's extra columns, mean final ``{N: Recall@N}`` per row.
        reverse: Table II's reverse-revisit columns, per row the means over the final
            pairs that have reverse-revisit queries (:func:`lookaround.report.average_reverse`).
        coverage: Table II's coverage columns, per row the mean coverage and precision of
            the matched scans (:func:`lookaround.report.average_coverage`).
        choices: Table I, the chosen (R, W) per (representation, sequence search).
        pairs: every evaluated pair, tuning and final.
        map_index: the map traversal; ``tuning`` and ``final`` the query traversals.
        n_tasks: evaluation tasks in the run; ``n_cached`` of them loaded from disk.
        files: output files by name (``"report"``, ``"pairs"``, ...).
        trained: the networks the experiment trained (or reused from its training cache).
    """

    rows: dict[tuple[str, str], PRSummary]
    recall: dict[tuple[str, str], dict[int, float]]
    reverse: dict[tuple[str, str], ReverseRevisits]
    coverage: dict[tuple[str, str], Coverage]
    choices: dict[tuple[str, str], GridChoice]
    pairs: tuple[PairResult, ...]
    map_index: int
    tuning: tuple[int, ...]
    final: tuple[int, ...]
    n_tasks: int
    n_cached: int
    files: dict[str, Path]
    trained: Mapping[str, TrainedNetwork] = field(default_factory=dict)


def run_experiment(
    config: ExperimentConfig,
    out_dir: str | os.PathLike,
    client: Client | str | None = None,
    *,
    command_line: Sequence[str] | None = None,
    n_workers: int = 2,
    progress: Progress | None = None,
    force: bool = False,
) -> Results:
    """Run the teach-and-repeat experiment and write its outputs into ``out_dir``.

    Args:
        config: the experiment (:func:`lookaround.experiment.load_experiment`).
        out_dir: output folder; caches under it make a rerun resume.
        client: a dask Client, a scheduler address, or None for a local cluster of
            ``n_workers`` one-thread processes.
        command_line: recorded in ``config.json``.
        progress: called as ``progress(stage, done, total)`` while tasks finish.
        force: write into a non-empty ``out_dir`` that is not a ``run`` output folder
            (:func:`lookaround.data.outputs.claim_output_folder`).
    """
    if isinstance(client, str):
        check_scheduler_address(client)  # before any work
    out = claim_output_folder(out_dir, "run", force=force)
    sequences = open_traversals(config.dataset)
    n = len(sequences)
    map_index = choose_map(n, config.training, config.map)
    queries = query_traversals(n, config.training, map_index)
    tuning = choose_tuning_pairs(queries, config.tuning_pairs, config.seed)
    final = final_pairs(queries, tuning)
    places = map_places(config, sequences, map_index) if config.split.by == "place" else None
    traversals = select_portions(config, sequences, map_index, queries, places)
    check_inputs(config, traversals, map_index)
    trained = train_networks(config, sequences, traversals, out / "training", progress)
    save_json(
        {
            "config": config.to_dict(),
            "command_line": list(command_line) if command_line is not None else None,
            "map": {"index": map_index, "name": traversals[map_index].name},
            "tuning": [{"index": q, "name": traversals[q].name} for q in tuning],
            "final": [{"index": q, "name": traversals[q].name} for q in final],
            "test_rows": {t.name: [list(r) for r in t.runs] for t in traversals.values()},
            "test_segments": {t.name: list(t.segments) for t in traversals.values()},
            "places": None if places is None else places.to_dict(),
            "training": {name: t.to_dict() for name, t in trained.items()},
        },
        out / "config.json",
    )
    with connect(client, n_workers) as dask:
        specs = with_checkpoints(config.representations, trained)
        descriptors = embed_all(
            dask,
            config.dataset,
            specs,
            list(traversals),
            out / "embeddings",
            progress,
            map_index=map_index,
            rows={i: t.runs for i, t in traversals.items()},
        )
        cache = TaskCache(dask, out / "tasks", progress)
        evaluate = functools.partial(
            _evaluate,
            cache,
            config=config,
            traversals=traversals,
            map_index=map_index,
            descriptors=descriptors,
        )
        grid = evaluate("tuning", _grid_keys(config, tuning))
        choices = choose_grid_points(grid)
        finals = evaluate("final", _final_keys(config, final, choices))
    per_row: dict[tuple[str, str], list[PairResult]] = {}
    for pair in finals:
        per_row.setdefault((pair.representation, pair.search), []).append(pair)
    rows = average_summaries({key: [p.summary for p in ps] for key, ps in per_row.items()})
    recall = average_recalls({key: [p.recall for p in ps] for key, ps in per_row.items()})
    reverse = average_reverse({key: [p.reverse for p in ps] for key, ps in per_row.items()})
    coverage = average_coverage({key: [p.coverage for p in ps] for key, ps in per_row.items()})
    figures = _figures(out, config, traversals, map_index, final[0], descriptors, choices)
    files = {
        "config": out / "config.json",
        "pairs": _write_pairs(out / "pairs.csv", finals),
        "grid": _write_pairs(out / "grid.csv", grid),
        "report": write_report(
            out,
            rows,
            choices or None,
            figures=figures,
            notes=_notes(config, traversals, map_index, tuning, final, trained, places),
            recall=recall,
            pairs=finals,
            reverse=reverse,
            coverage=coverage,
        ),
        "table2": out / "table2.md",
    }
    if choices:
        files["table1"] = out / "table1.md"
    return Results(
        rows=rows,
        recall=recall,
        reverse=reverse,
        coverage=coverage,
        choices=choices,
        pairs=(*grid, *finals),
        map_index=map_index,
        tuning=tuple(tuning),
        final=tuple(final),
        n_tasks=cache.n_tasks,
        n_cached=cache.n_cached,
        files=files,
        trained=trained,
    )


def check_inputs(
    config: ExperimentConfig, traversals: Mapping[int, TraversalPortion], map_index: int
) -> None:
    """Before any task runs: InputError naming the key unless every trained checkpoint
    exists and every grid point (R, W) fits the map's test rows and the longest segment of
    each query's (:meth:`lookaround.match.SearchConfig.check_fits`), and, with a spaced
    search, the map's keyframes."""
    for spec in config.representations:
        if spec.checkpoint is not None and not os.path.isfile(spec.checkpoint):
            raise InputError(
                f"representations: checkpoint of {spec.name} not found: {spec.checkpoint}"
            )
    if not any(is_sequence_search(search) for search in config.searches):
        return
    base = config.search
    n_map = len(traversals[map_index].xy)
    n_query = min(
        max(np.diff([*t.segments, len(t.xy)])) for i, t in traversals.items() if i != map_index
    )
    where = "grid"
    if config.stride > 1:
        where += f", with stride = {config.stride} keeping {n_map} test rows of the map"
    for R in config.grid.R:
        for W in config.grid.W:
            base.replace(R=R, W=W).check_fits(n_map, n_query, where=where)
    travelled = traversals[map_index].travelled
    if travelled is not None and any(is_spaced_search(s) for s in config.searches):
        n_keys = len(keyframes(travelled, base.spacing).rows)
        where = f"grid, for the spaced searches (the map's {n_keys} keyframes every "
        where += f"{base.spacing:g} m)"
        for R in config.grid.R:
            for W in config.grid.W:
                base.replace(R=R, W=W).check_fits(n_keys, where=where)


def _grid_keys(config: ExperimentConfig, tuning: Sequence[int]) -> list[Key]:
    """The grid search: every sequence search of every representation at every grid point
    of every tuning pair."""
    return [
        (spec.name, search, q, R, W)
        for spec in config.representations
        for search in config.searches
        if is_sequence_search(search)
        for q in tuning
        for R in config.grid.R
        for W in config.grid.W
    ]


def _final_keys(
    config: ExperimentConfig, final: Sequence[int], choices: dict[tuple[str, str], GridChoice]
) -> list[Key]:
    """Every search of every representation on every final pair, at the chosen point."""
    keys: list[Key] = []
    for spec in config.representations:
        for search in config.searches:
            choice = choices.get((spec.name, search))
            R, W = (choice.R, choice.W) if choice else (None, None)
            keys += [(spec.name, search, q, R, W) for q in final]
    return keys


def _evaluate(
    cache: TaskCache,
    role: str,
    keys: Sequence[Key],
    *,
    config: ExperimentConfig,
    traversals: dict[int, TraversalPortion],
    map_index: int,
    descriptors: dict[tuple[str, int], str],
) -> list[PairResult]:
    """Evaluate ``keys`` as ``role`` pairs, the tasks of each (representation, query) as one
    Dask task (:func:`lookaround.experiment.tasks.evaluate_pair`), cached."""
    base = config.search
    map_t = traversals[map_index]

    def task(rep: str, search: str, q: int, R: int | None, W: int | None) -> EvaluationTask:
        settings = (
            SEARCHES[search].settings(base.replace(R=R, W=W, direction=search_direction(search)))
            if is_sequence_search(search)
            else None
        )
        return EvaluationTask(
            rep,
            search,
            traversals[q].name,
            descriptors[rep, map_index],
            map_t.runs,
            descriptors[rep, q],
            traversals[q].runs,
            config.radius,
            settings,
            descriptor_distance(descriptors[rep, map_index]),
            traversals[q].segments,
        )

    by_pair: dict[tuple[str, int], list[int]] = {}
    for i, (rep, _, q, _, _) in enumerate(keys):
        by_pair.setdefault((rep, q), []).append(i)
    pairs = [
        (
            [task(*keys[i]) for i in members],
            map_t.xy,
            traversals[q].xy,
            map_t.heading,
            traversals[q].heading,
            _odometry(map_t, traversals[q]),
        )
        for (_, q), members in by_pair.items()
    ]
    results: list[TaskResult] = [{} for _ in keys]
    for members, found in zip(by_pair.values(), cache.run(pairs, role), strict=True):
        for i, result in zip(members, found, strict=True):
            results[i] = result
    return [
        PairResult(
            rep,
            search,
            q,
            traversals[q].name,
            role,
            R,
            W,
            PRSummary(**result["summary"]),
            {int(n): value for n, value in result["recall"].items()},
            reverse_from_record(result["reverse"]),
            coverage_from_record(result["coverage"]),
        )
        for (rep, search, q, R, W), result in zip(keys, results, strict=True)
    ]


def _odometry(
    map_t: TraversalPortion, query_t: TraversalPortion
) -> tuple[np.ndarray, np.ndarray] | None:
    """The odometry distances of the pair's test rows, when the spaced searches need them."""
    if map_t.travelled is None or query_t.travelled is None:
        return None
    return map_t.travelled, query_t.travelled


def _figures(
    out: Path,
    config: ExperimentConfig,
    traversals: dict[int, TraversalPortion],
    map_index: int,
    query: int,
    descriptors: dict[tuple[str, int], str],
    choices: dict[tuple[str, str], GridChoice],
) -> dict[str, Path]:
    """Figs. 3-6 of the map and ``query`` (:mod:`lookaround.experiment.pair_figures`)."""
    map_t, query_t = traversals[map_index], traversals[query]
    pair = {
        spec.name: (
            load_rows(descriptors[spec.name, map_index], map_t.runs),
            load_rows(descriptors[spec.name, query], query_t.runs),
        )
        for spec in config.representations
    }
    distances = {
        spec.name: descriptor_distance(descriptors[spec.name, map_index])
        for spec in config.representations
    }
    return write_pair_figures(
        out / "figures",
        f"{map_t.name} vs {query_t.name}",
        map_t.xy,
        query_t.xy,
        pair,
        choices,
        config.searches,
        config.search,
        config.radius,
        pdf=config.report.pdf,
        distances=distances,
        odometry=_odometry(map_t, query_t),
    )


def choose_grid_points(grid: Sequence[PairResult]) -> dict[tuple[str, str], GridChoice]:
    """Table I: per (representation, search), the grid point whose mean summary over the
    tuning pairs has the highest precision at 80 % recall."""
    per_point: dict[tuple[str, str], dict[tuple[int, int], list[PRSummary]]] = {}
    for pair in grid:
        name = (pair.representation, pair.search)
        assert pair.R is not None and pair.W is not None  # the grid: sequence searches
        per_point.setdefault(name, {}).setdefault((pair.R, pair.W), []).append(pair.summary)
    if not per_point:
        return {}
    return select_grid_points(
        {
            name: {key: average_summaries({name: s})[name] for key, s in points.items()}
            for name, points in per_point.items()
        }
    )


def _write_pairs(path: Path, pairs: Sequence[PairResult]) -> Path:
    """One CSV row per pair: its names, R, W, summary fields, ``recall_at_N`` (empty
    where the search has no such N) and ``reverse_queries``, ``reverse_recall``,
    ``reverse_auc``, ``opposite_recall`` (empty where the pair has no reverse-revisit
    query, and the last for a sequence search), ``coverage`` and ``matched_precision``
    (empty where no scan was matched)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        [
            "representation",
            "search",
            "query",
            "query_name",
            "role",
            "R",
            "W",
            *_METRICS,
            *(f"recall_at_{n}" for n in RECALL_NS),
            "reverse_queries",
            "reverse_recall",
            "reverse_auc",
            "opposite_recall",
            "coverage",
            "matched_precision",
        ]
    )
    for p in pairs:
        writer.writerow(
            [
                p.representation,
                p.search,
                p.query,
                p.query_name,
                p.role,
                "" if p.R is None else p.R,
                "" if p.W is None else p.W,
                *(repr(float(getattr(p.summary, m))) for m in _METRICS),
                *("" if n not in p.recall else repr(float(p.recall[n])) for n in RECALL_NS),
                p.reverse.n_queries,
                *(
                    repr(v) if p.reverse.defined and math.isfinite(v) else ""
                    for v in (p.reverse.recall, p.reverse.auc, p.reverse.opposite_recall)
                ),
                repr(p.coverage.coverage),
                repr(p.coverage.precision) if math.isfinite(p.coverage.precision) else "",
            ]
        )
    with atomic_path(path) as tmp:
        tmp.write_text(buffer.getvalue())
    return path


def _notes(
    config: ExperimentConfig,
    traversals: dict[int, TraversalPortion],
    map_index: int,
    tuning: Sequence[int],
    final: Sequence[int],
    trained: Mapping[str, TrainedNetwork],
    places: Places | None = None,
) -> list[str]:
    """The report's last section: the run's protocol and the representations' provenance."""
    lines = [
        "## This run",
        "",
        f"- Map: traversal {map_index} ({traversals[map_index].name}); training traversals "
        f"(excluded): {list(config.training) or 'none'}.",
        "- Tuning pairs (R and W chosen on these, excluded from Table II): "
        + ", ".join(f"{q} ({traversals[q].name})" for q in tuning)
        + ".",
        "- Final pairs (Table II means): "
        + ", ".join(f"{q} ({traversals[q].name})" for q in final)
        + ".",
        f"- Test portion: {_portion_text(config.split, places)}; ground-truth radius "
        f"{config.radius:g} m.",
    ]
    return lines + network_notes(config.representations, trained, config.radius)


def _portion_text(split: Split, places: Places | None) -> str:
    if places is not None:
        if places.stretch is None:
            where = "the map's scans inside split.test_polygon"
        else:
            how = "given" if split.test_range is not None else "most opposite-direction driving"
            where = (
                f"{places.stretch[0]:.0f}-{places.stretch[1]:.0f} m along the map's "
                f"{places.along[-1]:.0f} m ({how})"
            )
        valid = f", valid {split.valid_length:g} m beside it" if split.valid_length else ""
        return (
            f"the test region by place, {where}{valid}, buffers of {places.buffer:g} m; "
            "each scan assigned by its nearest map place, each contiguous run of a "
            "query's test scans searched as its own sequence"
        )
    return f"the last {split.test:.0%} of each traversal by time"
