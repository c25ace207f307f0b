"""A procedural 2-D city for the radar simulator.

The city is a perturbed grid of roads. Blocks hold buildings (wall segments with a
reflectivity), or are open parks with trees; streets have poles. Each day adds its own
parked cars and its own vegetation; each scan its own moving traffic. Everything that a
radar sees is either a wall segment (it reflects and occludes) or a point target.
Positions are metres in the world frame, x east, y north.
"""

from __future__ import annotations

from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from lookaround.core.checks import positive_int
from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length, even_path
from lookaround.sim.scatterers import (
    CAR_POINT_HEIGHT,
    GROUND_CONTINUUM,
    Scatterers,
    car_scatterers,
    city_scatterers,
    day_scatterers,
)

_CELL = 40.0  # metres: side of a spatial-index cell
_CAR_CLEARANCE = 2.5  # metres from a driven path within which no wall stands
TRAFFIC_GAP = (7.0, 3.0)
"""Metres between the centres of the vehicle and of a moving car, along and across the
vehicle's heading, that other traffic keeps at least one of: a queue packs a lane at
about 7 m a car (a car's length and the gap left behind it), and the next lane's cars
pass a lane width, 3.0-3.65 m on UK roads, to the side."""
CAR_HEIGHT = 1.5
"""Metres: the roof of a parked or moving car above the road (a family car stands
1.45-1.5 m tall). It hides from the radar only the rays that descend more steeply than
its roof line (:func:`lookaround.sim.rays.passing`)."""
CAR_LOBES: tuple[float, float] = (float(np.deg2rad(4.0)), float(np.deg2rad(20.0)))
"""Radians: sd of the specular lobe of a car's long sides and of its ends. A car's body is
smooth painted metal, a mirror at a 3.9 mm wavelength, so a panel returns the beam only
near normal incidence, within the spread of its surface's normals: a side 4.5 m long that
bows out ~8 cm (a radius of ~30 m) spans about +-4 degrees, the ends (bumpers, bonnet,
screens: ~0.3 m of curvature across 1.8 m, a radius of ~1.4 m) some +-40. Seen obliquely a
car returns from its corners, wheels and mirrors instead
(:func:`lookaround.sim.scatterers.car_scatterers`), as automotive radars measure it
(a few scattering centres)."""
CAR_LENGTH = 4.5  # metres: a family car's length, the long side its lobes are scaled to
LIMB_SWAY = 0.1  # metres: sd of a tree limb's position from day to day (wind)


def car_panel_lobes(sides: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Specular lobes of cars' ``(K, 2, 2)`` sides (walls, metres): ``(K,)`` lobe sd in
    radians (:data:`CAR_LOBES`: a side longer than 3 m is a long side, the rest ends) and
    ``(K,)`` the share of a long side's peak each returns at normal incidence: a panel
    reflects power in proportion to its length, spread over its lobe, so
    ``(length / CAR_LENGTH) (CAR_LOBES[0] / lobe)`` (about 0.08 for an end)."""
    length = np.linalg.norm(sides[:, 1] - sides[:, 0], axis=1)
    lobes = np.where(length > 3.0, CAR_LOBES[0], CAR_LOBES[1]).astype(np.float64)
    return lobes, np.minimum(length / CAR_LENGTH, 1.0) * CAR_LOBES[0] / lobes


CITY_LIMITS = {
    "blocks_x": 64,  # 64 x 64 blocks of the default size: a city about 8 km a side
    "blocks_y": 64,
    "block_size": 1000.0,  # metres
    "scatterer_density": 100.0,  # 100 times the default small scatterers
    "tree_density": 1.0,  # trees per square metre of park
}
"""The largest city :meth:`CityConfig.check` accepts (each field at most this)."""


@dataclass(frozen=True)
class CityConfig:
    """Parameters of the procedural city (metres unless stated)."""

    blocks_x: int = 8
    blocks_y: int = 8
    block_size: float = 110.0
    road_width: float = 14.0
    open_fraction: float = 0.2  # blocks that are parks: few walls, trees (aliasing)
    canyon_fraction: float = 0.45  # blocks with one continuous facade (urban canyons)
    pole_spacing: float = 25.0
    tree_density: float = 0.004  # trees per square metre of park
    parked_car_fraction: float = 0.35  # kerb slots occupied on a given day, on average
    # residents' cars (each slot's own car, the same one whenever it is there) among a day's
    # parked cars, and the chance that a resident's car is at home at a given time (cars
    # are parked at home ~80 % of the time: RAC Foundation, "Spaced Out", 2012); the rest
    # are visitors, drawn afresh each day (:attr:`City.residents`)
    resident_share: float = 0.9
    resident_presence: float = 0.8
    scatterer_density: float = 1.0  # scale of the dense small scatterers (sim/scatterers.py)
    wall_transmission: float = 1e-4  # two-way power seen past a building wall (windows, gaps)
    # mean depth of a facade behind a 2 m footway, in a city grown along a real route: each
    # 50 m piece of a side draws its own, exponentially (:func:`build_city_along`)
    street_setback: float = 3.0

    def check(self) -> None:
        """InputError naming the first field out of range, before any work: the sizes
        within :data:`CITY_LIMITS` (what sets the work of building and sensing a city)."""
        for name in ("blocks_x", "blocks_y"):
            positive_int(getattr(self, name), f"city {name}")
        if not (self.block_size > self.road_width > 0):
            raise InputError(
                f"need block_size > road_width > 0, got {self.block_size}, {self.road_width}"
            )
        for name, most in CITY_LIMITS.items():
            if getattr(self, name) > most:
                raise InputError(f"city {name} must be <= {most}, got {getattr(self, name)}")
        for name in (
            "open_fraction",
            "canyon_fraction",
            "parked_car_fraction",
            "wall_transmission",
            "resident_share",
        ):
            value = getattr(self, name)
            if not 0 <= value <= 1:
                raise InputError(f"{name} must be in [0, 1], got {value}")
        if not 0 < self.resident_presence <= 1:
            raise InputError(f"resident_presence must be in (0, 1], got {self.resident_presence}")
        if self.pole_spacing < 1 or self.tree_density < 0:
            raise InputError(
                f"pole_spacing must be >= 1 m and tree_density >= 0, got {self.pole_spacing}, "
                f"{self.tree_density}"
            )
        if not self.scatterer_density > 0:
            raise InputError(f"scatterer_density must be > 0, got {self.scatterer_density}")
        if not 0 <= self.street_setback <= 50:
            raise InputError(f"street_setback must be in [0, 50] m, got {self.street_setback}")


@dataclass
class Scene:
    """What the radar can see at one moment.

    Attributes:
        segments: ``(S, 2, 2)`` wall segments, endpoints in metres.
        reflectivity: ``(S,)`` in (0, 1].
        points: ``(P, 2)`` point targets in metres.
        point_rcs: ``(P,)`` relative radar cross-section of each point (linear).
        transmission: ``(S,)`` two-way share of power that passes each wall to the points
            behind it (through it, through gaps); None: every wall is opaque.
        heights: ``(S,)`` metres of each wall's top above the ground (inf: taller than
            the radar; a car: :data:`CAR_HEIGHT`): the beam passes over one lower than
            the antenna in part (:func:`lookaround.sim.rays.passing`); None: all inf.
        point_heights: ``(P,)`` metres of each point target above the ground: one lower
            than the antenna is seen along its one ray, which clears a car's roof or not;
            a taller one (inf) by the whole fan beam; None: all tall. The ground's
            (the last ``n_ground``) lie at 0 whatever this holds.
        n_ground: the last ``n_ground`` points lie on the rough ground: their
            ``point_rcs`` is that at normal incidence, and their return falls with the
            grazing angle.
        ground_continuum: the rough ground's continuum beneath every point and wall (its
            fine roughness, which fills every resolution cell): cross-section per square
            metre at normal incidence, seen as the ground's points are and speckling
            fully (:func:`lookaround.sim.returns.add_ground_continuum`); 0: none.
        lobes: ``(S,)`` radians: 0 for a rough wall (brick, stone: it returns at every
            incidence), else the sd of a smooth panel's specular lobe (a car's body,
            :data:`CAR_LOBES`); None: all rough.
    """

    segments: np.ndarray
    reflectivity: np.ndarray
    points: np.ndarray
    point_rcs: np.ndarray
    transmission: np.ndarray | None = None
    n_ground: int = 0
    heights: np.ndarray | None = None
    point_heights: np.ndarray | None = None
    lobes: np.ndarray | None = None
    ground_continuum: float = 0.0
    _index: _GridIndex | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not 0 <= self.n_ground <= len(self.points):
            raise InputError(
                f"n_ground must be in [0, {len(self.points)}] (the number of points), "
                f"got {self.n_ground}"
            )
        if not (np.isfinite(self.ground_continuum) and self.ground_continuum >= 0):
            raise InputError(
                f"ground_continuum must be finite and >= 0, got {self.ground_continuum}"
            )
        for name, value, n, what in (
            ("heights", self.heights, len(self.segments), "segment"),
            ("point_heights", self.point_heights, len(self.points), "point"),
            ("lobes", self.lobes, len(self.segments), "segment"),
        ):
            if value is not None and np.shape(value) != (n,):
                raise InputError(
                    f"{name} must be ({n},), one per {what}, got shape {np.shape(value)}"
                )

    def near(self, xy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the segments and points that may lie within ``radius`` of ``xy``."""
        if self._index is None:
            self._index = _GridIndex(self.segments, self.points)
        return self._index.near(xy, radius)


class _GridIndex:
    """Uniform-grid index of segments (by bounding box) and points, so a query costs the
    same whatever the city's size."""

    def __init__(self, segments: np.ndarray, points: np.ndarray) -> None:
        all_xy = np.concatenate([segments.reshape(-1, 2), points, np.zeros((1, 2))])
        self.origin = all_xy.min(axis=0) - _CELL
        self.shape = tuple(((all_xy.max(axis=0) - self.origin) // _CELL + 2).astype(int))
        self.segment_cells = self._bucket_segments(segments)
        self.point_cells = self._bucket(self._cell_of(points), np.arange(len(points)))
        self._last: tuple[tuple[int, int, int, int], tuple[np.ndarray, np.ndarray]] | None = None

    def _cell_of(self, xy: np.ndarray) -> np.ndarray:
        ij = ((xy - self.origin) // _CELL).astype(np.int64)
        return ij[:, 0] * self.shape[1] + ij[:, 1]

    def _bucket(self, cells: np.ndarray, ids: np.ndarray) -> dict[int, np.ndarray]:
        if len(cells) == 0:
            return {}
        order = np.argsort(cells, kind="stable")
        cells, ids = cells[order], ids[order]
        keys, starts = np.unique(cells, return_index=True)
        return dict(zip(keys.tolist(), np.split(ids, starts[1:]), strict=True))

    def _bucket_segments(self, segments: np.ndarray) -> dict[int, np.ndarray]:
        lo = ((segments.min(axis=1) - self.origin) // _CELL).astype(int)
        hi = ((segments.max(axis=1) - self.origin) // _CELL).astype(int)
        cells, ids = [], []
        for s, (a, b) in enumerate(zip(lo, hi, strict=True)):
            gi, gj = np.meshgrid(np.arange(a[0], b[0] + 1), np.arange(a[1], b[1] + 1))
            cell = (gi * self.shape[1] + gj).ravel()
            cells.append(cell)
            ids.append(np.full(cell.size, s))
        if not cells:
            return {}
        return self._bucket(np.concatenate(cells), np.concatenate(ids))

    def near(self, xy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """The ids in the cells of the square around ``xy``; the last query's answer is
        kept, since consecutive scans mostly share their cells (shared arrays: read
        them, do not write them)."""
        lo = np.maximum(((xy - radius - self.origin) // _CELL).astype(int), 0)
        hi = np.minimum(
            ((xy + radius - self.origin) // _CELL).astype(int), np.array(self.shape) - 1
        )
        box = (int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))
        if self._last is not None and self._last[0] == box:
            return self._last[1]
        keys = [
            i * self.shape[1] + j
            for i in range(box[0], box[2] + 1)
            for j in range(box[1], box[3] + 1)
        ]
        empty = np.zeros(0, dtype=np.int64)
        segs = [self.segment_cells[k] for k in keys if k in self.segment_cells]
        pts = [self.point_cells[k] for k in keys if k in self.point_cells]
        seg_ids = np.unique(np.concatenate(segs)) if segs else empty
        point_ids = np.concatenate(pts) if pts else empty
        self._last = (box, (seg_ids, point_ids))
        return seg_ids, point_ids


@dataclass(frozen=True)
class City:
    """The static city plus what changes from day to day.

    Attributes:
        config: how it was generated.
        nodes: ``(blocks_x + 1, blocks_y + 1, 2)`` road junction positions in metres
            (empty for a city built around a given path).
        roads: ``(R, 2, 2)`` road centre-line pieces (about 10 m each) that traffic uses.
        segments, reflectivity: static walls (buildings).
        poles: ``(P, 2)`` street furniture.
        trees: ``(T, 2)`` vegetation in parks and along streets.
        kerb_slots: ``(K, 2, 2)`` parking slots (car rectangles' long axis endpoints).
        seed: the generating seed.
        footprints: ``(F, 4, 2)`` the closed buildings' footprints (convex quadrilaterals),
            inside which the rough ground is not drawn; None: not known (a city grown
            along routes has open facades).
        facade_points: ``(F, 2)`` scatterers on the walls (windows, doors, pipes), 0.3 m in
            front; derived from ``segments`` and ``seed`` when the city is built.
        facade_rcs: ``(F,)`` their relative radar cross-section (linear).
        road_index: k-d tree of the road pieces' middles (:meth:`roads_near`).
    """

    config: CityConfig
    nodes: np.ndarray
    roads: np.ndarray
    segments: np.ndarray
    reflectivity: np.ndarray
    poles: np.ndarray
    trees: np.ndarray
    kerb_slots: np.ndarray
    seed: int
    footprints: np.ndarray | None = None
    facade_points: np.ndarray = field(init=False, repr=False)
    facade_rcs: np.ndarray = field(init=False, repr=False)
    road_index: cKDTree = field(init=False, repr=False)

    def __post_init__(self) -> None:
        points, rcs = _facade_scatterers(self.segments, np.random.default_rng([self.seed, 7]))
        object.__setattr__(self, "facade_points", points)  # frozen: set once, here
        object.__setattr__(self, "facade_rcs", rcs)
        middles = self.roads.mean(axis=1) if len(self.roads) else np.zeros((0, 2))
        object.__setattr__(self, "road_index", cKDTree(middles))

    def roads_near(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """Increasing indices of the road pieces whose middles lie within ``radius`` metres
        of ``xy`` ``(2,)``; a k-d tree, so the cost does not grow with the city."""
        return np.sort(np.asarray(self.road_index.query_ball_point(xy, radius), dtype=np.int64))

    @cached_property
    def scatterers(self) -> Scatterers:
        """The city's dense small scatterers (facade detail, furniture, ground, crowns)."""
        rng = np.random.default_rng([self.seed, 8])
        return city_scatterers(
            self.segments,
            self.trees,
            self.roads,
            self.config.road_width,
            self.config.scatterer_density,
            rng,
            self.footprints,
        )

    @cached_property
    def residents(self) -> Residents:
        """The kerb slots that are residents' and their cars, fixed for the city: a share
        ``min(1, parked_car_fraction * resident_share / resident_presence)`` of the slots,
        so that on average the residents' cars present make ``resident_share`` of the
        parked cars (all of them where the slots run out)."""
        config = self.config
        rng = np.random.default_rng([self.seed, 10])
        homes = min(
            1.0, config.parked_car_fraction * config.resident_share / config.resident_presence
        )
        home = rng.random(len(self.kerb_slots)) < homes
        return Residents(home, _parked_cars(self.kerb_slots, rng))

    @cached_property
    def limbs(self) -> tuple[np.ndarray, np.ndarray]:
        """``(3 T, 2)`` positions (metres) and ``(3 T,)`` cross-sections of each tree's three
        strongest scatterers, its trunk and main limbs, within ~0.6 m of the tree, fixed for
        the city: in winter a deciduous tree is bare, and what returns is its wood, which
        stays where it grew (:meth:`day` sways it)."""
        rng = np.random.default_rng([self.seed, 11])
        offsets = rng.normal(0.0, 0.6, (len(self.trees), 3, 2))
        limbs = (self.trees[:, None, :] + offsets).reshape(-1, 2)
        return limbs, rng.uniform(0.02, 0.12, len(limbs))

    def day(self, day: int, vegetation_change: float = 0.3) -> Scene:
        """The scene of one day: static walls and poles, that day's parked cars and
        vegetation (the trees' trunks and limbs sway; a fraction ``vegetation_change`` of
        their crowns' twig returns differ).

        Parked cars: each resident's car (:attr:`residents`) is in its slot with chance
        ``resident_presence``, the same car in the same place every day it is; every other
        slot holds a visitor's car, drawn for the day, with the chance that makes a slot
        occupied with chance ``parked_car_fraction`` on average."""
        rng = np.random.default_rng([self.seed, 1, day])
        config, residents = self.config, self.residents
        n = len(self.kerb_slots)
        present = residents.home & (rng.random(n) < config.resident_presence)
        at_home = float(np.mean(residents.home)) * config.resident_presence if n else 0.0
        visiting = (config.parked_car_fraction - at_home) / (1.0 - at_home) if at_home < 1 else 0.0
        visitor = ~present & (rng.random(n) < max(visiting, 0.0))
        visitors = _parked_cars(self.kerb_slots[visitor], rng)
        cars = _join_cars(residents.cars.take(present), visitors)
        car_segments = cars.sides.reshape(-1, 2, 2)
        # each tree's trunk and main limbs (:attr:`limbs`): where they grow, swaying a
        # little in the wind, their strength varying with wetness and aspect
        limbs, limb_rcs = self.limbs
        limbs = limbs + rng.normal(0.0, LIMB_SWAY, limbs.shape)
        limb_rcs = limb_rcs * np.exp(rng.normal(0.0, 0.5, len(limb_rcs)))
        dense, dense_rcs = day_scatterers(
            self.scatterers,
            cars.points.reshape(-1, 2),
            cars.rcs.reshape(-1),
            vegetation_change,
            np.random.default_rng([self.seed, 9, day]),
        )
        ground = self.scatterers.ground
        points = np.concatenate([self.poles, self.facade_points, limbs, dense, ground])
        # poles, facades and trees are tall; the dense scatterers: the fixed ones, foliage
        # (tree crowns, tall), the cars'
        n_car_points = cars.points.shape[0] * cars.points.shape[1]
        n_foliage = len(dense) - len(self.scatterers.fixed) - n_car_points
        point_heights = np.concatenate(
            [
                np.full(len(self.poles) + len(self.facade_points) + len(limbs), np.inf),
                self.scatterers.fixed_heights,
                np.full(n_foliage, np.inf),
                np.full(n_car_points, CAR_POINT_HEIGHT),
                np.zeros(len(ground)),
            ]
        )
        rcs = np.concatenate(
            [
                np.full(len(self.poles), 0.6),
                self.facade_rcs,
                limb_rcs,
                dense_rcs,
                self.scatterers.ground_rcs,
            ]
        )
        segments = np.concatenate([self.segments, car_segments])
        # a car's painted metal is smooth: each side returns within its specular lobe
        car_lobes, car_peaks = car_panel_lobes(car_segments)
        reflectivity = np.concatenate(
            [self.reflectivity, cars.reflectivity.reshape(-1) * car_peaks]
        )
        lobes = np.concatenate([np.zeros(len(self.segments)), car_lobes])
        # a car's metal body passes nothing: what lies behind it sees the rays over its roof
        walls = np.full(len(self.segments), self.config.wall_transmission)
        transmission = np.concatenate([walls, np.zeros(len(car_segments))])
        heights = np.concatenate(
            [np.full(len(self.segments), np.inf), np.full(len(car_segments), CAR_HEIGHT)]
        )
        return Scene(
            segments,
            reflectivity,
            points,
            rcs,
            transmission,
            len(ground),
            heights,
            point_heights,
            lobes,
            GROUND_CONTINUUM * self.config.scatterer_density,
        )


def build_city(config: CityConfig | None = None, seed: int = 0) -> City:
    """Generate a city deterministically from ``seed``."""
    config = config or CityConfig()
    config.check()
    rng = np.random.default_rng([seed, 0])
    bx, by, size = config.blocks_x, config.blocks_y, config.block_size
    gx, gy = np.meshgrid(np.arange(bx + 1) * size, np.arange(by + 1) * size, indexing="ij")
    nodes = np.stack([gx, gy], axis=-1) + rng.normal(0.0, 0.06 * size, (bx + 1, by + 1, 2))
    nodes[0, :, 0] = nodes[0, 0, 0]  # keep the outer roads straight
    half_road = config.road_width / 2

    segments, reflectivity, trees, poles, slots, footprints = [], [], [], [], [], []
    for i in range(bx):
        for j in range(by):
            corners = nodes[[i, i + 1, i + 1, i], [j, j, j + 1, j + 1]]
            inner = _shrink(corners, half_road + rng.uniform(1.0, 4.0))
            kind = rng.random()
            if kind < config.open_fraction:
                trees.append(_scatter_in(inner, config.tree_density, rng))
            elif kind < config.open_fraction + config.canyon_fraction:
                walls = _facade(inner, rng)
                segments.append(walls)
                reflectivity.append(rng.uniform(0.7, 1.0, len(walls)))
                footprints.append(inner[None])
            else:
                walls = _buildings(inner, rng)
                segments.append(walls)
                reflectivity.append(rng.uniform(0.4, 1.0, len(walls)))
                footprints.append(walls[:, 0].reshape(-1, 4, 2))  # four walls a box
            # street side of the block: poles and parking slots along each edge
            kerb = _shrink(corners, half_road - 1.0)
            for e in range(4):
                a, b = kerb[e], kerb[(e + 1) % 4]
                poles.append(_along_edge(a, b, config.pole_spacing, rng, jitter=3.0))
                slots.append(_slots(a, b, rng))
    segments_arr = np.concatenate(segments) if segments else np.zeros((0, 2, 2))
    roads = [
        _pieces(nodes[i, j], nodes[i + di, j + dj])
        for i in range(bx + 1)
        for j in range(by + 1)
        for di, dj in ((1, 0), (0, 1))
        if i + di <= bx and j + dj <= by
    ]
    return City(
        config=config,
        nodes=nodes,
        roads=np.concatenate(roads),
        segments=segments_arr,
        reflectivity=np.concatenate(reflectivity) if reflectivity else np.zeros(0),
        poles=np.concatenate(poles),
        trees=np.concatenate(trees) if trees else np.zeros((0, 2)),
        kerb_slots=np.concatenate(slots),
        seed=seed,
        footprints=np.concatenate(footprints) if footprints else np.zeros((0, 4, 2)),
    )


def build_city_along(path_xy: np.ndarray, config: CityConfig | None = None, seed: int = 0) -> City:
    """Generate a city around a given route (e.g. a real traversal's positions).

    Both sides of the road get street walls with gaps, parks with trees, poles and parking
    slots, as in :func:`build_city`; nothing is placed on the road itself, also where the
    route crosses or revisits itself.

    Args:
        path_xy: ``(N, 2)`` positions along the route in metres (any spacing; >= 2 points).
    """
    return build_city_around([path_xy], config, seed)


def build_city_around(
    paths_xy: SequenceABC[np.ndarray], config: CityConfig | None = None, seed: int = 0
) -> City:
    """Generate one static city around several routes (e.g. every traversal of a month).

    The routes are taken in order; each grows the city (as :func:`build_city_along`) only
    along its stretches farther than half a road width from every route before it, so a
    road driven by many traversals gets one set of buildings, which all of them see.
    Nothing is placed on the road wherever any route passes, and a road's facades stay
    where another traversal of it drives a lane or a GPS error to their side.

    Args:
        paths_xy: ``(N_k, 2)`` positions of each route in metres (any spacing).
    """
    config = config or CityConfig()
    config.check()
    if len(paths_xy) == 0:
        raise InputError("paths_xy must hold at least one route")
    paths = []
    for k, xy in enumerate(paths_xy):
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] < 2 or len(xy) < 2:
            raise InputError(f"path_xy {k} must be (N, 2) positions with N >= 2, got {xy.shape}")
        path = even_path(xy[:, :2], 2.0)
        if len(path) < 3:
            raise InputError(f"path_xy {k} must span at least 4 m")
        paths.append(path)
    half_road = config.road_width / 2
    pieces, owners = [], []  # the stretches new to the city, each grown on its own
    for k, path in enumerate(paths):
        if k == 0:
            new = np.ones(len(path), dtype=bool)
        else:
            new = cKDTree(np.concatenate(paths[:k])).query(path)[0] > half_road
        edges = np.diff(np.concatenate([[0], new.astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            if b - a >= 3:
                pieces.append(path[a:b])
                owners.append(k)
    parts = [
        _grow_along(p, config, np.random.default_rng([seed, 0, k])) for k, p in enumerate(pieces)
    ]
    segments_arr = np.concatenate([p[0] for p in parts])
    grown_by = np.concatenate([np.full(len(p[0]), k) for p, k in zip(parts, owners, strict=True)])
    reflectivity_arr = np.concatenate([p[1] for p in parts])
    tree_arr = np.concatenate([p[2] for p in parts])
    # clear the road wherever a route passes, also where routes cross
    road = cKDTree(np.concatenate(paths))
    clear = half_road + 0.5
    if len(segments_arr):
        off_road = ~_on_a_road(segments_arr, grown_by, paths, road, clear)
        segments_arr, reflectivity_arr = segments_arr[off_road], reflectivity_arr[off_road]
    return City(
        config=config,
        nodes=np.zeros((0, 0, 2)),
        roads=np.concatenate([np.stack([p[:-1], p[1:]], axis=1) for p in pieces]),
        segments=segments_arr,
        reflectivity=reflectivity_arr,
        poles=np.concatenate([p[3] for p in parts]),
        trees=tree_arr[road.query(tree_arr)[0] > clear] if len(tree_arr) else tree_arr,
        kerb_slots=np.concatenate([p[4] for p in parts]),
        seed=seed,
    )


def _on_a_road(
    walls: np.ndarray, grown_by: np.ndarray, paths: list, road: cKDTree, clear: float
) -> np.ndarray:
    """``(S,)`` whether each wall ``(S, 2, 2)`` stands on a driven road, ``grown_by`` ``(S,)``
    the route whose stretch placed it and ``road`` the k-d tree of all ``paths``' points, in
    order. On its own route's road: within ``clear`` of that route's path. On another
    route's road: within ``_CAR_CLEARANCE`` of its path, or within ``clear`` of it where
    the wall lies across it (more than 45 degrees to its direction: where roads cross).
    So a facade along a road stays however many traversals drive that road a lane or a
    GPS error to its side."""
    route_of = np.concatenate([np.full(len(p), k) for k, p in enumerate(paths)])
    tangents = np.concatenate([np.gradient(p, axis=0) for p in paths])
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-9)
    direction = walls[:, 1] - walls[:, 0]
    direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-9)
    middles = walls.mean(axis=1)
    on = np.zeros(len(walls), dtype=bool)
    for s, near in enumerate(road.query_ball_point(middles, clear)):
        if not near:
            continue
        near = np.asarray(near)
        own = route_of[near] == grown_by[s]
        if own.any():
            on[s] = True
            continue
        gap = np.linalg.norm(road.data[near] - middles[s], axis=1)
        across = np.abs(tangents[near] @ direction[s]) < np.cos(np.pi / 4)
        on[s] = bool(np.any(gap < _CAR_CLEARANCE) or np.any(across))
    return on


def _grow_along(
    path: np.ndarray, config: CityConfig, rng: np.random.Generator
) -> tuple[np.ndarray, ...]:
    """Walls ``(S, 2, 2)``, their reflectivity ``(S,)``, trees, poles ``(., 2)`` and kerb
    slots ``(K, 2, 2)`` along both sides of one stretch ``(N, 2)`` of road (any spacing).

    The street follows the driven path, resampled every 2 m and smoothed over ~6 m (a
    car's drift within its lane is not the street's); each 50 m piece of each side keeps
    one setback, so a facade runs straight along the street and steps only between
    pieces. A piece's facade stands 2 m behind the kerb (the footway) and a further
    exponentially drawn depth of mean ``config.street_setback`` (front gardens,
    forecourts, yards)."""
    half_road = config.road_width / 2
    arc = arc_length(path)
    along = np.arange(0.0, arc[-1] + 1e-9, 2.0)
    path = np.stack([np.interp(along, arc, path[:, 0]), np.interp(along, arc, path[:, 1])], 1)
    path = ndimage.gaussian_filter1d(path, 3.0, axis=0, mode="nearest")
    tangent = np.gradient(path, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    n_pieces = max(1, len(path) // 25)  # 50 m stretches
    kinds = rng.random((n_pieces, 2))
    segments, reflectivity, trees, poles, slots = [], [], [], [], []
    for side, sign in enumerate((1.0, -1.0)):
        setbacks = half_road + 1.0 + rng.exponential(config.street_setback, n_pieces)
        kerb = path + sign * normal * (half_road - 1.0)
        for k in range(n_pieces):
            idx = np.arange(k * 25, min((k + 1) * 25 + 1, len(path)))
            kind = kinds[k, side]
            if kind < config.open_fraction:
                offset = (
                    sign * normal[idx] * rng.uniform(half_road + 2, half_road + 30, (len(idx), 1))
                )
                trees.append(path[idx] + offset)
            else:
                corners = np.unique(np.append(idx[::2], idx[-1]))  # walls of ~4 m: fewer to trace
                keep = rng.random(len(corners) - 1) > (
                    0.05 if kind < config.open_fraction + config.canyon_fraction else 0.3
                )
                wall_line = path[corners] + sign * normal[corners] * setbacks[k]
                pieces = np.stack([wall_line[:-1], wall_line[1:]], 1)[keep]
                segments.append(pieces)
                reflectivity.append(rng.uniform(0.4, 1.0, len(pieces)))
            poles.append(_along_edge(kerb[idx[0]], kerb[idx[-1]], config.pole_spacing, rng, 3.0))
            slots.append(_slots(kerb[idx[0]], kerb[idx[-1]], rng))
    return (
        np.concatenate(segments) if segments else np.zeros((0, 2, 2)),
        np.concatenate(reflectivity) if reflectivity else np.zeros(0),
        np.concatenate(trees) if trees else np.zeros((0, 2)),
        np.concatenate(poles),
        np.concatenate(slots),
    )


def moving_traffic(city: City, pose: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """``(4 m, 2, 2)`` wall segments of the ``m <= n`` cars, of ``n`` drawn on the roads
    within 60 m of the vehicle at ``pose`` ``(3,)`` (x, y metres, yaw radians), that keep
    clear of it: a car whose centre lies within :data:`TRAFFIC_GAP` of the vehicle's,
    along and across its heading both, would stand in its way and is left out."""
    if n == 0 or len(city.roads) == 0:
        return np.zeros((0, 2, 2))
    near = city.roads_near(pose[:2], 60.0)
    if len(near) == 0:
        return np.zeros((0, 2, 2))
    pick = city.roads[near[rng.integers(len(near), size=n)]]
    axis = pick[:, 1] - pick[:, 0]
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
    lane = np.stack([-axis[:, 1], axis[:, 0]], axis=1) * rng.choice([-2.0, 2.0], (n, 1))
    centres = pick[:, 0] + rng.random((n, 1)) * (pick[:, 1] - pick[:, 0]) + lane
    sides = _car_sides(np.stack([centres - 2.2 * axis, centres + 2.2 * axis], axis=1), rng)
    forward = np.array([np.cos(pose[2]), np.sin(pose[2])])
    offset = sides[:, :, 0].mean(axis=1) - pose[:2]  # from the vehicle to each car's centre
    along, across = np.abs(offset @ forward), np.abs(offset @ (forward[::-1] * [-1, 1]))
    clear = (along >= TRAFFIC_GAP[0]) | (across >= TRAFFIC_GAP[1])
    return sides[clear].transpose(1, 0, 2, 3).reshape(-1, 2, 2)


def _pieces(a: np.ndarray, b: np.ndarray, length: float = 10.0) -> np.ndarray:
    """``(K, 2, 2)`` the segment a-b cut into pieces of about ``length`` metres."""
    n = max(1, int(np.linalg.norm(b - a) // length))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    points = a + t * (b - a)
    return np.stack([points[:-1], points[1:]], axis=1)


def _facade_scatterers(
    segments: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``(F, 2)`` scatterers, one per ~3 m of wall on a random face, and their ``(F,)``
    log-uniform strengths."""
    if len(segments) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    a, b = segments[:, 0], segments[:, 1]
    length = np.linalg.norm(b - a, axis=1)
    count = np.maximum(1, (length / 3.0).astype(int))
    seg = np.repeat(np.arange(len(segments)), count)
    t = rng.random(len(seg))[:, None]
    u = (b - a)[seg] / length[seg, None]
    normal = np.stack([-u[:, 1], u[:, 0]], axis=1) * rng.choice([-0.3, 0.3], (len(seg), 1))
    points = a[seg] + t * (b - a)[seg] + normal
    return points, 10 ** rng.uniform(-1.5, 0.0, len(seg))


def _shrink(corners: np.ndarray, inset: float) -> np.ndarray:
    """Move each corner of a convex quadrilateral towards its centre by ``inset`` metres."""
    centre = corners.mean(axis=0)
    out = corners - centre
    scale = np.maximum(np.linalg.norm(out, axis=1) - inset * np.sqrt(2), 1.0)
    return centre + out / np.linalg.norm(out, axis=1, keepdims=True) * scale[:, None]


def _polygon_segments(poly: np.ndarray) -> np.ndarray:
    return np.stack([poly, np.roll(poly, -1, axis=0)], axis=1)


def _facade(inner: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One large building filling the block: a continuous street wall."""
    walls = _polygon_segments(inner)
    # break long walls into pieces so that reflectivity varies along the facade
    pieces = []
    for a, b in walls:
        n = max(1, int(np.linalg.norm(b - a) // 12))
        t = np.sort(np.concatenate([[0, 1], rng.uniform(0, 1, n - 1)]))
        pieces.append(np.stack([a + t[:-1, None] * (b - a), a + t[1:, None] * (b - a)], 1))
    return np.concatenate(pieces)


def _buildings(inner: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Separate buildings along the block's edges with alleys between them."""
    out = []
    centre = inner.mean(axis=0)
    for e in range(4):
        a, b = inner[e], inner[(e + 1) % 4]
        length = np.linalg.norm(b - a)
        u = (b - a) / length
        n_in = (centre - a) - np.dot(centre - a, u) * u
        n_in /= np.linalg.norm(n_in)
        s = rng.uniform(0, 6)
        while s < length - 6:
            width = min(rng.uniform(8, 25), length - s)
            depth = rng.uniform(8, 20)
            setback = rng.uniform(0, 4)
            p0 = a + u * s + n_in * setback
            box = np.array([p0, p0 + u * width, p0 + u * width + n_in * depth, p0 + n_in * depth])
            out.append(_polygon_segments(box))
            s += width + rng.uniform(2, 10)
    return np.concatenate(out) if out else np.zeros((0, 2, 2))


def _scatter_in(poly: np.ndarray, density: float, rng: np.random.Generator) -> np.ndarray:
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    n = rng.poisson(density * np.prod(hi - lo))
    return rng.uniform(lo, hi, (n, 2))


def _along_edge(a, b, spacing, rng, jitter) -> np.ndarray:
    length = np.linalg.norm(b - a)
    n = max(1, int(length // spacing))
    t = (np.arange(n) + 0.5) / n + rng.normal(0, jitter / length, n)
    return a + np.clip(t, 0, 1)[:, None] * (b - a)


def _slots(a, b, rng) -> np.ndarray:
    """Parking slots (5 m long) along a kerb from ``a`` to ``b``."""
    length = np.linalg.norm(b - a)
    u = (b - a) / length
    starts = np.arange(8.0, length - 13.0, 6.0)
    starts = starts[rng.random(len(starts)) < 0.7]
    return np.stack([a + np.outer(starts, u), a + np.outer(starts + 4.5, u)], axis=1)


def _car_sides(slots: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``(K, 4, 2, 2)`` the four sides of a 1.8 m wide car on each of the ``(K, 2, 2)``
    long-axis segments, moved along it by ~0.2 m (where it was parked)."""
    if len(slots) == 0:
        return np.zeros((0, 4, 2, 2))
    a, b = slots[:, 0], slots[:, 1]
    u = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    n = np.stack([-u[:, 1], u[:, 0]], axis=1) * 0.9
    shift = rng.normal(0, 0.2, (len(slots), 1)) * u
    box = np.stack([a - n + shift, b - n + shift, b + n + shift, a + n + shift], axis=1)
    return np.stack([np.stack([box[:, k], box[:, (k + 1) % 4]], axis=1) for k in range(4)], axis=1)


@dataclass(frozen=True)
class ParkedCars:
    """Parked cars, one row each: ``sides`` ``(K, 4, 2, 2)`` (walls, metres),
    ``reflectivity`` ``(K, 4)`` of the sides, ``points`` ``(K, 8, 2)`` and ``rcs``
    ``(K, 8)`` their corners', wheels' and mirrors' point targets."""

    sides: np.ndarray
    reflectivity: np.ndarray
    points: np.ndarray
    rcs: np.ndarray

    def take(self, mask: np.ndarray) -> ParkedCars:
        """The cars where ``mask`` ``(K,)`` is true."""
        return ParkedCars(
            self.sides[mask], self.reflectivity[mask], self.points[mask], self.rcs[mask]
        )


@dataclass(frozen=True)
class Residents:
    """Which kerb slots are residents' (``home`` ``(K,)`` bool) and the car of every slot
    (``cars``, used where ``home``)."""

    home: np.ndarray
    cars: ParkedCars


def _parked_cars(slots: np.ndarray, rng: np.random.Generator) -> ParkedCars:
    """A car in each of the ``(K, 2, 2)`` slots: where it stands, how its sides reflect,
    its point targets."""
    sides = _car_sides(slots, rng)
    reflectivity = rng.uniform(0.5, 0.9, (len(slots), 4))
    points, rcs = car_scatterers(sides, rng)
    return ParkedCars(sides, reflectivity, points, rcs)


def _join_cars(a: ParkedCars, b: ParkedCars) -> ParkedCars:
    return ParkedCars(
        *(
            np.concatenate([x, y])
            for x, y in zip(
                (a.sides, a.reflectivity, a.points, a.rcs),
                (b.sides, b.reflectivity, b.points, b.rcs),
                strict=True,
            )
        )
    )
