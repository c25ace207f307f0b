"""The extension guides (docs/extend/*.md), followed literally, and the registration APIs
they use.

Each guide test runs its page's code blocks in order in a temporary folder: a ``python``
block that starts with ``# NAME.py`` is saved as that file (the guide says to), the other
``python`` blocks are executed; the ``bash`` blocks run their ``export`` and
``lookaround`` lines in process (:func:`lookaround.app.cli.run`), after the extension is
forgotten, so that only ``LOOKAROUND_PLUGINS`` brings it back, as in a new shell; the
``toml`` blocks are read into an experiment. Then the extension is run end to end.
"""

from __future__ import annotations

import re
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomllib

from lookaround.app.cli import run
from lookaround.core.errors import DataError, InputError
from lookaround.core.geometry import travel_headings
from lookaround.data import formats
from lookaround.data.outputs import check_output_file, protected_folder
from lookaround.evaluate import evaluate_matches
from lookaround.experiment.config import load_experiment
from lookaround.experiment.tasks import EvaluationTask, evaluate_pair
from lookaround.match import (
    SearchConfig,
    difference_matrix,
    load_matches,
    match_descriptors,
    search_difference,
)
from lookaround.match import registry as searches
from lookaround.report.plots import row_style
from lookaround.represent import registry as representations
from lookaround.sim.synthetic import synthetic_pair

ROOT = Path(__file__).resolve().parents[2]
GUIDES = ROOT / "docs" / "extend"
PRESET = ROOT / "experiments" / "demo-quick.toml"
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```$", re.DOTALL | re.MULTILINE)
FILE = re.compile(r"# (\w+)\.py\n")
MODULES = ("ring_mean", "npy_folder", "smoothed_search")
"""The guides' plugin modules."""


def blocks(guide: str, language: str) -> list[str]:
    """The ``language`` code blocks of ``docs/extend/<guide>.md``, in order."""
    return [
        code
        for lang, code in BLOCK.findall((GUIDES / f"{guide}.md").read_text())
        if lang == language
    ]


def forget_extensions() -> None:
    """Remove every registration the guides make and their modules, as a new process
    would start."""
    for name in set(searches.SEARCHES) - set(searches.BUILT_IN):
        searches.unregister_search(name)
    for name in set(representations.REPRESENTATIONS) - set(representations.BUILT_IN):
        representations.unregister_representation(name)
    for name in set(formats.FORMATS) - set(formats.BUILT_IN):
        formats.unregister_format(name)
    for module in MODULES:
        sys.modules.pop(module, None)


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A temporary working folder on ``sys.path``; every extension forgotten afterwards."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("LOOKAROUND_PLUGINS", raising=False)
    yield tmp_path
    forget_extensions()


def follow_python(guide: str, folder: Path) -> dict[str, Any]:
    """Save or execute the guide's python blocks in order; return the executed namespace."""
    namespace: dict[str, Any] = {"__name__": f"guide_{guide}"}
    for code in blocks(guide, "python"):
        file = FILE.match(code)
        if file:
            (folder / f"{file[1]}.py").write_text(code)
        else:
            exec(compile(code, str(GUIDES / f"{guide}.md"), "exec"), namespace)
    return namespace


def follow_shell(guide: str, monkeypatch, capsys) -> str:
    """Run the guide's bash blocks (``export`` and ``lookaround`` lines) with every
    extension forgotten first; return what the commands printed."""
    forget_extensions()
    capsys.readouterr()
    for code in blocks(guide, "bash"):
        for line in code.splitlines():
            words = shlex.split(line, comments=True)
            if not words:
                continue
            if words[0] == "export":
                monkeypatch.setenv(*words[1].split("=", 1))
            elif words[0] == "lookaround":
                assert run(words[1:]) == 0, capsys.readouterr().err
            else:
                raise AssertionError(f"{guide}.md: unexpected shell line {line!r}")
    captured = capsys.readouterr()
    return captured.out + captured.err


def experiment_with(tmp_path: Path, replace: str | None, extra: str = "") -> Path:
    """The quick demo's experiment file with its ``replace =`` line taken from ``extra``
    (or ``extra`` appended), written to ``tmp_path``."""
    text = PRESET.read_text()
    if replace is not None:
        line = re.search(rf"^{replace} = .*$", extra, re.MULTILINE)[0]
        text = re.sub(rf"^{replace} = .*$", line, text, flags=re.MULTILINE)
    else:
        text += "\n" + extra
    path = tmp_path / "experiment.toml"
    path.write_text(text)
    return path


def test_the_representation_guide(folder, monkeypatch, capsys):
    ns = follow_python("representation", folder)
    assert "ring-mean" in representations.REPRESENTATIONS
    rep, map_desc, query_desc = ns["rep"], ns["map_desc"], ns["query_desc"]
    assert rep.name == "ring-mean" and rep.dim == 32
    assert map_desc.shape == (len(ns["days"][0]), 32) and map_desc.dtype == np.float32
    assert query_desc.shape == (len(ns["days"][1]), 32)
    assert 0.0 <= ns["summary"].auc <= 1.0 and ns["matches"].defined.any()
    # rotation-invariant: a scan rolled in azimuth gives the same descriptor
    scans = np.random.default_rng(0).random((3, 40, 64), dtype=np.float32)
    np.testing.assert_allclose(rep.embed(np.roll(scans, 7, axis=1)), rep.embed(scans), atol=1e-6)
    assert representations.option_names("ring-mean") == ["bins"]

    printed = follow_shell("representation", monkeypatch, capsys)
    assert "ring-mean" in representations.REPRESENTATIONS  # brought back by the plugin
    assert printed.count("reused") == 2  # the same key as the Python embedding: the cache

    (toml,) = blocks("representation", "toml")
    config = load_experiment(experiment_with(folder, None, toml))
    assert config.representations[-1].name == "ring-mean"
    assert dict(config.representations[-1].options) == {"bins": 32}


def test_the_dataset_format_guide(folder, monkeypatch, capsys):
    ns = follow_python("dataset-format", folder)
    root, seq = ns["root"], ns["seq"]
    assert formats.detect_format(root) == "npy-folder" and seq.format == "npy-folder"
    assert len(seq) == 20 and seq.scan(0).shape == (64, 50) and seq.range_resolution == 0.5
    np.testing.assert_array_equal(seq.poses[:, 0], 2.0 * np.arange(20))
    scans = np.stack(list(seq.iter_scans(workers=2)))  # read in worker processes too
    np.testing.assert_array_equal(scans, np.stack([seq.scan(i) for i in range(20)]))
    assert protected_folder(root) == "sequence"
    with pytest.raises(InputError, match="sequence"):
        check_output_file(root / "matches.csv")
    poses = (root / "poses.csv").read_text()
    (root / "poses.csv").unlink()  # not this format any more, and no other's
    with pytest.raises(DataError, match="scans/\\*.npy and poses.csv"):
        formats.detect_format(root)
    (root / "poses.csv").write_text(poses)

    printed = follow_shell("dataset-format", monkeypatch, capsys)
    assert "npy-folder" in formats.FORMATS  # brought back by the plugin
    assert "drive-01" in printed

    (toml,) = blocks("dataset-format", "toml")
    assert tomllib.loads(toml)["dataset"]["kind"] == "real"


def test_the_search_guide(folder, monkeypatch, capsys):
    ns = follow_python("search", folder)
    info = searches.SEARCHES["smoothed-nn"]
    assert searches.is_sequence_search("smoothed-nn") and info.display == "smoothed NN"
    pair, settings, smoothed = ns["pair"], ns["settings"], ns["smoothed"]
    # the search the registry runs is the guide's function, on the raw difference matrix
    D = difference_matrix(pair.map_desc, pair.query_desc)
    direct = info.function()(D, settings)
    np.testing.assert_array_equal(smoothed.index, direct.index)
    area = {n: evaluate_matches(m, pair.map_xy, pair.query_xy, 10.0).summary.auc
            for n, m in (("nn", ns["nn"]), ("smoothed-nn", smoothed))}  # fmt: skip
    assert area["smoothed-nn"] > area["nn"]  # a sequence of scans is more distinctive

    follow_shell("search", monkeypatch, capsys)
    assert "smoothed-nn" in searches.SEARCHES  # brought back by the plugin
    from_cli = load_matches(folder / "matches.csv")
    np.testing.assert_array_equal(from_cli.index, smoothed.index)

    # the experiment's tasks run it (tuned over R and W as a sequence search)
    n_map, n_query = len(pair.map_desc), len(pair.query_desc)
    task = EvaluationTask("raw-polar", "smoothed-nn", "query", str(folder / "map.npy"),
                          ((0, n_map),), str(folder / "query.npy"), ((0, n_query),), 10.0,
                          SearchConfig(W=8, R=10, direction="forward"))  # fmt: skip
    (result,) = evaluate_pair([task], pair.map_xy, pair.query_xy, [str(folder / "t.json")],
                              map_heading=travel_headings(pair.map_xy),
                              query_heading=travel_headings(pair.query_xy))  # fmt: skip
    assert result["summary"]["auc"] == pytest.approx(area["smoothed-nn"])

    (toml,) = blocks("search", "toml")
    config = load_experiment(experiment_with(folder, "searches", toml))
    assert config.searches == ("nn", "seqslam", "lay", "smoothed-nn")


def test_a_plugin_that_cannot_be_imported_is_a_one_line_error(folder, monkeypatch, capsys):
    monkeypatch.setenv("LOOKAROUND_PLUGINS", "lookaround_no_such_plugin")
    assert run(["info", str(folder)]) == 1
    err = capsys.readouterr().err
    assert "LOOKAROUND_PLUGINS" in err and "lookaround_no_such_plugin" in err
    assert "Traceback" not in err


def test_the_built_in_searches_run_the_same_code_by_name():
    pair = synthetic_pair(200, seed=3)
    D = difference_matrix(pair.map_desc, pair.query_desc)
    seqslam, lay = SearchConfig(W=8, direction="forward"), SearchConfig(W=8)
    for name, settings in (("nn", None), ("seqslam", seqslam), ("lay", lay)):
        by_name, unnamed = search_difference(D, settings, name), search_difference(D, settings)
        for field in ("index", "score", "direction"):
            np.testing.assert_array_equal(getattr(by_name, field), getattr(unnamed, field))


def smallest(D: np.ndarray, settings: SearchConfig | None) -> Any:
    return search_difference(D, None)


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda: searches.register_search("nn", searches.SearchInfo("NN", None)), InputError,
         "name: a search named 'nn' is registered already"),
        (lambda: searches.register_search("x", ("X", None)), InputError,
         "info must be a SearchInfo, got tuple"),
        (lambda: searches.register_search("", searches.SearchInfo("X", None)), InputError,
         "name must be a non-empty string"),
        (lambda: searches.SearchInfo("X", "sideways"), InputError, "direction must be None"),
        (lambda: searches.SearchInfo("X", None, run=3), InputError,
         "run must be a callable or 'module:callable', got int"),
        (lambda: searches.SearchInfo("X", None, run="no_colon"), InputError,
         "run must be 'module:callable'"),
        (lambda: searches.unregister_search("lay"), InputError, "'lay' is a built-in search"),
        (lambda: searches.unregister_search("absent"), InputError,
         "name: unknown search 'absent'"),
        (lambda: match_descriptors(np.ones((20, 4)), np.ones((20, 4)), search="lay"),
         InputError, "settings: search 'lay' needs settings"),
        (lambda: match_descriptors(np.ones((20, 4)), np.ones((20, 4)), SearchConfig(W=4),
                                   search="nn"), InputError, "search 'nn' takes no settings"),
        (lambda: match_descriptors(np.ones((20, 4)), np.ones((20, 4)), search="absent"),
         InputError, "search: unknown search 'absent'"),
        (lambda: representations.register_representation(
            "raw-polar", representations.REPRESENTATIONS["raw-polar"]), InputError,
         "name: a representation named 'raw-polar' is registered already"),
        (lambda: representations.register_representation("x", "raw-polar"), InputError,
         "info must be a RepresentationInfo, got str"),
        (lambda: representations.register_representation(
            "x", representations.RepresentationInfo("X", "lookaround.represent.raw", "raw")),
         InputError, "info.builder must be 'module:callable'"),
        (lambda: representations.unregister_representation("kradar"), InputError,
         "'kradar' is a built-in representation"),
        (lambda: representations.unregister_representation("absent"), InputError,
         "name: unknown representation 'absent'"),
        (lambda: formats.register_format("npy-folder"), InputError,
         "register_format takes a DatasetFormat, got str"),
        (lambda: formats.register_format(formats.FORMATS["oxford"]), InputError,
         "a dataset format named 'oxford' is registered already"),
    ],
)  # fmt: skip
def test_bad_registrations_name_the_argument(call, error, message):
    before = (dict(searches.SEARCHES), dict(representations.REPRESENTATIONS),
              dict(formats.FORMATS))  # fmt: skip
    with pytest.raises(error, match=re.escape(message)):
        call()
    assert before == (searches.SEARCHES, representations.REPRESENTATIONS, formats.FORMATS)


def test_a_registered_search_is_listed_after_the_built_in_ones_and_removed(folder):
    info = searches.register_search("smallest", searches.SearchInfo("smallest", None, smallest))
    assert list(searches.SEARCHES)[-1] == "smallest"
    assert not searches.is_sequence_search("smallest")
    assert info.function() is smallest
    assert (
        row_style("raw-polar", "smallest")["linestyle"]
        == row_style("raw-polar", "nn")["linestyle"]
    )  # figures reuse the line styles in turn
    pair = synthetic_pair(100, seed=1)
    matches = match_descriptors(pair.map_desc, pair.query_desc, search="smallest")
    np.testing.assert_array_equal(
        matches.index, match_descriptors(pair.map_desc, pair.query_desc).index
    )
    searches.unregister_search("smallest")
    assert tuple(searches.SEARCHES) == searches.BUILT_IN
