"""Aligning traversals of one route: the paper's ground-truth preparation, automated.

Each traversal's odometry starts at the identity of its own first scan, so traversals of
different days disagree by a rigid offset (and drift). The paper picked, by hand, a moment
when the vehicle was stationary at a common point, trimmed each traversal to it and added
a small rotational offset. Here:

1. Stops: runs of scans slower than ``stop_speed`` for at least ``stop_duration_s``.
2. Coarse offset: every pairing of a map stop with a query stop (plus start-to-start and
   the identity) proposes ``T_map_query = T_map_stop * inverse(T_query_stop)``; the one
   that puts most of a sparse query path (one point per 20 m) within ``2 * scale`` of the
   map path wins.
3. Fine offset: robust SE(2) ICP (Cauchy kernel, scale ``scale``) of the query path, one
   point per ``spacing`` metres, onto the map polyline densified to 0.5 m
   (:func:`lookaround.core.geometry.register_paths`).
4. Common point: a map stop where queries also stopped (aligned stop centres within
   ``stop_radius``). Of those, the one that keeps the most scans of the traversals trimmed
   there (the map's and the paired queries' scans from the trim on), the earliest on ties.
   A start must keep at least ``MIN_KEPT_FRACTION`` of a traversal: a loop's end stop,
   back at the start, is not a place to begin.
   The map and each paired query are trimmed to start at the last stationary scan of
   that stop; a query that did not stop there is kept whole, flagged ``common_point``
   False.
5. Residual: distances from the aligned, trimmed query path to the trimmed map path.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from lookaround.core.errors import DataError
from lookaround.core.geometry import (
    compose,
    densify_path,
    inverse,
    register_paths,
    resample_path,
    transform_points,
)
from lookaround.core.io import save_json
from lookaround.data.kitti import write_kitti_poses
from lookaround.data.poses import read_kitti_poses
from lookaround.data.sequence import Trajectory

logger = logging.getLogger(__name__)

COARSE_SPACING = 20.0  # metres between query points scored by the coarse search
TARGET_SPACING = 0.5  # metres between points of the map polyline registered onto
MIN_KEPT_FRACTION = 0.5  # a trim may drop at most half of a traversal


def stationary_segments(
    trajectory: Trajectory, stop_speed: float = 0.2, stop_duration_s: float = 2.0
) -> np.ndarray:
    """``(K, 2)`` int ``[start, stop)`` scan ranges where the vehicle stood still.

    A segment is a run of consecutive steps slower than ``stop_speed`` m/s lasting at least
    ``stop_duration_s`` seconds; steps with unknown positions are not slow.
    """
    xy = trajectory.xy
    if len(xy) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    dt = np.diff(trajectory.timestamps) * 1e-6
    speed = np.hypot(*np.diff(xy, axis=0).T) / dt
    slow = np.concatenate([[False], np.nan_to_num(speed, nan=np.inf) < stop_speed, [False]])
    edges = np.diff(slow.astype(np.int8))
    first_step, end_step = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    # steps first_step .. end_step - 1 are slow: scans first_step .. end_step stand still
    long = (trajectory.timestamps[end_step] - trajectory.timestamps[first_step]) * 1e-6
    keep = long >= stop_duration_s
    return np.column_stack([first_step[keep], end_step[keep] + 1]).astype(np.int64)


@dataclass(frozen=True)
class Alignment:
    """One query traversal aligned to the map traversal.

    Attributes:
        name: the query's name.
        T_map_query: ``(3,)`` SE(2) offset mapping query poses into the map frame.
        map_start: index of the map scan at the common stationary point.
        query_start: index of this query's scan at that point (0 if it has none).
        common_point: whether this query stopped at the common point.
        aligned: the query from ``query_start`` on, in the map frame.
        residuals: ``(M,)`` metres from the aligned query path (one point per
            ``spacing``) to the trimmed map path.
        inlier_fraction: share of the registered points within the kernel scale.
    """

    name: str
    T_map_query: np.ndarray
    map_start: int
    query_start: int
    common_point: bool
    aligned: Trajectory
    residuals: np.ndarray
    inlier_fraction: float

    def summary(self) -> dict:
        """JSON-ready numbers: offset, trim indices, residual statistics in metres."""
        r = self.residuals
        return {
            "name": self.name,
            "T_map_query": [float(v) for v in self.T_map_query],
            "map_start": self.map_start,
            "query_start": self.query_start,
            "common_point": self.common_point,
            "residual_median_m": float(np.median(r)),
            "residual_p90_m": float(np.percentile(r, 90)),
            "residual_max_m": float(np.max(r)),
            "inlier_fraction": self.inlier_fraction,
        }


@dataclass(frozen=True)
class AlignmentSet:
    """A map traversal trimmed to the common point, and every query aligned to it."""

    map: Trajectory
    map_start: int
    alignments: list[Alignment]


def _finite(trajectory: Trajectory) -> np.ndarray:
    return np.flatnonzero(np.isfinite(trajectory.xy).all(axis=1))


def _stop_poses(trajectory: Trajectory, stops: np.ndarray) -> np.ndarray:
    mid = (stops[:, 0] + stops[:, 1] - 1) // 2
    return np.nan_to_num(trajectory.poses[mid], nan=0.0)


def coarse_offset(
    map_traj: Trajectory,
    query_traj: Trajectory,
    map_stops: np.ndarray,
    query_stops: np.ndarray,
    radius: float,
) -> np.ndarray:
    """``(3,)`` best ``T_map_query`` among the stop pairings (step 2 of the module doc)."""
    tree = cKDTree(map_traj.xy[_finite(map_traj)])
    q = query_traj.xy[resample_path(query_traj.xy, COARSE_SPACING)]
    fm, fq = _finite(map_traj)[0], _finite(query_traj)[0]
    start = np.nan_to_num(compose(map_traj.poses[fm], inverse(query_traj.poses[fq])), nan=0.0)
    candidates = [np.zeros(3), start]
    if len(map_stops) and len(query_stops):
        pm, pq = _stop_poses(map_traj, map_stops), _stop_poses(query_traj, query_stops)
        candidates.extend(compose(pm[:, None], inverse(pq)[None, :]).reshape(-1, 3))
    best, best_score = candidates[0], -1.0
    for T in candidates:
        dist, _ = tree.query(transform_points(T, q), distance_upper_bound=radius)
        score = float(np.mean(np.isfinite(dist)))
        if score > best_score:
            best, best_score = T, score
    logger.debug("%s: coarse offset %s scores %.2f", query_traj.name, best, best_score)
    return np.asarray(best, dtype=np.float64)


def align_traversals(
    map_traj: Trajectory,
    queries: SequenceABC[Trajectory],
    spacing: float = 2.0,
    scale: float = 5.0,
    stop_speed: float = 0.2,
    stop_duration_s: float = 2.0,
    stop_radius: float = 5.0,
) -> AlignmentSet:
    """Align each query traversal to the map and trim all to a common stationary point.

    Args:
        map_traj: the map (reference) traversal; its frame is the result's frame.
        queries: traversals of the same route.
        spacing: metres between the query points registered.
        scale: robust kernel scale of the registration, metres.
        stop_speed, stop_duration_s: what counts as stationary (m/s, s).
        stop_radius: how close two aligned stops must be to be one point, metres.
    """
    if not queries:
        raise DataError("align_traversals needs at least one query traversal")
    for t in (map_traj, *queries):
        if len(_finite(t)) < 2:
            raise DataError(f"{t.name}: fewer than two known positions, nothing to align")
    map_stops = stationary_segments(map_traj, stop_speed, stop_duration_s)
    target = densify_path(map_traj.xy, TARGET_SPACING)
    offsets, query_stops = [], []
    for q in queries:
        stops = stationary_segments(q, stop_speed, stop_duration_s)
        T0 = coarse_offset(map_traj, q, map_stops, stops, 2 * scale)
        points = q.xy[resample_path(q.xy, spacing)]
        reg = register_paths(points, target, T_init=T0, scale=scale)
        offsets.append(reg.T_target_source)
        query_stops.append(stops)
    map_start, starts = _common_point(
        map_traj, map_stops, queries, query_stops, offsets, stop_radius
    )
    trimmed_map = map_traj.subset(slice(map_start, None))
    tree = cKDTree(trimmed_map.xy[_finite(trimmed_map)])
    alignments = []
    for q, T, start in zip(queries, offsets, starts, strict=True):
        if start is None:
            logger.warning("%s: no stop at the common point; kept untrimmed", q.name)
        aligned = q.subset(slice(start or 0, None)).transformed(T)
        points = aligned.xy[resample_path(aligned.xy, spacing)]
        residuals, _ = tree.query(points, k=1)
        alignments.append(
            Alignment(
                name=q.name,
                T_map_query=T,
                map_start=map_start,
                query_start=start or 0,
                common_point=start is not None,
                aligned=aligned,
                residuals=residuals,
                inlier_fraction=float(np.mean(residuals <= scale)),
            )
        )
    return AlignmentSet(map=trimmed_map, map_start=map_start, alignments=alignments)


def _common_point(
    map_traj: Trajectory,
    map_stops: np.ndarray,
    queries: SequenceABC[Trajectory],
    query_stops: list[np.ndarray],
    offsets: list[np.ndarray],
    radius: float,
) -> tuple[int, list[int | None]]:
    """The map scan at the common stop and each query's scan there (None: no stop)."""
    if len(map_stops) == 0:
        logger.warning("%s: the map never stops; traversals are not trimmed", map_traj.name)
        return 0, [None] * len(queries)
    map_stops = map_stops[map_stops[:, 1] - 1 <= (1 - MIN_KEPT_FRACTION) * len(map_traj)]
    if len(map_stops) == 0:
        logger.warning("%s: no stop in the map's first half; not trimmed", map_traj.name)
        return 0, [None] * len(queries)
    map_xy = _stop_poses(map_traj, map_stops)[:, :2]
    # for each query, per map stop: the query's earliest stop within radius (or None)
    paired: list[list[int | None]] = []
    for q, stops, T in zip(queries, query_stops, offsets, strict=True):
        row: list[int | None] = [None] * len(map_stops)
        if len(stops):
            stops = stops[stops[:, 1] - 1 <= (1 - MIN_KEPT_FRACTION) * len(q)]
            q_xy = transform_points(T, _stop_poses(q, stops)[:, :2])
            near = np.hypot(*(map_xy[:, None, :] - q_xy[None, :, :]).transpose(2, 0, 1))
            for m in range(len(map_stops)):
                hits = np.flatnonzero(near[m] <= radius)
                row[m] = int(stops[hits[0], 1] - 1) if len(hits) else None
        paired.append(row)
    starts = map_stops[:, 1] - 1
    kept = [
        len(map_traj)
        - starts[m]
        + sum(
            len(q) - first_row
            for q, row in zip(queries, paired, strict=True)
            if (first_row := row[m]) is not None
        )
        for m in range(len(map_stops))
    ]
    best = int(np.argmax(kept))  # argmax keeps the earliest on ties
    return int(starts[best]), [row[best] for row in paired]


def write_alignment(
    result: AlignmentSet,
    out_dir: str | os.PathLike,
    sources: SequenceABC[str | os.PathLike] | None = None,
) -> Path:
    """Write an alignment's outputs into ``out_dir``; return the ``alignment.json`` path.

    ``alignment.json`` holds the offsets, trims and residuals, and per traversal the file
    of its poses (``poses``) and, given ``sources`` (the map's then each query's sequence
    path), its resolved ``path``; ``<name>_aligned.txt`` the KITTI poses of each trimmed
    traversal in the map frame (the map's included). Traversals that share a name (folders
    of the same name in different places) get ``<name>-2_aligned.txt``, ``-3``, ... in
    order, so none overwrites another.
    """
    out_dir = Path(out_dir)
    names = [result.map.name, *(a.name for a in result.alignments)]
    if sources is not None and len(sources) != len(names):
        raise DataError(f"write_alignment: {len(names)} traversals but {len(sources)} sources")
    files = [aligned_pose_path(out_dir, stem).name for stem in _unique(names)]
    write_kitti_poses(out_dir / files[0], result.map.poses)
    for a, file in zip(result.alignments, files[1:], strict=True):
        write_kitti_poses(out_dir / file, a.aligned.poses)
    paths = [None] * len(names) if sources is None else [str(Path(s).resolve()) for s in sources]
    return save_json(
        {
            "map": result.map.name,
            "map_start": result.map_start,
            "map_poses": files[0],
            "map_path": paths[0],
            "queries": [
                {**a.summary(), "poses": file, "path": path}
                for a, file, path in zip(result.alignments, files[1:], paths[1:], strict=True)
            ],
        },
        out_dir / "alignment.json",
    )


def _unique(names: SequenceABC[str]) -> list[str]:
    """``names`` with the second, third, ... of a name suffixed ``-2``, ``-3``, ...; a
    suffixed name never equals another name."""
    taken, out = set(names), []
    seen: dict[str, int] = {}
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        stem, k = name, seen[name]
        if k > 1:
            while f"{name}-{k}" in taken:
                k += 1
            stem = f"{name}-{k}"
            taken.add(stem)
        out.append(stem)
    return out


def aligned_pose_path(out_dir: str | os.PathLike, name: str) -> Path:
    """Where :func:`write_alignment` writes the aligned poses of the first traversal named
    ``name``."""
    return Path(out_dir) / f"{name}_aligned.txt"


def read_aligned_poses(
    alignment: str | os.PathLike,
    name: str,
    n_scans: int,
    source: str | os.PathLike | None = None,
) -> np.ndarray:
    """One pose per scan of traversal ``name`` in the map frame of an ``alignment.json``.

    Reads the traversal's aligned poses beside ``alignment.json`` and puts its rows at the
    scans from the traversal's trim start on (``map_start`` for the map, ``query_start``
    for a query); the scans before the common point, which the alignment dropped, get NaN.

    Args:
        alignment: the ``alignment.json`` written by ``lookaround align``.
        name: the traversal's name (its sequence folder's name).
        n_scans: scans in the traversal's sequence.
        source: the traversal's sequence path: picks it among traversals of the same name
            by the path the alignment recorded.
    Returns ``(n_scans, 3)`` float64 ``(x, y, yaw)``, metres and radians.
    """
    path = Path(alignment)
    try:
        summary = json.loads(path.read_text())
        entries = [
            (
                summary["map"],
                summary["map_start"],
                summary.get("map_poses"),
                summary.get("map_path"),
            )
        ]
        entries += [
            (q["name"], q["query_start"], q.get("poses"), q.get("path"))
            for q in summary["queries"]
        ]
    except FileNotFoundError:
        raise DataError(f"alignment file not found: {path}") from None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise DataError(f"{path} is not readable JSON: {error}") from None
    except (KeyError, TypeError) as error:
        raise DataError(f"{path} is not an alignment.json of lookaround align: {error}") from None
    found = [e for e in entries if e[0] == name]
    if not found:
        aligned = sorted({e[0] for e in entries})
        raise DataError(f"{path} has no traversal {name!r}; it aligned {aligned}")
    if len(found) > 1 and source is not None:
        found = [e for e in found if e[3] == str(Path(source).resolve())]
    if len(found) != 1:
        raise DataError(
            f"{path}: {len(found) or 'none'} of its traversals named {name!r} "
            + ("match the sequence path" if source is not None else "(pass the sequence path)")
        )
    _, start, file, _ = found[0]
    poses_file = (
        path.parent / file if isinstance(file, str) else aligned_pose_path(path.parent, name)
    )
    trimmed = read_kitti_poses(poses_file)
    if not isinstance(start, int) or start < 0 or len(trimmed) != n_scans - start:
        raise DataError(
            f"{poses_file}: {len(trimmed)} poses, but {name} has "
            f"{n_scans} scans and {path.name} starts it at scan {start!r}: was another "
            "sequence aligned under this name?"
        )
    poses = np.full((n_scans, 3), np.nan)
    poses[start:] = trimmed
    return poses
