"""The experiment's tasks: one pair's evaluation tasks run together give each task's own
result, are saved one by one and cached by their record; an embedding task opens one
traversal."""

from __future__ import annotations

import dataclasses
import http.server
import json
import socket
import threading
from pathlib import Path

import numpy as np
import pytest
from distributed import Client, LocalCluster

from lookaround.app import cli
from lookaround.core.errors import InputError
from lookaround.core.geometry import travel_headings
from lookaround.evaluate import (
    evaluate_ball_search,
    evaluate_matches,
    match_coverage,
    opposed_headings,
    opposite_matches,
    recall_at_1_of_matches,
    recall_at_n,
    reverse_revisits_of_ball_search,
    reverse_revisits_of_matches,
)
from lookaround.experiment import tasks
from lookaround.experiment.config import SimulatedDataset
from lookaround.experiment.tasks import (
    TASK_VERSION,
    EvaluationTask,
    TaskCache,
    embed_traversal,
    evaluate_pair,
    search_segments,
)
from lookaround.experiment.traversals import (
    load_rows,
    open_traversal,
    open_traversals,
)
from lookaround.match import (
    SearchConfig,
    difference_matrix,
    enhance_contrast,
    match_descriptors,
    nearest_neighbour,
    sequence_search,
)
from lookaround.match.registry import search_direction
from lookaround.represent.registry import RepresentationSpec, build_representation
from lookaround.sim import CityConfig, RadarConfig, RouteConfig, SimulationConfig
from lookaround.sim.synthetic import synthetic_pair

RADIUS = 15.0
MAP_ROWS = ((0, 120), (130, 260))
QUERY_ROWS = ((10, 250),)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A synthetic pair saved as descriptor files, and its test rows' positions."""
    folder = tmp_path_factory.mktemp("descriptors")
    p = synthetic_pair(260, seed=3)
    np.save(folder / "map.npy", p.map_desc)
    np.save(folder / "query.npy", p.query_desc[:250])
    map_rows = np.r_[0:120, 130:260]
    return {
        "map": str(folder / "map.npy"),
        "query": str(folder / "query.npy"),
        "map_desc": p.map_desc[map_rows],
        "query_desc": p.query_desc[10:250],
        "map_xy": p.map_xy[map_rows],
        "query_xy": p.query_xy[10:250],
        "map_heading": travel_headings(p.map_xy)[map_rows],
        "query_heading": travel_headings(p.query_xy)[10:250],
    }


def headings(pair):
    """The pair's headings as :func:`evaluate_pair` takes them."""
    return {"map_heading": pair["map_heading"], "query_heading": pair["query_heading"]}


def job(pair, tasks):
    """The tasks with the pair's positions and headings (no odometry: no spaced search), as
    :class:`TaskCache` runs them."""
    return (
        tasks,
        pair["map_xy"],
        pair["query_xy"],
        pair["map_heading"],
        pair["query_heading"],
        None,
    )


def task(pair, search, R=None, W=None, radius=RADIUS):
    settings = None
    if search != "nn":
        direction = search_direction(search)
        settings = SearchConfig(R=R, W=W, direction=direction, vmin=0.7, rwindow=8)
    return EvaluationTask("raw-polar", search, "day2", pair["map"], MAP_ROWS, pair["query"],
                          QUERY_ROWS, radius, settings)  # fmt: skip


def grid(pair):
    """NN and a 3 x 3 grid of both sequence searches, not in order of R."""
    return [task(pair, "nn")] + [
        task(pair, search, R, W)
        for search in ("seqslam", "lay")
        for W in (6, 10, 14)
        for R in (8, 4, 12)
    ]


def alone(pair, t):
    """The task evaluated by itself: the pipeline from the descriptors."""
    xy = pair["map_xy"], pair["query_xy"]
    opposite = opposite_matches(pair["map_xy"], pair["map_heading"], pair["query_xy"],
                                pair["query_heading"], t.radius)  # fmt: skip
    if t.settings is None:
        D = difference_matrix(pair["map_desc"], pair["query_desc"])
        evaluation = evaluate_ball_search(D, *xy, t.radius)
        recall = {str(n): r for n, r in recall_at_n(D, *xy, t.radius).items()}
        opposed = opposed_headings(pair["map_heading"], pair["query_heading"])
        reverse = reverse_revisits_of_ball_search(D, opposite, opposed)
        top = nearest_neighbour(D)  # its coverage: of the top-1 match
        coverage = match_coverage(top, evaluate_matches(top, *xy, t.radius).correct)
    else:
        matches = match_descriptors(pair["map_desc"], pair["query_desc"], t.settings)
        evaluation = evaluate_matches(matches, *xy, t.radius)
        recall = {"1": recall_at_1_of_matches(matches, *xy, t.radius)}
        reverse = reverse_revisits_of_matches(matches, opposite)
        coverage = match_coverage(matches, evaluation.correct)
    opposite_recall = reverse.opposite_recall if t.settings is None else None
    return {"summary": evaluation.summary.to_dict(), "recall": recall,
            "reverse": {"n_queries": reverse.n_queries, "recall": reverse.recall,
                        "auc": reverse.auc, "opposite_recall": opposite_recall},
            "coverage": coverage.to_dict()}  # fmt: skip


def test_a_pair_evaluated_at_once_gives_each_task_its_own_result(pair, tmp_path):
    tasks = grid(pair)
    paths = [str(tmp_path / f"{i}.json") for i in range(len(tasks))]
    results = evaluate_pair(tasks, pair["map_xy"], pair["query_xy"], paths, **headings(pair))
    assert results == [alone(pair, t) for t in tasks]  # bit-identical
    one_by_one = [
        evaluate_pair([t], pair["map_xy"], pair["query_xy"], [str(tmp_path / "one.json")],
                      **headings(pair))[0]
        for t in tasks
    ]  # fmt: skip
    assert results == one_by_one
    assert len({json.dumps(r["summary"]) for r in results}) > len(tasks) // 2  # points differ
    # NN: Recall@1, 5, 10, 25 of the raw matrix; a sequence search: Recall@1 of its matches
    assert [set(r["recall"]) for r in results] == [{"1", "5", "10", "25"}] + [{"1"}] * 18
    assert 0.0 < results[0]["recall"]["1"] <= results[0]["recall"]["25"] <= 1.0
    # a third of the query is driven against the map: the mirrored search finds more of it
    reverse = {t.search: [] for t in tasks}
    for t, r in zip(tasks, results, strict=True):
        reverse[t.search].append(r["reverse"])
    assert reverse["nn"][0]["n_queries"] > 50
    assert {r["n_queries"] for rs in reverse.values() for r in rs} == {
        reverse["nn"][0]["n_queries"]
    }
    mean_auc = {s: np.mean([r["auc"] for r in rs]) for s, rs in reverse.items()}
    assert mean_auc["lay"] > 2 * mean_auc["seqslam"]
    for t, path, result in zip(tasks, paths, results, strict=True):
        saved = json.loads(open(path).read())
        assert saved == {"task": t.to_dict(), **result}
        assert saved["task"]["version"] == TASK_VERSION


def test_tasks_are_saved_as_they_finish_and_a_failure_names_the_task(pair, tmp_path):
    tasks = [task(pair, "lay", 4, 6), task(pair, "seqslam", 4, 10),
             task(pair, "lay", 8, 6, radius=1e-9)]  # fmt: skip
    paths = [str(tmp_path / f"{i}.json") for i in range(3)]
    with pytest.raises(InputError, match="raw-polar lay on query day2: no query position"):
        evaluate_pair(tasks, pair["map_xy"], pair["query_xy"], paths, **headings(pair))
    assert [(tmp_path / f"{i}.json").is_file() for i in range(3)] == [True, True, False]


@pytest.mark.parametrize("direction", ["forward", "both"])
def test_no_trajectory_spans_a_gap_between_query_segments(pair, direction):
    DD = enhance_contrast(difference_matrix(pair["map_desc"], pair["query_desc"]), R=8)
    settings = SearchConfig(W=10, direction=direction, vmin=0.7, rwindow=8)
    h, n = settings.half, DD.shape[1]
    whole = sequence_search(DD, settings)
    split = search_segments(DD, settings, (0, 100, 103))
    # each run searched alone, as if the other columns were not there
    for a, b in ((0, 100), (100, 103), (103, n)):
        alone_ = sequence_search(DD[:, a:b], settings)
        np.testing.assert_array_equal(split.index[a:b], alone_.index)
        np.testing.assert_array_equal(split.score[a:b], alone_.score)
        np.testing.assert_array_equal(split.direction[a:b], alone_.direction)
    # matched: the columns whose whole window lies in one run; a 3-column run gets none
    windowed = np.zeros(n, bool)
    windowed[h : 100 - h] = windowed[103 + h : n - h] = True
    np.testing.assert_array_equal(split.defined, windowed)
    assert whole.defined[100 - h : 103 + h].all()  # the whole search spans the gap there
    inside = windowed & whole.defined
    np.testing.assert_array_equal(split.index[inside], whole.index[inside])
    assert (search_segments(DD, settings).index == whole.index).all()


def test_a_task_with_query_segments_pools_their_matches(pair, tmp_path):
    segments = (0, 100)
    base = task(pair, "lay", 4, 10)
    split = dataclasses.replace(base, query_segments=segments)
    assert split.to_dict()["query_segments"] == [0, 100] and split.pair != base.pair
    [result] = evaluate_pair(
        [split], pair["map_xy"], pair["query_xy"], [str(tmp_path / "a")], **headings(pair)
    )
    DD = enhance_contrast(difference_matrix(pair["map_desc"], pair["query_desc"]), R=4)
    matches = search_segments(DD, split.settings, segments)
    expected = evaluate_matches(matches, pair["map_xy"], pair["query_xy"], RADIUS)
    assert result["summary"] == expected.summary.to_dict()
    assert result["recall"]["1"] == recall_at_1_of_matches(
        matches, pair["map_xy"], pair["query_xy"], RADIUS
    )
    assert result != alone(pair, base)  # the columns around the gap lost their matches
    for bad in ((), (3,), (0, 5, 5)):
        with pytest.raises(InputError, match="query_segments must increase from 0"):
            dataclasses.replace(base, query_segments=bad)


def test_each_task_finds_its_reverse_revisits_within_its_own_radius(pair, tmp_path):
    tasks = [task(pair, "lay", 8, 10, radius=r) for r in (5.0, RADIUS)]
    paths = [str(tmp_path / f"{i}.json") for i in range(2)]
    together = evaluate_pair(tasks, pair["map_xy"], pair["query_xy"], paths, **headings(pair))
    assert together == [alone(pair, t) for t in tasks]
    assert together[0]["reverse"]["n_queries"] < together[1]["reverse"]["n_queries"]


def test_tasks_of_different_pairs_are_refused(pair, tmp_path):
    other = EvaluationTask("raw-polar", "nn", "day2", pair["map"], ((0, 100),), pair["query"],
                           QUERY_ROWS, RADIUS)  # fmt: skip
    with pytest.raises(InputError, match="different map/query pairs"):
        evaluate_pair([task(pair, "nn"), other], pair["map_xy"], pair["query_xy"], ["a", "b"],
                      **headings(pair))  # fmt: skip
    with pytest.raises(InputError, match="2 tasks but 1 paths"):
        evaluate_pair([task(pair, "nn")] * 2, pair["map_xy"], pair["query_xy"], ["a"],
                      **headings(pair))  # fmt: skip


def test_a_task_has_settings_exactly_when_its_search_is_a_sequence_search(pair):
    base = dict(representation="raw-polar", query_name="day2", map_descriptors=pair["map"],
                map_rows=MAP_ROWS, query_descriptors=pair["query"], query_rows=QUERY_ROWS,
                radius=RADIUS)  # fmt: skip
    with pytest.raises(InputError, match="search 'nn' takes no search settings"):
        EvaluationTask(search="nn", settings=SearchConfig(), **base)
    with pytest.raises(InputError, match="search 'lay' needs search settings with direction"):
        EvaluationTask(search="lay", **base)
    with pytest.raises(InputError, match="'seqslam' needs search settings with direction 'fo"):
        EvaluationTask(search="seqslam", settings=SearchConfig(direction="both"), **base)
    with pytest.raises(InputError, match="unknown search 'sad'"):
        EvaluationTask(search="sad", **base)


@pytest.fixture(scope="module")
def client():
    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster,
        Client(cluster) as connected,
    ):
        yield connected


def test_the_cache_runs_only_missing_tasks_and_counts_them_in_progress(pair, tmp_path, client):
    calls = []
    cache = TaskCache(client, tmp_path, progress=lambda *call: calls.append(call))
    tasks = grid(pair)
    jobs = [job(pair, tasks[:7]), job(pair, tasks[7:])]
    first = cache.run(jobs, "tuning")
    assert [s for group in first for s in group] == [alone(pair, t) for t in tasks]
    assert (cache.n_tasks, cache.n_cached) == (19, 0)
    assert calls[0] == ("tuning", 0, 19) and calls[-1] == ("tuning", 19, 19) and len(calls) == 3
    files = sorted(tmp_path.glob("*.json"))
    assert len(files) == 19
    # an interrupted run: two results lost, one written by another version of the task
    files[0].unlink()
    files[1].unlink()
    stale = json.loads(files[2].read_text())
    stale["task"]["version"] = TASK_VERSION - 1
    files[2].write_text(json.dumps(stale))
    calls.clear()
    again = cache.run(jobs, "tuning")
    assert again == first
    assert (cache.n_tasks, cache.n_cached) == (38, 16)
    assert calls[0] == ("tuning", 0, 3) and calls[-1] == ("tuning", 3, 3)
    assert json.loads(files[2].read_text())["task"]["version"] == TASK_VERSION
    calls.clear()
    assert cache.run(jobs, "tuning") == first and calls == []  # all cached: nothing to report


def test_the_cache_recomputes_a_task_saved_without_its_recall(pair, tmp_path, client):
    cache = TaskCache(client, tmp_path)
    jobs = [job(pair, [task(pair, "nn"), task(pair, "lay", 4, 6)])]
    first = cache.run(jobs, "final")
    for key in ("recall", "reverse"):  # as versions 2 and 4 wrote them: without those
        for path in tmp_path.glob("*.json"):
            saved = json.loads(path.read_text())
            del saved[key]
            path.write_text(json.dumps(saved))
        again = cache.run(jobs, "final")
        assert again == first and cache.n_cached == 0
        assert all(key in json.loads(p.read_text()) for p in tmp_path.glob("*.json"))


def test_the_cache_key_covers_the_headings(pair, tmp_path, client):
    cache = TaskCache(client, tmp_path)
    jobs = [job(pair, [task(pair, "lay", 4, 6)])]
    cache.run(jobs, "final")
    turned = (*jobs[0][:4], pair["query_heading"] + np.pi, None)  # the query driven back
    cache.run([turned], "final")
    assert (cache.n_tasks, cache.n_cached) == (2, 0) and len(list(tmp_path.glob("*.json"))) == 2


def small_days(n_azimuths: int, n_bins: int, range_resolution: float) -> SimulatedDataset:
    """Three simulated days of a two-block route, scans of the given size."""
    return SimulatedDataset(
        SimulationConfig(
            seed=1, n_days=3, city=CityConfig(blocks_x=2, blocks_y=2),
            route=RouteConfig(n_edges=2, retrace_edges=1),
            radar=RadarConfig(n_azimuths=n_azimuths, n_bins=n_bins,
                              range_resolution=range_resolution),
        )
    )  # fmt: skip


def test_embed_traversal_embeds_the_one_traversal_it_names(tmp_path):
    dataset = small_days(50, 64, 2.0)
    days = open_traversals(dataset)
    assert open_traversal(dataset, 2).name == days[2].name
    np.testing.assert_array_equal(open_traversal(dataset, 2).timestamps, days[2].timestamps)
    specs = [
        RepresentationSpec("raw-polar"),
        RepresentationSpec("ring-key", options=(("rings", 16),)),
    ]
    polar, ring = map(Path, embed_traversal(dataset, 2, specs, str(tmp_path)))
    assert polar.name.startswith(days[2].name + ".raw-polar-")
    assert ring.name.startswith(days[2].name + ".ring-key")
    assert np.load(polar).shape[0] == np.load(ring).shape[0] == len(days[2])


def test_embed_traversal_fills_only_the_rows_it_is_given(tmp_path):
    dataset = small_days(50, 64, 2.0)
    runs = ((3, 9), (20, 24))
    spec = RepresentationSpec("raw-polar")
    (part,) = embed_traversal(dataset, 1, [spec], str(tmp_path / "part"), rows=runs)
    (whole,) = embed_traversal(dataset, 1, [spec], str(tmp_path / "whole"))
    np.testing.assert_array_equal(load_rows(part, runs), load_rows(whole, runs))
    with pytest.raises(InputError, match=r"rows \(\(0, 4\),\) were not all embedded"):
        load_rows(part, ((0, 4),))


def test_embed_traversal_fits_on_the_map_traversal_only(tmp_path):
    dataset = small_days(40, 512, 0.3)
    days = open_traversals(dataset)
    spec = [RepresentationSpec("vlad")]
    with pytest.raises(InputError, match="vlad must be fitted on the map traversal"):
        embed_traversal(dataset, 2, spec, str(tmp_path))
    (query,) = map(Path, embed_traversal(dataset, 2, spec, str(tmp_path), fit_on=0))
    (map_,) = map(Path, embed_traversal(dataset, 0, spec, str(tmp_path), fit_on=0))
    (other,) = map(Path, embed_traversal(dataset, 2, spec, str(tmp_path), fit_on=1))
    key = build_representation(spec[0], range_resolution=0.3).fit(days[0]).key
    assert key in map_.name and key in query.name  # one vocabulary: the map's
    assert key not in other.name  # fitted on another traversal: another vocabulary
    assert np.load(query).shape[0] == len(days[2])


@pytest.fixture
def silent_port():
    """A listening socket that never answers (nor accepts): its tcp:// address."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    server.close()


@pytest.fixture
def http_port():
    """An HTTP server, which waits for a request Dask never sends: its tcp:// address."""

    class Quiet(http.server.BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    server.daemon_threads = True  # a handler waits for a request line Dask never sends
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"tcp://127.0.0.1:{server.server_port}"
    server.shutdown()
    server.server_close()


def _closed_port() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{probe.getsockname()[1]}"


@pytest.mark.parametrize("where", ["silent", "http", "closed"])
def test_a_scheduler_address_where_no_scheduler_answers_times_out_naming_it(
    where, request, monkeypatch
):
    address = _closed_port() if where == "closed" else request.getfixturevalue(f"{where}_port")
    monkeypatch.setattr(tasks, "SCHEDULER_TIMEOUT_S", 1.0)
    with pytest.raises(InputError, match=f"cannot connect to the Dask scheduler at {address}"):
        with tasks.connect(address, n_workers=1):
            pass


@pytest.mark.parametrize("address", ["not-an-address", "tcp://127.0.0.1:", "foo://h:1",
                                     "tcp://h:70000"])  # fmt: skip
def test_a_scheduler_address_that_is_not_one_is_refused_naming_it(address, tmp_path, capsys):
    with pytest.raises(InputError, match=f"scheduler address '{address}' is not a Dask"):
        tasks.check_scheduler_address(address)
    (tmp_path / "e.toml").write_text('[dataset]\nkind = "simulated"\n')
    argv = ["run", str(tmp_path / "e.toml"), "--out", str(tmp_path / "out")]
    assert cli.run([*argv, "--scheduler", address]) == 1
    assert f"'{address}' is not a Dask scheduler address" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_city_too_large_to_simulate_is_refused_before_any_work(tmp_path, capsys):
    experiment = tmp_path / "e.toml"
    experiment.write_text(
        '[dataset]\nkind = "simulated"\ndays = 3\n[dataset.city]\nblocks_x = 1000000\n'
        '[[representations]]\nname = "raw-polar"\n'
    )
    assert cli.run(["run", str(experiment), "--out", str(tmp_path / "out")]) == 1
    assert "city blocks_x must be <= 64, got 1000000" in capsys.readouterr().err
    assert not (tmp_path / "out" / "embeddings").exists()


def test_a_stride_that_leaves_too_few_test_rows_is_named(tmp_path, capsys):
    experiment = tmp_path / "e.toml"
    experiment.write_text(
        'stride = 100000\ntuning_pairs = 1\n[dataset]\nkind = "simulated"\ndays = 3\n'
        "[dataset.city]\nblocks_x = 2\nblocks_y = 2\n"
        "[dataset.route]\nn_edges = 3\nretrace_edges = 1\n"
        "[dataset.radar]\nn_azimuths = 40\nn_bins = 32\n[split]\ntrain = 0.2\ntest = 0.8\n"
        '[[representations]]\nname = "raw-polar"\n[grid]\nR = [4]\nW = [6]\n'
    )
    assert cli.run(["run", str(experiment), "--out", str(tmp_path / "out")]) == 1
    error = " ".join(capsys.readouterr().err.split())
    assert "grid, with stride = 100000 keeping 1 test rows of the map: R = " in error
