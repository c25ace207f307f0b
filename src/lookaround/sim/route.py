"""Routes through the simulated city and the traversals ("days") that drive them."""

from __future__ import annotations

import os
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from lookaround.core.checks import positive_int
from lookaround.core.errors import InputError, LookaroundError
from lookaround.core.geometry import even_path, path_length, wrap_angle
from lookaround.data import Trajectory, open_sequence
from lookaround.data.align import align_traversals
from lookaround.sim.world import City

SCAN_PERIOD_US = 250_000  # 4 Hz
MAX_ROUTE_EDGES = 10_000  # the most edges a route may drive (each one block long)
MIN_CRUISE_SPEED = 0.5  # m/s: slower, a day would hold more than 8 scans a metre


@dataclass(frozen=True)
class RouteConfig:
    """How the route is laid out through the road grid."""

    n_edges: int = 30  # road segments (block sides) driven
    retrace_edges: int = 3  # of which a stretch driven back the other way in the same run
    lane_offset: float = 1.75  # metres to the right of the road's centre line

    def check(self) -> None:
        positive_int(self.n_edges, "route n_edges", 2, MAX_ROUTE_EDGES)
        if not 0 <= self.retrace_edges < self.n_edges:
            raise InputError(f"retrace_edges must be in [0, n_edges), got {self.retrace_edges}")


@dataclass(frozen=True)
class DriveConfig:
    """How one traversal drives the route: speeds in m/s, accelerations in m/s^2, times in
    s, lengths in metres; the defaults reproduce how the Oxford Radar RobotCar traversals
    drive their route (see :mod:`lookaround.sim.statistics`).

    Every day drives the same way round. Its target speed varies smoothly along the route
    around ``cruise_speed``, slowed in curves to keep the lateral acceleration under
    ``lateral_acceleration``; it stops at some turns and in traffic (log-normal
    durations), drifts within its lane and now and then changes lane for a while, and its
    heading deviates from the path's, correlated over ``heading_correlation`` metres.
    """

    cruise_speed: float = 7.0
    speed_sd: float = 2.0  # of the target speed along the route
    speed_correlation: float = 60.0
    lateral_acceleration: float = 1.5
    acceleration: float = 1.0
    braking: float = 1.5
    turn_stop_probability: float = 0.2  # per turn of the route
    traffic_stops_per_km: float = 1.9
    stop_median: float = 4.0
    stop_p90: float = 42.0
    max_stop: float = 130.0
    lane_sd: float = 0.33  # drift within the lane
    lane_correlation: float = 25.0
    swerves_per_km: float = 6.0
    swerve_sd: float = 1.0
    lane_changes_per_km: float = 0.1
    lane_width: float = 2.5  # a lane change moves this far to the left, for a while
    heading_sd: float = np.deg2rad(0.6)
    heading_correlation: float = 6.0
    stand_at_start: bool = True  # a stop before setting off, as a recording begins
    reverse_probability: float = 0.0  # the whole route driven the other way that day

    def check(self) -> None:
        positive = (
            "cruise_speed",
            "lateral_acceleration",
            "acceleration",
            "braking",
            "stop_median",
            "speed_correlation",
            "lane_correlation",
            "heading_correlation",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.cruise_speed < MIN_CRUISE_SPEED:
            raise InputError(
                f"cruise_speed must be >= {MIN_CRUISE_SPEED} m/s, got {self.cruise_speed}"
            )
        non_negative = (
            "speed_sd",
            "traffic_stops_per_km",
            "lane_sd",
            "swerves_per_km",
            "swerve_sd",
            "lane_changes_per_km",
            "lane_width",
            "heading_sd",
        )
        for name in non_negative:
            if not getattr(self, name) >= 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.max_stop >= self.stop_p90 >= self.stop_median:
            raise InputError(
                f"need max_stop >= stop_p90 >= stop_median, got {self.max_stop}, "
                f"{self.stop_p90}, {self.stop_median}"
            )
        for name in ("turn_stop_probability", "reverse_probability"):
            if not 0 <= getattr(self, name) <= 1:
                raise InputError(f"{name} must be in [0, 1], got {getattr(self, name)}")


def plan_route(city: City, config: RouteConfig, rng: np.random.Generator) -> np.ndarray:
    """``(n_edges + 1, 2)`` integer grid coordinates of the junctions visited in order.

    A random walk that takes a road it has not driven yet wherever it can (and never turns
    back), except once: its last ``retrace_edges`` edges before a junction P are driven
    back the other way later in the same traversal, after a loop round one or two blocks
    from P (or at once, where the route is too short for the loop), so that stretch is
    seen in both directions minutes apart, as on the Oxford route; then it continues.
    Going straight on is twice as likely as each turn.
    """
    config.check()
    nx, ny = city.nodes.shape[:2]
    moves = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
    path = [np.array([rng.integers(nx), rng.integers(ny)])]
    driven: set[frozenset] = set()
    n, r = config.n_edges, config.retrace_edges
    loop_edges = 6 if n - 2 * r >= 6 + 2 else 4  # round 2 x 1 blocks, or 1 x 1

    def step() -> np.ndarray:
        here = path[-1]
        options = [here + m for m in moves]
        options = [p for p in options if 0 <= p[0] < nx and 0 <= p[1] < ny]
        if len(path) > 1 and len(options) > 1:  # no U-turn
            options = [p for p in options if not (p == path[-2]).all()]
        fresh = [p for p in options if _edge(here, p) not in driven]
        onward = [p for p in fresh if _undriven_from(p, here, driven, (nx, ny))]
        choice = onward or fresh or options  # keep out of dead ends of driven roads
        # straight on is twice as likely as a turn: long straight stretches, as in a town
        ahead = here + (here - path[-2]) if len(path) > 1 else None
        weight = np.array(
            [2.0 if ahead is not None and (p == ahead).all() else 1.0 for p in choice]
        )
        return choice[rng.choice(len(choice), p=weight / weight.sum())]

    def extend(p: np.ndarray) -> None:
        driven.add(_edge(path[-1], p))
        path.append(p)

    first_part = r + max(0, n - 2 * r - loop_edges) // 2
    while len(path) - 1 < first_part:
        extend(step())
    stem = path[-r - 1 : -1][::-1]  # the junctions to drive back through
    if r and len(path) - 1 + loop_edges + r <= n:
        for p in _block_loop(path[-1], path[-2], loop_edges, (nx, ny), driven, rng) or []:
            extend(p)
    for p in stem:  # drive back the same way
        extend(p)
    while len(path) - 1 < n:
        extend(step())
    return np.array(path[: n + 1])


def _block_loop(
    here: np.ndarray,
    came_from: np.ndarray,
    n_edges: int,
    shape: tuple[int, int],
    driven: set[frozenset],
    rng: np.random.Generator,
) -> list[np.ndarray] | None:
    """The junctions after ``here`` of a loop round a rectangle of blocks (4 edges: one
    block; 6: two) that starts and ends at ``here`` and leaves the road arrived by free,
    on the fewest roads ``driven`` already; None if none fits the grid."""
    long = 2 if n_edges == 6 else 1
    options = []
    for sx in (1, -1):
        for sy in (1, -1):
            for w, h in ((long, 1), (1, long)):
                corners = [here + [sx * w, 0], here + [sx * w, sy * h], here + [0, sy * h]]
                inside = all(0 <= c[0] < shape[0] and 0 <= c[1] < shape[1] for c in corners)
                touches = (here + [sx, 0] == came_from).all() or (
                    here + [0, sy] == came_from
                ).all()
                if inside and not touches:
                    options.append((sx, sy, w, h))
    if not options:
        return None
    walks = [_rectangle(here, *o) for o in options]
    redriven = np.array(
        [
            sum(_edge(a, b) in driven for a, b in zip([here, *w[:-1]], w, strict=True))
            for w in walks
        ]
    )
    least = np.flatnonzero(redriven == redriven.min())
    return walks[least[rng.integers(len(least))]]


def _edge(a: np.ndarray, b: np.ndarray) -> frozenset:
    """The road between junctions ``a`` and ``b``, either way."""
    return frozenset((tuple(a), tuple(b)))


def _rectangle(here: np.ndarray, sx: int, sy: int, w: int, h: int) -> list[np.ndarray]:
    walk = [here + [sx * i, 0] for i in range(1, w + 1)]
    walk += [here + [sx * w, sy * j] for j in range(1, h + 1)]
    walk += [here + [sx * i, sy * h] for i in range(w - 1, -1, -1)]
    walk += [here + [0, sy * j] for j in range(h - 1, -1, -1)]
    return walk


def _undriven_from(
    node: np.ndarray, came_from: np.ndarray, driven: set[frozenset], shape: tuple[int, int]
) -> bool:
    """Whether a road not driven yet leaves ``node``, other than the one from ``came_from``."""
    for m in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        p = node + m
        inside = 0 <= p[0] < shape[0] and 0 <= p[1] < shape[1]
        if inside and not (p == came_from).all() and _edge(node, p) not in driven:
            return True
    return False


def route_polyline(city: City, junctions: np.ndarray, lane_offset: float) -> np.ndarray:
    """``(K, 2)`` the lane followed along the junctions, sampled every metre."""
    centre = city.nodes[junctions[:, 0], junctions[:, 1]]
    points = []
    for a, b in zip(centre[:-1], centre[1:], strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(b - a))))
        t = np.linspace(0.0, 1.0, n, endpoint=False)[:, None]
        u = (b - a) / np.linalg.norm(b - a)
        right = np.array([u[1], -u[0]])
        points.append(a + t * (b - a) + lane_offset * right)
    points.append(centre[-1:])
    line = np.concatenate(points)
    kernel = np.ones(9) / 9  # round the corners
    padded = np.pad(line, ((4, 4), (0, 0)), mode="edge")
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)], 1)


def drive(
    polyline: np.ndarray,
    config: DriveConfig,
    rng: np.random.Generator,
    start_time_us: int,
    reverse: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Sample a drive along ``polyline`` ``(K, 2)`` (metres, about 1 m apart) at 4 Hz.

    Returns:
        ``timestamps`` ``(N,)`` int64 UNIX microseconds and ``poses`` ``(N, 3)`` x, y, yaw
        (metres, radians, yaw counter-clockwise from the world x axis).
    """
    config.check()
    line = polyline[::-1] if reverse else polyline
    lane = even_path(line, 1.0)  # at most a metre apart, no repeated points
    grid = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(lane, axis=0).T))])
    path = lane + _lateral_offsets(grid, config, rng)[:, None] * _left_normals(lane)
    s = _speed_profile(grid, lane, config, rng)
    xy = np.stack([np.interp(s, grid, path[:, k]) for k in range(2)], axis=1)
    ahead = np.stack([np.interp(np.minimum(s + 2, grid[-1]), grid, path[:, k]) for k in (0, 1)], 1)
    behind = np.stack([np.interp(np.maximum(s - 2, 0), grid, path[:, k]) for k in (0, 1)], 1)
    deviation = _smooth_noise(len(grid), config.heading_correlation, config.heading_sd, rng)
    yaw = wrap_angle(np.arctan2(*(ahead - behind).T[::-1]) + np.interp(s, grid, deviation))
    timestamps = start_time_us + SCAN_PERIOD_US * np.arange(len(s), dtype=np.int64)
    return timestamps, np.column_stack([xy, yaw])


def _smooth_noise(n: int, correlation: float, sd: float, rng: np.random.Generator) -> np.ndarray:
    """``(n,)`` smooth stationary Gaussian noise on a 1 m grid: standard deviation ``sd``,
    white noise under a Gaussian kernel of ``correlation`` metres (so its covariance
    falls as ``exp(-d^2 / (4 correlation^2))``, and its slope stays small)."""
    pad = int(4 * correlation) + 1
    white = rng.normal(0.0, 1.0, n + 2 * pad)
    smooth = gaussian_filter1d(white, correlation, mode="constant", truncate=4.0)
    return sd * np.sqrt(2 * np.sqrt(np.pi) * correlation) * smooth[pad : pad + n]


def _lateral_offsets(grid: np.ndarray, config: DriveConfig, rng: np.random.Generator):
    """``(len(grid),)`` metres to the left of the lane: a smooth drift; swerves (around
    parked cars, cyclists) out and back over 15-40 m; lane changes, each moving
    ``lane_width`` to the left over 30 m and back after 20-150 m."""
    offset = _smooth_noise(len(grid), config.lane_correlation, config.lane_sd, rng)
    km = grid[-1] / 1000
    for start in rng.uniform(0.0, grid[-1], rng.poisson(config.swerves_per_km * km)):
        width, depth = rng.uniform(15.0, 40.0), rng.normal(0.0, config.swerve_sd)
        inside = np.clip((grid - start) / width, 0, 1)
        offset += depth * np.sin(np.pi * inside) ** 2
    for start in rng.uniform(0.0, grid[-1], rng.poisson(config.lane_changes_per_km * km)):
        end = start + 30.0 + rng.uniform(20.0, 150.0)
        ramp_in = np.clip((grid - start) / 30.0, 0, 1)
        ramp_out = np.clip((end - grid) / 30.0, 0, 1)
        offset += config.lane_width * _smoothstep(np.minimum(ramp_in, ramp_out))
    return offset


def _smoothstep(t: np.ndarray) -> np.ndarray:
    return t * t * (3 - 2 * t)


def _speed_profile(
    grid: np.ndarray, lane: np.ndarray, config: DriveConfig, rng: np.random.Generator
) -> np.ndarray:
    """``(N,)`` metres along ``grid`` of each scan, 4 Hz: the vehicle follows a target
    speed within its acceleration limits and stands still at its stops."""
    length = grid[-1]
    target = config.cruise_speed + _smooth_noise(
        len(grid), config.speed_correlation, config.speed_sd, rng
    )
    target = np.maximum(target, 0.3 * config.cruise_speed)
    heading = np.unwrap(np.arctan2(*np.gradient(lane, axis=0).T[::-1]))
    curvature = np.abs(np.gradient(heading)) + 1e-6  # rad per metre
    limit = np.minimum(target, np.sqrt(config.lateral_acceleration / curvature))
    for k in range(len(limit) - 2, -1, -1):  # brake in time for the curves ahead
        limit[k] = min(limit[k], np.sqrt(limit[k + 1] ** 2 + 2 * config.braking))
    turns = _corners(lane, grid)
    chosen = [c for c in turns if rng.random() < config.turn_stop_probability]
    chosen += list(
        rng.uniform(20.0, length - 5.0, rng.poisson(config.traffic_stops_per_km * length / 1000))
    )
    stops = np.sort(chosen) if chosen else np.zeros(0)
    sigma = np.log(config.stop_p90 / config.stop_median) / 1.2816  # the 90th percentile's z
    # the first: standing at the start, as a recorded traversal does
    durations = np.minimum(
        rng.lognormal(np.log(config.stop_median), sigma, len(stops) + 1), config.max_stop
    )
    dt = SCAN_PERIOD_US / 1e6
    s, v, held, k = 0.0, 0.0, durations[0] if config.stand_at_start else 0.0, 0
    out = [0.0]
    while s < length:
        if held > 0:  # standing at a stop
            held -= dt
            out.append(s)
            continue
        want = float(np.interp(s, grid, limit))
        if k < len(stops):
            gap = stops[k] - s
            want = min(want, np.sqrt(max(0.0, 2 * config.braking * (gap - 0.5))))
            if gap < 0.5 or (gap < 3.0 and v < 0.3):
                held, v, k = durations[k + 1], 0.0, k + 1
                out.append(s)
                continue
        v = v + np.clip(want - v, -config.braking * dt, config.acceleration * dt)
        v = max(v, 0.2)  # creep on towards a stop point
        s = min(s + v * dt, length)
        out.append(s)
    return np.array(out)


def noisy_odometry(
    poses: np.ndarray,
    rng: np.random.Generator,
    scale_noise: float = 0.01,
    yaw_noise: float = np.deg2rad(0.1),
) -> np.ndarray:
    """``(N - 1, 3)`` relative motion ``(dx, dy, dyaw)`` of scan k+1 in the frame of scan k,
    with multiplicative translation noise and additive yaw noise."""
    delta = np.diff(poses[:, :2], axis=0)
    c, s = np.cos(poses[:-1, 2]), np.sin(poses[:-1, 2])
    local = np.stack([c * delta[:, 0] + s * delta[:, 1], -s * delta[:, 0] + c * delta[:, 1]], 1)
    local *= 1 + rng.normal(0.0, scale_noise, (len(local), 1))
    dyaw = np.angle(np.exp(1j * np.diff(poses[:, 2]))) + rng.normal(0.0, yaw_noise, len(local))
    return np.column_stack([local, dyaw])


def _left_normals(line: np.ndarray) -> np.ndarray:
    """``(K, 2)`` unit normals of a polyline ``(K, 2)``, pointing to its left."""
    tangent = np.gradient(line, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


def _corners(line: np.ndarray, arc: np.ndarray) -> list[float]:
    """Arc lengths (metres) where the polyline turns by more than 30 degrees: junctions."""
    heading = np.unwrap(np.arctan2(*np.gradient(line, axis=0).T[::-1]))
    turn = np.abs(heading[10:] - heading[:-10]) > np.deg2rad(30)
    idx = np.flatnonzero(np.diff(turn.astype(int)) == 1) + 5
    return [float(arc[i]) - 12.0 for i in idx if arc[i] > 20.0]  # at the stop line


MIN_ROUTE_SCANS = 8
MIN_ROUTE_LENGTH = 10.0  # metres


def expand_routes(paths: SequenceABC[str | os.PathLike]) -> tuple[str, ...]:
    """Route files from files and folders: a folder holding KITTI pose files
    (``*.txt``, ``*.txt.gz``) stands for those files in name order; any other path
    (a pose file, a sequence folder) for itself."""
    out: list[str] = []
    for path in map(Path, paths):
        inside = sorted(p for p in path.glob("*.txt*") if p.name.endswith((".txt", ".txt.gz")))
        out.extend(str(p) for p in (inside if path.is_dir() and inside else [path]))
    return tuple(out)


def read_route(path: str | os.PathLike) -> Trajectory:
    """The recorded trajectory of one traversal, to be driven as it is.

    Accepted: a KITTI pose file (``.txt``/``.txt.gz``, 4 Hz timestamps from 0, as
    :func:`lookaround.data.open_sequence` gives them; ``lookaround align``'s
    ``*_aligned.txt`` are such files) or any sequence folder ``open_sequence`` reads
    (its own timestamps and poses). Raises InputError naming the file when it cannot be
    read, has NaN poses, or is shorter than ``MIN_ROUTE_SCANS`` scans or
    ``MIN_ROUTE_LENGTH`` metres.
    """
    try:
        trajectory = open_sequence(path).trajectory
    except LookaroundError as error:
        raise InputError(f"route file {path}: {error}") from None
    bad = np.flatnonzero(~np.isfinite(trajectory.poses).all(axis=1))
    if len(bad):
        raise InputError(f"route file {path}: NaN or inf pose at scan {int(bad[0])}")
    length = path_length(trajectory.xy)
    if len(trajectory) < MIN_ROUTE_SCANS or length < MIN_ROUTE_LENGTH:
        raise InputError(
            f"route file {path} is too short: {len(trajectory)} scans over {length:.1f} m "
            f"(need {MIN_ROUTE_SCANS} scans and {MIN_ROUTE_LENGTH:g} m)"
        )
    return trajectory


def align_routes(routes: SequenceABC[Trajectory]) -> list[Trajectory]:
    """The routes in the first one's frame: each other route moved rigidly by its offset
    from :func:`lookaround.data.align.align_traversals` (whole, not trimmed), so scans
    keep their own poses up to that offset."""
    if len(routes) < 2:
        return list(routes)
    result = align_traversals(routes[0], routes[1:])
    moved = [
        r.transformed(a.T_map_query) for r, a in zip(routes[1:], result.alignments, strict=True)
    ]
    return [routes[0], *moved]
