"""The experiment's Dask tasks and the on-disk cache of their results.

- :func:`embed_traversal`: the rows the experiment uses of one traversal under every
  representation, each scan formed once, into the descriptor cache
  (:func:`lookaround.represent.embed.embed_rows`); :func:`embed_all` runs one per traversal on the
  cluster.
- :func:`evaluate_pair`: the evaluation tasks of one map/query pair, as one Dask task: the
  pair's difference matrix once, its enhanced matrix once per R, every search and W on
  them; each task's result (PR summary, Recall@N, reverse-revisit metrics, coverage)
  saved to its own JSON file as soon as it is known.
- :class:`TaskCache`: loads the tasks whose file already holds their result and runs the
  others, one :func:`evaluate_pair` per pair, so a rerun computes nothing twice and an
  interrupted run resumes from the last finished task.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import math
import queue
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from distributed import Client, LocalCluster, as_completed
from distributed.comm.addressing import parse_address, parse_host_port
from distributed.comm.registry import get_backend

from lookaround.core.errors import InputError
from lookaround.core.io import save_json
from lookaround.core.plugins import load_plugins
from lookaround.evaluate import (
    RECALL_NS,
    Coverage,
    PRSummary,
    evaluate_ball_search,
    evaluate_matches,
    match_coverage,
    recall_at_1_of_matches,
    recall_at_n,
)
from lookaround.evaluate.reverse import (
    ReverseRevisits,
    opposed_headings,
    opposite_matches,
    reverse_revisits_of_ball_search,
    reverse_revisits_of_matches,
)
from lookaround.experiment.config import RealDataset, SimulatedDataset
from lookaround.experiment.traversals import (
    Runs,
    load_rows,
    open_traversal,
    runs_to_rows,
)
from lookaround.match import (
    Distance,
    Matches,
    SearchConfig,
    difference_matrix,
    enhance_contrast,
    nearest_neighbour,
    search_difference,
    sequence_search,
)
from lookaround.match.pipeline import Odometry
from lookaround.match.registry import (
    SEARCHES,
    SearchRun,
    is_sequence_search,
    search_direction,
)
from lookaround.match.spacing import spaced_search
from lookaround.represent.embed import embed_rows
from lookaround.represent.registry import (
    REPRESENTATIONS,
    RepresentationSpec,
    build_representation,
)

logger = logging.getLogger(__name__)

TASK_VERSION = 8
"""Version of an evaluation task's record (:meth:`EvaluationTask.to_dict`) and of what it
computes. Part of every cache key and stored in every task file: a task cached by another
version is recomputed, never read as current. 2: the search as ``SearchConfig``.
3: the result holds Recall@N beside the PR summary. 4: the record names the distance.
5: a sequence search runs per query segment (the record holds ``query_segments``).
6: the result holds the reverse-revisit metrics, and the cache key covers the headings.
7: the reverse-revisit metrics hold the opposite-direction recall. 8: the result holds the
coverage; a spaced search's record holds the keyframe spacing, its key the odometry."""

_METRICS = tuple(f.name for f in fields(PRSummary))

TaskResult = dict[str, dict[str, Any]]
"""A task's result as JSON: ``{"summary": PRSummary dict, "recall": {"N": Recall@N},
"reverse": {"n_queries": int, "recall": float, "auc": float}, "coverage": {"coverage":
float, "precision": float}}`` (reverse-revisit recall and AUC null when the pair has no
reverse-revisit query, :func:`reverse_record`; precision null when no scan was matched;
NN's coverage is that of its top-1 match)."""

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: units finished of a stage (traversals embedded, tasks
evaluated)."""


@dataclass(frozen=True)
class EvaluationTask:
    """One evaluation: a search over one representation's descriptors of a map/query pair.

    Attributes:
        representation, search: registry names (:mod:`lookaround.represent.registry`).
        query_name: the query traversal's name, for messages.
        map_descriptors, query_descriptors: descriptor files, ``(N, d)`` ``.npy``.
        map_rows, query_rows: their test rows, ``[first, last)`` runs.
        radius: ground-truth radius, metres.
        settings: the sequence search (R, W, direction, velocities, rwindow); None for NN,
            the ball search over the raw difference matrix.
        distance: the representation's declared distance
            (:class:`lookaround.match.Distance` name), the Euclidean one by default.
        query_segments: start offsets into the query's test rows of the runs searched as
            separate sequences (``TraversalPortion.segments``); ``(0,)``: one sequence.
    """

    representation: str
    search: str
    query_name: str
    map_descriptors: str
    map_rows: Runs
    query_descriptors: str
    query_rows: Runs
    radius: float
    settings: SearchConfig | None = None
    distance: str = "euclidean"
    query_segments: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", str(Distance.parse(self.distance)))
        segments = tuple(int(i) for i in self.query_segments)
        if not segments or segments[0] != 0 or (np.diff(segments) <= 0).any():
            raise InputError(f"query_segments must increase from 0, got {list(segments)}")
        object.__setattr__(self, "query_segments", segments)
        sequence = is_sequence_search(self.search)
        if not sequence and self.settings is not None:
            raise InputError(f"search {self.search!r} takes no search settings")
        if sequence and (
            self.settings is None or self.settings.direction.value != search_direction(self.search)
        ):
            raise InputError(
                f"search {self.search!r} needs search settings with direction "
                f"{search_direction(self.search)!r}"
            )

    @property
    def pair(self) -> tuple[str, Runs, str, Runs, str, tuple[int, ...]]:
        """What the difference matrix (and the query's segments) depend on; tasks with the
        same pair share it."""
        return (
            self.map_descriptors,
            self.map_rows,
            self.query_descriptors,
            self.query_rows,
            self.distance,
            self.query_segments,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields with :data:`TASK_VERSION`: the cache key and the task's record."""
        return {
            "version": TASK_VERSION,
            "representation": self.representation,
            "search": self.search,
            "query_name": self.query_name,
            "map_descriptors": self.map_descriptors,
            "map_rows": [list(run) for run in self.map_rows],
            "query_descriptors": self.query_descriptors,
            "query_rows": [list(run) for run in self.query_rows],
            "radius": self.radius,
            "settings": self._settings_record(),
            "distance": self.distance,
            "query_segments": list(self.query_segments),
        }

    def _settings_record(self) -> dict[str, Any] | None:
        """The settings as the task's record: the keyframe spacing only for a spaced
        search (the others never read it, so a changed spacing leaves their keys)."""
        if self.settings is None:
            return None
        record = self.settings.to_dict()
        if not SEARCHES[self.search].spaced:
            del record["spacing"]
        return record


def embed_traversal(
    dataset: SimulatedDataset | RealDataset,
    index: int,
    specs: Sequence[RepresentationSpec],
    cache: str,
    fit_on: int | None = None,
    rows: Runs | None = None,
) -> list[str]:
    """Embed rows ``rows`` (``[first, last)`` runs; None = every scan) of traversal
    ``index`` with every representation of ``specs``, each scan read or formed once
    (:func:`lookaround.represent.embed.embed_rows`); return the ``.npy`` paths, in the order of
    ``specs``.

    A representation that needs fitting (``vlad``, ``fft-vlad``) is first fitted on
    traversal ``fit_on``, the map, seeded by its ``seed``: the same vocabulary, and so the
    same representation key, for the map and every query.
    """
    load_plugins()  # in a worker process: the representations the plugins register
    sequence = open_traversal(dataset, index)
    representations = []
    for spec in specs:
        representation = build_representation(spec, range_resolution=sequence.range_resolution)
        if REPRESENTATIONS[spec.name].needs_fitting:
            if fit_on is None:
                raise InputError(
                    f"{spec.name} must be fitted on the map traversal: embed_traversal needs "
                    "fit_on"
                )
            fit_sequence = sequence if fit_on == index else open_traversal(dataset, fit_on)
            representation = representation.fit(fit_sequence, seed=spec.seed)
        representations.append(representation)
    wanted = None if rows is None else runs_to_rows(rows)
    return [str(e.path) for e in embed_rows(sequence, representations, cache, wanted)]


def embed_all(
    client: Client,
    dataset: SimulatedDataset | RealDataset,
    specs: Sequence[RepresentationSpec],
    indices: Sequence[int],
    cache: Path,
    progress: Progress | None = None,
    *,
    map_index: int,
    rows: Mapping[int, Runs] | None = None,
) -> dict[tuple[str, int], str]:
    """``{(representation, traversal): descriptor file}``, one :func:`embed_traversal` per
    traversal of ``indices`` with every representation; ``rows[index]`` the rows of it to
    embed (every row of a traversal it does not name). Representations that need fitting
    are fitted on traversal ``map_index``."""
    rows = rows or {}
    submit = functools.partial(client.submit, embed_traversal, pure=False)
    futures = [
        submit(dataset, i, list(specs), str(cache), map_index, rows.get(i)) for i in indices
    ]
    if progress is not None and futures:
        progress("embedding", 0, len(futures))
        for done, _ in enumerate(as_completed(futures), 1):
            progress("embedding", done, len(futures))
    paths = client.gather(futures)
    return {
        (spec.name, i): path
        for i, found in zip(indices, paths, strict=True)
        for spec, path in zip(specs, found, strict=True)
    }


def evaluate_pair(
    tasks: Sequence[EvaluationTask],
    map_xy: np.ndarray,
    query_xy: np.ndarray,
    paths: Sequence[str],
    *,
    map_heading: np.ndarray,
    query_heading: np.ndarray,
    odometry: Odometry | None = None,
) -> list[TaskResult]:
    """Evaluate the tasks of one map/query pair; save ``{"task", "summary", "recall",
    "reverse", "coverage"}`` of each to its path as soon as it is known.

    The difference matrix (under the tasks' :attr:`EvaluationTask.distance`) is computed
    once and each enhanced matrix once per R (the tasks
    run in order of R, NN first); a sequence search runs on each query segment's columns
    alone (:func:`search_segments`), NN on the whole matrix, and each summary pools every
    query column of the pair (one PR sweep over the concatenated matches). With one segment
    it is the one the task alone gives (:func:`lookaround.match.search_difference` on the
    pair's difference matrix). Recall:
    NN's Recall@N for every N of :data:`~lookaround.evaluate.RECALL_NS`, on the raw
    difference matrix (:func:`~lookaround.evaluate.recall_at_n`); a sequence search's
    Recall@1 of its top matches (:func:`~lookaround.evaluate.recall_at_1_of_matches`).
    Reverse revisits: :func:`reverse_record`. Coverage and the precision of the matched
    scans: :func:`~lookaround.evaluate.match_coverage` (NN: of its top-1 match). A spaced
    search runs on the raw matrix over each segment's keyframes
    (:func:`search_segments` with ``odometry``), every scan evaluated.

    Args:
        tasks: tasks of one pair (the same :attr:`EvaluationTask.pair`).
        map_xy, query_xy: ``(n, 2)`` positions (metres) of the map and query test rows.
        map_heading, query_heading: ``(n,)`` their directions of travel, radians.
        paths: one JSON file per task.
        odometry: ``(n,)`` odometry distances (metres) of the map and query test rows;
            needed by the spaced searches only.
    Returns each task's :data:`TaskResult`, in the order of ``tasks``.
    """
    if len(paths) != len(tasks):
        raise InputError(f"evaluate_pair: {len(tasks)} tasks but {len(paths)} paths")
    if len({task.pair for task in tasks}) > 1:
        raise InputError(
            "evaluate_pair: the tasks are of different map/query pairs (descriptor files, "
            "test rows or distances differ)"
        )
    if not tasks:
        return []
    load_plugins()  # in a worker process: the searches the plugins register
    first = tasks[0]
    D = difference_matrix(
        load_rows(first.map_descriptors, first.map_rows),
        load_rows(first.query_descriptors, first.query_rows),
        first.distance,
    )
    opposite: dict[float, np.ndarray] = {}  # per radius: the opposite-direction matches
    opposed = opposed_headings(map_heading, query_heading)  # driven the other way, anywhere
    results: list[TaskResult] = [{} for _ in tasks]
    DD, R = None, None
    for i in sorted(range(len(tasks)), key=lambda i: _enhancement(tasks[i])):
        task = tasks[i]
        try:
            matches = None
            info = SEARCHES[task.search]
            run = info.function()
            if info.spaced and odometry is None:
                raise InputError("a spaced search needs the odometry of map and query")
            if info.spaced or run is not None:  # on the raw matrix, per segment (keyframes)
                keyframes_by = odometry if info.spaced else None
                search = run or search_difference
                matches = search_segments(
                    D, task.settings, task.query_segments, search, keyframes_by
                )
                evaluation = evaluate_matches(matches, map_xy, query_xy, task.radius)
                recall = {1: recall_at_1_of_matches(matches, map_xy, query_xy, task.radius)}
            elif task.settings is None:
                evaluation = evaluate_ball_search(D, map_xy, query_xy, task.radius)
                recall = recall_at_n(D, map_xy, query_xy, task.radius)
            else:
                if task.settings.R != R:
                    DD, R = enhance_contrast(D, R=task.settings.R), task.settings.R
                assert DD is not None  # enhanced above for the first sequence search
                matches = search_segments(DD, task.settings, task.query_segments)
                evaluation = evaluate_matches(matches, map_xy, query_xy, task.radius)
                recall = {1: recall_at_1_of_matches(matches, map_xy, query_xy, task.radius)}
            if task.radius not in opposite:
                opposite[task.radius] = opposite_matches(
                    map_xy, map_heading, query_xy, query_heading, task.radius
                )
            reverse = reverse_record(D, matches, opposite[task.radius], opposed)
            if matches is None:  # NN: the coverage of its top-1 match
                top = nearest_neighbour(D)
                correct = evaluate_matches(top, map_xy, query_xy, task.radius).correct
                assert correct is not None  # per-query evaluations have it
                found = match_coverage(top, correct)
            else:
                assert evaluation.correct is not None  # per-query evaluations have it
                found = match_coverage(matches, evaluation.correct)
        except InputError as error:
            raise InputError(
                f"{task.representation} {task.search} on query {task.query_name}: {error}"
            ) from None
        results[i] = {
            "summary": evaluation.summary.to_dict(),
            "recall": {str(n): value for n, value in recall.items()},
            "reverse": reverse,
            "coverage": {
                "coverage": found.coverage,
                "precision": found.precision if math.isfinite(found.precision) else None,
            },
        }
        save_json({"task": task.to_dict(), **results[i]}, paths[i])
    return results


def search_segments(
    DD: np.ndarray,
    settings: SearchConfig | None,
    starts: Sequence[int] = (0,),
    run: SearchRun = sequence_search,
    odometry: Odometry | None = None,
) -> Matches:
    """:func:`lookaround.match.sequence_search` (or another ``run``) of each run of query
    columns alone; with ``odometry``, ``run`` over each run's keyframes
    (:func:`lookaround.match.spacing.spaced_search`, the run's first column a keyframe).

    Args:
        DD: ``(n_map, n_query)`` enhanced difference matrix (enhancement is per query
            column, so enhancing the whole matrix equals enhancing each run's columns), or
            the raw one for a registered search's ``run``.
        settings: the sequence search (None for a registered single-scan search).
        starts: increasing first columns of the runs, the first 0; each run ends where the
            next starts. No trajectory spans two runs; a run shorter than the search's
            window gets no matches (index -1, score NaN), as the columns at a run's ends.
        run: the search (:data:`lookaround.match.registry.SearchRun`).
        odometry: ``(n_map,)``, ``(n_query,)`` metres travelled at the map rows and query
            columns, for a spaced search (``settings.spacing``).
    Returns ``n_query`` matches, the runs' in column order.
    """
    bounds = [*starts, DD.shape[1]]
    parts = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if odometry is None:
            parts.append(run(DD[:, a:b], settings))
        else:
            assert settings is not None  # a spaced search is a sequence search
            parts.append(spaced_search(DD[:, a:b], settings, odometry[0], odometry[1][a:b], run))
    return Matches(
        index=np.concatenate([m.index for m in parts]),
        score=np.concatenate([m.score for m in parts]),
        direction=np.concatenate([m.direction for m in parts]),
    )


def reverse_record(
    D: np.ndarray, matches: Matches | None, opposite: np.ndarray, opposed: np.ndarray
) -> dict[str, Any]:
    """A task's reverse-revisit metrics as JSON (NaN as null): of ``matches`` (a sequence
    search's, :func:`~lookaround.evaluate.reverse_revisits_of_matches`), or with None of
    NN's ball search over the raw ``(n_map, n_query)`` difference matrix ``D``
    (:func:`~lookaround.evaluate.reverse_revisits_of_ball_search`, with the
    opposite-direction recall); ``opposite`` is the pair's
    :func:`~lookaround.evaluate.opposite_matches`, ``opposed`` its
    :func:`~lookaround.evaluate.opposed_headings`."""
    if matches is None:
        found = reverse_revisits_of_ball_search(D, opposite, opposed)
    else:
        found = reverse_revisits_of_matches(matches, opposite)

    def value(x: float) -> float | None:
        return x if found.defined and math.isfinite(x) else None

    return {
        "n_queries": found.n_queries,
        "recall": value(found.recall),
        "auc": value(found.auc),
        "opposite_recall": value(found.opposite_recall),
    }


def reverse_from_record(record: dict[str, Any]) -> ReverseRevisits:
    """The :class:`~lookaround.evaluate.ReverseRevisits` of a :func:`reverse_record`."""

    def value(key: str) -> float:
        found = record[key]
        return float("nan") if found is None else float(found)

    return ReverseRevisits(
        int(record["n_queries"]), value("recall"), value("auc"), value("opposite_recall")
    )


def coverage_from_record(record: dict[str, Any]) -> Coverage:
    """The :class:`~lookaround.evaluate.Coverage` of a result's ``coverage`` record."""
    precision = record["precision"]
    return Coverage(
        float(record["coverage"]), float("nan") if precision is None else float(precision)
    )


def _enhancement(task: EvaluationTask) -> int:
    """The task's contrast-enhancement window R; 0 for NN, which uses the raw matrix."""
    return 0 if task.settings is None else task.settings.R


PairTasks = tuple[
    Sequence[EvaluationTask], np.ndarray, np.ndarray, np.ndarray, np.ndarray, Odometry | None
]
"""The tasks of one map/query pair, with the ``(n, 2)`` map and query test positions,
their ``(n,)`` headings (radians) and, for the spaced searches, their ``(n,)`` odometry
distances (metres; None without a spaced search)."""


class TaskCache:
    """Evaluation tasks with their on-disk cache: ``folder/<hash>.json`` per task, the hash
    covering the task's record, the positions, the headings and, for a spaced search, the
    odometry distances. Counts what was reused."""

    def __init__(self, client: Client, folder: Path, progress: Progress | None = None) -> None:
        self.client, self.folder, self.progress = client, folder, progress
        self.n_tasks = self.n_cached = 0

    def run(self, pairs: Sequence[PairTasks], stage: str) -> list[list[TaskResult]]:
        """The :data:`TaskResult` of every task of every pair, in order: loaded from the
        cache, or computed by one :func:`evaluate_pair` per pair with missing tasks.

        ``progress(stage, done, total)`` counts the tasks computed, as each pair finishes.
        """
        results: list[list[TaskResult | None]] = []
        pending = {}  # future key -> (pair, indices of its missing tasks, future)
        for p, (tasks, *arrays, odometry) in enumerate(pairs):
            paths = [
                self.folder / f"{_hash(t.to_dict(), *arrays, *_odometry_key(t, odometry))}.json"
                for t in tasks
            ]
            cached = [_load_cached(path, t) for path, t in zip(paths, tasks, strict=True)]
            results.append(cached)
            missing = [i for i, result in enumerate(cached) if result is None]
            self.n_tasks += len(tasks)
            self.n_cached += len(tasks) - len(missing)
            if missing:
                map_xy, query_xy, map_heading, query_heading = arrays
                future = self.client.submit(
                    evaluate_pair,
                    [tasks[i] for i in missing],
                    map_xy,
                    query_xy,
                    [str(paths[i]) for i in missing],
                    map_heading=map_heading,
                    query_heading=query_heading,
                    odometry=odometry,
                    pure=False,
                )
                pending[future.key] = (p, missing, future)
        total = sum(len(missing) for _, missing, _ in pending.values())
        n_tasks = sum(len(tasks) for tasks, *_ in pairs)
        logger.info(
            "%s: %d tasks of %d pairs, %d cached, %d to run in %d Dask tasks",
            stage,
            n_tasks,
            len(pairs),
            n_tasks - total,
            total,
            len(pending),
        )
        if self.progress is not None and pending:
            self.progress(stage, 0, total)
        done = 0
        for future in as_completed([future for _, _, future in pending.values()]):
            p, missing, _ = pending[future.key]
            for i, result in zip(missing, future.result(), strict=True):
                results[p][i] = result
            done += len(missing)
            if self.progress is not None:
                self.progress(stage, done, total)
        return results  # type: ignore[return-value]


def _odometry_key(task: EvaluationTask, odometry: Odometry | None) -> Odometry | tuple[()]:
    """The odometry a task's result depends on: a spaced search's, nothing otherwise."""
    if odometry is None or not SEARCHES[task.search].spaced:
        return ()
    return odometry


def _hash(task: dict[str, Any], *arrays: np.ndarray) -> str:
    digest = hashlib.sha256(json.dumps(task, sort_keys=True).encode())
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return digest.hexdigest()[:20]


def _recall_keys(task: EvaluationTask) -> set[str]:
    """The N (as JSON keys) of the task's Recall@N: all for NN, 1 for a sequence search."""
    return {str(n) for n in RECALL_NS} if task.settings is None else {"1"}


REVERSE_KEYS = {"n_queries", "recall", "auc", "opposite_recall"}
"""The keys of a result's ``reverse`` record (:func:`reverse_record`)."""

COVERAGE_KEYS = {"coverage", "precision"}
"""The keys of a result's ``coverage`` record."""


def _load_cached(path: Path, task: EvaluationTask) -> TaskResult | None:
    """The result saved in ``path`` for ``task``, or None if absent, stale or broken."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if (
        data.get("task") != task.to_dict()
        or set(data.get("summary", {})) != set(_METRICS)
        or set(data.get("recall", {})) != _recall_keys(task)
        or set(data.get("reverse", {})) != REVERSE_KEYS
        or set(data.get("coverage", {})) != COVERAGE_KEYS
    ):
        return None
    return {key: data[key] for key in ("summary", "recall", "reverse", "coverage")}


DASHBOARD = "127.0.0.1:0"  # the local cluster's dashboard: this machine only, any free port


SCHEDULER_TIMEOUT_S = 30.0
"""Seconds a Dask scheduler is given to answer before :func:`connect_scheduler` gives up."""


def check_scheduler_address(address: str) -> str:
    """``address`` if it is a Dask scheduler address (``tcp://HOST:PORT``, or another
    scheme distributed knows), else InputError naming it."""
    try:
        scheme, location = parse_address(address)
        get_backend(scheme)
        if scheme in ("tcp", "tls") and not 0 < int(parse_host_port(location)[1]) < 65536:
            raise ValueError(f"port {parse_host_port(location)[1]} is not in 1..65535")
    except (ValueError, TypeError) as error:
        raise InputError(
            f"scheduler address {address!r} is not a Dask scheduler address "
            f"(tcp://HOST:PORT): {error}"
        ) from None
    return address


def connect_scheduler(address: str, timeout: float | None = None) -> Client:
    """A Client of the Dask scheduler at ``address``; InputError naming the address when
    nothing there answers as a scheduler within ``timeout`` seconds
    (:data:`SCHEDULER_TIMEOUT_S`): a closed port, or a socket that never speaks Dask's
    handshake (on which distributed itself would wait for ever)."""
    check_scheduler_address(address)
    seconds = SCHEDULER_TIMEOUT_S if timeout is None else timeout
    answer: queue.Queue[Client | BaseException] = queue.Queue()

    def attempt() -> None:
        try:
            answer.put(Client(address, timeout=seconds))
        except BaseException as error:  # handed to the caller
            answer.put(error)

    threading.Thread(target=attempt, daemon=True).start()  # left behind if it hangs
    try:
        result = answer.get(timeout=seconds + 1.0)
    except queue.Empty:
        result = TimeoutError(f"no answer to Dask's handshake within {seconds:g} s")
    if isinstance(result, (OSError, TimeoutError)):
        raise InputError(
            f"cannot connect to the Dask scheduler at {address}: {result} (is a scheduler "
            "running there? 'dask scheduler' starts one)"
        ) from None
    if isinstance(result, BaseException):
        raise result
    return result


@contextlib.contextmanager
def connect(client: Client | str | None, n_workers: int) -> Iterator[Client]:
    """``client`` itself, a Client of the scheduler at address ``client``, or (None) a
    LocalCluster of ``n_workers`` one-thread worker processes, closed on exit (its
    dashboard on a free port of 127.0.0.1 only, :data:`DASHBOARD`)."""
    if isinstance(client, Client):
        yield client
    elif isinstance(client, str):
        with connect_scheduler(client) as connected:
            yield connected
    else:
        with (
            LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=DASHBOARD,
            ) as cluster,
            Client(cluster) as local,
        ):
            yield local
