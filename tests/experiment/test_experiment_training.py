"""Training inside the experiment: the ``[training]`` section, the guard against test
places, a tiny simulated experiment that trains once and reuses, ``lookaround train
--experiment`` and ``--alignment``."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from represent_helpers import assignment_gradient_share
from test_experiment_align import SIMULATION as ALIGNED_SIMULATION
from test_experiment_runner import TINY

from lookaround.app import cli
from lookaround.core.errors import InputError
from lookaround.data import open_sequence
from lookaround.data.align import read_aligned_poses
from lookaround.experiment import load_experiment, parse_experiment, run_experiment
from lookaround.experiment.config import ExperimentTrainingConfig
from lookaround.experiment.split import (
    TrainingPortion,
    TraversalPortion,
    select_portions,
    training_portions,
)
from lookaround.experiment.training import (
    NOT_CONTROLLED,
    check_training_region,
    nearest_test_place,
    network_notes,
    to_train,
    train_config,
    train_experiment,
    train_networks,
)
from lookaround.experiment.traversals import (
    open_traversals,
    runs_to_rows,
    traversal_positions,
)
from lookaround.represent import read_checkpoint
from lookaround.represent.registry import RepresentationSpec
from lookaround.represent.training import ConcatenatedScans, chosen_epoch, known_scans
from lookaround.represent.training.checkpoints import training_data_key
from lookaround.sim import write_simulation

TINY_TRAINING = """
[training]
epochs = 1
batches_per_epoch = 2
width = 0.125
input_size = [32, 32]
descriptor_size = 512
kmeans_scans = 16
places_per_batch = 4
scans_per_place = 2
"""

# A route driven one way round without retracing (seed 2, five edges): under the time
# split the first half of a day (train | valid) lies more than `radius` from the second
# half (test) of every other day.
TRAINED = (
    """
seed = 0
tuning_pairs = 1
radius = 10.0
[dataset]
kind = "simulated"
seed = 2
days = 5
[dataset.city]
blocks_x = 2
blocks_y = 2
[dataset.route]
n_edges = 5
retrace_edges = 0
[dataset.drive]
reverse_probability = 0.0
traffic_stops_per_km = 0.0
turn_stop_probability = 0.0
[dataset.radar]
n_azimuths = 64
n_bins = 128
range_resolution = 1.2
[split]
train = 0.35
valid = 0.15
test = 0.5
[traversals]
training = [1, 2]
[[representations]]
name = "raw-polar"
[[representations]]
name = "kradar"
[grid]
R = [4]
W = [6]
"""
    + TINY_TRAINING
)


def parsed(text: str):
    return parse_experiment(tomllib.loads(text))


# --- the [training] section -------------------------------------------------------------


def test_training_keys_reach_the_network_and_the_training_settings():
    config = parsed(TRAINED)
    assert config.train == ExperimentTrainingConfig(
        net=(("width", 0.125), ("descriptor_size", 512), ("input_size", (32, 32))),
        train=(("epochs", 1), ("batches_per_epoch", 2), ("places_per_batch", 4),
               ("scans_per_place", 2), ("kmeans_scans", 16)),
    )  # fmt: skip
    settings = train_config(config.train, "kradar")
    assert settings.net.variant == "kradar" and settings.net.width == 0.125
    assert settings.net.input_size == (32, 32) and settings.net.descriptor_size == 512
    assert (settings.epochs, settings.batches_per_epoch, settings.kmeans_scans) == (1, 2, 16)
    assert settings.lr == 1e-4 and settings.triplets == "all"  # defaults where not given
    assert settings.validation_radius == 5.0
    radius = parsed(TRAINED.replace("kmeans_scans = 16", "validation_radius = 3.0"))
    assert train_config(radius.train, "vanilla").validation_radius == 3.0
    assert parsed(TRAINED.replace(TINY_TRAINING, "")).train is None
    assert json.dumps(config.to_dict())  # config.json takes it


@pytest.mark.parametrize(
    "line, message",
    [
        ("epochs = 0", "training.epochs must be an integer >= 1"),
        ("lr = -1.0", "training.lr must be a number > 0"),
        ("triplets = 'most'", "training, for kradar: triplets must be one of"),
        ("device = 'tpu'", "training, for kradar: device must be auto, cpu or cuda"),
        ("device = 1", "training.device must be a string"),
        ("input_size = [32]", r"training.input_size must be \[azimuths, range bins\]"),
        ("input_size = [40, 32]", "training, for kradar: kradar input_size azimuths must be"),
        ("negative_radius = 5.0", "training, for kradar: negative_radius"),
        ("clusters = 4", "training.clusters is not a known key"),
    ],
)
def test_a_bad_training_key_is_an_error_naming_it(line, message):
    key = line.split(" = ")[0]
    given = re.search(rf"^{key} = .*$", TINY_TRAINING, re.MULTILINE)
    text = TRAINED.replace(given.group(0), line) if given else TRAINED + line + "\n"
    with pytest.raises(InputError, match=message):
        parsed(text)


def test_training_needs_training_traversals():
    text = TRAINED.replace("[traversals]\ntraining = [1, 2]\n", "")
    with pytest.raises(InputError, match="training: needs traversals.training"):
        parsed(text)


# --- lazy row subsets -------------------------------------------------------------------


class Counted:
    """A sequence of ``n`` constant scans that counts which scans were formed."""

    def __init__(self, name: str, n: int) -> None:
        self.name, self.n, self.formed = name, n, []

    def __len__(self) -> int:
        return self.n

    @property
    def fingerprint(self) -> str:
        return f"counted-{self.name}"

    def scan(self, i: int) -> np.ndarray:
        self.formed.append(i)
        return np.full((4, 4), i, dtype=np.float32)


def test_concatenated_row_subsets_form_only_their_scans():
    a, b = Counted("a", 10), Counted("b", 6)
    scans = ConcatenatedScans([a, b], [np.array([2, 3, 7]), np.array([5])])
    assert len(scans) == 4
    assert [float(scans[i][0, 0]) for i in range(4)] == [2, 3, 7, 5]
    assert a.formed == [2, 3, 7] and b.formed == [5]
    other = ConcatenatedScans([a, b], [np.array([2, 3, 8]), np.array([5])])
    assert other.fingerprint != scans.fingerprint != ConcatenatedScans([a, b]).fingerprint
    with pytest.raises(InputError, match="b: rows must be 1-D indices below 6"):
        ConcatenatedScans([a, b], [np.array([0]), np.array([6])])


def test_known_scans_leave_out_unknown_positions():
    a = Counted("a", 5)
    xy = np.arange(10, dtype=float).reshape(5, 2)
    xy[[0, 1]] = np.nan
    scans, known = known_scans([a], [xy])
    assert len(scans) == 3 and np.array_equal(known, xy[2:])
    assert float(scans[0][0, 0]) == 2
    whole, _ = known_scans([a], [np.zeros((5, 2))])
    assert whole.rows is None  # every position known: the plain concatenation


# --- the guard --------------------------------------------------------------------------


def portion(name, train, valid, xy):
    return TrainingPortion(name, train, valid, np.asarray(xy, dtype=float))


def test_guard_known_answer():
    tests = {0: TraversalPortion("map", ((0, 2),), np.array([[0.0, 0.0], [100.0, 0.0]]),
                                 np.zeros(2))}  # fmt: skip
    xy = [[50.0, 0.0], [50.0, 30.0], [100.0, 12.0], [0.0, 9.0]]
    training = {3: portion("t", ((0, 2),), ((2, 3),), xy)}  # row 3 is neither: ignored
    assert nearest_test_place(training, tests) == (12.0, 3, 2, 0)
    assert check_training_region(training, tests, 11.9) == 12.0
    with pytest.raises(InputError, match=r"scan 2 of training traversal 3 \(t\) lies 12.0 m"):
        check_training_region(training, tests, 12.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 20), st.integers(1, 20))
def test_nearest_test_place_is_the_brute_force_minimum(seed, n_test, n_train):
    rng = np.random.default_rng(seed)
    test_xy = rng.uniform(-50, 50, (n_test, 2))
    xy = rng.uniform(-50, 50, (n_train + 3, 2))
    tests = {0: TraversalPortion("m", ((0, n_test),), test_xy, np.zeros(n_test))}
    training = {1: portion("t", ((0, n_train),), (), xy)}
    brute = np.hypot(*(xy[:n_train, None] - test_xy[None]).transpose(2, 0, 1)).min()
    assert nearest_test_place(training, tests)[0] == pytest.approx(brute)


def test_time_split_that_lets_training_see_test_places_is_refused(tmp_path):
    """TINY splits each day by time on a retraced route: day 1's first 20 % passes test
    places of the map and the queries. Nothing is trained."""
    text = TINY + '[[representations]]\nname = "kradar"\n' + TINY_TRAINING
    (tmp_path / "tiny.toml").write_text(text)
    with pytest.raises(InputError, match="within radius 15 m: the split lets the networks"):
        run_experiment(load_experiment(tmp_path / "tiny.toml"), tmp_path / "out")
    assert not (tmp_path / "out" / "training").exists()


def test_an_explicit_checkpoint_is_reported_as_not_controlled():
    specs = (RepresentationSpec("vanilla", checkpoint="w/v.safetensors"),
             RepresentationSpec("kradar", seed=3), RepresentationSpec("raw-polar"))  # fmt: skip
    lines = network_notes(specs, {}, 15.0)
    assert lines == [
        f"- vanilla: trained checkpoint w/v.safetensors ({NOT_CONTROLLED}).",
        "- kradar: UNTRAINED network, weights initialised with seed 3.",
    ]


def test_a_shipped_network_is_named_never_trained_and_reported_as_shipped():
    text = TINY + '[[representations]]\nname = "kradar-pretrained"\n' + TINY_TRAINING
    config = parsed(text)
    assert [s.name for s in config.representations] == ["raw-polar", "kradar-pretrained"]
    assert to_train(config) == []
    (line,) = network_notes(config.representations, {}, 15.0)
    assert line.startswith("- kradar-pretrained: shipped trained weights")
    for key, message in [
        ('checkpoint = "w.safetensors"', "checkpoint is not a known key"),
        ("seed = 3", "seed is not a known key"),
    ]:
        bad = TINY + f'[[representations]]\nname = "kradar-pretrained"\n{key}\n'
        with pytest.raises(InputError, match=message):
            parsed(bad)
    with pytest.raises(InputError, match="ships trained: it takes no checkpoint"):
        RepresentationSpec("kradar-pretrained", checkpoint="w.safetensors")


PRESETS = Path(__file__).resolve().parents[2] / "experiments"


@pytest.mark.parametrize("preset", ["demo.toml", "demo-quick.toml", "oxford-routes.toml"])
@pytest.mark.parametrize("variant", ["kradar", "vanilla"])
def test_the_presets_networks_assignment_learns_from_the_start(preset, variant):
    """Each shipped experiment's networks: NetVLAD's soft assignment gets a gradient at the
    k-means start (at least 1e-3 of the centroids'; a frozen one gets 1e-8 or less). The
    preset's ``[training]`` section is read into a tiny experiment, so that a preset whose
    dataset lies in ../shared is checked without it."""
    training = tomllib.loads((PRESETS / preset).read_text())["training"]
    config = parse_experiment({**tomllib.loads(TINY), "training": training})
    share = assignment_gradient_share(train_config(config.train, variant).net)
    assert math.isfinite(share) and share > 1e-3


# --- a tiny experiment that trains ------------------------------------------------------


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory, client):
    folder = tmp_path_factory.mktemp("trained")
    (folder / "exp.toml").write_text(TRAINED)
    config = load_experiment(folder / "exp.toml")
    return folder, config, run_experiment(config, folder / "out", client)


def brute_nearest(xy, test_xy):
    return float(np.hypot(*(xy[:, None] - test_xy[None]).transpose(2, 0, 1)).min())


def test_the_network_is_trained_on_train_rows_far_from_every_test_place(trained_run):
    folder, config, results = trained_run
    out = folder / "out"
    recorded = json.loads((out / "config.json").read_text())
    assert set(recorded["training"]) == {"kradar"} == set(results.trained)
    t = recorded["training"]["kradar"]
    sequences = open_traversals(config.dataset)
    portions = training_portions(config, sequences)
    assert [s["index"] for s in t["traversals"]] == [1, 2]
    for seen in t["traversals"]:
        p = portions[seen["index"]]
        assert [tuple(r) for r in seen["train"]] == list(p.train)
        assert [tuple(r) for r in seen["valid"]] == list(p.valid)
    assert t["n_train"] == sum(len(runs_to_rows(p.train)) for p in portions.values())
    assert t["n_valid"] == sum(len(runs_to_rows(p.valid)) for p in portions.values())
    # no training or validation scan lies within radius of any test place
    test_xy = np.concatenate([
        traversal_positions(config.dataset, i, sequences[i])[runs_to_rows(recorded["test_rows"][
            sequences[i].name])]
        for i in (results.map_index, *results.tuning, *results.final)
    ])  # fmt: skip
    seen_xy = np.concatenate([
        traversal_positions(config.dataset, s["index"], sequences[s["index"]])[
            runs_to_rows(s["train"] + s["valid"])]
        for s in t["traversals"]
    ])  # fmt: skip
    assert t["min_test_distance"] == pytest.approx(brute_nearest(seen_xy, test_xy))
    assert t["min_test_distance"] > config.radius
    report = (out / "report.md").read_text()
    assert "kradar: trained by this experiment on " in report
    assert f"{t['min_test_distance']:.1f} m from a test place" in report


def test_the_checkpoint_is_chosen_by_validation_recall_and_embeds(trained_run):
    folder, _, results = trained_run
    t = results.trained["kradar"]
    assert t.selected == "best" and t.checkpoint.name == "best.safetensors"
    assert t.validation == (1, 2)
    with open(t.checkpoint.parent / "history.csv") as f:
        history = list(csv.DictReader(f))
    rows = [{key: float(value) for key, value in row.items()} for row in history]
    assert len(rows) == 2 and t.epoch == chosen_epoch(rows)
    assert t.val_recall_at_1 == pytest.approx(rows[t.epoch]["val_recall_at_1"])
    assert t.start_recall_at_1 == pytest.approx(rows[0]["val_recall_at_1"])
    best = read_checkpoint(t.checkpoint)
    assert len(best.train["history"]) == t.epoch + 1
    # every traversal was embedded with the chosen weights (their hash names the file)
    files = list((folder / "out" / "embeddings").glob(f"*.kradar-{best.model_sha256[:16]}.*.npy"))
    assert len(files) == 1 + len(results.tuning) + len(results.final)


def test_a_rerun_trains_nothing(trained_run, client):
    folder, config, first = trained_run
    checkpoint = first.trained["kradar"].checkpoint
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in checkpoint.parent.iterdir()}
    again = run_experiment(config, folder / "out", client)
    assert again.trained["kradar"].reused and not first.trained["kradar"].reused
    assert again.trained["kradar"].checkpoint == checkpoint
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in checkpoint.parent.iterdir()}
    assert after == before
    assert again.n_cached == again.n_tasks


@pytest.mark.parametrize(
    "change",
    [
        lambda c: dataclasses.replace(c, train=dataclasses.replace(
            c.train, train=(*c.train.train, ("seed", 1)))),
        lambda c: dataclasses.replace(c, split=dataclasses.replace(c.split, train=0.3,
                                                                   valid=0.2)),
    ],
    ids=["settings", "rows"],
)  # fmt: skip
def test_changed_settings_or_rows_train_anew(trained_run, change):
    folder, config, first = trained_run
    changed = change(config)
    sequences = open_traversals(changed.dataset)
    tests = select_portions(changed, sequences, first.map_index, [*first.tuning, *first.final])
    trained = train_networks(changed, sequences, tests, folder / "out" / "training")
    assert not trained["kradar"].reused
    assert trained["kradar"].checkpoint.parent != first.trained["kradar"].checkpoint.parent
    assert trained["kradar"].checkpoint.is_file()


def test_train_experiment_finds_the_experiments_checkpoints(trained_run, capsys):
    """``lookaround train --experiment`` computes the run's training folder: into the run
    folder it reuses what the run trained."""
    folder, _, first = trained_run
    argv = ["train", "--experiment", str(folder / "exp.toml"), "--out", str(folder / "out")]
    assert cli.run(argv) == 0
    err = capsys.readouterr().err.replace("\n", "")  # rich wraps long lines
    assert re.search(r"kradar: reused on \d+ train and \d+ valid scans", err)
    assert str(first.trained["kradar"].checkpoint) in err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["{root}"], "--experiment takes its traversals"),
        (["--alignment", "{root}/a.json"], "--experiment takes its traversals"),
        (["--epochs", "3"], "--epochs: with --experiment, the experiment file's training"),
        (["--input-size", "32", "32"], "--input-size: with --experiment"),
    ],
)
def test_train_experiment_refuses_what_the_file_sets(tmp_path, capsys, extra, message):
    (tmp_path / "exp.toml").write_text(TRAINED)
    argv = ["train", "--experiment", str(tmp_path / "exp.toml"), "--out", str(tmp_path / "o"),
            *(e.format(root=tmp_path) for e in extra)]  # fmt: skip
    assert cli.run(argv) == 1
    assert message in capsys.readouterr().err.replace("\n", "")
    assert not (tmp_path / "o").exists()


# --- under torchrun, and the full-size recipe --------------------------------------------

SRC = Path(__file__).resolve().parents[2] / "src"


def torchrun_train(experiment: Path, out: Path) -> subprocess.CompletedProcess:
    """``lookaround train --experiment`` as two CPU ranks of torchrun."""
    env = {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone",
               "--nproc_per_node=2", "-m", "lookaround", "train", "--experiment",
               str(experiment), "--out", str(out)]  # fmt: skip
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)


def test_train_experiment_under_torchrun_trains_every_network_on_both_ranks(tmp_path):
    """Two networks in one torchrun group (the group is opened once for both), rank 0
    writes and reports; a folder rank 0 refuses stops every rank with its message."""
    (tmp_path / "exp.toml").write_text(TRAINED.replace(
        'name = "kradar"', 'name = "kradar"\n[[representations]]\nname = "vanilla"'))  # fmt: skip
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("not lookaround's")
    refused = torchrun_train(tmp_path / "exp.toml", taken)
    assert refused.returncode != 0
    assert refused.stderr.replace("\n", "").count("is not empty and lookaround did not") == 2, (
        refused.stderr
    )
    done = torchrun_train(tmp_path / "exp.toml", tmp_path / "out")
    assert done.returncode == 0, done.stderr[-3000:]
    printed = done.stdout + done.stderr.replace("\n", "")
    for name in ("kradar", "vanilla"):
        assert len(re.findall(rf"{name}: trained on \d+ train and \d+ valid scans", printed)) == 1
        (folder,) = (tmp_path / "out" / "training").glob(f"{name}-*")
        ckpt = read_checkpoint(folder / "last.safetensors")
        assert ckpt.train["world_size"] == 2
        assert [row["epoch"] for row in ckpt.train["history"]] == [0, 1]
    again = train_experiment(load_experiment(tmp_path / "exp.toml"), tmp_path / "out")
    assert {name: t.reused for name, t in again.items()} == {"kradar": True, "vanilla": True}


def test_the_full_size_recipe_trains_the_papers_networks_on_native_scans():
    config = load_experiment(PRESETS / "pretrain-full.toml")
    specs = to_train(config)
    assert sorted(spec.name for spec in specs) == ["kradar", "vanilla"]
    for spec in specs:
        net = train_config(config.train, spec.name).net
        assert (net.width, net.input_size, net.descriptor_size) == (1.0, (400, 3768), 4096)
        clusters = net.descriptor_size // 512  # conv5 of VGG-16 at width 1: 512 channels
        assert math.ceil(net.input_size[1] / 16) >= clusters
    day = open_traversals(config.dataset)[1]
    assert day.scan(0).shape == (400, 3768)  # the network sees the scan unresized
    assert config.dataset.simulation.seed == load_experiment(
        PRESETS / "pretrain.toml").dataset.simulation.seed  # fmt: skip


# --- lookaround train --alignment -------------------------------------------------------


def test_train_reads_aligned_poses_and_leaves_out_scans_before_the_common_point(tmp_path):
    folders = write_simulation(ALIGNED_SIMULATION, tmp_path / "days")
    assert cli.run(["align", *(str(f) for f in folders), "--out", str(tmp_path / "al")]) == 0
    alignment = tmp_path / "al" / "alignment.json"
    sequences = [open_sequence(f) for f in folders[1:3]]
    xy = [read_aligned_poses(alignment, s.name, len(s), f)[:, :2]
          for s, f in zip(sequences, folders[1:3], strict=True)]  # fmt: skip
    assert any(np.isnan(p).any() for p in xy)  # a traversal trimmed at the common point
    argv = ["train", str(folders[1]), str(folders[2]), "--alignment", str(alignment),
            "--out", str(tmp_path / "t"), "--width", "0.125", "--input-size", "32", "32",
            "--descriptor-size", "512", "--epochs", "1", "--batches-per-epoch", "1"]  # fmt: skip
    assert cli.run(argv) == 0
    stored = read_checkpoint(tmp_path / "t" / "last.safetensors").train["data"]
    scans, known = known_scans(sequences, xy)
    assert stored == training_data_key(scans, known)
    assert len(known) == sum(int(np.isfinite(p).all(axis=1).sum()) for p in xy)
    both = [*argv, "--poses", str(alignment), "--poses", str(alignment)]
    assert cli.run(both) == 1


def test_without_valid_rows_the_last_checkpoint_is_used_and_the_report_says_so(trained_run):
    folder, config, first = trained_run
    changed = dataclasses.replace(config, split=dataclasses.replace(config.split, train=0.5,
                                                                    valid=0.0))  # fmt: skip
    sequences = open_traversals(changed.dataset)
    tests = select_portions(changed, sequences, first.map_index, [*first.tuning, *first.final])
    trained = train_networks(changed, sequences, tests, folder / "out" / "training")["kradar"]
    assert trained.selected == "last" and trained.checkpoint.name == "last.safetensors"
    assert trained.validation is None and trained.n_valid == 0
    assert trained.epoch == trained.epochs == 1
    (line,) = network_notes(changed.representations, {"kradar": trained}, changed.radius)
    assert "last.safetensors, epoch 1: NO VALIDATION" in line
    assert "valid rows none" in line


def test_the_report_says_when_the_chosen_checkpoint_is_the_untrained_epoch(trained_run):
    _, config, first = trained_run
    trained = first.trained["kradar"]
    for epoch, said in ((0, True), (1, False)):
        chosen = dataclasses.replace(trained, selected="best", epoch=epoch, validation=(1, 2),
                                     val_recall_at_1=0.9, start_recall_at_1=0.8,
                                     val_gain_se=0.02)  # fmt: skip
        (line,) = network_notes(config.representations, {"kradar": chosen}, config.radius)
        assert f"epoch {epoch} of" in line and "valid rows of traversals 1, 2" in line
        assert ("before any training step" in line) is said
        assert ("+0.100 over the untrained epoch 0 (0.800; standard error 0.020)" in line) is (
            not said
        )


def test_exported_weights_load_by_their_card_and_embed_as_the_trained_network(
    trained_run, tmp_path, capsys
):
    """``lookaround weights export``: the chosen checkpoint in float16 with its card; the
    loaded network embeds as the trained one does, up to float16 rounding; a changed
    byte is refused naming the file."""
    from lookaround.represent.netfile import load_model
    from lookaround.represent.pretrained import (
        MODEL_CARD,
        load_pretrained,
        model_cards,
        pretrained_file,
    )

    folder, _, results = trained_run
    trained = results.trained["kradar"]
    out = tmp_path / "weights"
    training = str(trained.checkpoint.parent)  # other tests here train in the same run
    argv = ["weights", "export", training, "--experiment", str(folder / "exp.toml")]
    assert cli.run([*argv, "--out", str(out)]) == 0
    cards = model_cards(out)
    assert list(cards) == ["kradar-pretrained"]
    card = cards["kradar-pretrained"]
    assert card.validation["epoch"] == trained.epoch
    assert card.validation["recall_at_1"] == pytest.approx(trained.val_recall_at_1)
    assert len(card.validation["history"]) == trained.epochs + 1
    assert card.data["train_scans"] == trained.n_train
    assert card.data["dataset"]["simulation"]["seed"] == 2
    assert f"--out {folder / 'out'} && lookaround weights export" in card.command
    assert "kradar-pretrained" in (out / MODEL_CARD).read_text()
    net = load_pretrained("kradar-pretrained", out)
    dtypes = {k: v.dtype for k, v in read_checkpoint(out / card.file).model_state.items()}
    assert {dtypes[k] for k in dtypes if k.startswith("trunk.")} == {torch.float16}
    assert {dtypes[k] for k in dtypes if k.startswith("netvlad.")} == {torch.float32}
    scans = np.random.default_rng(0).random((4, 32, 32), dtype=np.float32)
    reference = load_model(trained.checkpoint).embed(scans)
    np.testing.assert_allclose(net.embed(scans), reference, atol=1e-2)
    data = bytearray((out / card.file).read_bytes())
    data[-1] ^= 1
    (out / card.file).write_bytes(bytes(data))
    with pytest.raises(InputError, match=re.escape(str(out / card.file))):
        pretrained_file("kradar-pretrained", out)
