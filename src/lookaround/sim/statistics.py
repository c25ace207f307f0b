"""Statistics of how a set of traversals drives its route, the same for real and simulated
traversals, so the simulator's default route can be compared with the paper's
Oxford traversals.

The traversals must share one frame (real ones aligned first, e.g. with
:func:`lookaround.data.align.align_traversals`); the first is the map. Speeds are those of
the steps between consecutive scans; a scan is stationary when the step into it is
slower than ``STOP_SPEED``. "At the same place, same direction" pairs each moving scan of
a query with the nearest map scan within ``SAME_PLACE`` metres whose heading differs by
less than 90 degrees; the lateral offset is the query's position along the map's left
normal there (its path tangent), the heading difference the wrapped yaw difference.
"""

from __future__ import annotations

from collections.abc import Sequence as SequenceABC
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from lookaround.core.errors import InputError
from lookaround.core.geometry import path_length, wrap_angle
from lookaround.data import Trajectory

STOP_SPEED = 0.5  # m/s: slower is stationary
REVISIT_GAP = 200  # scans apart, at least, for a revisit within a traversal
REVISIT_RADIUS = 5.0  # metres
SAME_PLACE = 5.0  # metres: the most a query scan may be from "its" map scan
_NEIGHBOURS = 16  # map scans looked at per query scan for one driven the same way


@dataclass(frozen=True)
class RouteStatistics:
    """The statistics of driving a route: revisits, stops, speed, lateral and heading
    deviation from the map (medians over traversals unless pooled).

    Attributes:
        length_km: median path length of a traversal; ``length_km_range`` its min, max.
        reverse_revisit: median over traversals of the share of its scans with a revisit
            in the same traversal driven the other way (> ``REVISIT_GAP`` scans apart,
            < ``REVISIT_RADIUS`` m).
        stationary: median share of stationary scans; ``stationary_range`` min, max.
        stops_per_km: stops (runs of stationary scans) per km driven, all traversals.
        stop_s_median, stop_s_p90, stop_s_max: stop durations in seconds, pooled.
        speed_median, speed_p10, speed_p90: moving speeds in m/s, pooled.
        lateral_sd: median over queries of the sd of the signed lateral offset (m);
            ``lateral_sd_range`` its min, max; ``lateral_abs_p90`` the pooled 90th
            percentile of its absolute value.
        heading_median, heading_p90, heading_p99: absolute heading difference, degrees,
            pooled over queries.
        yaw_rate_p99: the 99th percentile of the turn rate between moving scans, degrees
            a second, pooled (:data:`REPORTED`: printed beside the compared ones).
    """

    length_km: float
    length_km_range: tuple[float, float]
    reverse_revisit: float
    stationary: float
    stationary_range: tuple[float, float]
    stops_per_km: float
    stop_s_median: float
    stop_s_p90: float
    stop_s_max: float
    speed_median: float
    speed_p10: float
    speed_p90: float
    lateral_sd: float
    lateral_sd_range: tuple[float, float]
    lateral_abs_p90: float
    heading_median: float
    heading_p90: float
    heading_p99: float
    yaw_rate_p99: float

    def as_dict(self) -> dict[str, float | tuple[float, float]]:
        """The fields by name (JSON-ready)."""
        return asdict(self)


COMPARED = (
    "reverse_revisit",
    "stationary",
    "stops_per_km",
    "stop_s_median",
    "stop_s_p90",
    "stop_s_max",
    "speed_median",
    "speed_p10",
    "speed_p90",
    "lateral_sd",
    "lateral_abs_p90",
    "heading_median",
    "heading_p90",
    "heading_p99",
)
"""The statistics a simulated route must match (all but the length and :data:`REPORTED`)."""

REPORTED = ("yaw_rate_p99",)
"""Statistics measured and printed but not yet matched: the default route turns its corners
1.4-1.9 times as fast as the real drives do (99th percentile)."""

OXFORD_ROUTES = RouteStatistics(
    length_km=9.04,
    length_km_range=(8.85, 9.89),
    reverse_revisit=0.230,
    stationary=0.210,
    stationary_range=(0.090, 0.319),
    stops_per_km=3.24,
    stop_s_median=4.5,
    stop_s_p90=44.75,
    stop_s_max=128.25,
    speed_median=6.04,
    speed_p10=2.53,
    speed_p90=9.00,
    lateral_sd=0.625,
    lateral_sd_range=(0.464, 1.070),
    lateral_abs_p90=1.05,
    heading_median=0.99,
    heading_p90=4.57,
    heading_p99=13.1,
    yaw_rate_p99=27.2,
)
""":func:`route_statistics` of the 27 Oxford Radar RobotCar ground-truth traversals of
January 2019 (``../shared/data/oxford-routes/poses``), aligned by
:func:`lookaround.data.align.align_traversals` to 2019-01-10-11-46-21, the map."""


def relative_errors(
    statistics: RouteStatistics,
    reference: RouteStatistics = OXFORD_ROUTES,
    names: SequenceABC[str] = COMPARED,
) -> dict[str, float]:
    """``value / reference - 1`` of each statistic in ``names``."""
    return {k: getattr(statistics, k) / getattr(reference, k) - 1 for k in names}


def route_statistics(traversals: SequenceABC[Trajectory]) -> RouteStatistics:
    """The statistics of traversals in one frame; the first is the map.

    Args:
        traversals: at least two; each at least ``REVISIT_GAP + 2`` scans with finite
            poses (scans with NaN poses, e.g. before an alignment's common point, are
            dropped first).
    """
    if len(traversals) < 2:
        raise InputError(f"route statistics need a map and a query, got {len(traversals)}")
    clean = [_known(t) for t in traversals]
    speeds = [_speeds(t) for t in clean]
    lengths = np.array([path_length(t.xy) / 1000 for t in clean])
    stationary = np.array([np.mean(v < STOP_SPEED) for v in speeds])
    stops = np.concatenate([_stop_durations(t, v) for t, v in zip(clean, speeds, strict=True)])
    stops = stops if len(stops) else np.zeros(1)
    moving = np.concatenate([v[v >= STOP_SPEED] for v in speeds])
    turn_rates = np.concatenate([_turn_rates(t, v) for t, v in zip(clean, speeds, strict=True)])
    pairs = zip(clean[1:], speeds[1:], strict=True)
    lateral, heading = zip(*(_same_place(clean[0], q, v) for q, v in pairs), strict=True)
    sds = np.array([np.std(x) if len(x) > 1 else np.nan for x in lateral])
    pooled_lateral = np.abs(np.concatenate(lateral))
    pooled_heading = np.rad2deg(np.abs(np.concatenate(heading)))
    if len(pooled_heading) == 0:
        raise InputError("no query scan passes the map's places in the map's direction")
    return RouteStatistics(
        length_km=float(np.median(lengths)),
        length_km_range=(float(lengths.min()), float(lengths.max())),
        reverse_revisit=float(np.median([reverse_revisit_fraction(t) for t in clean])),
        stationary=float(np.median(stationary)),
        stationary_range=(float(stationary.min()), float(stationary.max())),
        stops_per_km=float(len(stops) / max(lengths.sum(), 1e-9)),
        stop_s_median=float(np.median(stops)),
        stop_s_p90=float(np.percentile(stops, 90)),
        stop_s_max=float(stops.max()),
        speed_median=float(np.median(moving)),
        speed_p10=float(np.percentile(moving, 10)),
        speed_p90=float(np.percentile(moving, 90)),
        lateral_sd=float(np.nanmedian(sds)),
        lateral_sd_range=(float(np.nanmin(sds)), float(np.nanmax(sds))),
        lateral_abs_p90=float(np.percentile(pooled_lateral, 90)),
        heading_median=float(np.median(pooled_heading)),
        heading_p90=float(np.percentile(pooled_heading, 90)),
        heading_p99=float(np.percentile(pooled_heading, 99)),
        yaw_rate_p99=float(np.percentile(turn_rates, 99)),
    )


def reverse_revisit_fraction(trajectory: Trajectory) -> float:
    """Share of scans with another scan of the same traversal driven the other way
    (heading differing by more than 90 degrees), more than ``REVISIT_GAP`` scans apart
    and closer than ``REVISIT_RADIUS`` metres."""
    t = _known(trajectory)
    xy, yaw = t.xy, t.poses[:, 2]
    pairs = cKDTree(xy).query_pairs(REVISIT_RADIUS, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    keep = (np.abs(i - j) > REVISIT_GAP) & (np.abs(wrap_angle(yaw[i] - yaw[j])) > np.pi / 2)
    revisited = np.zeros(len(t), dtype=bool)
    revisited[i[keep]] = True
    revisited[j[keep]] = True
    return float(np.mean(revisited))


def _known(trajectory: Trajectory) -> Trajectory:
    finite = np.isfinite(trajectory.poses).all(axis=1)
    t = trajectory.subset(np.flatnonzero(finite))
    if len(t) < REVISIT_GAP + 2:
        raise InputError(
            f"{trajectory.name}: {len(t)} scans with known poses; route statistics need at "
            f"least {REVISIT_GAP + 2}"
        )
    return t


def _speeds(t: Trajectory) -> np.ndarray:
    """``(N,)`` m/s of the step into each scan (scan 0: the step out of it)."""
    step = np.hypot(*np.diff(t.xy, axis=0).T) / (np.diff(t.timestamps) * 1e-6)
    return np.concatenate([step[:1], step])


def _turn_rates(t: Trajectory, speed: np.ndarray) -> np.ndarray:
    """Degrees a second the vehicle turns on each step between consecutive scans that moves
    faster than ``STOP_SPEED`` (``speed``: :func:`_speeds` of ``t``, the step into each scan)."""
    moving = speed[1:] >= STOP_SPEED
    seconds = np.diff(t.timestamps)[moving] * 1e-6
    return np.rad2deg(np.abs(wrap_angle(np.diff(t.poses[:, 2])[moving])) / seconds)


def _stop_durations(t: Trajectory, speed: np.ndarray) -> np.ndarray:
    """Seconds of each maximal run of stationary scans."""
    slow = np.concatenate([[False], speed < STOP_SPEED, [False]]).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(slow) == 1), np.flatnonzero(np.diff(slow) == -1)
    period = np.median(np.diff(t.timestamps)) * 1e-6
    return (ends - starts) * period


def _same_place(
    map_t: Trajectory, query: Trajectory, speed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Signed lateral offsets (m) and heading differences (rad) of the query's moving scans
    from the nearest map scan driven the same way, within ``SAME_PLACE`` metres."""
    tangent = np.gradient(map_t.xy, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-9)[:, None]
    # the map's path direction where it moves, its yaw where it stands
    still = np.hypot(*np.gradient(map_t.xy, axis=0).T) < 1e-3
    tangent[still] = np.column_stack(
        [np.cos(map_t.poses[still, 2]), np.sin(map_t.poses[still, 2])]
    )
    q = query.subset(np.flatnonzero(speed >= STOP_SPEED))
    k = min(_NEIGHBOURS, len(map_t))
    dist, idx = cKDTree(map_t.xy).query(q.xy, k=k, distance_upper_bound=SAME_PLACE)
    idx = np.minimum(idx, len(map_t) - 1)
    dyaw = wrap_angle(q.poses[:, 2, None] - map_t.poses[idx, 2])
    ok = np.isfinite(dist) & (np.abs(dyaw) < np.pi / 2)
    found = ok.any(axis=1)
    first = np.argmax(ok, axis=1)[found]  # neighbours come nearest first
    rows = np.flatnonzero(found)
    m = idx[rows, first]
    offset = q.xy[rows] - map_t.xy[m]
    lateral = -tangent[m, 1] * offset[:, 0] + tangent[m, 0] * offset[:, 1]
    return lateral, dyaw[rows, first]


__all__ = [
    "COMPARED",
    "OXFORD_ROUTES",
    "REPORTED",
    "RouteStatistics",
    "relative_errors",
    "reverse_revisit_fraction",
    "route_statistics",
]
