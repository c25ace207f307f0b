"""The experiment file: TOML parsed into frozen dataclasses, every key checked.

A minimal simulated experiment::

    seed = 0                      # picks the tuning pairs
    radius = 15.0                 # metres, ground-truth radius
    stride = 1                    # every k-th test scan of map and queries (Open-RadVLAD: 10)
    tuning_pairs = 2
    searches = ["nn", "seqslam", "lay"]

    [dataset]
    kind = "simulated"            # or "real" with sequences = ["folder", ...] and
                                  # optionally alignment = "aligned/alignment.json"
    seed = 0
    days = 8                      # or routes = ["poses/"]: recorded trajectories (pose
                                  # files, sequence folders, folders of KITTI files), one
                                  # day each, aligned to the first unless
                                  # align_routes = false (lookaround.sim.SimulationConfig)
    [dataset.city]                # optional, fields of lookaround.sim.CityConfig
    blocks_x = 4

    [split]                       # fractions of each traversal, in time order
    by = "time"
    train = 0.6
    valid = 0.1
    test = 0.3
    min_spacing = 0.0             # metres; > 0 thins the test rows, dropping stops

    [split]                       # or: regions of the route, by place along the map
    by = "place"
    test_length = 2000.0          # metres, the stretch with the most opposite-direction
                                  # driving; or test_range = [s0, s1] (metres along the
                                  # map) or test_polygon = [[x, y], ...] (dataset frame)
    valid_length = 500.0          # metres next to the test region; 0 = none
    buffer = 15.0                 # metres between regions, >= radius (default radius)

    [traversals]
    training = [1, 2]             # indices into the dataset's traversals
    # map = 0                     # default: the first traversal not used for training

    [[representations]]
    name = "raw-polar"
    [[representations]]
    name = "fft-vlad"
    clusters = 32                 # any other key: an option of its builder (not networks)
    [[representations]]
    name = "kradar"
    checkpoint = "weights/kradar.safetensors"   # optional; else untrained with `seed`

    [grid]                        # scans
    R = [5, 10]
    W = [10, 20]

    [training]                    # optional: train each network without a checkpoint
    epochs = 10                   # on the train rows of traversals.training
    width = 0.25                  # (lookaround.experiment.training)

    [report]                      # optional
    pdf = true                    # each figure as PDF too (always PNG)

Every malformed, missing or unknown key raises :class:`InputError` naming its path, e.g.
``grid.W[2] must be an integer >= 1``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lookaround.core.errors import InputError
from lookaround.evaluate import DEFAULT_RADIUS
from lookaround.match import SearchSettings
from lookaround.match.registry import SEARCHES, default_searches
from lookaround.represent.config import NetConfig, TrainConfig
from lookaround.represent.registry import (
    NETWORKS,
    REPRESENTATIONS,
    RepresentationSpec,
    build_representation,
    option_names,
)
from lookaround.sim import CityConfig, DriveConfig, RadarConfig, RouteConfig, SimulationConfig
from lookaround.sim.route import expand_routes

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SPLITS = ("time", "place")
"""``time``: each traversal's own fractions of its duration; ``place``: regions of the
route along the map, carried to every traversal by its scans' nearest map place."""

PLACE_TESTS = ("test_range", "test_polygon", "test_length")
"""The keys that give the test region of a ``place`` split; exactly one is required."""


@dataclass(frozen=True)
class SimulatedDataset:
    """Simulated traversals: ``simulation`` is passed to :func:`lookaround.sim.simulate`."""

    simulation: SimulationConfig

    @property
    def n_traversals(self) -> int:
        return self.simulation.n_days


@dataclass(frozen=True)
class RealDataset:
    """Recorded traversals.

    Attributes:
        sequences: sequence folders, opened with :func:`lookaround.data.open_sequence`.
        poses: optional pose files, one per sequence, aligned into one common frame
            (``(N, 2|3|12)``, one row per scan).
        alignment: optional ``alignment.json`` of ``lookaround align``: its aligned poses,
            unknown before each traversal's common point. Without ``poses`` or
            ``alignment``: each sequence's own poses.
    """

    sequences: tuple[str, ...]
    poses: tuple[str, ...] | None = None
    alignment: str | None = None

    @property
    def n_traversals(self) -> int:
        return len(self.sequences)


@dataclass(frozen=True)
class Split:
    """How each traversal is cut into train, valid and test rows.

    ``by = "time"``: ``train``, ``valid``, ``test`` are fractions of each traversal's
    duration, in that order. ``by = "place"``: regions of the route along the map
    (:mod:`lookaround.experiment.split`): the test region is ``test_range``
    (``(s0, s1)`` metres of arc length along the map), ``test_polygon`` (``(x, y)``
    vertices, metres, the dataset's frame) or, with ``test_length`` metres, the stretch
    of the map with the most opposite-direction driving; the valid region is
    ``valid_length`` metres next to it; ``buffer`` metres (None: the experiment's radius)
    separate the regions. ``min_spacing`` (metres, 0 = off) keeps only test rows that far
    apart along the path (:func:`lookaround.experiment.split.spaced_rows`).
    """

    train: float = 0.0
    valid: float = 0.0
    test: float = 0.0
    by: str = "time"
    min_spacing: float = 0.0
    test_range: tuple[float, float] | None = None
    test_polygon: tuple[tuple[float, float], ...] | None = None
    test_length: float | None = None
    valid_length: float = 0.0
    buffer: float | None = None


@dataclass(frozen=True)
class Grid:
    """Grid-search values (scans): contrast-enhancement windows R, sequence lengths W."""

    R: tuple[int, ...]
    W: tuple[int, ...]


SEARCH_KEYS = ("vmin", "vmax", "rwindow", "max_step", "step_penalty", "partial")
"""The keys of ``[search]``: the :class:`SearchSettings` fields an experiment sets (R and W
come from ``[grid]``, the direction from each search), their defaults SearchSettings'."""


@dataclass(frozen=True)
class ReportOptions:
    """What the report writes besides the tables: ``pdf``, each figure as PDF too."""

    pdf: bool = False


NET_KEYS = ("width", "input_size", "descriptor_size")
"""The keys of ``[training]`` that set the architecture (NetConfig fields; the variant is
the network's name)."""


@dataclass(frozen=True)
class TrainingOptions:
    """The ``[training]`` section: the settings given, as ``(key, value)`` pairs, for the
    networks the experiment trains. ``net``: :data:`NET_KEYS`; ``train``: the other fields
    of :class:`lookaround.represent.training.TrainConfig` (defaults for the keys not given;
    :func:`train_config` builds it)."""

    net: tuple[tuple[str, Any], ...] = ()
    train: tuple[tuple[str, Any], ...] = ()


def train_config(options: TrainingOptions, variant: str) -> TrainConfig:
    """The :class:`~lookaround.represent.config.TrainConfig` of network ``variant`` under
    ``options`` (the defaults for every key not given)."""
    return TrainConfig(net=NetConfig(variant=variant, **dict(options.net)), **dict(options.train))


@dataclass(frozen=True)
class ExperimentConfig:
    """A whole experiment (see the module docstring for the file layout)."""

    dataset: SimulatedDataset | RealDataset
    split: Split
    training: tuple[int, ...]
    representations: tuple[RepresentationSpec, ...]
    grid: Grid
    map: int | None = None
    searches: tuple[str, ...] = field(default_factory=default_searches)
    search: SearchSettings = field(default_factory=SearchSettings)
    report: ReportOptions = field(default_factory=ReportOptions)
    train: TrainingOptions | None = None
    radius: float = DEFAULT_RADIUS
    stride: int = 1
    tuning_pairs: int = 2
    seed: int = 0

    def with_seed(self, seed: int) -> ExperimentConfig:
        """The same experiment with every seed set to ``seed``: the tuning pairs', a
        simulated dataset's and the training's."""
        dataset = self.dataset
        if isinstance(dataset, SimulatedDataset):
            dataset = SimulatedDataset(dataclasses.replace(dataset.simulation, seed=seed))
        train = self.train
        if train is not None:
            settings = {**dict(train.train), "seed": seed}
            train = TrainingOptions(net=train.net, train=tuple(settings.items()))
        return dataclasses.replace(self, dataset=dataset, train=train, seed=seed)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every resolved value (dataset kind included)."""
        out = dataclasses.asdict(self)
        out["search"] = {key: getattr(self.search, key) for key in SEARCH_KEYS}
        out["dataset"]["kind"] = (
            "simulated" if isinstance(self.dataset, SimulatedDataset) else "real"
        )
        return out


def load_experiment(path: str | os.PathLike) -> ExperimentConfig:
    """Read and check an experiment file; relative paths resolve against its folder."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"experiment file not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: not valid TOML: {error}") from None
    return parse_experiment(data, base=path.parent)


def parse_experiment(data: Mapping[str, Any], base: str | os.PathLike = ".") -> ExperimentConfig:
    """Check a parsed experiment table and build the config.

    Args:
        data: the TOML document as a dict.
        base: folder that relative sequence, pose and checkpoint paths resolve against.
    """
    base = Path(base)
    top = _Table(data, "")
    dataset = _dataset(top.table("dataset"), base)
    radius = top.get_float("radius", default=DEFAULT_RADIUS, minimum=0.0, strict=True)
    split = _split(top.table("split"), radius)
    traversals = top.table("traversals", required=False)
    training = traversals.int_list("training", default=[], minimum=0)
    map_index = traversals.get_int("map", default=None, minimum=0)
    traversals.done()
    n = dataset.n_traversals
    for i, index in enumerate(training):
        if index >= n:
            raise InputError(f"traversals.training[{i}] = {index} is not below {n} traversals")
    if len(set(training)) != len(training):
        raise InputError("traversals.training lists a traversal twice")
    if map_index is not None:
        if map_index >= n:
            raise InputError(f"traversals.map = {map_index} is not below {n} traversals")
        if map_index in training:
            raise InputError(f"traversals.map = {map_index} is a training traversal")
    representations = _representations(top.array_of_tables("representations"), base)
    searches = top.str_list("searches", default=list(default_searches()), choices=tuple(SEARCHES))
    grid_table = top.table("grid")
    grid = Grid(R=tuple(grid_table.int_list("R", minimum=2)), W=tuple(grid_table.int_list("W")))
    grid_table.done()
    search_table = top.table("search", required=False)
    defaults = SearchSettings()
    vmin = search_table.get_float("vmin", default=defaults.vmin, minimum=0.0)
    vmax = search_table.get_float("vmax", default=defaults.vmax, minimum=0.0)
    rwindow = search_table.get_int("rwindow", default=defaults.rwindow, minimum=0)
    max_step = search_table.get_int("max_step", default=defaults.max_step, minimum=1)
    penalty = search_table.get_float("step_penalty", default=defaults.step_penalty, minimum=0.0)
    partial = search_table.get_bool("partial", default=defaults.partial)
    search_table.done()
    if vmin > vmax:
        raise InputError(f"search.vmin = {vmin} exceeds search.vmax = {vmax}")
    options = SearchSettings(
        vmin=vmin,
        vmax=vmax,
        rwindow=rwindow,
        max_step=max_step,
        step_penalty=penalty,
        partial=partial,
    )
    report_table = top.table("report", required=False)
    report = ReportOptions(pdf=report_table.get_bool("pdf", default=False))
    report_table.done()
    train = None
    if "training" in data:
        if not training:
            raise InputError("training: needs traversals.training, the traversals it trains on")
        train = _training(top.table("training"), representations)
    config = ExperimentConfig(
        dataset=dataset,
        split=split,
        training=tuple(training),
        map=map_index,
        representations=representations,
        searches=tuple(searches),
        grid=grid,
        search=options,
        report=report,
        train=train,
        radius=radius,
        stride=top.get_int("stride", default=1, minimum=1),
        tuning_pairs=top.get_int("tuning_pairs", default=2, minimum=1),
        seed=top.get_int("seed", default=0, minimum=0),
    )
    top.done()
    return config


class _Table:
    """A TOML table with its key path; each getter checks type and range, ``done`` rejects
    keys nobody asked for."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, Mapping):
            raise InputError(f"{path or 'the experiment'} must be a table")
        self.data, self.path = data, path
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def get(self, name: str, default: Any, required: bool) -> Any:
        self.seen.add(name)
        if name not in self.data:
            if required:
                raise InputError(f"{self.key(name)} is missing")
            return default
        return self.data[name]

    def table(self, name: str, required: bool = True) -> _Table:
        return _Table(self.get(name, {}, required), self.key(name))

    def array_of_tables(self, name: str) -> list[_Table]:
        value = self.get(name, None, True)
        if not isinstance(value, list) or not value:
            raise InputError(f"{self.key(name)} must be a non-empty array of tables")
        return [_Table(v, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def get_int(self, name: str, default: Any = ..., minimum: int | None = None) -> Any:
        value = self.get(name, default, default is ...)
        if value is default:
            return value
        return _check_int(value, self.key(name), minimum)

    def get_float(
        self, name: str, default: Any = ..., minimum: float = -math.inf, strict: bool = False
    ) -> Any:
        value = self.get(name, default, default is ...)
        if value is default:
            return value
        bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
            or (value <= minimum if strict else value < minimum)
        ):
            raise InputError(f"{self.key(name)} must be a number {bound}, got {value!r}")
        return float(value)

    def get_bool(self, name: str, default: bool) -> bool:
        value = self.get(name, default, False)
        if not isinstance(value, bool):
            raise InputError(f"{self.key(name)} must be true or false, got {value!r}")
        return value

    def get_str(
        self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None
    ) -> Any:
        value = self.get(name, default, default is ...)
        if value is default:
            return value
        if not isinstance(value, str) or (choices is not None and value not in choices):
            wanted = f"one of {list(choices)}" if choices else "a string"
            raise InputError(f"{self.key(name)} must be {wanted}, got {value!r}")
        return value

    def _list(self, name: str, default: Any) -> Any:
        value = self.get(name, default, default is ...)
        if value is not default and not isinstance(value, list):
            raise InputError(f"{self.key(name)} must be an array, got {value!r}")
        return value

    def int_list(self, name: str, default: Any = ..., minimum: int = 1) -> list[int]:
        values = self._list(name, default)
        if values is not default and not values:
            raise InputError(f"{self.key(name)} must not be empty")
        return [_check_int(v, f"{self.key(name)}[{i}]", minimum) for i, v in enumerate(values)]

    def str_list(
        self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None
    ) -> list[str]:
        values = self._list(name, default)
        if not values:
            raise InputError(f"{self.key(name)} must not be empty")
        for i, v in enumerate(values):
            if not isinstance(v, str) or (choices is not None and v not in choices):
                wanted = f"one of {list(choices)}" if choices else "a string"
                raise InputError(f"{self.key(name)}[{i}] must be {wanted}, got {v!r}")
        if len(set(values)) != len(values):
            raise InputError(f"{self.key(name)} lists an entry twice")
        return list(values)

    def rest(self) -> dict[str, Any]:
        """The keys not asked for yet (marked as seen)."""
        rest = {k: v for k, v in self.data.items() if k not in self.seen}
        self.seen.update(rest)
        return rest

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self.seen]
        if unknown:
            raise InputError(f"{self.key(unknown[0])} is not a known key")


def _check_int(value: Any, key: str, minimum: int | None) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, int)
        or (minimum is not None and value < minimum)
    ):
        bound = f" >= {minimum}" if minimum is not None else ""
        raise InputError(f"{key} must be an integer{bound}, got {value!r}")
    return value


_SIM_PARTS = {"city": CityConfig, "route": RouteConfig, "drive": DriveConfig, "radar": RadarConfig}


def _sim_part(table: _Table, cls: type) -> Any:
    known = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for name, value in table.rest().items():
        if name not in known:
            raise InputError(f"{table.key(name)} is not a known key")
        default = known[name].default
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok:
            raise InputError(f"{table.key(name)} must be {type(default).__name__}, got {value!r}")
        values[name] = float(value) if isinstance(default, float) else value
    return cls(**values)


def _dataset(table: _Table, base: Path) -> SimulatedDataset | RealDataset:
    kind = table.get_str("kind", choices=("simulated", "real"))
    if kind == "real":
        sequences = table.str_list("sequences")
        poses = table.get("poses", None, False)
        if poses is not None:
            poses = table.str_list("poses")
            if len(poses) != len(sequences):
                raise InputError(
                    f"{table.key('poses')} has {len(poses)} files for {len(sequences)} sequences"
                )
        alignment = table.get_str("alignment", default=None)
        if poses is not None and alignment is not None:
            raise InputError(
                f"{table.key('poses')} and {table.key('alignment')} both give the poses: keep one"
            )
        table.done()
        return RealDataset(
            sequences=tuple(str(base / s) for s in sequences),
            poses=None if poses is None else tuple(str(base / p) for p in poses),
            alignment=None if alignment is None else str(base / alignment),
        )
    parts = {
        name: _sim_part(table.table(name, required=False), cls) for name, cls in _SIM_PARTS.items()
    }
    routes: tuple[str, ...] = ()
    if table.get("routes", None, False) is not None:
        routes = expand_routes([base / r for r in table.str_list("routes")])
    simulation = SimulationConfig(
        seed=table.get_int("seed", default=0, minimum=0),
        n_days=table.get_int("days", minimum=1, default=len(routes) if routes else ...),
        routes=routes,
        align_routes=table.get_bool("align_routes", default=True),
        rainy_probability=table.get_float("rainy_probability", default=0.3, minimum=0.0),
        motion_distortion=table.get_bool("motion_distortion", default=False),
        **parts,
    )
    table.done()
    try:
        simulation.check()
    except InputError as error:
        raise InputError(f"{table.path}: {error}") from None
    return SimulatedDataset(simulation)


def _split(table: _Table, radius: float) -> Split:
    by = table.get_str("by", default="time", choices=SPLITS)
    min_spacing = table.get_float("min_spacing", default=0.0, minimum=0.0)
    if by == "place":
        split = _place_split(table, radius, min_spacing)
        table.done()
        return split
    for name in (*PLACE_TESTS, "valid_length", "buffer"):
        if name in table.data:
            raise InputError(f'{table.key(name)} needs by = "place" (this split is by time)')
    fractions = {
        name: table.get_float(name, default=0.0, minimum=0.0)
        for name in ("train", "valid", "test")
    }
    table.done()
    if fractions["test"] <= 0:
        raise InputError(f"{table.key('test')} must be > 0: the results use the test portion")
    total = sum(fractions.values())
    if not math.isclose(total, 1.0, abs_tol=1e-9):
        raise InputError(f"{table.path}: train + valid + test must be 1, got {total:g}")
    return Split(by=by, min_spacing=min_spacing, **fractions)


def _place_split(table: _Table, radius: float, min_spacing: float) -> Split:
    """The keys of ``by = "place"``: one of :data:`PLACE_TESTS`, ``valid_length``, ``buffer``."""
    for name in ("train", "valid", "test"):
        if name in table.data:
            raise InputError(
                f'{table.key(name)} is a fraction of a time split; by = "place" takes '
                f"{' or '.join(PLACE_TESTS)}, valid_length and buffer (metres)"
            )
    given = [name for name in PLACE_TESTS if name in table.data]
    if len(given) != 1:
        raise InputError(
            f'{table.path}: by = "place" needs exactly one of {list(PLACE_TESTS)}, got '
            f"{given or 'none'}"
        )
    test_range: tuple[float, float] | None = None
    test_polygon: tuple[tuple[float, float], ...] | None = None
    test_length: float | None = None
    if given[0] == "test_length":
        test_length = table.get_float("test_length", minimum=0.0, strict=True)
    elif given[0] == "test_range":
        s0, s1 = _numbers(table, "test_range", 2)
        test_range = (s0, s1)
        if not 0 <= test_range[0] < test_range[1]:
            raise InputError(
                f"{table.key('test_range')} must be [s0, s1] metres along the map "
                f"with 0 <= s0 < s1, got {list(test_range)}"
            )
    else:
        vertices = table.get("test_polygon", None, True)
        if not isinstance(vertices, list) or len(vertices) < 3:
            raise InputError(
                f"{table.key('test_polygon')} must be an array of at least 3 "
                f"[x, y] vertices, got {vertices!r}"
            )
        points = [
            _numbers(table, "test_polygon", 2, vertex, f"[{i}]")
            for i, vertex in enumerate(vertices)
        ]
        test_polygon = tuple((x, y) for x, y in points)
    buffer = table.get_float("buffer", default=radius, minimum=0.0)
    if buffer < radius:
        raise InputError(
            f"{table.key('buffer')} = {buffer:g} m must be at least the radius "
            f"({radius:g} m): no train or valid scan may lie within it of a test "
            "place"
        )
    return Split(
        by="place",
        min_spacing=min_spacing,
        test_range=test_range,
        test_polygon=test_polygon,
        test_length=test_length,
        valid_length=table.get_float("valid_length", default=0.0, minimum=0.0),
        buffer=buffer,
    )


def _numbers(table: _Table, name: str, n: int, value: Any = ..., suffix: str = "") -> list[float]:
    """``n`` finite numbers: ``value``, or the table's ``name``; errors name the key."""
    value = table.get(name, None, True) if value is ... else value
    if (
        not isinstance(value, list)
        or len(value) != n
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise InputError(f"{table.key(name)}{suffix} must be {n} finite numbers, got {value!r}")
    return [float(v) for v in value]


def _training(table: _Table, specs: tuple[RepresentationSpec, ...]) -> TrainingOptions:
    """The ``[training]`` table, every key checked; a trial build of each network's
    settings (of every network when none is listed) checks the values' choices and
    combination (e.g. ``triplets``, kradar's ``input_size``)."""
    given = {
        "epochs": table.get_int("epochs", default=None, minimum=1),
        "batches_per_epoch": table.get_int("batches_per_epoch", default=None, minimum=1),
        "places_per_batch": table.get_int("places_per_batch", default=None, minimum=2),
        "scans_per_place": table.get_int("scans_per_place", default=None, minimum=2),
        "positive_radius": table.get_float(
            "positive_radius", default=None, minimum=0.0, strict=True
        ),
        "negative_radius": table.get_float(
            "negative_radius", default=None, minimum=0.0, strict=True
        ),
        "validation_radius": table.get_float(
            "validation_radius", default=None, minimum=0.0, strict=True
        ),
        "margin": table.get_float("margin", default=None, minimum=0.0, strict=True),
        "triplets": table.get_str("triplets", default=None),
        "lr": table.get_float("lr", default=None, minimum=0.0, strict=True),
        "weight_decay": table.get_float("weight_decay", default=None, minimum=0.0),
        "seed": table.get_int("seed", default=None, minimum=0),
        "kmeans_scans": table.get_int("kmeans_scans", default=None, minimum=1),
        "device": table.get_str("device", default=None),
        "width": table.get_float("width", default=None, minimum=0.0, strict=True),
        "descriptor_size": table.get_int("descriptor_size", default=None, minimum=1),
    }
    input_size = table.get("input_size", None, False)
    if input_size is not None:
        given["input_size"] = tuple(table.int_list("input_size"))
        if len(given["input_size"]) != 2:
            raise InputError(
                f"{table.key('input_size')} must be [azimuths, range bins], got {input_size!r}"
            )
    table.done()
    given = {k: v for k, v in given.items() if v is not None}
    options = TrainingOptions(
        net=tuple((k, v) for k, v in given.items() if k in NET_KEYS),
        train=tuple((k, v) for k, v in given.items() if k not in NET_KEYS),
    )
    for name in [s.name for s in specs if s.name in NETWORKS] or list(NETWORKS):
        try:
            train_config(options, name)
        except InputError as error:
            raise InputError(f"training, for {name}: {error}") from None
    return options


def _representations(tables: list[_Table], base: Path) -> tuple[RepresentationSpec, ...]:
    specs = []
    for table in tables:
        name = table.get_str("name", choices=tuple(REPRESENTATIONS))
        checkpoint = seed = None
        if name in NETWORKS:
            checkpoint = table.get_str("checkpoint", default=None)
        if name in NETWORKS or REPRESENTATIONS[name].needs_fitting:
            seed = table.get_int("seed", default=0, minimum=0)
        options: tuple[tuple[str, Any], ...] = ()
        if name not in NETWORKS:
            options = tuple(sorted(table.rest().items()))
            for key, _ in options:
                if key not in option_names(name):
                    raise InputError(
                        f"{table.key(key)} is not a known key; the options of {name}: "
                        f"{option_names(name)}"
                    )
        table.done()
        try:  # a trial build checks the options' values too (no weights, no fit)
            spec = RepresentationSpec(
                name=name,
                checkpoint=None if checkpoint is None else str(base / checkpoint),
                seed=seed or 0,
                options=options,
            )
            if options:
                build_representation(spec, range_resolution=1.0)
        except InputError as error:
            raise InputError(f"{table.path}: {error}") from None
        specs.append(spec)
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise InputError("representations lists a representation twice")
    return tuple(specs)
