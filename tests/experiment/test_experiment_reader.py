"""The experiment file's reader: tables read into dataclasses from their type hints, every
fault named by its key path, the settings and their defaults those of the typed configs."""

from __future__ import annotations

import copy
import dataclasses
import re
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal

import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_experiment_config import VALID

from lookaround.core.errors import InputError
from lookaround.experiment import parse_experiment
from lookaround.experiment.config import (
    NET_KEYS,
    SEARCH_KEYS,
    TRAIN_KEYS,
    ExperimentTrainingConfig,
    train_config,
)
from lookaround.experiment.reader import Limit, Table, limit
from lookaround.match import SearchConfig
from lookaround.match.registry import SearchInfo, register_search, unregister_search
from lookaround.represent.config import NetConfig, TrainConfig
from lookaround.sim import CityConfig, DriveConfig, RadarConfig, RouteConfig


class Colour(str, Enum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True)
class Inner:
    size: int = field(default=1, metadata=limit(minimum=1))
    pair: tuple[float, float] = (0.0, 1.0)


@dataclass(frozen=True)
class Toy:
    name: str
    count: int = 3
    scale: float = field(default=1.0, metadata=limit(above=0.0))
    on: bool = False
    colour: Colour = Colour.RED
    mode: Literal["a", "b"] = "a"
    sizes: tuple[int, ...] = (1,)
    label: str | None = None
    inner: Inner = field(default_factory=Inner)


def toml_value(value: object) -> object:
    """``value`` as TOML holds it: tuples as lists, enums as values, dataclasses as tables."""
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, tuple):
        return [toml_value(v) for v in value]
    if dataclasses.is_dataclass(value):
        return {f.name: toml_value(getattr(value, f.name)) for f in dataclasses.fields(value)}
    return value


toys = st.builds(
    Toy,
    name=st.text(max_size=5),
    count=st.integers(-(2**40), 2**40),
    scale=st.floats(min_value=1e-6, max_value=1e6),
    on=st.booleans(),
    colour=st.sampled_from(Colour),
    mode=st.sampled_from(["a", "b"]),
    sizes=st.lists(st.integers(0, 9), min_size=1, max_size=4).map(tuple),
    label=st.none() | st.text(max_size=3),
    inner=st.builds(
        Inner,
        size=st.integers(1, 100),
        pair=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    ),
)


@given(toys)
def test_a_table_of_a_dataclass_reads_back_to_it(toy):
    data = {k: v for k, v in toml_value(toy).items() if v is not None}  # TOML has no null
    assert Table(data, "toy").read(Toy) == toy


def test_keys_left_out_keep_the_fields_defaults():
    assert Table({"name": "x"}, "toy").read(Toy) == Toy(name="x")
    assert Table({"name": "x", "count": 2}, "").fields(Toy) == {"name": "x", "count": 2}
    assert Table({"count": 2.0}, "toy").fields(Toy, names=["scale"]) == {}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"name": ...}, "toy.name is missing"),
        ({"count": 1.5}, "toy.count must be int, got 1.5"),
        ({"count": True}, "toy.count must be int, got True"),
        ({"scale": 0}, "toy.scale must be a number > 0, got 0"),
        ({"scale": float("inf")}, "toy.scale must be a number > 0, got inf"),
        ({"on": 1}, "toy.on must be true or false, got 1"),
        ({"colour": "green"}, "toy.colour must be one of ['red', 'blue'], got 'green'"),
        ({"mode": "c"}, "toy.mode must be one of ['a', 'b'], got 'c'"),
        ({"sizes": 3}, "toy.sizes must be an array, got 3"),
        ({"sizes": []}, "toy.sizes must not be empty"),
        ({"sizes": [1, "2"]}, "toy.sizes[1] must be int, got '2'"),
        ({"label": 4}, "toy.label must be a string, got 4"),
        ({"inner": 4}, "toy.inner must be a table"),
        ({"inner": {"size": 0}}, "toy.inner.size must be an integer >= 1, got 0"),
        ({"inner": {"pair": [1.0]}}, "toy.inner.pair must be 2 finite numbers, got [1.0]"),
        ({"inner": {"depth": 1}}, "toy.inner.depth is not a known key"),
        ({"weight": 1}, "toy.weight is not a known key"),
    ],
)
def test_a_bad_key_is_named_by_its_path(change, message):
    data = {"name": "x", **change}
    data = {k: v for k, v in data.items() if v is not ...}
    with pytest.raises(InputError, match=re.escape(message)):
        Table(data, "toy").read(Toy)


def test_the_callers_limit_comes_before_the_fields_own_and_choices_are_asked_late():
    with pytest.raises(InputError, match=re.escape("t.count must be an integer >= 5, got 3")):
        Table({"name": "x", "count": 3}, "t").read(Toy, limits={"count": Limit(minimum=5)})
    names = ["a"]
    late = Limit(choices=lambda: tuple(names))
    names.append("b")
    assert Table({"k": "b"}, "t").value("k", str, late) == "b"


def test_the_dataclasss_own_check_is_named_by_the_table():
    with pytest.raises(InputError, match=re.escape("search: need finite 0 <= vmin <= vmax")):
        Table({"vmin": 2.0}, "search").read(SearchConfig, names=["vmin"])


# --- the experiment's settings are the typed configs' ----------------------------------


def parsed_with(section: str, table: dict) -> object:
    data = copy.deepcopy(VALID)
    node = data
    *parents, last = section.split(".")
    for part in parents:
        node = node[part]
    node[last] = table
    return parse_experiment(data)


def defaults_of(cls: type, skip: tuple[str, ...] = ()) -> dict:
    """Every field of ``cls`` with a TOML-writable default, as TOML writes it."""
    out = {}
    for f in dataclasses.fields(cls):
        value = getattr(cls(), f.name) if f.name not in skip else None
        if value is not None and not dataclasses.is_dataclass(value):
            out[f.name] = toml_value(value)
    return out


@pytest.mark.parametrize(
    ("section", "cls"),
    [("city", CityConfig), ("route", RouteConfig), ("drive", DriveConfig), ("radar", RadarConfig)],
)
def test_every_simulator_setting_is_a_key_and_writing_its_default_changes_nothing(section, cls):
    plain = copy.deepcopy(VALID)
    del plain["dataset"]["city"]
    written = copy.deepcopy(plain)
    written["dataset"][section] = defaults_of(cls)
    assert parse_experiment(written) == parse_experiment(plain)


def test_every_search_and_training_setting_is_a_key_with_the_configs_default():
    assert SEARCH_KEYS == ("vmin", "vmax", "rwindow") + tuple(
        f.name for f in dataclasses.fields(SearchConfig)[9:]
    )
    search = {k: v for k, v in defaults_of(SearchConfig).items() if k in SEARCH_KEYS}
    assert parsed_with("search", search).search == SearchConfig()
    assert set(NET_KEYS) == {f.name for f in dataclasses.fields(NetConfig)} - {"variant"}
    assert set(TRAIN_KEYS) == {f.name for f in dataclasses.fields(TrainConfig)} - {"net"}
    training = {k: v for k, v in defaults_of(TrainConfig).items()}
    training.update({k: v for k, v in defaults_of(NetConfig).items() if k != "variant"})
    config = parsed_with("training", training)
    assert train_config(config.train, "kradar") == TrainConfig(net=NetConfig("kradar"))


def test_a_search_registered_later_is_a_choice_and_in_the_default():
    register_search("toy-nn", SearchInfo("Toy NN", None))
    try:
        data = {k: v for k, v in VALID.items() if k != "searches"}
        assert parse_experiment(data).searches[-1] == "toy-nn"
        assert parse_experiment({**VALID, "searches": ["toy-nn"]}).searches == ("toy-nn",)
    finally:
        unregister_search("toy-nn")
    with pytest.raises(InputError, match=re.escape("searches[0] must be one of")):
        parse_experiment({**VALID, "searches": ["toy-nn"]})


@given(st.permutations(TRAIN_KEYS[:5]), st.permutations(NET_KEYS))
def test_training_options_are_the_same_in_any_order(train_keys, net_keys):
    train = TrainConfig()
    net = NetConfig()
    options = ExperimentTrainingConfig(
        net=tuple((k, getattr(net, k)) for k in net_keys),
        train=tuple((k, getattr(train, k)) for k in train_keys),
    )
    assert options == ExperimentTrainingConfig(
        net=tuple((k, getattr(net, k)) for k in NET_KEYS),
        train=tuple((k, getattr(train, k)) for k in TRAIN_KEYS[:5]),
    )
    with pytest.raises(InputError, match=re.escape("unknown training settings ['colour']")):
        ExperimentTrainingConfig(train=(("colour", 1),))
