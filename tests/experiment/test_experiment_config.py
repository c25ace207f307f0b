"""The experiment file: a valid file parses; every malformed key is named in the error."""

from __future__ import annotations

import copy
import re

import pytest

from lookaround.core.errors import InputError
from lookaround.experiment import (
    RealDataset,
    SimulatedDataset,
    load_experiment,
    parse_experiment,
)
from lookaround.match import SearchConfig

VALID = {
    "seed": 3,
    "searches": ["nn", "lay"],
    "dataset": {"kind": "simulated", "seed": 1, "days": 5, "city": {"blocks_x": 2}},
    "split": {"train": 0.5, "valid": 0.2, "test": 0.3},
    "traversals": {"training": [1]},
    "representations": [{"name": "raw-polar"}, {"name": "kradar", "seed": 4}],
    "grid": {"R": [4, 8], "W": [10, 20, 30]},
}


def with_change(path: str, value: object) -> dict:
    """``VALID`` with the value at a dotted path (``a.b[1]``) replaced (``...``: deleted)."""
    data = copy.deepcopy(VALID)
    *parents, last = path.split(".")
    node = data
    for part in parents:
        name, _, index = part.partition("[")
        node = node[name] if not index else node[name][int(index[:-1])]
    name, _, index = last.partition("[")
    if index:
        node[name][int(index[:-1])] = value
    elif value is ...:
        del node[name]
    else:
        node[name] = value
    return data


def test_valid_file_parses(tmp_path):
    config = parse_experiment(VALID)
    assert isinstance(config.dataset, SimulatedDataset)
    assert config.dataset.simulation.n_days == 5
    assert config.dataset.simulation.city.blocks_x == 2
    assert config.training == (1,) and config.map is None
    assert config.grid.W == (10, 20, 30)
    assert [s.name for s in config.representations] == ["raw-polar", "kradar"]
    assert config.representations[1].seed == 4 and config.representations[1].checkpoint is None
    assert config.radius == 15.0 and config.tuning_pairs == 2 and config.seed == 3
    assert config.searches == ("nn", "lay")
    assert config.report.pdf is False
    assert config.to_dict()["dataset"]["kind"] == "simulated"
    assert parse_experiment({**VALID, "report": {"pdf": True}}).report.pdf is True


def test_search_options_build_the_search_settings():
    config = parse_experiment({**VALID, "search": {"vmin": 0.7, "rwindow": 6}})
    assert config.search == SearchConfig(vmin=0.7, vmax=1.2, rwindow=6)
    assert config.to_dict()["search"] == {
        "vmin": 0.7,
        "vmax": 1.2,
        "rwindow": 6,
        "max_step": 2,
        "step_penalty": 0.0,
        "partial": False,
        "spacing": 2.5,
    }
    assert parse_experiment(VALID).search == SearchConfig()
    follow = {"max_step": 3, "step_penalty": 0.5, "partial": True}
    assert parse_experiment({**VALID, "search": follow}).search == SearchConfig(**follow)
    with pytest.raises(InputError, match="search.partial must be true or false"):
        parse_experiment({**VALID, "search": {"partial": 1}})
    assert parse_experiment({**VALID, "search": {"spacing": 4}}).search.spacing == 4.0
    for bad in (0, -1.0, "far"):
        with pytest.raises(InputError, match="search.spacing must be"):
            parse_experiment({**VALID, "search": {"spacing": bad}})


def test_file_and_real_dataset_paths_resolve_against_its_folder(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text(
        """
[dataset]
kind = "real"
sequences = ["a", "b", "c"]
poses = ["a.txt", "b.txt", "c.txt"]
[split]
test = 1.0
[[representations]]
name = "vanilla"
checkpoint = "w.safetensors"
[grid]
R = [10]
W = [20]
"""
    )
    config = load_experiment(path)
    assert isinstance(config.dataset, RealDataset)
    assert config.dataset.sequences == tuple(str(tmp_path / s) for s in "abc")
    assert config.dataset.poses[0] == str(tmp_path / "a.txt")
    assert config.representations[0].checkpoint == str(tmp_path / "w.safetensors")
    assert config.training == ()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("grid.W[2]", 0, "grid.W[2] must be an integer >= 1"),
        ("grid.W[1]", 2.5, "grid.W[1] must be an integer >= 1"),
        ("grid.R[0]", 1, "grid.R[0] must be an integer >= 2"),
        ("grid.W", [], "grid.W must not be empty"),
        ("grid.V", [1], "grid.V is not a known key"),
        ("grid", ..., "grid is missing"),
        ("colour", "red", "colour is not a known key"),
        ("radius", 0, "radius must be a number > 0"),
        ("tuning_pairs", 0, "tuning_pairs must be an integer >= 1"),
        ("dataset.kind", "imagined", "dataset.kind must be one of"),
        ("dataset.days", ..., "dataset.days is missing"),
        ("dataset.city.blocks_q", 3, "dataset.city.blocks_q is not a known key"),
        ("dataset.city.blocks_x", "two", "dataset.city.blocks_x must be int"),
        ("dataset.city.blocks_x", 0, "dataset: "),
        ("split.by", "space", "split.by must be one of ['time', 'place']"),
        ("split.test_length", 500.0, 'split.test_length needs by = "place"'),
        ("split.buffer", 20.0, 'split.buffer needs by = "place"'),
        ("split.test", 0.0, "split.test must be > 0"),
        ("split.train", 0.9, "split: train + valid + test must be 1"),
        ("split.min_spacing", -2.0, "split.min_spacing must be a number >= 0"),
        ("traversals.training[0]", 5, "traversals.training[0] = 5 is not below 5"),
        ("traversals.map", 1, "traversals.map = 1 is a training traversal"),
        ("representations[0].name", "sonar", "representations[0].name must be one of"),
        ("representations[0].checkpoint", "x", "representations[0].checkpoint is not a known"),
        ("representations[1].seed", -0.5, "representations[1].seed must be an integer"),
        ("representations[1].width", 0.5, "representations[1].width is not a known key"),
        ("stride", 0, "stride must be an integer >= 1"),
        ("stride", 2.5, "stride must be an integer >= 1"),
        ("representations[1].seed", -1, "representations[1].seed must be an integer >= 0"),
        ("seed", -1, "seed must be an integer >= 0, got -1"),
        ("dataset.seed", -3, "dataset.seed must be an integer >= 0, got -3"),
        ("dataset.seed", 2**63, "dataset: seed must be < 2**63"),
        ("searches[1]", "bfs", "searches[1] must be one of"),
        ("search", {"vmin": 2.0, "vmax": 1.0}, "search.vmin = 2.0 exceeds search.vmax"),
        ("report", {"pdf": "yes"}, "report.pdf must be true or false, got 'yes'"),
        ("report", {"svg": True}, "report.svg is not a known key"),
    ],
)
def test_malformed_key_is_named(path, value, message):
    with pytest.raises(InputError, match=re.escape(message)):
        parse_experiment(with_change(path, value))


PLACE = {"by": "place", "test_length": 800.0}


def test_place_split_parses_with_the_radius_as_default_buffer():
    split = parse_experiment({**VALID, "radius": 12.0, "split": PLACE}).split
    assert (split.by, split.test_length, split.buffer, split.valid_length) == (
        "place", 800.0, 12.0, 0.0,
    )  # fmt: skip
    assert split.test_range is None and split.test_polygon is None
    ranged = {"by": "place", "test_range": [100, 900.5], "valid_length": 300, "buffer": 40}
    split = parse_experiment({**VALID, "split": ranged}).split
    assert split.test_range == (100.0, 900.5) and split.valid_length == 300.0
    assert split.buffer == 40.0
    polygon = {"by": "place", "test_polygon": [[0, 0], [10, 0], [10, 10.5]]}
    split = parse_experiment({**VALID, "split": polygon}).split
    assert split.test_polygon == ((0.0, 0.0), (10.0, 0.0), (10.0, 10.5))


@pytest.mark.parametrize(
    ("split", "message"),
    [
        ({"by": "place"}, "split: by = \"place\" needs exactly one of ['test_range', "
         "'test_polygon', 'test_length'], got none"),
        ({**PLACE, "test_range": [0, 100]}, "needs exactly one of ['test_range', "
         "'test_polygon', 'test_length'], got ['test_range', 'test_length']"),
        ({**PLACE, "test": 0.3}, "split.test is a fraction of a time split"),
        ({**PLACE, "train": 0.7}, "split.train is a fraction of a time split"),
        ({**PLACE, "buffer": 14.0}, "split.buffer = 14 m must be at least the radius (15 m)"),
        ({**PLACE, "valid_length": -1}, "split.valid_length must be a number >= 0"),
        ({**PLACE, "test_length": 0}, "split.test_length must be a number > 0"),
        ({**PLACE, "colour": 1}, "split.colour is not a known key"),
        ({"by": "place", "test_range": [5, 5]}, "split.test_range must be [s0, s1] metres"),
        ({"by": "place", "test_range": [-1, 5]}, "with 0 <= s0 < s1, got [-1.0, 5.0]"),
        ({"by": "place", "test_range": [1, 2, 3]}, "split.test_range must be 2 finite numbers"),
        ({"by": "place", "test_range": [1, "b"]}, "split.test_range must be 2 finite numbers"),
        ({"by": "place", "test_polygon": [[0, 0], [1, 1]]}, "split.test_polygon must be an "
         "array of at least 3 [x, y] vertices"),
        ({"by": "place", "test_polygon": [[0, 0], [1, 1], [2]]}, "split.test_polygon[2] must be "
         "2 finite numbers, got [2]"),
        ({"by": "place", "test_polygon": [[0, 0], [1, 1], [2, float("nan")]]},
         "split.test_polygon[2] must be 2 finite numbers"),
    ],
)  # fmt: skip
def test_bad_place_split_keys_are_named(split, message):
    with pytest.raises(InputError, match=re.escape(message)):
        parse_experiment({**VALID, "split": split})


def test_bad_toml_and_missing_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[grid\nR = 1")
    with pytest.raises(InputError, match="not valid TOML"):
        load_experiment(path)
    with pytest.raises(InputError, match="not found"):
        load_experiment(tmp_path / "absent.toml")


REAL = {**VALID, "dataset": {"kind": "real", "sequences": ["a", "b", "c", "d", "e"]}}


def test_alignment_resolves_against_the_base_folder(tmp_path):
    data = copy.deepcopy(REAL)
    data["dataset"]["alignment"] = "aligned/alignment.json"
    config = parse_experiment(data, base=tmp_path)
    assert config.dataset.alignment == str(tmp_path / "aligned" / "alignment.json")
    assert config.dataset.poses is None
    assert parse_experiment(REAL).dataset.alignment is None


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"alignment": 3}, "dataset.alignment must be a string, got 3"),
        (
            {"alignment": "alignment.json", "poses": list("abcde")},
            "dataset.poses and dataset.alignment both give the poses",
        ),
    ],
)
def test_bad_alignment_key_is_named(change, message):
    data = copy.deepcopy(REAL)
    data["dataset"].update(change)
    with pytest.raises(InputError, match=re.escape(message)):
        parse_experiment(data)


def test_representation_options_are_checked_against_the_builder():
    data = copy.deepcopy(VALID)
    data["representations"] = [{"name": "fft-vlad", "clusters": 32, "seed": 2},
                               {"name": "scan-context", "sectors": 30}]  # fmt: skip
    fft, scan = parse_experiment({**data, "stride": 10}).representations
    assert fft.options == (("clusters", 32),) and fft.seed == 2
    assert scan.options == (("sectors", 30),)
    from lookaround.represent.registry import build_representation

    assert build_representation(fft, range_resolution=0.0432).clusters == 32
    assert build_representation(scan, range_resolution=0.0432).distance == "shift-cosine:30"
    assert parse_experiment({**data, "stride": 10}).stride == 10
    bad = [
        ("sectors", 0, "representations[1]: rings and sectors must be >= 1"),
        (
            "colour",
            1,
            "representations[1].colour is not a known key; the options of "
            "scan-context: ['max_range', 'min_range', 'rings', 'sectors'",
        ),
        ("range_resolution", 1.0, "representations[1].range_resolution is not a known"),
    ]
    for key, value, message in bad:  # fmt: skip
        data["representations"][1] = {"name": "scan-context", key: value}
        with pytest.raises(InputError, match=re.escape(message)):
            parse_experiment(data)


def test_raw_rows_patch_normalise_by_default_and_a_key_turns_it_off():
    from lookaround.represent.registry import build_representation

    data = copy.deepcopy(VALID)
    data["representations"] = [{"name": "raw-polar"},
                               {"name": "raw-cartesian", "patch_normalise": False},
                               {"name": "kradar"}]  # fmt: skip
    polar, cartesian, _ = parse_experiment(data).representations
    assert build_representation(polar).patch_normalise is True
    assert build_representation(polar).key.endswith("-pn8")
    built = build_representation(cartesian, range_resolution=0.0432)
    assert built.patch_normalise is False and "-pn" not in built.key
    data["representations"][0] = {"name": "raw-polar", "patch_size": 4}
    assert build_representation(parse_experiment(data).representations[0]).key.endswith("-pn4")
    data["representations"][0] = {"name": "raw-polar", "patch_size": 0}
    with pytest.raises(InputError, match=re.escape("representations[0]: patch_size must be >= 1")):
        parse_experiment(data)
