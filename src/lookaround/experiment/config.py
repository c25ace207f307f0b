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
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from lookaround.core.errors import InputError
from lookaround.evaluate import DEFAULT_RADIUS
from lookaround.experiment.reader import Limit, Table, build, default_of, limit
from lookaround.match import SearchConfig
from lookaround.match.registry import SEARCHES, default_searches
from lookaround.represent.config import NetConfig, TrainConfig
from lookaround.represent.registry import (
    NETWORKS,
    REPRESENTATIONS,
    TRAINABLE,
    RepresentationSpec,
    build_representation,
    option_names,
)
from lookaround.sim import SimulationConfig
from lookaround.sim.route import expand_routes

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SplitBy = Literal["time", "place"]
"""``time``: each traversal's own fractions of its duration; ``place``: regions of the
route along the map, carried to every traversal by its scans' nearest map place."""

PLACE_TESTS = ("test_range", "test_polygon", "test_length")
"""The keys that give the test region of a ``place`` split; exactly one is required."""


@dataclass(frozen=True)
class SimulatedDataset:
    """Simulated traversals: ``simulation`` is passed to :func:`lookaround.sim.simulate`.

    In the file its fields sit in ``[dataset]`` itself (``n_days`` as ``days``, required
    unless ``routes`` gives one day per route), its city, route, drive and radar in
    sub-tables (:data:`SIMULATION_LIMITS` bounds them besides their own checks)."""

    simulation: SimulationConfig

    @property
    def n_traversals(self) -> int:
        return self.simulation.n_days


SIMULATION_LIMITS = {
    "seed": Limit(minimum=0),
    "n_days": Limit(minimum=1),
    "rainy_probability": Limit(minimum=0.0),
}
"""Bounds on :class:`~lookaround.sim.SimulationConfig` fields that name the key."""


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


DATASETS = {"simulated": SimulatedDataset, "real": RealDataset}
"""The ``kind`` of ``[dataset]`` and the dataset each one reads."""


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

    train: float = field(default=0.0, metadata=limit(minimum=0.0))
    valid: float = field(default=0.0, metadata=limit(minimum=0.0))
    test: float = field(default=0.0, metadata=limit(minimum=0.0))
    by: SplitBy = "time"
    min_spacing: float = field(default=0.0, metadata=limit(minimum=0.0))
    test_range: tuple[float, float] | None = None
    test_polygon: tuple[tuple[float, float], ...] | None = None
    test_length: float | None = field(default=None, metadata=limit(above=0.0))
    valid_length: float = field(default=0.0, metadata=limit(minimum=0.0))
    buffer: float | None = field(default=None, metadata=limit(minimum=0.0))


@dataclass(frozen=True)
class Grid:
    """Grid-search values (scans): contrast-enhancement windows R, sequence lengths W."""

    R: tuple[int, ...] = field(metadata=limit(minimum=2))
    W: tuple[int, ...] = field(metadata=limit(minimum=1))


SEARCH_FIXED = ("W", "R", "direction", "method", "n_velocities", "causal")
"""The :class:`SearchConfig` fields that ``[search]`` does not set: R and W come from
``[grid]``, the direction and the method from each search; the experiment searches the
centred window with the exact trajectories' slopes (``n_velocities`` is the lines
method's, ``causal`` the online localiser's)."""

SEARCH_KEYS = tuple(f.name for f in dataclasses.fields(SearchConfig) if f.name not in SEARCH_FIXED)
"""The keys of ``[search]``: every other :class:`SearchConfig` field, its default
SearchConfig'."""

SEARCH_LIMITS = {
    "vmin": Limit(minimum=0.0),
    "vmax": Limit(minimum=0.0),
    "rwindow": Limit(minimum=0),
    "max_step": Limit(minimum=1),
    "step_penalty": Limit(minimum=0.0),
    "spacing": Limit(above=0.0),
}
"""Bounds on ``[search]`` keys that name the key (SearchConfig checks the rest)."""


@dataclass(frozen=True)
class ReportConfig:
    """What the report writes besides the tables: ``pdf``, each figure as PDF too."""

    pdf: bool = False


NET_KEYS = tuple(f.name for f in dataclasses.fields(NetConfig) if f.name != "variant")
"""The keys of ``[training]`` that set the architecture (NetConfig fields; the variant is
the network's name)."""

TRAIN_KEYS = tuple(f.name for f in dataclasses.fields(TrainConfig) if f.name != "net")
"""The other keys of ``[training]``: the fields of TrainConfig."""

TRAINING_LIMITS = {
    "epochs": Limit(minimum=1),
    "batches_per_epoch": Limit(minimum=1),
    "places_per_batch": Limit(minimum=2),
    "scans_per_place": Limit(minimum=2),
    "positive_radius": Limit(above=0.0),
    "negative_radius": Limit(above=0.0),
    "validation_radius": Limit(above=0.0),
    "margin": Limit(above=0.0),
    "lr": Limit(above=0.0),
    "weight_decay": Limit(minimum=0.0),
    "seed": Limit(minimum=0),
    "kmeans_scans": Limit(minimum=1),
    "width": Limit(above=0.0),
    "input_size": Limit(minimum=1, describe="[azimuths, range bins]"),
    "descriptor_size": Limit(minimum=1),
}
"""Bounds on ``[training]`` keys that name the key; a trial build of each network's
settings checks the rest (choices, combinations)."""


@dataclass(frozen=True)
class ExperimentTrainingConfig:
    """The ``[training]`` section: the settings given, as ``(key, value)`` pairs in the
    order of the fields, for the networks the experiment trains. ``net``:
    :data:`NET_KEYS`; ``train``: :data:`TRAIN_KEYS` (defaults for the keys not given;
    :func:`train_config` builds it)."""

    net: tuple[tuple[str, Any], ...] = ()
    train: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        for name, keys in (("net", NET_KEYS), ("train", TRAIN_KEYS)):
            pairs = dict(getattr(self, name))
            unknown = sorted(set(pairs) - set(keys))
            if unknown:
                raise InputError(f"{name}: unknown training settings {unknown}; known: {keys}")
            ordered = tuple((key, pairs[key]) for key in keys if key in pairs)
            object.__setattr__(self, name, ordered)


def train_config(options: ExperimentTrainingConfig, variant: str) -> TrainConfig:
    """The :class:`~lookaround.represent.config.TrainConfig` of network ``variant`` under
    ``options`` (the defaults for every key not given)."""
    return TrainConfig(net=NetConfig(variant=variant, **dict(options.net)), **dict(options.train))


def registered_searches() -> tuple[str, ...]:
    """Every registered search name, in table order: what ``searches`` may list (when it
    lists none, :func:`~lookaround.match.registry.default_searches`)."""
    return tuple(SEARCHES)


@dataclass(frozen=True, kw_only=True)
class ExperimentConfig:
    """A whole experiment (see the module docstring for the file layout; the fields'
    metadata bound the keys, :func:`parse_experiment` reads them)."""

    dataset: SimulatedDataset | RealDataset
    split: Split
    training: tuple[int, ...] = field(default=(), metadata=limit(minimum=0))
    representations: tuple[RepresentationSpec, ...]
    grid: Grid
    map: int | None = field(default=None, metadata=limit(minimum=0))
    searches: tuple[str, ...] = field(
        default_factory=default_searches, metadata=limit(choices=registered_searches)
    )
    search: SearchConfig = field(default_factory=SearchConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    train: ExperimentTrainingConfig | None = None
    radius: float = field(default=DEFAULT_RADIUS, metadata=limit(above=0.0))
    stride: int = field(default=1, metadata=limit(minimum=1))
    tuning_pairs: int = field(default=2, metadata=limit(minimum=1))
    seed: int = field(default=0, metadata=limit(minimum=0))

    def with_seed(self, seed: int) -> ExperimentConfig:
        """The same experiment with every seed set to ``seed``: the tuning pairs', a
        simulated dataset's and the training's."""
        dataset = self.dataset
        if isinstance(dataset, SimulatedDataset):
            dataset = SimulatedDataset(dataclasses.replace(dataset.simulation, seed=seed))
        train = self.train
        if train is not None:
            settings = {**dict(train.train), "seed": seed}
            train = ExperimentTrainingConfig(net=train.net, train=tuple(settings.items()))
        return dataclasses.replace(self, dataset=dataset, train=train, seed=seed)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every resolved value (dataset kind included)."""
        out = dataclasses.asdict(self)
        out["search"] = {k: v for k, v in self.search.to_dict().items() if k in SEARCH_KEYS}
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


TOP_KEYS = ("radius", "stride", "tuning_pairs", "seed", "searches")
"""The :class:`ExperimentConfig` fields set at the top of the file; ``training`` and
``map`` sit in ``[traversals]``, ``train`` is ``[training]``, the rest are sections."""


def parse_experiment(data: Mapping[str, Any], base: str | os.PathLike = ".") -> ExperimentConfig:
    """Check a parsed experiment table and build the config.

    Args:
        data: the TOML document as a dict.
        base: folder that relative sequence, pose and checkpoint paths resolve against.
    """
    base = Path(base)
    top = Table(data, "")
    dataset = _dataset(top.table("dataset"), base)
    given = top.fields(ExperimentConfig, names=TOP_KEYS)
    split = _split(top.table("split"), given.get("radius", default_of(ExperimentConfig, "radius")))
    traversals = top.table("traversals", required=False)
    given.update(traversals.fields(ExperimentConfig, names=("training", "map")))
    traversals.done()
    representations = _representations(top.tables("representations"), base)
    if "training" in data:
        given["train"] = _training(top.table("training"), representations)
    sections = {
        "grid": top.table("grid").read(Grid),
        "search": _search(top.table("search", required=False)),
        "report": top.table("report", required=False).read(ReportConfig),
    }
    top.done()
    config = build(
        ExperimentConfig,
        {
            **given,
            **sections,
            "dataset": dataset,
            "split": split,
            "representations": representations,
        },
        "",
    )
    _check_traversals(config)
    return config


def _check_traversals(config: ExperimentConfig) -> None:
    """The training and map traversals exist, differ, and training has its traversals."""
    n = config.dataset.n_traversals
    for i, index in enumerate(config.training):
        if index >= n:
            raise InputError(f"traversals.training[{i}] = {index} is not below {n} traversals")
    if len(set(config.training)) != len(config.training):
        raise InputError("traversals.training lists a traversal twice")
    if config.map is not None:
        if config.map >= n:
            raise InputError(f"traversals.map = {config.map} is not below {n} traversals")
        if config.map in config.training:
            raise InputError(f"traversals.map = {config.map} is a training traversal")
    if config.train is not None and not config.training:
        raise InputError("training: needs traversals.training, the traversals it trains on")


def _dataset(table: Table, base: Path) -> SimulatedDataset | RealDataset:
    kind = table.value("kind", str, Limit(choices=tuple(DATASETS)), required=True)
    if kind == "real":
        return _real_dataset(table, base)
    given = table.fields(  # one route file is one of `routes`
        SimulationConfig, skip=("route_file",), keys={"n_days": "days"}, limits=SIMULATION_LIMITS
    )
    table.done()
    if "routes" in given:
        given["routes"] = expand_routes([base / r for r in given["routes"]])
    if "n_days" not in given:
        if not given.get("routes"):
            raise InputError(f"{table.key('days')} is missing")
        given["n_days"] = len(given["routes"])
    simulation = build(SimulationConfig, given, table.path)
    try:
        simulation.check()
    except InputError as error:
        raise InputError(f"{table.path}: {error}") from None
    return SimulatedDataset(simulation)


def _real_dataset(table: Table, base: Path) -> RealDataset:
    given = table.fields(RealDataset)
    poses, alignment = given.get("poses"), given.get("alignment")
    if poses is not None and len(poses) != len(given["sequences"]):
        raise InputError(
            f"{table.key('poses')} has {len(poses)} files for {len(given['sequences'])} sequences"
        )
    if poses is not None and alignment is not None:
        raise InputError(
            f"{table.key('poses')} and {table.key('alignment')} both give the poses: keep one"
        )
    table.done()
    resolved = {
        name: str(base / value) if isinstance(value, str) else tuple(str(base / v) for v in value)
        for name, value in given.items()
    }
    return build(RealDataset, resolved, table.path)


def _split(table: Table, radius: float) -> Split:
    given = table.fields(Split)
    table.done()
    if given.get("by") == "place":
        return _place_split(table, given, radius)
    for name in (*PLACE_TESTS, "valid_length", "buffer"):
        if name in given:
            raise InputError(f'{table.key(name)} needs by = "place" (this split is by time)')
    split = build(Split, given, table.path)
    if split.test <= 0:
        raise InputError(f"{table.key('test')} must be > 0: the results use the test portion")
    total = split.train + split.valid + split.test
    if abs(total - 1.0) > 1e-9:
        raise InputError(f"{table.path}: train + valid + test must be 1, got {total:g}")
    return split


def _place_split(table: Table, given: dict[str, Any], radius: float) -> Split:
    """The keys of ``by = "place"``: one of :data:`PLACE_TESTS`, ``valid_length``, ``buffer``."""
    for name in ("train", "valid", "test"):
        if name in given:
            raise InputError(
                f'{table.key(name)} is a fraction of a time split; by = "place" takes '
                f"{' or '.join(PLACE_TESTS)}, valid_length and buffer (metres)"
            )
    tests = [name for name in PLACE_TESTS if name in given]
    if len(tests) != 1:
        raise InputError(
            f'{table.path}: by = "place" needs exactly one of {list(PLACE_TESTS)}, got '
            f"{tests or 'none'}"
        )
    test_range = given.get("test_range")
    if test_range is not None and not 0 <= test_range[0] < test_range[1]:
        raise InputError(
            f"{table.key('test_range')} must be [s0, s1] metres along the map "
            f"with 0 <= s0 < s1, got {list(test_range)}"
        )
    polygon = given.get("test_polygon")
    if polygon is not None and len(polygon) < 3:
        raise InputError(
            f"{table.key('test_polygon')} must be an array of at least 3 "
            f"[x, y] vertices, got {table.data['test_polygon']!r}"
        )
    buffer = given.setdefault("buffer", radius)
    if buffer < radius:
        raise InputError(
            f"{table.key('buffer')} = {buffer:g} m must be at least the radius "
            f"({radius:g} m): no train or valid scan may lie within it of a test "
            "place"
        )
    return build(Split, given, table.path)


def _search(table: Table) -> SearchConfig:
    """The ``[search]`` table: :data:`SEARCH_KEYS`, checked by SearchConfig."""
    given = table.fields(SearchConfig, skip=SEARCH_FIXED, limits=SEARCH_LIMITS)
    table.done()
    vmin = given.get("vmin", default_of(SearchConfig, "vmin"))
    vmax = given.get("vmax", default_of(SearchConfig, "vmax"))
    if vmin > vmax:
        raise InputError(f"search.vmin = {vmin} exceeds search.vmax = {vmax}")
    return build(SearchConfig, given, table.path)


def _training(table: Table, specs: tuple[RepresentationSpec, ...]) -> ExperimentTrainingConfig:
    """The ``[training]`` table, every key checked; a trial build of each network's
    settings (of every network when none is listed) checks the values' choices and
    combination (e.g. ``triplets``, kradar's ``input_size``)."""
    net = table.fields(NetConfig, skip=("variant",), limits=TRAINING_LIMITS)
    train = table.fields(TrainConfig, skip=("net",), limits=TRAINING_LIMITS)
    table.done()
    options = ExperimentTrainingConfig(net=tuple(net.items()), train=tuple(train.items()))
    for name in [s.name for s in specs if s.name in TRAINABLE] or list(TRAINABLE):
        try:
            train_config(options, name)
        except InputError as error:
            raise InputError(f"training, for {name}: {error}") from None
    return options


def _representations(tables: list[Table], base: Path) -> tuple[RepresentationSpec, ...]:
    """Each ``[[representations]]`` table: a registered ``name``; a network's
    ``checkpoint``; the ``seed`` of a network or of a fitted representation; any other
    key an option of the builder (checked by a trial build: no weights, no fit)."""
    specs = []
    for table in tables:
        name = table.value("name", str, Limit(choices=lambda: tuple(REPRESENTATIONS)), True)
        trainable = name in TRAINABLE
        keys = ["checkpoint"] if trainable else []
        if trainable or REPRESENTATIONS[name].needs_fitting:
            keys.append("seed")
        given = table.fields(RepresentationSpec, names=keys, limits={"seed": Limit(minimum=0)})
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
        if "checkpoint" in given:
            given["checkpoint"] = str(base / given["checkpoint"])
        spec = build(RepresentationSpec, {**given, "name": name, "options": options}, table.path)
        if options:
            try:
                build_representation(spec, range_resolution=1.0)
            except InputError as error:
                raise InputError(f"{table.path}: {error}") from None
        specs.append(spec)
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise InputError("representations lists a representation twice")
    return tuple(specs)
