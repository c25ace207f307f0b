"""Built-in radar simulator: a procedural city, a route with reverse revisits, and a month
of traversals with ground truth, deterministic for a seed; or recorded trajectories (e.g.
the 27 Oxford traversals) driven exactly through one city grown around all of them.

>>> from lookaround.sim import SimulationConfig, simulate
>>> days = simulate(SimulationConfig(seed=0, n_days=4))
>>> days[0].scan(0).shape
(400, 512)
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from lookaround.core.checks import check_seed, positive_int
from lookaround.core.errors import InputError
from lookaround.core.geometry import even_path
from lookaround.core.io import array_fingerprint, file_fingerprint, load_positions, save_json
from lookaround.data import Trajectory
from lookaround.data.outputs import claim_output_folder
from lookaround.sim import radar as scan_formation
from lookaround.sim.radar import form_scan
from lookaround.sim.radar_config import RadarConfig, Weather
from lookaround.sim.route import (
    DriveConfig,
    RouteConfig,
    align_routes,
    drive,
    plan_route,
    read_route,
    route_polyline,
)
from lookaround.sim.traversal import SimulatedSequence, odometry_of, write_simulated
from lookaround.sim.world import CityConfig, build_city, build_city_along, build_city_around

FIRST_DAY_US = 1_546_938_000_000_000  # 2019-01-08 09:00 UTC, the month the paper drove
DAY_US = 86_400_000_000


MAX_DAYS = 1000
"""The most days one simulation may hold."""


@dataclass(frozen=True)
class SimulationConfig:
    """Everything that defines a simulated benchmark."""

    seed: int = 0
    n_days: int = 8
    city: CityConfig = field(default_factory=CityConfig)
    route: RouteConfig = field(default_factory=RouteConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)
    radar: RadarConfig = field(default_factory=RadarConfig)
    rainy_probability: float = 0.3  # days of rain (Weather.rain at a rain_rate)
    motion_distortion: bool = False
    route_file: str | None = None  # drive this poses file's path (city built around it)
    # recorded traversals, one per day, each driven exactly (poses and timestamps); the
    # city is grown around all of them; n_days must equal their number
    routes: tuple[str, ...] = ()
    align_routes: bool = True  # move routes 1.. into route 0's frame first

    def __post_init__(self) -> None:
        # a list of paths is fine too: kept as a tuple of strings (hashable, JSON-ready)
        object.__setattr__(self, "routes", tuple(str(r) for r in self.routes))

    def check(self) -> None:
        check_seed(self.seed)
        positive_int(self.n_days, "n_days", 1, MAX_DAYS)
        if self.routes and self.n_days != len(self.routes):
            raise InputError(
                f"n_days={self.n_days} but {len(self.routes)} routes are given: one day per "
                "route, set n_days to the number of routes"
            )
        if self.routes and self.route_file is not None:
            raise InputError("route_file and routes both give the route: keep one")
        if not 0 <= self.rainy_probability <= 1:
            raise InputError(f"rainy_probability must be in [0, 1], got {self.rainy_probability}")
        self.city.check()
        self.route.check()
        self.drive.check()
        self.radar.check()


def write_simulation(
    config: SimulationConfig,
    out: str | os.PathLike,
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
    *,
    force: bool = False,
) -> list[Path]:
    """Simulate and write every day in the Oxford layout under ``out``, plus
    ``simulation.json`` (the configuration).

    ``out`` is claimed as the output folder of ``simulate``
    (:func:`lookaround.data.outputs.claim_output_folder`; ``force`` writes into a foreign one).
    Each day folder records the digest of the configuration that wrote it
    (:func:`config_digest`) in :data:`DAY_RECORD`, written first marked incomplete and
    rewritten last: a day whose complete record matches is kept (more days only add
    days); any other day folder carrying a record is rewritten, and days of another
    configuration that this one does not have are removed, so the folder only ever holds
    days of the configuration ``simulation.json`` names. A non-empty folder with a day's
    name but no record is not the simulator's: InputError naming it, ``force`` or not.
    """
    out = claim_output_folder(out, "simulate", [config.route_file, *config.routes], force=force)
    days = simulate(config)
    record = {"simulation": config_digest(config)}
    names = {day.name for day in days}
    for name in sorted(names):
        folder = out / name
        if folder.exists() and _day_record(folder) is None and not _empty_folder(folder):
            raise InputError(
                f"{folder} has the name of a simulated day but no {DAY_RECORD}: lookaround "
                "did not write it, and nothing it did not write is removed; move it away"
            )
    for folder in sorted(out.glob("sim-seed*-day*")):
        if folder.name not in names and _day_record(folder) is not None:
            shutil.rmtree(folder)  # a day of another configuration, not of this one
    save_json(asdict(config), out / "simulation.json")
    written = []
    for number, day in enumerate(days, 1):
        folder = out / day.name
        if (folder / "radar.timestamps").is_file() and _day_record(folder) == record:
            written.append(folder)
            continue
        if folder.is_dir():
            shutil.rmtree(folder)  # incomplete, or of another configuration: a day of ours
        if progress is not None:
            progress(f"day {number} of {len(days)}: {len(day)} scans -> {folder}")
        save_json({**record, "complete": False}, folder / DAY_RECORD)  # marks it ours
        written.append(write_simulated(day, folder, workers=workers))
        save_json(record, folder / DAY_RECORD)
    return written


def _empty_folder(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink() and not any(path.iterdir())


DAY_RECORD = "simulation-day.json"
"""The file of a written day naming the configuration that wrote it."""


def config_digest(config: SimulationConfig) -> str:
    """A hash of what every day depends on: each field of ``config`` but ``n_days`` (day
    ``k`` is the same whatever the number of days), with the route file's content, the
    recorded routes' timestamps and poses as read, and the simulator's version
    (:data:`lookaround.sim.radar.SCAN_MODEL`)."""
    fields = {k: v for k, v in asdict(config).items() if k != "n_days"}
    fields["scan_model"] = scan_formation.SCAN_MODEL
    digest = hashlib.sha256(json.dumps(fields, sort_keys=True).encode())
    if config.route_file is not None:
        digest.update(file_fingerprint(config.route_file).encode())
    if config.routes:
        arrays = [a for r in _read_routes(config) for a in (r.timestamps, r.poses)]
        digest.update(array_fingerprint(*arrays).encode())
    return digest.hexdigest()[:20]


def _day_record(folder: Path) -> dict | None:
    try:
        return json.loads((folder / DAY_RECORD).read_text())
    except (OSError, ValueError):
        return None


def simulate(config: SimulationConfig | None = None) -> list[SimulatedSequence]:
    """One traversal per day of the same route; day 0 drives it forwards (the map)."""
    config = config or SimulationConfig()
    config.check()
    recorded = _read_routes(config)
    if recorded:
        city = build_city_around([r.xy for r in recorded], config.city, seed=config.seed)
    elif config.route_file is None:
        city = build_city(config.city, seed=config.seed)
        junctions = plan_route(city, config.route, np.random.default_rng([config.seed, 6]))
        polyline = route_polyline(city, junctions, config.route.lane_offset)
    else:
        path = load_positions(config.route_file)
        city = build_city_along(path, config.city, seed=config.seed)
        polyline = even_path(path, 1.0)  # the recorded path already follows its lane
    days = []
    for day in range(config.n_days):
        rng = np.random.default_rng([config.seed, 5, day])
        reverse = day > 0 and rng.random() < config.drive.reverse_probability
        start = FIRST_DAY_US + day * DAY_US + int(rng.uniform(0, 8 * 3600)) * 1_000_000
        if recorded:
            timestamps, poses, reverse = recorded[day].timestamps, recorded[day].poses, False
        else:
            timestamps, poses = drive(polyline, config.drive, rng, start, reverse)
        rainy = rng.random() < config.rainy_probability
        noise_db = float(rng.uniform(0.0, 0.5))  # the receiver's day-to-day temperature
        weather = Weather.rain(rain_rate(rng), noise_db) if rainy else Weather(noise_db)
        days.append(
            SimulatedSequence(
                name=f"sim-seed{config.seed}-day{day:02d}"
                + (f"-{recorded[day].name}" if recorded else ""),
                timestamps=timestamps,
                poses=poses,
                odometry=odometry_of(poses, config.seed, day),
                reversed_route=reverse,
                city=city,
                day=day,
                radar=config.radar,
                weather=weather,
                seed=config.seed,
                motion_distortion=config.motion_distortion,
            )
        )
    return days


RAIN_RATES = (0.5, 4.0)
"""mm/h: a rainy day's rain rate is drawn log-uniformly between these: light to moderate
rain (the Met Office's light rain is below 2 mm/h, moderate 2-10), as winter rain in
southern England mostly is."""


def rain_rate(rng: np.random.Generator) -> float:
    """A rainy day's rain rate, mm/h, log-uniform over :data:`RAIN_RATES`."""
    low, high = np.log(RAIN_RATES)
    return float(np.exp(rng.uniform(low, high)))


def _read_routes(config: SimulationConfig) -> tuple[Trajectory, ...]:
    """The configuration's recorded routes, read and (if asked) aligned."""
    return _recorded_routes(config.routes, config.align_routes, _file_stamps(config.routes))


@functools.lru_cache(maxsize=4)
def _recorded_routes(
    routes: tuple[str, ...], align: bool, stamps: tuple[tuple[int, int], ...]
) -> tuple[Trajectory, ...]:
    """The routes read (and aligned), kept per process for their files' ``stamps``: an
    experiment opens its traversals one by one, each through :func:`simulate`."""
    recorded = [read_route(path) for path in routes]
    return tuple(align_routes(recorded) if align else recorded)


def _file_stamps(paths: tuple[str, ...]) -> tuple[tuple[int, int], ...]:
    """(modification time in ns, size) of each route path (a folder's own stamp for a
    sequence folder; (0, 0) for a missing one, which reading then reports)."""
    stamps = []
    for path in paths:
        try:
            info = os.stat(path)
            stamps.append((info.st_mtime_ns, info.st_size))
        except OSError:
            stamps.append((0, 0))
    return tuple(stamps)


__all__ = [
    "DAY_RECORD",
    "CityConfig",
    "DriveConfig",
    "RadarConfig",
    "RouteConfig",
    "SimulatedSequence",
    "SimulationConfig",
    "Weather",
    "build_city",
    "build_city_along",
    "build_city_around",
    "form_scan",
    "simulate",
    "write_simulated",
    "write_simulation",
]
