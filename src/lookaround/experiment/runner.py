"""The experiment runner: embed, grid-search R and W on the tuning pairs, evaluate the rest.

Stages and their caches under ``out_dir``:

- ``embeddings/``: descriptors of every map and query traversal per representation
  (:func:`lookaround.embed.embed_sequence`; whole traversals, sliced to the test portion).
- ``tasks/<hash>.json``: one file per evaluation task (representation, search, pair, grid
  point), named by a hash of everything the result depends on (descriptor files, rows,
  positions, search settings, radius). A rerun loads finished tasks instead of computing.

Tasks run on dask.distributed: a :class:`~distributed.LocalCluster` of two one-thread
worker processes unless a :class:`~distributed.Client` or a scheduler address is given.

Outputs: ``config.json`` (resolved config, command line, traversal roles),
``pairs.csv`` (final per-pair metrics), ``grid.csv`` (every tuning task), ``table1.*``,
``table2.*`` and ``report.md``.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from distributed import Client, LocalCluster, as_completed

from lookaround.embed import embed_sequence
from lookaround.errors import InputError
from lookaround.evaluate import (
    GridChoice,
    PRSummary,
    evaluate_ball_search,
    evaluate_matches,
    select_grid_points,
)
from lookaround.experiment.config import (
    ExperimentConfig,
    RealDataset,
    SimulatedDataset,
    Split,
)
from lookaround.experiment.figures import write_pair_figures
from lookaround.experiment.protocol import (
    choose_map,
    choose_tuning_pairs,
    final_pairs,
    query_traversals,
)
from lookaround.experiment.traversals import (
    TraversalPortion,
    open_traversal,
    open_traversals,
    runs_to_rows,
    select_portions,
)
from lookaround.io import atomic_path, save_json
from lookaround.match import difference_matrix, enhance_contrast, sequence_search
from lookaround.registry import (
    NETWORKS,
    SEQUENCE_SEARCHES,
    RepresentationSpec,
    build_representation,
    search_direction,
)
from lookaround.report import average_summaries, write_report

logger = logging.getLogger(__name__)

TASK_VERSION = 1
"""Sequence searches and the direction :func:`sequence_search` runs them with."""

_METRICS = tuple(f.name for f in fields(PRSummary))


@dataclass(frozen=True)
class PairResult:
    """Metrics of one (representation, search) on one map/query pair.

    Attributes:
        query: the query traversal's index; ``query_name`` its name.
        role: ``"tuning"`` (grid search) or ``"final"`` (the reported numbers).
        R, W: the grid point in scans; None for NN.
    """

    representation: str
    search: str
    query: int
    query_name: str
    role: str
    R: int | None
    W: int | None
    summary: PRSummary


@dataclass(frozen=True)
class Results:
    """What :func:`run_experiment` produced.

    Attributes:
        rows: Table II, mean final summary per (representation, search).
        choices: Table I, the chosen (R, W) per (representation, sequence search).
        pairs: every evaluated pair, tuning and final.
        map_index: the map traversal; ``tuning`` and ``final`` the query traversals.
        n_tasks: evaluation tasks in the run; ``n_cached`` of them loaded from disk.
        files: output files by name (``"report"``, ``"pairs"``, ...).
    """

    rows: dict[tuple[str, str], PRSummary]
    choices: dict[tuple[str, str], GridChoice]
    pairs: tuple[PairResult, ...]
    map_index: int
    tuning: tuple[int, ...]
    final: tuple[int, ...]
    n_tasks: int
    n_cached: int
    files: dict[str, Path]


def embed_task(
    dataset: SimulatedDataset | RealDataset, index: int, spec: RepresentationSpec, cache: str
) -> str:
    """Embed traversal ``index`` with ``spec`` into the cache; return the ``.npy`` path."""
    sequence = open_traversal(dataset, index)
    representation = build_representation(spec, range_resolution=sequence.range_resolution)
    return str(embed_sequence(sequence, representation, cache).path)


def evaluate_task(
    task: dict[str, Any], map_xy: np.ndarray, query_xy: np.ndarray, path: str
) -> dict[str, float]:
    """Evaluate one pair at one grid point, save ``{"task", "summary"}`` to ``path``.

    Args:
        task: descriptor files and test rows of map and query, search, R, W, radius, ...
        map_xy, query_xy: ``(n, 2)`` positions (metres) of the test rows.
    Returns the :class:`PRSummary` as a dict.
    """
    map_desc = np.load(task["map_descriptors"], mmap_mode="r", allow_pickle=False)
    query_desc = np.load(task["query_descriptors"], mmap_mode="r", allow_pickle=False)
    D = difference_matrix(
        np.asarray(map_desc[runs_to_rows(task["map_rows"])]),
        np.asarray(query_desc[runs_to_rows(task["query_rows"])]),
    )
    try:
        if task["search"] == "nn":
            evaluation = evaluate_ball_search(D, map_xy, query_xy, task["radius"])
        else:
            DD = enhance_contrast(D, R=task["R"])
            matches = sequence_search(
                DD, W=task["W"], vmin=task["vmin"], vmax=task["vmax"],
                rwindow=task["rwindow"], direction=search_direction(task["search"]),
            )  # fmt: skip
            evaluation = evaluate_matches(matches, map_xy, query_xy, task["radius"])
    except InputError as error:
        raise InputError(
            f"{task['representation']} {task['search']} on query {task['query_name']}: {error}"
        ) from None
    summary = evaluation.summary.to_dict()
    save_json({"task": task, "summary": summary}, path)
    return summary


def _hash(task: dict[str, Any], *arrays: np.ndarray) -> str:
    digest = hashlib.sha256(json.dumps(task, sort_keys=True).encode())
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return digest.hexdigest()[:20]


def _load_cached(path: Path, task: dict[str, Any]) -> dict[str, float] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if data.get("task") != task or set(data.get("summary", {})) != set(_METRICS):
        return None
    return data["summary"]


@contextlib.contextmanager
def _connect(client: Client | str | None, n_workers: int) -> Iterator[Client]:
    if isinstance(client, Client):
        yield client
    elif isinstance(client, str):
        with Client(client) as connected:
            yield connected
    else:
        with (
            LocalCluster(
                n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0"
            ) as cluster,
            Client(cluster) as local,
        ):
            yield local


class _Tasks:
    """Evaluation tasks with their on-disk cache; counts what was reused."""

    def __init__(self, client: Client, folder: Path, progress: Progress | None = None) -> None:
        self.client, self.folder, self.progress = client, folder, progress
        self.n_tasks = self.n_cached = 0

    def run(
        self, jobs: Sequence[tuple[dict[str, Any], np.ndarray, np.ndarray]], stage: str
    ) -> list[dict]:
        results: list[dict | None] = []
        pending = {}
        for i, (task, map_xy, query_xy) in enumerate(jobs):
            path = self.folder / f"{_hash(task, map_xy, query_xy)}.json"
            cached = _load_cached(path, task)
            results.append(cached)
            if cached is None:
                pending[i] = self.client.submit(
                    evaluate_task, task, map_xy, query_xy, str(path), pure=False
                )
        self.n_tasks += len(jobs)
        self.n_cached += len(jobs) - len(pending)
        logger.info("%d tasks: %d cached, %d to run", len(jobs), len(jobs) - len(pending),
                    len(pending))  # fmt: skip
        futures = list(pending.values())
        _wait(futures, stage, self.progress)
        for i, summary in zip(pending, self.client.gather(futures), strict=True):
            results[i] = summary
        return results  # type: ignore[return-value]


Progress = Callable[[str, int, int], None]  # (stage, done, total)


def _wait(futures: list, stage: str, progress: Progress | None) -> None:
    """Report ``progress(stage, done, total)`` as the futures finish."""
    if progress is None or not futures:
        return
    progress(stage, 0, len(futures))
    for done, _ in enumerate(as_completed(futures), 1):
        progress(stage, done, len(futures))


def run_experiment(
    config: ExperimentConfig,
    out_dir: str | os.PathLike,
    client: Client | str | None = None,
    *,
    command_line: Sequence[str] | None = None,
    n_workers: int = 2,
    progress: Progress | None = None,
) -> Results:
    """Run the teach-and-repeat experiment and write its outputs into ``out_dir``.

    Args:
        config: the experiment (:func:`lookaround.experiment.load_experiment`).
        out_dir: output folder; caches under it make a rerun resume.
        client: a dask Client, a scheduler address, or None for a local cluster of
            ``n_workers`` one-thread processes.
        command_line: recorded in ``config.json``.
        progress: called as ``progress(stage, done, total)`` while tasks finish.
    """
    out = Path(out_dir)
    sequences = open_traversals(config.dataset)
    n = len(sequences)
    map_index = choose_map(n, config.training, config.map)
    queries = query_traversals(n, config.training, map_index)
    tuning = choose_tuning_pairs(queries, config.tuning_pairs, config.seed)
    final = final_pairs(queries, tuning)
    traversals = select_portions(config, sequences, map_index, queries)
    save_json(
        {
            "config": config.to_dict(),
            "command_line": list(command_line) if command_line is not None else None,
            "map": {"index": map_index, "name": traversals[map_index].name},
            "tuning": [{"index": q, "name": traversals[q].name} for q in tuning],
            "final": [{"index": q, "name": traversals[q].name} for q in final],
            "test_rows": {t.name: [list(r) for r in t.runs] for t in traversals.values()},
        },
        out / "config.json",
    )
    with _connect(client, n_workers) as dask:
        descriptors = _embed_all(dask, config, list(traversals), out / "embeddings", progress)
        tasks = _Tasks(dask, out / "tasks", progress)
        base = {"version": TASK_VERSION, "radius": config.radius, "vmin": config.search.vmin,
                "vmax": config.search.vmax, "rwindow": config.search.rwindow}  # fmt: skip

        def evaluate(role: str, keys: list[tuple]) -> list[PairResult]:
            """Run ``(representation, search, query, R, W)`` tasks as ``role`` pairs."""
            jobs = []
            for rep, search, q, R, W in keys:
                task = {
                    **base, "representation": rep, "search": search, "R": R, "W": W,
                    "map_descriptors": descriptors[rep, map_index],
                    "map_rows": [list(r) for r in traversals[map_index].runs],
                    "query_descriptors": descriptors[rep, q],
                    "query_rows": [list(r) for r in traversals[q].runs],
                    "query_name": traversals[q].name,
                }  # fmt: skip
                jobs.append((task, traversals[map_index].xy, traversals[q].xy))
            return [
                PairResult(rep, search, q, traversals[q].name, role, R, W, PRSummary(**summary))
                for (rep, search, q, R, W), summary in zip(
                    keys, tasks.run(jobs, role), strict=True
                )
            ]

        sequence_searches = [s for s in config.searches if s in SEQUENCE_SEARCHES]
        grid = evaluate(
            "tuning",
            [
                (spec.name, search, q, R, W)
                for spec in config.representations
                for search in sequence_searches
                for q in tuning
                for R in config.grid.R
                for W in config.grid.W
            ],
        )
        choices = _choose(grid)
        final_keys = []
        for spec in config.representations:
            for search in config.searches:
                choice = choices.get((spec.name, search))
                R, W = (choice.R, choice.W) if choice else (None, None)
                final_keys += [(spec.name, search, q, R, W) for q in final]
        finals = evaluate("final", final_keys)
    per_row: dict[tuple[str, str], list[PRSummary]] = {}
    for pair in finals:
        per_row.setdefault((pair.representation, pair.search), []).append(pair.summary)
    rows = average_summaries(per_row)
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
            notes=_notes(config, traversals, map_index, tuning, final),
        ),
        "table2": out / "table2.md",
    }
    if choices:
        files["table1"] = out / "table1.md"
    return Results(
        rows=rows,
        choices=choices,
        pairs=(*grid, *finals),
        map_index=map_index,
        tuning=tuple(tuning),
        final=tuple(final),
        n_tasks=tasks.n_tasks,
        n_cached=tasks.n_cached,
        files=files,
    )


def _figures(out, config, traversals, map_index, query, descriptors, choices) -> dict:
    """Figs. 3-6 of the first final pair (see :mod:`lookaround.experiment.figures`)."""
    map_t, query_t = traversals[map_index], traversals[query]

    def test_rows(path: str, t: TraversalPortion) -> np.ndarray:
        return np.asarray(np.load(path, mmap_mode="r", allow_pickle=False)[t.rows])

    pair = {
        spec.name: (test_rows(descriptors[spec.name, map_index], map_t),
                    test_rows(descriptors[spec.name, query], query_t))
        for spec in config.representations
    }  # fmt: skip
    settings = {"radius": config.radius, "vmin": config.search.vmin,
                "vmax": config.search.vmax, "rwindow": config.search.rwindow}  # fmt: skip
    return write_pair_figures(out / "figures", f"{map_t.name} vs {query_t.name}", map_t.xy,
                              query_t.xy, pair, choices, config.searches, settings,
                              pdf=config.report.pdf)  # fmt: skip


def _choose(grid: Sequence[PairResult]) -> dict[tuple[str, str], GridChoice]:
    """Table I: per (representation, search), the grid point whose mean summary over the
    tuning pairs has the highest precision at 80 % recall."""
    per_point: dict[tuple[str, str], dict[tuple[int, int], list[PRSummary]]] = {}
    for pair in grid:
        name = (pair.representation, pair.search)
        per_point.setdefault(name, {}).setdefault((pair.R, pair.W), []).append(pair.summary)
    if not per_point:
        return {}
    return select_grid_points(
        {
            name: {key: average_summaries({name: s})[name] for key, s in points.items()}
            for name, points in per_point.items()
        }
    )


def _embed_all(
    client: Client,
    config: ExperimentConfig,
    indices: Sequence[int],
    cache: Path,
    progress: Progress | None = None,
) -> dict[tuple[str, int], str]:
    """``{(representation, traversal): descriptor file}``, embedded on the workers."""
    keys = [(spec, i) for spec in config.representations for i in indices]
    futures = [
        client.submit(embed_task, config.dataset, i, spec, str(cache), pure=False)
        for spec, i in keys
    ]
    _wait(futures, "embedding", progress)
    paths = client.gather(futures)
    return {(spec.name, i): path for (spec, i), path in zip(keys, paths, strict=True)}


def _write_pairs(path: Path, pairs: Sequence[PairResult]) -> Path:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["representation", "search", "query", "query_name", "role", "R", "W",
                     *_METRICS])  # fmt: skip
    for p in pairs:
        writer.writerow([
            p.representation, p.search, p.query, p.query_name, p.role,
            "" if p.R is None else p.R, "" if p.W is None else p.W,
            *(repr(float(getattr(p.summary, m))) for m in _METRICS),
        ])  # fmt: skip
    with atomic_path(path) as tmp:
        tmp.write_text(buffer.getvalue())
    return path


def _notes(
    config: ExperimentConfig,
    traversals: dict[int, TraversalPortion],
    map_index: int,
    tuning: Sequence[int],
    final: Sequence[int],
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
        f"- Test portion: {_portion_text(config.split)}; ground-truth radius {config.radius:g} m.",
    ]
    for spec in config.representations:
        if spec.name in NETWORKS:
            origin = (
                f"trained checkpoint {spec.checkpoint}"
                if spec.checkpoint is not None
                else f"UNTRAINED network, weights initialised with seed {spec.seed}"
            )
            lines.append(f"- {spec.name}: {origin}.")
    return lines


def _portion_text(split: Split) -> str:
    if split.by == "region":
        return (
            f"the region of the map's last {split.test:.0%} by time (each scan assigned by "
            "its nearest map scan)"
        )
    return f"the last {split.test:.0%} of each traversal by time"
