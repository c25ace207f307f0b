"""Dense point-like scatterers of the simulated city: what makes a real radar scan grainy.

A real urban scan is dense with small returns at every range: facade detail (windows,
ledges, drainpipes), street furniture (signs, bins, bollards, railings), the kerbs and
road surface, tree crowns, parked cars. Each is a point target with a log-normal radar
cross-section. Most are fixed in the world; foliage moves a little and partly changes
from day to day, and parked cars are those of the day (each car the same whenever it is
parked: :func:`car_scatterers`). Beneath them all lies the rough
ground itself (tarmac, paving, verges, gravel, yards): a carpet of weak scatterers, about
one a square metre (its cracks, stones and joints, :func:`ground_clutter`), over the
continuum of its fine roughness, which fills every resolution cell
(:data:`GROUND_CONTINUUM`); the return of both falls with the grazing angle and, near the
sensor, the antenna's elevation pattern (``RadarConfig.ground_beam_edge``).
Positions are metres in the world frame, cross-sections linear, relative to a pole's ~0.6.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

GROUND_DENSITY = 1.0  # ground scatterers per square metre (at density 1)
GROUND_RCS = (0.0096, 0.7)  # their cross-section at normal incidence: median, log-spread
# the rough ground's continuum (the fine roughness that fills every resolution cell): its
# cross-section per square metre at normal incidence (``Scene.ground_continuum``)
GROUND_CONTINUUM = 0.004
GROUND_REACH = 80.0  # metres from a road within which the ground is modelled
_GROUND_CELL = 20.0  # metres: side of the squares the ground is drawn in
FURNITURE_HEIGHT = 1.0  # metres: street furniture (bins, bollards, railings, sign posts)
CAR_POINT_HEIGHT = 0.5  # metres: a parked car's corners, wheels and mirrors


@dataclass(frozen=True)
class Scatterers:
    """The static scatterer population of a city.

    Attributes:
        fixed: ``(F, 2)`` positions that never change (facades, furniture, ground).
        fixed_rcs: ``(F,)`` their cross-sections.
        fixed_heights: ``(F,)`` metres above the ground of each (inf: a tall target, the
            facades' detail; :data:`FURNITURE_HEIGHT`; 0: kerbs and road surface).
        foliage: ``(V, 2)`` tree-crown scatterers, which move and change from day to day.
        foliage_rcs: ``(V,)`` their cross-sections on an average day.
        ground: ``(G, 2)`` the rough ground's scatterers, fixed, seen at a grazing angle.
        ground_rcs: ``(G,)`` their cross-sections at normal incidence.
    """

    fixed: np.ndarray
    fixed_rcs: np.ndarray
    fixed_heights: np.ndarray
    foliage: np.ndarray
    foliage_rcs: np.ndarray
    ground: np.ndarray
    ground_rcs: np.ndarray


def city_scatterers(
    segments: np.ndarray,
    trees: np.ndarray,
    roads: np.ndarray,
    road_width: float,
    density: float,
    rng: np.random.Generator,
    footprints: np.ndarray | None = None,
) -> Scatterers:
    """The static population of a city.

    Args:
        segments: ``(S, 2, 2)`` walls; facade detail lies on both faces.
        trees: ``(T, 2)`` tree positions; each gets a crown of scatterers.
        roads: ``(R, 2, 2)`` road centre-line pieces; furniture and ground detail lie
            along them, and street trees on some of them.
        road_width: metres.
        density: scale of every population's density (1 = the default city).
        rng: the city's source of randomness.
        footprints: ``(F, 4, 2)`` closed buildings (convex quadrilaterals): no ground is
            drawn inside them, where no one sees it.
    """
    half = road_width / 2
    # facade detail: at a 3.9 mm wavelength a brick or stone facade is rough and full of
    # structure (joints, sills, reveals, pipes), so most of its return is diffuse, from
    # detail seen at any angle, and it stays bright at grazing incidence where the wall's
    # specular part fades (the real street corridor); one per 0.5 m of each face
    facade, facade_rcs = _along_segments(segments, 0.5 / density, 0.2, 0.2, rng)
    facade_rcs *= _log_normal(rng, 9.0, 0.6, len(facade_rcs))
    # street furniture: a few metres either side of the kerb
    furniture, _ = _along_segments(roads, 2.0 / density, half - 0.5, half + 2.5, rng)
    furniture_rcs = 10 ** rng.uniform(-2.0, 0.3, len(furniture))
    # kerbs, road markings, manholes, pavement: weak and dense
    ground, _ = _along_segments(roads, 0.6 / density, 0.0, half + 5.0, rng)
    ground_rcs = _log_normal(rng, 0.004, 1.3, len(ground))
    # street trees on the pavement, one per ~15 m of road on average
    street_trees, _ = _along_segments(roads, 15.0 / density, half + 1.0, half + 2.5, rng)
    crowns = np.concatenate([trees, street_trees]) if len(trees) else street_trees
    per_tree = 18
    foliage = (crowns[:, None, :] + rng.normal(0.0, 1.3, (len(crowns), per_tree, 2))).reshape(
        -1, 2
    )
    foliage_rcs = _log_normal(rng, 0.015, 1.2, len(foliage))
    rough = ground_clutter(roads, GROUND_REACH, GROUND_DENSITY * density, rng)
    if footprints is not None and len(footprints):
        rough = rough[~inside_any(rough, footprints)]
    return Scatterers(
        fixed=np.concatenate([facade, furniture, ground]),
        fixed_rcs=np.concatenate([facade_rcs, furniture_rcs, ground_rcs]),
        fixed_heights=np.concatenate(
            [
                np.full(len(facade), np.inf),
                np.full(len(furniture), FURNITURE_HEIGHT),
                np.zeros(len(ground)),
            ]
        ),
        foliage=foliage,
        foliage_rcs=foliage_rcs,
        ground=rough,
        ground_rcs=_log_normal(rng, *GROUND_RCS, len(rough)),
    )


def ground_clutter(
    roads: np.ndarray, reach: float, density: float, rng: np.random.Generator
) -> np.ndarray:
    """``(G, 2)`` Poisson points, ``density`` per square metre, uniform over the squares
    of side 20 m whose centres lie within ``reach`` metres of the middle of a road piece
    (``roads`` ``(R, 2, 2)``): the ground the routes can see, each square drawn once
    however many roads pass it."""
    if len(roads) == 0 or density <= 0:
        return np.zeros((0, 2))
    middles = roads.mean(axis=1)
    k = int(np.ceil(reach / _GROUND_CELL))
    steps = np.arange(-k, k + 1)
    offsets = np.stack(np.meshgrid(steps, steps), axis=-1).reshape(-1, 2)
    home = np.unique(np.floor(middles / _GROUND_CELL).astype(np.int64), axis=0)
    cells = np.unique((home[:, None, :] + offsets[None]).reshape(-1, 2), axis=0)
    distance = cKDTree(middles).query((cells + 0.5) * _GROUND_CELL)[0]
    cells = cells[distance <= reach]
    count = rng.poisson(density * _GROUND_CELL**2, len(cells))
    corners = np.repeat(cells * _GROUND_CELL, count, axis=0).astype(float)
    return corners + rng.random((len(corners), 2)) * _GROUND_CELL


def car_scatterers(sides: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The point targets of parked cars whose ``(K, 4, 2, 2)`` sides are given: strong
    corners (the sides' start points) and weaker wheels and mirrors (the sides' middles),
    ``(K, 8, 2)`` positions in metres and ``(K, 8)`` cross-sections, the same car's
    always in the same order."""
    points = np.concatenate([sides[:, :, 0], sides.mean(axis=2)], axis=1)
    rcs = np.concatenate(
        [
            _log_normal(rng, 0.4, 1.0, 4 * len(sides)).reshape(-1, 4),
            _log_normal(rng, 0.08, 1.0, 4 * len(sides)).reshape(-1, 4),
        ],
        axis=1,
    )
    return points, rcs


def day_scatterers(
    population: Scatterers,
    cars: np.ndarray,
    car_rcs: np.ndarray,
    vegetation_change: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """``(P, 2)`` positions and ``(P,)`` cross-sections of one day's scatterers.

    Foliage: a share ``vegetation_change / 2`` of the crown scatterers is missing, the
    rest moves by ~0.15 m and its cross-section varies by a factor of ~1.6 (wind, leaf
    orientation, wetness). Parked cars: the day's cars' point targets ``(C, 2)`` and
    their cross-sections ``(C,)`` (:func:`car_scatterers`), as given.
    """
    keep = rng.random(len(population.foliage)) >= vegetation_change * 0.5
    foliage = population.foliage[keep] + rng.normal(0.0, 0.15, (int(keep.sum()), 2))
    foliage_rcs = population.foliage_rcs[keep] * _log_normal(rng, 1.0, 0.5, int(keep.sum()))
    return (
        np.concatenate([population.fixed, foliage, cars]),
        np.concatenate([population.fixed_rcs, foliage_rcs, car_rcs]),
    )


def inside_any(xy: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: which points ``(N, 2)`` lie inside any of the convex quadrilaterals
    ``(F, 4, 2)`` (corners in order, either way round)."""
    inside = np.zeros(len(xy), dtype=bool)
    order = np.argsort(xy[:, 0])
    xs = xy[order, 0]
    for quad in quads:
        lo, hi = np.searchsorted(xs, [quad[:, 0].min(), quad[:, 0].max()])
        ids = order[lo:hi]
        p = xy[ids]
        edges = np.roll(quad, -1, axis=0) - quad  # (4, 2)
        rel = p[:, None, :] - quad[None]  # (n, 4, 2)
        cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
        inside[ids] |= np.all(cross > 0, axis=1) | np.all(cross < 0, axis=1)
    return inside


def _along_segments(
    segments: np.ndarray, spacing: float, near: float, far: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Poisson points along ``(S, 2, 2)`` segments, one per ``spacing`` metres on average,
    each offset sideways (either side) by a uniform distance in ``[near, far]``; returns
    positions ``(P, 2)`` and ones ``(P,)``."""
    if len(segments) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    a, b = segments[:, 0], segments[:, 1]
    length = np.linalg.norm(b - a, axis=1)
    count = rng.poisson(length / spacing)
    seg = np.repeat(np.arange(len(segments)), count)
    u = (b - a)[seg] / np.maximum(length[seg, None], 1e-9)
    side = rng.choice([-1.0, 1.0], (len(seg), 1)) * rng.uniform(near, far, (len(seg), 1))
    xy = (
        a[seg] + rng.random((len(seg), 1)) * (b - a)[seg] + np.stack([-u[:, 1], u[:, 0]], 1) * side
    )
    return xy, np.ones(len(seg))


def _log_normal(rng: np.random.Generator, median: float, sigma: float, n: int) -> np.ndarray:
    return median * np.exp(rng.normal(0.0, sigma, n))
