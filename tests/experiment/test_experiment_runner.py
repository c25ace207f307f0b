"""The runner end to end on a tiny simulated experiment, on a real two-worker LocalCluster."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shutil

import numpy as np
import pytest

from lookaround.app import cli
from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length, travel_headings
from lookaround.evaluate import (
    Coverage,
    PRSummary,
    ReverseRevisits,
    evaluate_matches,
    opposite_matches,
    recall_at_1_of_matches,
    recall_at_n,
)
from lookaround.experiment import PairResult, load_experiment, run_experiment
from lookaround.experiment.config import Split
from lookaround.experiment.runner import choose_grid_points
from lookaround.experiment.split import (
    opposite_driving,
    select_portions,
    training_portions,
)
from lookaround.experiment.tasks import search_segments
from lookaround.experiment.traversals import (
    load_rows,
    open_traversals,
    runs_to_rows,
    traversal_positions,
)
from lookaround.match import (
    SearchConfig,
    difference_matrix,
    match_descriptors,
    search_difference,
)
from lookaround.report import read_table_csv
from lookaround.sim import simulate

TINY = """
seed = 0
tuning_pairs = 1

[dataset]
kind = "simulated"
seed = 0
days = 4
[dataset.city]
blocks_x = 2
blocks_y = 2
[dataset.route]
n_edges = 3
retrace_edges = 1
[dataset.drive]
reverse_probability = 0.3     # some days driven the other way round (the place split)
[dataset.radar]
n_azimuths = 100
n_bins = 128
range_resolution = 1.2

[split]
train = 0.2
test = 0.8

[traversals]
training = [1]

[[representations]]
name = "raw-polar"

[grid]
R = [4, 8]
W = [6, 10]
"""

OUTPUTS = [
    "config.json", "pairs.csv", "grid.csv", "report.md",
    *(f"table{n}.{suffix}" for n in (1, 2) for suffix in ("md", "csv", "tex")),
]  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory, client):
    folder = tmp_path_factory.mktemp("experiment")
    (folder / "tiny.toml").write_text(TINY)
    config = load_experiment(folder / "tiny.toml")
    out = folder / "out"
    return config, out, run_experiment(config, out, client, command_line=["run", "tiny.toml"])


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_every_output_is_written_and_metrics_are_in_range(run):
    _, out, results = run
    for name in OUTPUTS:
        assert (out / name).is_file(), name
    assert set(results.rows) == {("raw-polar", s) for s in ("nn", "seqslam", "lay")}
    for summary in results.rows.values():
        for value in summary.to_dict().values():
            assert 0.0 <= value <= 1.0
    assert set(results.choices) == {("raw-polar", "seqslam"), ("raw-polar", "lay")}
    for choice in results.choices.values():
        assert choice.R in (4, 8) and choice.W in (6, 10)
    table2 = read_table_csv(out / "table2.csv")
    assert {names for names, _ in table2.rows} == set(results.rows)
    # empty (NaN) cells: a sequence search's R@5, R@10, R@25
    assert all(0.0 <= v <= 1.0 or math.isnan(v) for _, values in table2.rows for v in values)
    report = (out / "report.md").read_text()
    assert "This run" in report
    # figures of the first final pair; Fig. 4 needs both networks, absent here
    for n in (3, 5, 6):
        image = out / "figures" / f"fig{n}.png"
        assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/fig{n}.png" in report
    assert not (out / "figures" / "fig4.png").exists()
    # 2 sequence searches x 1 tuning pair x 4 grid points, then 3 searches x 1 final pair
    assert results.n_tasks == 8 + 3 and results.n_cached == 0
    assert len(list((out / "tasks").glob("*.json"))) == 11


def test_tuning_pairs_are_excluded_from_the_final_numbers(run):
    config, out, results = run
    assert results.map_index == 0  # traversal 1 is reserved for training
    assert set(results.tuning) | set(results.final) == {2, 3}
    assert not set(results.tuning) & set(results.final)
    final_rows = read_csv(out / "pairs.csv")
    assert {int(r["query"]) for r in final_rows} == set(results.final)
    assert {r["role"] for r in final_rows} == {"final"}
    assert {int(r["query"]) for r in read_csv(out / "grid.csv")} == set(results.tuning)
    for (rep, search), summary in results.rows.items():
        mine = [r for r in final_rows if (r["representation"], r["search"]) == (rep, search)]
        assert math.isclose(summary.auc, sum(float(r["auc"]) for r in mine) / len(mine))
        chosen = results.choices.get((rep, search))
        if chosen is not None:
            assert {(int(r["R"]), int(r["W"])) for r in mine} == {(chosen.R, chosen.W)}


RECALL_COLUMNS = ["recall_at_1", "recall_at_5", "recall_at_10", "recall_at_25"]


def direct_recall(config, task):
    """Recall@N of a saved task computed from its descriptors and test rows directly."""
    sequences = open_traversals(config.dataset)
    names = [s.name for s in sequences]

    def side(which, name):
        index = names.index(name)
        runs = [tuple(r) for r in task[f"{which}_rows"]]
        xy = traversal_positions(config.dataset, index, sequences[index])[runs_to_rows(runs)]
        return load_rows(task[f"{which}_descriptors"], runs), xy

    (map_desc, map_xy), (query_desc, query_xy) = (
        side("map", names[0]),
        side("query", task["query_name"]),
    )
    if task["settings"] is None:
        D = difference_matrix(map_desc, query_desc)
        return recall_at_n(D, map_xy, query_xy, task["radius"])
    matches = match_descriptors(map_desc, query_desc, SearchConfig.from_dict(task["settings"]))
    return {1: recall_at_1_of_matches(matches, map_xy, query_xy, task["radius"])}


def test_recall_at_n_per_pair_and_its_means_in_table_two(run):
    config, out, results = run
    assert results.map_index == 0
    tasks = {}  # (search, query name, R, W) -> the saved task record
    for path in (out / "tasks").glob("*.json"):
        task = json.loads(path.read_text())["task"]
        settings = task["settings"] or {"R": None, "W": None}
        tasks[task["search"], task["query_name"], settings["R"], settings["W"]] = task
    for name in ("pairs.csv", "grid.csv"):
        for row in read_csv(out / name):
            R, W = (int(row[k]) if row[k] else None for k in ("R", "W"))
            task = tasks[row["search"], row["query_name"], R, W]
            expected = direct_recall(config, task)
            got = {n: float(row[f"recall_at_{n}"]) for n in (1, 5, 10, 25)
                   if row[f"recall_at_{n}"]}  # fmt: skip
            assert got == expected  # exact: the same matrix, the same matches
            assert set(got) == ({1, 5, 10, 25} if row["search"] == "nn" else {1})
    final = [p for p in results.pairs if p.role == "final"]
    table2 = {names: values[6:10] for names, values in read_table_csv(out / "table2.csv").rows}
    for key, mean in results.recall.items():
        mine = [p.recall for p in final if (p.representation, p.search) == key]
        assert mean == {n: pytest.approx(sum(r[n] for r in mine) / len(mine)) for n in mine[0]}
        cells = table2[key]
        assert [math.isnan(c) for c in cells] == [n not in mean for n in (1, 5, 10, 25)]
        assert [c for c in cells if not math.isnan(c)] == [mean[n] for n in sorted(mean)]
    report = (out / "report.md").read_text()
    assert "| R@P=80% | R@1 | R@5 | R@10 | R@25 |" in report
    assert "| raw polar | LAY |" in report and " – | – | – |" in report


def test_reverse_revisit_metrics_per_pair_in_pairs_csv_table_two_and_the_report(run):
    config, out, results = run
    sequences = open_traversals(config.dataset)
    test = json.loads((out / "config.json").read_text())["test_rows"]

    def portion(index):
        xy = traversal_positions(config.dataset, index, sequences[index])
        rows = runs_to_rows(test[sequences[index].name])
        return xy[rows], travel_headings(xy)[rows]

    map_xy, map_heading = portion(results.map_index)
    rows = read_csv(out / "pairs.csv")
    for row in rows:
        query_xy, query_heading = portion(int(row["query"]))
        opposite = opposite_matches(map_xy, map_heading, query_xy, query_heading, config.radius)
        assert int(row["reverse_queries"]) == int(opposite.any(axis=0).sum())
        cells = row["reverse_recall"], row["reverse_auc"]
        if int(row["reverse_queries"]) == 0:
            assert cells == ("", "") and row["opposite_recall"] == ""
        else:
            assert all(0.0 <= float(c) <= 1.0 for c in cells)
            assert (row["opposite_recall"] != "") == (row["search"] == "nn")
    table2 = read_table_csv(out / "table2.csv")
    assert table2.columns[-5:-2] == ("rev. R@1", "rev. AUC", "opp. R@1")
    for names, values in table2.rows:
        mine = [p.reverse for p in results.pairs
                if p.role == "final" and (p.representation, p.search) == names
                and p.reverse.defined]  # fmt: skip
        reverse = values[-5:-2]  # then coverage and matched prec.
        if not mine:
            assert all(math.isnan(v) for v in reverse)
        else:
            assert reverse[0] == pytest.approx(np.mean([r.recall for r in mine]))
            assert reverse[1] == pytest.approx(np.mean([r.auc for r in mine]))
            if names[1] == "nn":  # the opposite-direction recall: NN rows only
                assert reverse[2] == pytest.approx(np.mean([r.opposite_recall for r in mine]))
            else:
                assert math.isnan(reverse[2])
    report = (out / "report.md").read_text()
    assert (
        "- **4b.** The mirrored search LAY boosts kRadar over SeqSLAM, on reverse revisits."
        in report
    )
    assert "## Table II beside the paper's" in report


def test_a_rerun_recomputes_no_task(run):
    config, out, first = run
    tasks = sorted((out / "tasks").glob("*.json"))
    embeddings = sorted((out / "embeddings").glob("*.npy"))
    mtimes = {p: p.stat().st_mtime_ns for p in [*tasks, *embeddings]}
    again = run_experiment(config, out)  # its own LocalCluster this time
    assert again.n_tasks == first.n_tasks and again.n_cached == first.n_tasks
    assert sorted((out / "tasks").glob("*.json")) == tasks
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    assert again.rows == first.rows and again.choices == first.choices
    assert again.recall == first.recall
    assert str(again.reverse) == str(first.reverse)  # NaN where undefined: compare as text


def test_only_the_test_rows_of_each_traversal_are_embedded(run):
    _, out, _ = run
    test_rows = json.loads((out / "config.json").read_text())["test_rows"]
    files = sorted((out / "embeddings").glob("*.npy"))
    assert len(files) == len(test_rows)  # one representation
    for path in files:
        rows = test_rows[path.name.split(".")[0]]
        assert json.loads(path.with_suffix(".json").read_text())["filled"] == rows
        descriptors = np.load(path)
        filled = np.zeros(len(descriptors), bool)
        filled[runs_to_rows(rows)] = True
        assert not filled.all() and np.isnan(descriptors[~filled]).all()
        assert np.isfinite(descriptors[filled]).all()


def test_a_changed_city_recomputes_the_embeddings_and_tasks(run, client, tmp_path):
    """[dataset.city] changed, same --out: the same traversal names, scan counts and poses,
    but other scans, so nothing may come from the cache."""
    config, out, first = run
    copy = shutil.copytree(out, tmp_path / "out")
    simulation = config.dataset.simulation
    city = dataclasses.replace(simulation.city, parked_car_fraction=0.9)
    dataset = dataclasses.replace(
        config.dataset, simulation=dataclasses.replace(simulation, city=city)
    )
    changed = dataclasses.replace(config, dataset=dataset)
    before = set((copy / "embeddings").glob("*.npy"))
    again = run_experiment(changed, copy, client)
    assert again.n_cached == 0 and again.n_tasks == first.n_tasks
    new = set((copy / "embeddings").glob("*.npy")) - before
    assert len(new) == len(before)  # every traversal embedded again, beside the old files
    old_days, new_days = open_traversals(config.dataset), open_traversals(dataset)
    assert [d.name for d in old_days] == [d.name for d in new_days]
    np.testing.assert_array_equal(old_days[0].poses, new_days[0].poses)
    for path in new:
        old = next(p for p in before if p.name.split(".")[0] == path.name.split(".")[0])
        assert not np.array_equal(np.load(path), np.load(old), equal_nan=True)
    assert (
        json.loads((copy / "config.json").read_text())["config"]["dataset"]
        != json.loads((out / "config.json").read_text())["config"]["dataset"]
    )


def test_run_refuses_a_folder_of_the_users_own_files(run, tmp_path, capsys):
    config, _, _ = run
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "config.json").write_text("my notes")
    (mine / "report.md").write_text("my report")
    with pytest.raises(InputError, match="lookaround did not write.*--force"):
        run_experiment(config, mine)
    assert (mine / "config.json").read_text() == "my notes"
    assert (mine / "report.md").read_text() == "my report"


def test_a_run_cut_short_computes_only_the_missing_tasks(run, client):
    config, out, first = run
    tasks = sorted((out / "tasks").glob("*.json"))
    lost, kept = tasks[:3], tasks[3:]  # as if the run had stopped before these finished
    for path in lost:
        path.unlink()
    mtimes = {p: p.stat().st_mtime_ns for p in kept}
    again = run_experiment(config, out, client)
    assert again.n_cached == first.n_tasks - 3
    assert all(p.is_file() for p in lost)
    assert {p: p.stat().st_mtime_ns for p in kept} == mtimes
    assert again.rows == first.rows and again.choices == first.choices


def test_a_wider_grid_computes_only_the_new_points(run, client):
    config, out, first = run
    wider = dataclasses.replace(config, grid=dataclasses.replace(config.grid, W=(6, 10, 12)))
    again = run_experiment(wider, out, client.scheduler.address)  # by scheduler address
    assert again.n_tasks == 2 * 6 + 3
    assert again.n_cached >= 2 * 4 + 1  # the old grid points and the NN pair
    assert again.rows[("raw-polar", "nn")] == first.rows[("raw-polar", "nn")]


def test_cli_run_prints_table_two(run, client, capsys):
    _, out, first = run
    toml = out.parent / "tiny.toml"
    argv = ["run", str(toml), "--out", str(out), "--scheduler", client.scheduler.address]
    assert cli.run(argv) == 0
    captured = capsys.readouterr()
    assert "| raw polar | LAY |" in captured.out and "AUC" in captured.out
    recorded = json.loads((out / "config.json").read_text())["command_line"]
    assert recorded == ["lookaround", *argv]


def test_cli_run_pdf_writes_a_pdf_beside_every_png_figure(run, client, capsys):
    _, out, first = run
    pdf_out = out.parent / "pdf"
    shutil.copytree(out, pdf_out)  # its embeddings are reused
    toml = out.parent / "tiny.toml"
    argv = ["run", str(toml), "--out", str(pdf_out), "--scheduler", client.scheduler.address]
    assert cli.run([*argv, "--pdf"]) == 0
    pngs = sorted((pdf_out / "figures").glob("*.png"))
    assert [p.stem for p in pngs] == ["fig3", "fig5", "fig6"]
    for png in pngs:
        assert png.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"
    recorded = json.loads((pdf_out / "config.json").read_text())
    assert recorded["config"]["report"] == {"pdf": True}
    assert recorded["command_line"] == ["lookaround", *argv, "--pdf"]
    assert not list((out / "figures").glob("*.pdf"))  # PNG only unless asked


def test_cli_run_names_the_bad_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("W = [6, 10]", "W = [6, 0]"))
    assert cli.run(["run", str(bad), "--out", str(tmp_path / "out")]) == 1
    assert "grid.W[1] must be an integer >= 1" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "change, message",
    [
        (
            ("W = [6, 10]", "W = [6, 100000000]"),
            r"grid: W = 100000000: its slowest trajectory "
            r"\(vmin = 0.8\) spans 80000001 map rows, more than the map's \d+",
        ),
        (("R = [4, 8]", "R = [4, 100000]"), r"grid: R = 100000 exceeds the map's \d+ rows"),
        (
            ('name = "raw-polar"', 'name = "kradar"\ncheckpoint = "absent.safetensors"'),
            r"representations: checkpoint of kradar not found: .*absent\.safetensors",
        ),
    ],
)
def test_grid_points_and_checkpoints_are_checked_before_any_task(tmp_path, change, message):
    from lookaround.core.errors import InputError

    (tmp_path / "x.toml").write_text(TINY.replace(*change))
    config = load_experiment(tmp_path / "x.toml")
    with pytest.raises(InputError, match=message):
        run_experiment(config, tmp_path / "out", "tcp://127.0.0.1:9")  # never reached
    written = {p.name for p in (tmp_path / "out").iterdir()}
    assert not written & {"config.json", "embeddings", "tasks"}  # nothing computed


def place_split(config, **keys):
    return dataclasses.replace(config, split=Split(by="place", **keys))


def test_place_split_tests_every_traversal_on_the_map_stretch_driven_both_ways(run, client):
    config, out, _ = run
    by_place = place_split(config, test_length=150.0, valid_length=40.0)
    sequences = simulate(config.dataset.simulation)
    map_xy = sequences[0].poses[:, :2]
    along = arc_length(map_xy)
    opposite = opposite_driving(map_xy, travel_headings(map_xy), config.radius)
    results = run_experiment(by_place, out / "place", client)
    record = json.loads((out / "place" / "config.json").read_text())
    s0, s1 = record["places"]["test_stretch"]
    assert s1 - s0 == 150.0 and record["places"]["buffer"] == config.radius
    # no other 150 m window of the map holds more of its opposite-direction driving
    inside = np.sum(opposite & (along >= s0) & (along <= s1))
    for start in np.arange(0.0, along[-1] - 150.0, 5.0):
        assert np.sum(opposite & (along >= start) & (along <= start + 150.0)) <= inside
    map_rows = runs_to_rows(record["test_rows"][sequences[0].name])
    np.testing.assert_array_equal(map_rows, np.flatnonzero((along >= s0) & (along <= s1)))
    assert record["places"]["map_scans"]["test"] == len(map_rows)
    test_places = map_xy[map_rows]
    for q in (2, 3):
        rows = runs_to_rows(record["test_rows"][sequences[q].name])
        xy = sequences[q].poses[rows, :2]
        # each test scan's nearest map place is a test place (2 x radius at most away)
        nearest = np.hypot(*(xy[:, None] - map_xy[None]).transpose(2, 0, 1)).argmin(axis=1)
        assert set(nearest) <= set(map_rows)
        assert record["test_segments"][sequences[q].name][0] == 0
        # a query driven the other way round tests the same places the other way
        against = np.cos(travel_headings(sequences[q].poses[:, :2])[rows]
                         - travel_headings(map_xy)[nearest])  # fmt: skip
        assert np.median(against) < 0 if sequences[q].reversed_route else np.median(against) > 0
    # no train or valid scan of any traversal within the radius of a test place: of the
    # map's or of any query's test scans
    test_places = np.concatenate([
        sequences[i].poses[runs_to_rows(record["test_rows"][sequences[i].name]), :2]
        for i in (0, 2, 3)
    ])  # fmt: skip
    for index, portion in training_portions(by_place, sequences).items():
        for runs in (portion.train, portion.valid):
            if runs:
                xy = portion.xy[runs_to_rows(runs)]
                gaps = np.hypot(*(xy[:, None] - test_places[None]).transpose(2, 0, 1))
                assert gaps.min() > config.radius, index
    assert training_portions(by_place, sequences)[1].train
    assert "the test region by place" in (out / "place" / "report.md").read_text()
    assert results.n_cached == 0 and set(results.rows) == set(run[2].rows)


def test_place_split_errors_name_the_key(run):
    config, _, _ = run
    sequences = simulate(config.dataset.simulation)
    cases = [
        (dict(test_length=5000.0), "split.test_length: a test stretch of 5000 m does not fit"),
        (dict(test_range=(4000.0, 5000.0)), r"split.test_range \[4000.0, 5000.0\] m holds no"),
        (dict(test_polygon=((1e5, 0), (1e5, 1), (1e5 + 1, 0))), "split.test_polygon holds no"),
        (dict(test_length=100.0, valid_length=1e4), "split.valid_length = 10000 m does not fit"),
    ]
    for keys, message in cases:
        with pytest.raises(InputError, match=message):
            select_portions(place_split(config, **keys), sequences, 0, [2, 3])


def test_spaced_searches_use_each_days_odometry_and_evaluate_every_scan(run, client):
    config, out, base = run
    spaced = dataclasses.replace(
        config,
        searches=(*config.searches, "seqslam-spaced", "lay-spaced"),
        search=config.search.replace(spacing=3.0),
    )
    results = run_experiment(spaced, out, client)
    assert results.n_cached == base.n_tasks  # the other searches' keys are unchanged
    days = simulate(config.dataset.simulation)
    test_rows = json.loads((out / "config.json").read_text())["test_rows"]
    final = [p for p in results.pairs if p.role == "final" and p.search == "lay-spaced"]
    assert final
    for pair in final:
        choice = results.choices["raw-polar", "lay-spaced"]
        rows = {name: runs_to_rows(runs) for name, runs in test_rows.items()}
        odometry = {
            d.name: arc_length(d.odometry_poses())[rows[d.name]] for d in days if d.name in rows
        }
        map_day = days[results.map_index]
        descriptors = {
            name: load_rows(path, test_rows[name])
            for name, path in (
                (d.name, next((out / "embeddings").glob(f"{d.name}.raw-polar*.npy")))
                for d in (map_day, days[pair.query])
            )
        }
        query = days[pair.query].name
        s = spaced.search.replace(R=choice.R, W=choice.W, direction="both", partial=True)
        segments = json.loads((out / "config.json").read_text())["test_segments"][query]
        D = difference_matrix(descriptors[map_day.name], descriptors[query])
        m = search_segments(
            D, s, segments, search_difference, (odometry[map_day.name], odometry[query])
        )
        xy = {
            name: traversal_positions(config.dataset, i, days[i])[rows[name]]
            for i, name in ((results.map_index, map_day.name), (pair.query, query))
        }
        direct = evaluate_matches(m, xy[map_day.name], xy[query], config.radius)
        assert pair.summary == direct.summary
        assert len(m) == len(rows[query])  # every query scan is evaluated
        assert pair.coverage.coverage == pytest.approx(m.defined.mean()) == 1.0  # partial
    pairs = read_csv(out / "pairs.csv")
    assert {float(p["coverage"]) for p in pairs if p["search"] == "nn"} == {1.0}
    table2 = read_table_csv(out / "table2.csv")
    assert table2.columns[-2:] == ("coverage", "matched prec.")
    assert {search for (_, search), _ in table2.rows} == set(spaced.searches)
    run_experiment(config, out, client)  # the module's run's outputs again (all cached)


def test_min_spacing_thins_the_test_rows_of_every_traversal(run, client):
    config, out, _ = run
    spacing = 6.0
    spaced = dataclasses.replace(
        config, split=dataclasses.replace(config.split, min_spacing=spacing)
    )
    results = run_experiment(spaced, out / "spaced", client)
    before = json.loads((out / "config.json").read_text())["test_rows"]
    after = json.loads((out / "spaced" / "config.json").read_text())["test_rows"]
    sequences = {s.name: s for s in simulate(config.dataset.simulation)}
    for name, runs in after.items():
        rows = np.concatenate([np.arange(a, b) for a, b in runs])
        full = np.concatenate([np.arange(a, b) for a, b in before[name]])
        assert set(rows) < set(full)  # a strict subset: stops and close scans dropped
        steps = np.linalg.norm(np.diff(sequences[name].poses[rows, :2], axis=0), axis=1)
        assert steps.min() >= spacing
    assert results.n_cached == 0 and set(results.rows) == set(run[2].rows)


def summary(precision_at_r80):
    return PRSummary(0.5, 0.5, 0.5, 0.5, 0.5, 0.5, precision_at_r80)


def test_grid_search_picks_the_best_mean_over_the_tuning_pairs():
    scores = {  # (R, W): precision at 80 % recall on tuning pairs 2 and 3
        (4, 6): (0.9, 0.1),  # best on one pair, mean 0.5
        (4, 10): (0.6, 0.6),  # best mean
        (8, 6): (0.2, 0.7),
        (8, 10): (0.6, 0.6),  # tied with (4, 10): the smaller R wins
    }
    grid = [
        PairResult(
            "kradar",
            "lay",
            q,
            f"day{q}",
            "tuning",
            R,
            W,
            summary(p),
            {1: 0.5},
            ReverseRevisits(0, math.nan, math.nan),
            Coverage(1.0, 0.5),
        )  # fmt: skip
        for (R, W), ps in scores.items()
        for q, p in zip((2, 3), ps, strict=True)
    ]
    choice = choose_grid_points(grid)[("kradar", "lay")]
    assert (choice.R, choice.W) == (4, 10) and math.isclose(choice.precision_at_r80, 0.6)
    assert choose_grid_points([]) == {}


def test_stride_keeps_every_kth_test_row_of_every_traversal(tmp_path):
    from lookaround.experiment.protocol import (
        choose_map,
        query_traversals,
    )

    (tmp_path / "tiny.toml").write_text(TINY)
    config = load_experiment(tmp_path / "tiny.toml")
    sequences = open_traversals(config.dataset)
    map_index = choose_map(len(sequences), config.training, config.map)
    queries = query_traversals(len(sequences), config.training, map_index)
    every = select_portions(config, sequences, map_index, queries)
    third = select_portions(dataclasses.replace(config, stride=3), sequences, map_index, queries)
    assert set(third) == set(every)
    for index, portion in every.items():
        np.testing.assert_array_equal(third[index].rows, portion.rows[::3])
        np.testing.assert_array_equal(third[index].xy, portion.xy[::3])


def test_training_free_rows_with_options_their_distance_and_a_stride(tmp_path, client):
    text = "stride = 2\n" + TINY.replace(
        '[[representations]]\nname = "raw-polar"\n',
        """
[[representations]]
name = "scan-context"
rings = 8
sectors = 20
[[representations]]
name = "fft-vlad"
clusters = 8
bins = 64
seed = 1
""",
    )
    (tmp_path / "tf.toml").write_text(text)
    config = load_experiment(tmp_path / "tf.toml")
    assert config.stride == 2
    assert config.representations[1].options == (("bins", 64), ("clusters", 8))
    results = run_experiment(config, tmp_path / "out", client)
    assert {rep for rep, _ in results.rows} == {"scan-context", "fft-vlad"}
    tasks = [json.loads(p.read_text())["task"] for p in (tmp_path / "out" / "tasks").glob("*")]
    distances = {(t["representation"], t["distance"]) for t in tasks}
    assert distances == {("scan-context", "shift-cosine:20"), ("fft-vlad", "euclidean")}
    rows = json.loads((tmp_path / "out" / "config.json").read_text())["test_rows"]
    assert all(b - a == 1 for runs in rows.values() for a, b in runs)  # every 2nd row
    embedded = [p.name for p in (tmp_path / "out" / "embeddings").glob("*.npy")]
    assert any(".fft-vlad-8x33-64b-2.592m-1.2m-" in name for name in embedded)
    assert any(".scan-context-8x20-2.592-all-1.2m." in name for name in embedded)
    # a VLAD of more range bins than the scans have is refused, naming the option
    (tmp_path / "wide.toml").write_text(text.replace("bins = 64", "bins = 512"))
    with pytest.raises(Exception, match="bins=512"):
        run_experiment(load_experiment(tmp_path / "wide.toml"), tmp_path / "wide", client)


def test_the_local_cluster_dashboard_listens_on_localhost_only():
    from pathlib import Path

    from lookaround.experiment.tasks import connect

    table = Path("/proc/net/tcp")
    if not table.is_file():
        pytest.skip("needs Linux's /proc/net/tcp")
    with connect(None, 1) as local:
        port = local.scheduler_info()["services"]["dashboard"]
        listening = [line.split() for line in table.read_text().splitlines()[1:]]
        hosts = {local_address.split(":")[0] for _, local_address, _, state, *_ in listening
                 if int(local_address.split(":")[1], 16) == port and state == "0A"}  # fmt: skip
    assert hosts == {"0100007F"}  # 127.0.0.1, little-endian hex; not 00000000 (any)


def test_training_portions_are_the_first_fractions_of_each_training_traversal(tmp_path):

    (tmp_path / "tiny.toml").write_text(TINY.replace("train = 0.2", "train = 0.15\nvalid = 0.05"))
    config = load_experiment(tmp_path / "tiny.toml")
    sequences = open_traversals(config.dataset)
    portions = training_portions(config, sequences)
    assert set(portions) == {1}
    portion, times = portions[1], sequences[1].timestamps
    train, valid = runs_to_rows(portion.train), runs_to_rows(portion.valid)
    fraction = (times - times[0]) / (times[-1] - times[0])
    assert train[0] == 0 and valid[0] == train[-1] + 1
    assert fraction[train].max() < 0.15 <= fraction[valid].min()
    assert fraction[valid].max() < 0.2 <= fraction[valid[-1] + 1]
    assert portion.xy.shape == (len(sequences[1]), 2)
    no_valid = dataclasses.replace(config, split=dataclasses.replace(config.split, valid=0.0))
    assert training_portions(no_valid, sequences)[1].valid == ()
