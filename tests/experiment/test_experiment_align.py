"""The runner on the output of ``lookaround align``: simulated Oxford folders, aligned, run."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil

import numpy as np
import pytest

from lookaround.app import cli
from lookaround.core.errors import InputError
from lookaround.core.geometry import compose, transform_points
from lookaround.data import open_sequence, read_kitti_poses
from lookaround.experiment import Split, load_experiment, run_experiment
from lookaround.experiment.split import (
    cut_test_portion,
)
from lookaround.experiment.traversals import (
    traversal_positions,
)
from lookaround.sim import (
    CityConfig,
    DriveConfig,
    RadarConfig,
    RouteConfig,
    SimulationConfig,
    write_simulation,
)

# Every day stops at every turn (and nowhere else), so most days stop at a common point
# (seed 4: the map and two queries are trimmed there, one query is kept whole).
SIMULATION = SimulationConfig(
    seed=4,
    n_days=4,
    city=CityConfig(blocks_x=2, blocks_y=2),
    route=RouteConfig(n_edges=3, retrace_edges=1),
    drive=DriveConfig(turn_stop_probability=1.0, traffic_stops_per_km=0.0, stand_at_start=False),
    radar=RadarConfig(n_azimuths=100, n_bins=128, range_resolution=1.2),
)

EXPERIMENT = """
tuning_pairs = 1
[dataset]
kind = "real"
sequences = {sequences}
alignment = "aligned/alignment.json"
[split]
train = 0.2
test = 0.8
[[representations]]
name = "raw-polar"
[grid]
R = [4]
W = [6, 10]
"""


@pytest.fixture(scope="module")
def aligned(tmp_path_factory):
    """Simulated folders, ``lookaround align`` run on them, and an experiment file."""
    root = tmp_path_factory.mktemp("aligned-experiment")
    folders = write_simulation(SIMULATION, root)
    argv = ["align", *(str(f) for f in folders), "--out", str(root / "aligned")]
    assert cli.run(argv) == 0
    names = [f.name for f in folders]
    (root / "exp.toml").write_text(EXPERIMENT.format(sequences=names))
    summary = json.loads((root / "aligned" / "alignment.json").read_text())
    starts = {summary["map"]: summary["map_start"]}
    starts.update({q["name"]: q["query_start"] for q in summary["queries"]})
    return root, folders, starts


@pytest.fixture(scope="module")
def run(aligned):
    root, _, _ = aligned
    config = load_experiment(root / "exp.toml")
    return config, run_experiment(config, root / "out", n_workers=1)


def test_the_data_has_trimmed_and_untrimmed_traversals(aligned):
    _, folders, starts = aligned
    trimmed = [name for name, start in starts.items() if start > 0]
    assert len(trimmed) >= 2 and len(trimmed) < len(folders)


def test_positions_are_the_aligned_poses_with_the_trimmed_scans_unknown(aligned, run):
    root, folders, starts = aligned
    config, _ = run
    summary = json.loads((root / "aligned" / "alignment.json").read_text())
    offsets = {q["name"]: np.array(q["T_map_query"]) for q in summary["queries"]}
    offsets[summary["map"]] = np.zeros(3)
    for index, folder in enumerate(folders):
        sequence = open_sequence(folder)
        xy = traversal_positions(config.dataset, index, sequence)
        start = starts[sequence.name]
        assert xy.shape == (len(sequence), 2)
        assert np.isnan(xy[:start]).all() and np.isfinite(xy[start:]).all()
        # scan i holds the alignment's offset applied to the sequence's own pose i
        own = compose(offsets[sequence.name], sequence.poses[start:])
        np.testing.assert_allclose(xy[start:], own[:, :2], atol=1e-9)


def test_positions_agree_with_the_simulated_ground_truth(aligned, run):
    _, folders, starts = aligned
    config, _ = run
    truth = [read_kitti_poses(f / "gt" / "ground_truth_kitti.txt") for f in folders]
    T_world_map = truth[0][0]  # the map's odometry frame starts at its true first pose
    for index, folder in enumerate(folders):
        sequence = open_sequence(folder)
        start = starts[sequence.name]
        xy = traversal_positions(config.dataset, index, sequence)[start:]
        error = np.hypot(*(transform_points(T_world_map, xy) - truth[index][start:, :2]).T)
        # align's residuals here are 1-2 m (median), on top of the odometry's drift
        assert np.median(error) < 3.0 and error.max() < 6.0, sequence.name


def test_the_experiment_evaluates_only_scans_with_known_poses(aligned, run):
    root, folders, starts = aligned
    _, results = run
    assert set(results.rows) == {("raw-polar", s) for s in ("nn", "seqslam", "lay")}
    for summary in results.rows.values():
        assert all(0.0 <= v <= 1.0 for v in summary.to_dict().values())
    test_rows = json.loads((root / "out" / "config.json").read_text())["test_rows"]
    for folder in folders:
        sequence = open_sequence(folder)
        start = starts[sequence.name]
        # the last 80 % of the aligned span's duration, not of the whole sequence's
        first, last = cut_test_portion(sequence.timestamps[start:], 0.2, 0.0)
        assert test_rows[sequence.name] == [[start + first, start + last]]
    assert (root / "out" / "figures" / "fig6.png").is_file()


def test_the_place_split_uses_only_scans_with_known_poses(aligned, run):
    root, _, starts = aligned
    config, first = run
    by_place = dataclasses.replace(config, split=Split(by="place", test_length=120.0))
    results = run_experiment(by_place, root / "place", n_workers=1)
    assert set(results.rows) == set(first.rows)
    record = json.loads((root / "place" / "config.json").read_text())
    for name, runs in record["test_rows"].items():
        assert runs and all(starts[name] <= a < b for a, b in runs), name
        assert record["test_segments"][name][0] == 0
    assert record["places"]["test_stretch"][1] - record["places"]["test_stretch"][0] == 120.0


def edited_alignment(folders, root, tmp_path, edit):
    """The experiment on a copy of the align output whose ``alignment.json`` ``edit`` changed."""
    shutil.copytree(root / "aligned", tmp_path / "aligned")
    path = tmp_path / "aligned" / "alignment.json"
    summary = json.loads(path.read_text())
    edit(summary)
    path.write_text(json.dumps(summary))
    (tmp_path / "exp.toml").write_text(EXPERIMENT.format(sequences=[str(f) for f in folders]))
    return load_experiment(tmp_path / "exp.toml")


def test_a_traversal_missing_from_the_alignment_is_named(aligned, tmp_path):
    root, folders, _ = aligned
    config = edited_alignment(folders, root, tmp_path, lambda s: s["queries"].pop(0))
    missing = json.loads((root / "aligned" / "alignment.json").read_text())["queries"][0]
    index = [f.name for f in folders].index(missing["name"])
    message = (
        f"dataset.alignment, for dataset.sequences[{index}]: "
        f"{tmp_path / 'aligned' / 'alignment.json'} has no traversal {missing['name']!r}"
    )
    with pytest.raises(InputError, match=re.escape(message)):
        run_experiment(config, tmp_path / "out", n_workers=1)


def test_an_alignment_of_another_sequence_is_named(aligned, tmp_path):
    root, folders, _ = aligned

    def shift(summary):
        summary["map_start"] += 1  # as if the map had one scan more than the one aligned

    config = edited_alignment(folders, root, tmp_path, shift)
    message = re.escape(f"{tmp_path / 'aligned'}/") + r"\S+_aligned.txt: \d+ poses, but"
    with pytest.raises(InputError, match=message):
        run_experiment(config, tmp_path / "out", n_workers=1)
