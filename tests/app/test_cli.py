import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lookaround.app.cli import run
from lookaround.match import load_matches
from lookaround.sim.synthetic import synthetic_pair


@pytest.fixture(scope="module")
def pair_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("pair")
    pair = synthetic_pair(300, seed=3, noise=0.6)
    np.save(root / "map.npy", pair.map_desc)
    np.save(root / "query.npy", pair.query_desc)
    np.save(root / "map_xy.npy", pair.map_xy)
    np.savetxt(root / "query_xy.txt", pair.query_xy)
    return root, pair


def test_match_then_evaluate(pair_files, capsys):
    root, pair = pair_files
    out = root / "matches.csv"
    assert (
        run(
            [
                "match",
                str(root / "map.npy"),
                str(root / "query.npy"),
                "--out",
                str(out),
                "-W",
                "20",
                "--direction",
                "both",
            ]
        )
        == 0
    )
    matches = load_matches(out)
    assert len(matches) == 300 and matches.defined.sum() == 280
    assert (
        run(
            [
                "evaluate",
                str(out),
                "--map-poses",
                str(root / "map_xy.npy"),
                "--query-poses",
                str(root / "query_xy.txt"),
                "--out",
                str(root / "m.json"),
                "--plot",
                str(root / "pr.png"),
            ]
        )
        == 0
    )
    metrics = json.loads((root / "m.json").read_text())
    assert metrics["radius"] == 15.0
    assert 0.5 < metrics["auc"] <= 1.0
    assert (root / "pr.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| matches |" in capsys.readouterr().out


def test_match_nearest_neighbour(pair_files):
    root, _ = pair_files
    out = root / "nn.csv"
    assert (
        run(
            [
                "match",
                str(root / "map.npy"),
                str(root / "query.npy"),
                "-o",
                str(out),
                "--search",
                "nn",
            ]
        )
        == 0
    )
    m = load_matches(out)
    assert m.defined.all() and (m.direction == 0).all()


def test_match_passes_the_speed_following_and_partial_options(pair_files, capsys):
    """``--max-step``, ``--step-penalty`` and ``--partial`` reach the search: the CSV equals
    the library's matches under the same settings."""
    from lookaround.match import SearchConfig, match_descriptors

    root, pair = pair_files
    out = root / "follow.csv"
    argv = ["match", str(root / "map.npy"), str(root / "query.npy"), "-o", str(out),
            "--search", "lay-follow", "-W", "20", "--max-step", "3", "--step-penalty", "0.5",
            "--partial"]  # fmt: skip
    assert run(argv) == 0
    settings = SearchConfig(W=20, direction="both", max_step=3, step_penalty=0.5, partial=True)
    expected = match_descriptors(pair.map_desc, pair.query_desc, settings, search="lay-follow")
    got = load_matches(out)
    assert got.defined.all()  # partial windows: the ends are matched too
    np.testing.assert_array_equal(got.index, expected.index)
    np.testing.assert_allclose(got.score, expected.score, rtol=1e-9)
    capsys.readouterr()
    assert run([*argv[:-1], "--max-step", "0"]) == 1  # the last value counts: refused
    assert "max_step" in capsys.readouterr().err


def test_missing_file_is_one_line_error(pair_files, capsys):
    root, _ = pair_files
    code = run(
        ["match", str(root / "nope.npy"), str(root / "query.npy"), "-o", str(root / "x.csv")]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "descriptor file not found" in err and "nope.npy" in err
    assert "Traceback" not in err


def test_mismatched_poses_are_reported(pair_files, capsys):
    root, _ = pair_files
    np.save(root / "short.npy", np.zeros((10, 2)))
    out = root / "m2.csv"
    run(["match", str(root / "map.npy"), str(root / "query.npy"), "-o", str(out)])
    code = run(
        [
            "evaluate",
            str(out),
            "--map-poses",
            str(root / "map_xy.npy"),
            "--query-poses",
            str(root / "short.npy"),
        ]
    )
    assert code == 1
    assert "matches has 300 queries but query_xy has 10" in capsys.readouterr().err


def test_bad_option_value_is_a_usage_error(pair_files, capsys):
    root, _ = pair_files
    code = run(
        [
            "match",
            str(root / "map.npy"),
            str(root / "query.npy"),
            "-o",
            str(root / "x.csv"),
            "--direction",
            "sideways",
        ]
    )
    assert code == 2
    assert "sideways" in capsys.readouterr().err


def test_synthetic_demo_quick(tmp_path, capsys):
    assert run(["demo", "--synthetic", "--quick", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    for row in ("NN top-1", "NN ball search", "SeqSLAM", "LAY"):
        assert f"| {row} |" in printed
    names = {p.name for p in tmp_path.iterdir()}
    assert {"metrics.json", "table.md", "pr_curves.png", "matches_lay.csv"} <= names


def test_experiment_demo_quick(tmp_path, capsys):
    assert run(["demo", "--quick", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    for rep in ("raw polar", "raw Cartesian", "vanilla", "kRadar"):
        for search in ("NN", "SeqSLAM", "LAY"):
            assert f"| {rep} | {search} |" in printed
    report = (tmp_path / "experiment" / "report.md").read_text()
    assert "Table I" in report and "figures/fig4.png" in report
    assert "UNTRAINED" not in report and "(paper)" in report
    config = json.loads((tmp_path / "experiment" / "config.json").read_text())
    assert config["config"]["split"]["by"] == "place"
    assert config["config"]["split"]["min_spacing"] == 0.0  # every test scan, stops included
    for network in ("vanilla", "kradar"):  # trained inside the experiment, clear of the tests
        seen = config["training"][network]
        assert seen["min_test_distance"] > config["config"]["radius"]
        assert Path(seen["checkpoint"]).is_file()


@pytest.mark.parametrize("given, expected", [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_importing_lookaround_makes_idle_openmp_threads_sleep_unless_told(given, expected):
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    code = "import os, lookaround; print(os.environ['OMP_WAIT_POLICY'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == expected


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["demo", "--synthetic", "--quick", "--seed", "-1"], 2, "--seed"),
        (["simulate", "{root}/sim", "--seed", "-1"], 2, "--seed"),
        (["train", "{root}", "--out", "{root}/t", "--seed", "-2"], 2, "--seed"),
        (["simulate", "{root}/sim", "--workers", "0"], 2, "--workers"),
        (["match", "{root}/empty.npy", "{root}/query.npy", "-o", "{root}/e.csv"], 1,
         "empty.npy is not a readable .npy array"),
        (["match", "{root}/map.npy", "{root}/query.npy", "-o", "{root}/e.csv", "-W", "1000"], 1,
         "W = 1000: its slowest trajectory (vmin = 0.8) spans 801 map rows, more than the map's "
         "300"),
        (["match", "{root}/map.npy", "{root}/query.npy", "-o", "{root}/e.csv", "-W", "320",
          "--vmin", "0"], 1, "W = 320: a window is W + 1 = 321 query scans, more than the "
         "query's 300"),
        (["match", "{root}/map.npy", "{root}/query.npy", "-o", "{root}/e.csv", "-R", "301"], 1,
         "R = 301 exceeds the map's 300 rows"),
        # the figure's format is checked before the (absent) matches are read
        (["evaluate", "{root}/absent.csv", "--map-poses", "{root}/map_xy.npy", "--query-poses",
          "{root}/query_xy.txt", "--plot", "{root}/pr.xyz"], 1,
         "pr.xyz: unsupported figure format '.xyz'; use one of"),
    ],
)  # fmt: skip
def test_hostile_arguments_are_one_line_errors(pair_files, capsys, monkeypatch, args, code,
                                               message):  # fmt: skip
    from lookaround.app.cli import console

    monkeypatch.setattr(console, "width", 10_000)
    root, _ = pair_files
    (root / "empty.npy").write_bytes(b"")
    assert run([a.format(root=root) for a in args]) == code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (root / "e.csv").exists() and not (root / "sim").exists()
