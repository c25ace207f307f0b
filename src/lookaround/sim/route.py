"""Routes through the simulated city and the traversals ("days") that drive them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lookaround.errors import InputError
from lookaround.geometry import wrap_angle
from lookaround.sim.world import City

SCAN_PERIOD_US = 250_000  # 4 Hz


@dataclass(frozen=True)
class RouteConfig:
    """How the route is laid out through the road grid."""

    n_edges: int = 16  # road segments (block sides) driven
    retrace_edges: int = 3  # of which a stretch driven back the other way in the same run
    lane_offset: float = 3.5  # metres to the right of the road's centre line

    def check(self) -> None:
        if self.n_edges < 2:
            raise InputError(f"a route needs at least 2 edges, got n_edges={self.n_edges}")
        if not 0 <= self.retrace_edges < self.n_edges:
            raise InputError(f"retrace_edges must be in [0, n_edges), got {self.retrace_edges}")


@dataclass(frozen=True)
class DriveConfig:
    """How one traversal drives the route (speeds in m/s, times in s)."""

    cruise_speed: float = 9.0
    speed_jitter: float = 1.5
    stop_probability: float = 0.35  # per junction
    max_stop: float = 12.0
    lane_jitter: float = 1.5  # metres, per day (lane choice and position)
    heading_jitter: float = np.deg2rad(1.0)  # per scan
    reverse_probability: float = 0.3  # the whole route driven the other way that day

    def check(self) -> None:
        if not self.cruise_speed > 0:
            raise InputError(f"cruise_speed must be > 0 m/s, got {self.cruise_speed}")
        if self.speed_jitter < 0 or self.max_stop < 0:
            raise InputError("speed_jitter and max_stop must be >= 0")
        if not (0 <= self.stop_probability <= 1 and 0 <= self.reverse_probability <= 1):
            raise InputError("stop_probability and reverse_probability must be in [0, 1]")


def plan_route(city: City, config: RouteConfig, rng: np.random.Generator) -> np.ndarray:
    """``(n_edges + 1, 2)`` integer grid coordinates of the junctions visited in order.

    A random walk without U-turns, except once: after the first part of the walk the route
    turns back along its last ``retrace_edges`` edges, so that stretch is driven in both
    directions, then continues elsewhere.
    """
    config.check()
    nx, ny = city.nodes.shape[:2]
    moves = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
    path = [np.array([rng.integers(nx), rng.integers(ny)])]
    first_part = (config.n_edges - config.retrace_edges) // 2 + config.retrace_edges

    def step(avoid: list[np.ndarray]) -> np.ndarray:
        here = path[-1]
        options = [here + m for m in moves]
        options = [p for p in options if 0 <= p[0] < nx and 0 <= p[1] < ny]
        fresh = [p for p in options if not any((p == a).all() for a in avoid)]
        choice = fresh or options
        return choice[rng.integers(len(choice))]

    while len(path) - 1 < first_part:
        path.append(step(path[-2:-1]))
    path.extend(path[-2 : -config.retrace_edges - 2 : -1])  # drive back the same way
    while len(path) - 1 < config.n_edges:
        path.append(step(path[-2 - config.retrace_edges : -1]))
    return np.array(path[: config.n_edges + 1])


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
    """Sample a drive along ``polyline`` at 4 Hz.

    Returns:
        ``timestamps`` ``(N,)`` int64 UNIX microseconds and ``poses`` ``(N, 3)`` x, y, yaw
        (metres, radians, yaw counter-clockwise from the world x axis).
    """
    config.check()
    line = polyline[::-1] if reverse else polyline
    line = line + rng.normal(0.0, config.lane_jitter) * _normals(line)
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    length = arc[-1]
    dt = SCAN_PERIOD_US / 1e6
    # a speed profile: smooth variation around the cruise speed, stops at some junctions
    corner = _corners(line, arc)
    s, v, stopped = [0.0], config.cruise_speed, 0.0
    stops = [c for c in corner if rng.random() < config.stop_probability]
    while s[-1] < length:
        target = config.cruise_speed + config.speed_jitter * np.sin(s[-1] / 60.0 + rng.random())
        upcoming = [c for c in stops if c > s[-1]]
        if upcoming and upcoming[0] - s[-1] < v * v / 3.0 + 1.0:  # brake at ~1.5 m/s^2
            target = 0.0
            if v < 0.3 or upcoming[0] - s[-1] < 1.0:
                stopped = rng.uniform(0.0, config.max_stop)
                stops.remove(upcoming[0])
        if stopped > 0:
            stopped -= dt
            v = 0.0
        else:
            v += np.clip(target - v, -1.5 * dt, 1.0 * dt)
            v = max(v, 0.5 if target > 0 else 0.0)
        s.append(s[-1] + v * dt)
    s = np.minimum(np.array(s), length)
    xy = np.stack([np.interp(s, arc, line[:, k]) for k in range(2)], axis=1)
    ahead = np.stack([np.interp(np.minimum(s + 2, length), arc, line[:, k]) for k in (0, 1)], 1)
    behind = np.stack([np.interp(np.maximum(s - 2, 0), arc, line[:, k]) for k in (0, 1)], 1)
    yaw = np.arctan2(*(ahead - behind).T[::-1])
    yaw = wrap_angle(yaw + rng.normal(0.0, config.heading_jitter, len(yaw)))
    timestamps = start_time_us + SCAN_PERIOD_US * np.arange(len(s), dtype=np.int64)
    return timestamps, np.column_stack([xy, yaw])


def noisy_odometry(
    poses: np.ndarray, rng: np.random.Generator, scale_noise: float = 0.01,
    yaw_noise: float = np.deg2rad(0.1),
) -> np.ndarray:  # fmt: skip
    """``(N - 1, 3)`` relative motion ``(dx, dy, dyaw)`` of scan k+1 in the frame of scan k,
    with multiplicative translation noise and additive yaw noise."""
    delta = np.diff(poses[:, :2], axis=0)
    c, s = np.cos(poses[:-1, 2]), np.sin(poses[:-1, 2])
    local = np.stack([c * delta[:, 0] + s * delta[:, 1], -s * delta[:, 0] + c * delta[:, 1]], 1)
    local *= 1 + rng.normal(0.0, scale_noise, (len(local), 1))
    dyaw = np.angle(np.exp(1j * np.diff(poses[:, 2]))) + rng.normal(0.0, yaw_noise, len(local))
    return np.column_stack([local, dyaw])


def _normals(line: np.ndarray) -> np.ndarray:
    tangent = np.gradient(line, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    return np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)


def _corners(line: np.ndarray, arc: np.ndarray) -> list[float]:
    """Arc lengths (metres) where the polyline turns by more than 30 degrees: junctions."""
    heading = np.unwrap(np.arctan2(*np.gradient(line, axis=0).T[::-1]))
    turn = np.abs(heading[10:] - heading[:-10]) > np.deg2rad(30)
    idx = np.flatnonzero(np.diff(turn.astype(int)) == 1) + 5
    return [float(arc[i]) - 8.0 for i in idx if arc[i] > 20.0]
