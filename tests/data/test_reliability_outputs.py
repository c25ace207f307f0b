"""Outputs never overwrite inputs, maps or sequences; output folders carry their command's
marker; simulated days are kept only under the configuration that wrote them."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from lookaround.app.cli import run
from lookaround.core.errors import InputError
from lookaround.data import open_sequence
from lookaround.data.outputs import MARKER, check_output_file, claim_output_folder, marker_command
from lookaround.sim import (
    DAY_RECORD,
    CityConfig,
    RadarConfig,
    RouteConfig,
    SimulationConfig,
    write_simulation,
)

SMALL = SimulationConfig(
    seed=1,
    n_days=2,
    city=CityConfig(blocks_x=2, blocks_y=2),
    route=RouteConfig(n_edges=2, retrace_edges=0),
    radar=RadarConfig(n_azimuths=40, n_bins=64, range_resolution=2.0),
)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim")
    return root, write_simulation(SMALL, root)


# --- simulated days follow their configuration --------------------------------------------


def _snapshot(folder):
    return {p.relative_to(folder): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def test_an_unchanged_simulation_rerun_keeps_every_day(simulated):
    root, days = simulated
    before = {day: _snapshot(day) for day in days}
    assert write_simulation(SMALL, root) == days
    assert {day: _snapshot(day) for day in days} == before
    assert marker_command(root) == "simulate"


def test_simulating_another_configuration_into_the_folder_rewrites_its_days(simulated, tmp_path):
    root, days = simulated
    other_root = tmp_path / "sim"
    write_simulation(SMALL, other_root)
    other = dataclasses.replace(SMALL, n_days=1, city=CityConfig(blocks_x=2, blocks_y=2,
                                                                 block_size=80.0))  # fmt: skip
    (written,) = write_simulation(other, other_root)
    assert sorted(p.name for p in other_root.iterdir()) == sorted(
        [MARKER, "simulation.json", written.name]
    )  # day 2 of the old configuration is gone
    assert json.loads((other_root / "simulation.json").read_text())["city"]["block_size"] == 80.0
    new, old = open_sequence(written), open_sequence(days[0])
    assert new.name == old.name
    assert new.fingerprint != old.fingerprint
    assert not np.array_equal(new.scan(0), old.scan(0))
    fresh = open_sequence(write_simulation(other, tmp_path / "fresh")[0])
    np.testing.assert_array_equal(fresh.scan(0), new.scan(0))  # what a fresh folder holds


def test_more_days_add_days_and_fewer_remove_them(simulated, tmp_path):
    root, days = simulated
    copy = tmp_path / "sim"
    shutil.copytree(root, copy, copy_function=shutil.copy2)
    kept = {day.name: _snapshot(copy / day.name) for day in days}
    three = write_simulation(dataclasses.replace(SMALL, n_days=3), copy)
    assert [d.name for d in three[:2]] == [d.name for d in days]
    assert {d.name: _snapshot(d) for d in three[:2]} == kept  # untouched
    assert (three[2] / DAY_RECORD).is_file()
    (one,) = write_simulation(dataclasses.replace(SMALL, n_days=1), copy)
    assert sorted(p.name for p in copy.iterdir()) == sorted([MARKER, "simulation.json", one.name])
    assert _snapshot(one) == kept[one.name]


def test_an_interrupted_day_is_rewritten(simulated, tmp_path):
    root = tmp_path / "sim"
    days = write_simulation(SMALL, root)
    record = json.loads((days[1] / DAY_RECORD).read_text())
    # killed after the scans, before the record was completed
    (days[1] / DAY_RECORD).write_text(json.dumps({**record, "complete": False}))
    scans = sorted((days[1] / "radar").glob("*.png"))
    scans[0].write_bytes(b"truncated")
    write_simulation(SMALL, root)
    assert open_sequence(days[1]).scan(0).shape == (40, 64)
    assert (days[1] / DAY_RECORD).is_file()


def test_simulate_refuses_a_foreign_folder_unless_forced(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="lookaround did not write.*--force"):
        write_simulation(SMALL, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    write_simulation(SMALL, tmp_path, force=True)
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert marker_command(tmp_path) == "simulate"


def test_a_forced_simulate_keeps_a_users_folder_of_a_days_name(tmp_path):
    mine = tmp_path / "s" / "sim-seed1-day00"
    mine.mkdir(parents=True)
    (mine / "mine.txt").write_text("mine")
    for force in (True, False):  # forced, then into the folder the first call marked
        with pytest.raises(InputError, match=rf"sim-seed1-day00 has the name .* no {DAY_RECORD}"):
            write_simulation(SMALL, tmp_path / "s", force=force)
    assert sorted(p.name for p in mine.iterdir()) == ["mine.txt"]
    (mine / "mine.txt").unlink()  # an empty folder of the name is used
    assert write_simulation(SMALL, tmp_path / "s", force=True)[0] == mine


# --- the output rules -----------------------------------------------------------------------


def test_an_output_file_may_not_be_an_input_or_inside_a_map_or_sequence(simulated, tmp_path):
    _, days = simulated
    a = tmp_path / "a.npy"
    np.save(a, np.zeros((2, 2)))
    with pytest.raises(InputError, match="also an input"):
        check_output_file(a, [a])
    with pytest.raises(InputError, match="also an input"):
        check_output_file(tmp_path / "x" / ".." / "a.npy", [a])  # the same file, spelled apart
    link = tmp_path / "link.npy"
    link.symlink_to(a)
    with pytest.raises(InputError, match="also an input"):
        check_output_file(link, [a])
    with pytest.raises(InputError, match="inside the sequence"):
        check_output_file(days[0] / "radar.timestamps")
    with pytest.raises(InputError, match="inside the sequence"):
        check_output_file(days[0] / "radar" / "new.csv")
    (tmp_path / "map").mkdir()
    (tmp_path / "map" / "map.json").write_text("{}")
    with pytest.raises(InputError, match="inside the stored map"):
        check_output_file(tmp_path / "map" / "descriptors.npy")
    assert check_output_file(tmp_path / "b.csv", [a, None]) == tmp_path / "b.csv"


def test_an_output_folder_is_claimed_reused_and_refused(tmp_path):
    out = tmp_path / "run"
    claim_output_folder(out, "run")
    (out / "report.md").write_text("ours")
    assert claim_output_folder(out, "run") == out  # our own folder: reused
    with pytest.raises(InputError, match="written by 'lookaround run'"):
        claim_output_folder(out, "align")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "config.json").write_text("{}")
    with pytest.raises(InputError, match="lookaround did not write"):
        claim_output_folder(mine, "run")
    assert not (mine / MARKER).exists()
    claim_output_folder(mine, "run", force=True)
    assert marker_command(mine) == "run"
    (tmp_path / "empty").mkdir()
    claim_output_folder(tmp_path / "empty", "show")
    with pytest.raises(InputError, match="input"):
        claim_output_folder(tmp_path / "in" / "out", "show", [tmp_path / "in"])
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="is a file"):
        claim_output_folder(tmp_path / "file", "show", force=True)


def test_a_sequence_or_map_folder_is_never_an_output_folder(simulated, tmp_path):
    _, days = simulated
    with pytest.raises(InputError, match="is a sequence"):
        claim_output_folder(days[0], "run", force=True)
    with pytest.raises(InputError, match="inside the sequence"):
        claim_output_folder(days[0] / "figures", "show", force=True)
    (tmp_path / "map.json").write_text("{}")
    with pytest.raises(InputError, match="is a stored map"):
        claim_output_folder(tmp_path, "run", force=True)
    (tmp_path / MARKER).write_text(json.dumps({"tool": "lookaround", "command": "map build"}))
    assert claim_output_folder(tmp_path, "map build", writes="stored map") == tmp_path


# --- the commands ---------------------------------------------------------------------------


def _error(capsys) -> str:
    return " ".join(capsys.readouterr().err.split())


def test_match_and_evaluate_never_write_over_their_inputs(tmp_path, capsys):
    rng = np.random.default_rng(0)
    map_npy, query_npy = tmp_path / "map.npy", tmp_path / "query.npy"
    np.save(map_npy, rng.random((30, 4)))
    np.save(query_npy, rng.random((20, 4)))
    before = query_npy.read_bytes()
    assert run(["match", str(map_npy), str(query_npy), "--out", str(query_npy)]) == 1
    assert "is also an input" in _error(capsys) and query_npy.read_bytes() == before
    matches = tmp_path / "matches.csv"
    assert run(["match", str(map_npy), str(query_npy), "--out", str(matches), "-W", "3",
                "-R", "2"]) == 0  # fmt: skip
    capsys.readouterr()
    poses = tmp_path / "poses.txt"
    np.savetxt(poses, np.zeros((30, 2)))
    written = matches.read_bytes()
    common = ["evaluate", str(matches), "--map-poses", str(poses), "--query-poses", str(poses)]
    assert run([*common, "--out", str(matches)]) == 1
    assert "is also an input" in _error(capsys) and matches.read_bytes() == written
    assert run([*common, "--plot", str(poses)]) == 1
    assert "--plot" in _error(capsys) and np.loadtxt(poses).shape == (30, 2)
    assert (
        run([*common, "--out", str(tmp_path / "m.json"), "--plot", str(tmp_path / "m.json")]) == 1
    )
    assert "is also an input" in _error(capsys) and not (tmp_path / "m.json").exists()


def test_localise_never_writes_into_its_map_or_sequence(simulated, tmp_path, capsys):
    _, days = simulated
    stored = tmp_path / "map"
    stored.mkdir()
    (stored / "map.json").write_text("{}")
    (stored / "descriptors.npy").write_bytes(b"the map")
    timestamps = (days[0] / "radar.timestamps").read_bytes()
    for out in (stored / "descriptors.npy", days[0] / "radar.timestamps"):
        assert run(["localise", str(days[0]), "--map", str(stored), "--out", str(out)]) == 1
        assert "lies inside the" in _error(capsys)
    assert (stored / "descriptors.npy").read_bytes() == b"the map"
    assert (days[0] / "radar.timestamps").read_bytes() == timestamps


def test_show_refuses_a_folder_inside_its_sequence(simulated, capsys):
    _, days = simulated
    assert run(["show", str(days[0]), "--out", str(days[0] / "pictures")]) == 1
    assert "lies inside, the input" in _error(capsys)
    assert not (days[0] / "pictures").exists()


def test_map_build_rewrites_its_own_map_and_refuses_other_folders(simulated, tmp_path):
    from lookaround.online import build_map
    from lookaround.represent.registry import RepresentationSpec

    _, days = simulated
    seq = open_sequence(days[0])
    first = build_map(seq, RepresentationSpec("raw-polar"), tmp_path / "map")
    again = build_map(seq, RepresentationSpec("raw-polar"), tmp_path / "map")  # its own map
    np.testing.assert_array_equal(again.descriptors, first.descriptors)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "descriptors.npy").write_bytes(b"mine")
    with pytest.raises(InputError, match="lookaround did not write"):
        build_map(seq, RepresentationSpec("raw-polar"), mine)
    assert (mine / "descriptors.npy").read_bytes() == b"mine"
    with pytest.raises(InputError, match="input"):
        build_map(seq, RepresentationSpec("raw-polar"), days[0] / "map")


def test_embed_keeps_its_cache_out_of_sequences_and_maps(simulated, tmp_path, capsys):
    _, days = simulated
    stored = tmp_path / "map"
    stored.mkdir()
    (stored / "map.json").write_text("{}")
    other = days[1]
    refusals = {
        days[0] / "cache": "lies inside, the input",  # inside the sequence embedded
        other: "is a sequence",
        other / "cache": "lies inside the sequence",
        stored: "is a stored map",
    }
    before = {day: _snapshot(day) for day in days}
    for cache, message in refusals.items():
        embed = ["embed", str(days[0]), "--cache", str(cache), "--representation", "raw-polar"]
        assert run([*embed, "--force"]) == 1
        assert message in _error(capsys)
    assert {day: _snapshot(day) for day in days} == before and list(stored.iterdir()) == [
        stored / "map.json"
    ]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    assert run(["embed", str(days[0]), "--cache", str(mine), "--workers", "1"]) == 1
    assert "lookaround did not write" in _error(capsys)
