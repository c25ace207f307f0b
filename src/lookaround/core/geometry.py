"""Planar geometry: SE(2) poses, odometry chaining, path registration, ground-truth distances.

Positions are ``(N, 2)`` metres in one world frame; ``(N, 3)`` SE(2) poses ``(x, y, yaw)``
are accepted wherever positions are and their yaw is ignored.

SE(2) poses are arrays ``(..., 3)`` of ``(x, y, yaw)``: metres and radians, right-handed
(x forward, y left, yaw counter-clockwise seen from above). ``T_a_b`` maps points from frame
``b`` into frame ``a``; ``compose(T_a_b, T_b_c) == T_a_c``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from lookaround.core.errors import InputError

_BLOCK_ROWS = 2048  # map rows per block of a distance computation


def check_positions(xy: np.ndarray, name: str) -> np.ndarray:
    """Return the ``(N, 2)`` float64 positions of ``xy`` (N x 2 or N x 3), or raise."""
    arr = np.asarray(xy, dtype=np.float64) if np.asarray(xy).dtype != object else None
    if arr is None or arr.ndim != 2 or arr.shape[1] not in (2, 3):
        shape = None if arr is None else arr.shape
        raise InputError(f"{name} must be (N, 2) positions or (N, 3) poses, got shape {shape}")
    if len(arr) == 0:
        raise InputError(f"{name} is empty: the trajectory has no poses")
    xy = arr[:, :2]
    finite = np.isfinite(xy).all(axis=1)
    if not finite.all():
        first = int(np.argmin(finite))
        raise InputError(f"{name} has NaN or inf positions (first at row {first})")
    return np.ascontiguousarray(xy)


def distance_matrix(
    map_xy: np.ndarray, query_xy: np.ndarray, dtype: type = np.float64
) -> np.ndarray:
    """``(n_map, n_query)`` Euclidean distances between positions, in metres.

    Computed in blocks of map rows, so the temporaries stay small; ``dtype=np.float32``
    halves the output (9000 x 9000 float32 is 324 MB).
    """
    a = check_positions(map_xy, "map_xy")
    b = check_positions(query_xy, "query_xy")
    out: np.ndarray = np.empty((len(a), len(b)), dtype=dtype)
    for top in range(0, len(a), _BLOCK_ROWS):
        block = a[top : top + _BLOCK_ROWS]
        dx = block[:, 0, None] - b[None, :, 0]
        dy = block[:, 1, None] - b[None, :, 1]
        out[top : top + len(block)] = np.hypot(dx, dy)
    return out


def within_radius(map_xy: np.ndarray, query_xy: np.ndarray, radius: float) -> np.ndarray:
    """``(n_map, n_query)`` bool: map and query positions at most ``radius`` metres apart."""
    radius = check_radius(radius)
    return distance_matrix(map_xy, query_xy) <= radius


def nearest_distance(map_xy: np.ndarray, query_xy: np.ndarray) -> np.ndarray:
    """``(n_query,)`` distance from each query position to the closest map position."""
    a = check_positions(map_xy, "map_xy")
    b = check_positions(query_xy, "query_xy")
    distance, _ = cKDTree(a).query(b, k=1)
    return distance


def check_radius(radius: float) -> float:
    """Return ``radius`` as a float > 0, or raise."""
    if not (np.isfinite(radius) and radius > 0):
        raise InputError(f"radius must be a finite distance > 0 metres, got {radius}")
    return float(radius)


# --- SE(2) -------------------------------------------------------------------------------


def check_poses(poses: np.ndarray, name: str) -> np.ndarray:
    """Return ``poses`` as a float64 ``(..., 3)`` array of ``(x, y, yaw)``, or raise."""
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise InputError(f"{name} must be SE(2) poses (..., 3) of (x, y, yaw), got {arr.shape}")
    return arr


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``[-pi, pi)`` radians."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def compose(T_a_b: np.ndarray, T_b_c: np.ndarray) -> np.ndarray:
    """``T_a_c = T_a_b * T_b_c`` for SE(2) poses ``(..., 3)``; broadcasts like numpy."""
    ab = check_poses(T_a_b, "T_a_b")
    bc = check_poses(T_b_c, "T_b_c")
    c, s = np.cos(ab[..., 2]), np.sin(ab[..., 2])
    x = ab[..., 0] + c * bc[..., 0] - s * bc[..., 1]
    y = ab[..., 1] + s * bc[..., 0] + c * bc[..., 1]
    return np.stack([x, y, wrap_angle(ab[..., 2] + bc[..., 2])], axis=-1)


def inverse(T_a_b: np.ndarray) -> np.ndarray:
    """``T_b_a`` for SE(2) poses ``(..., 3)``."""
    ab = check_poses(T_a_b, "T_a_b")
    c, s = np.cos(ab[..., 2]), np.sin(ab[..., 2])
    x = -(c * ab[..., 0] + s * ab[..., 1])
    y = s * ab[..., 0] - c * ab[..., 1]
    return np.stack([x, y, wrap_angle(-ab[..., 2])], axis=-1)


def transform_points(T_a_b: np.ndarray, xy_b: np.ndarray) -> np.ndarray:
    """Points ``(N, 2)`` in frame b mapped into frame a by one pose ``T_a_b`` ``(3,)``."""
    ab = check_poses(T_a_b, "T_a_b").reshape(3)
    xy = np.asarray(xy_b, dtype=np.float64)[..., :2]
    c, s = np.cos(ab[2]), np.sin(ab[2])
    return np.stack(
        [ab[0] + c * xy[..., 0] - s * xy[..., 1], ab[1] + s * xy[..., 0] + c * xy[..., 1]],
        axis=-1,
    )


def chain_odometry(T_prev_next: np.ndarray, T_world_first: np.ndarray | None = None) -> np.ndarray:
    """Chain relative motions ``(N, 3)`` (each ``T_{k-1}_k``) into ``(N + 1, 3)`` poses.

    Pose 0 is ``T_world_first`` (identity by default) and pose ``k`` is
    ``T_world_first * T_0_1 * ... * T_{k-1}_k``, computed in closed form (cumulative yaw,
    cumulative rotated steps) rather than by N sequential products.
    """
    rel = check_poses(T_prev_next, "T_prev_next")
    if rel.ndim != 2:
        raise InputError(f"T_prev_next must be (N, 3) relative motions, got {rel.shape}")
    start = np.zeros(3) if T_world_first is None else check_poses(T_world_first, "T_world_first")
    yaw = start[2] + np.concatenate([[0.0], np.cumsum(rel[:, 2])])
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    steps = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], axis=-1)
    xy = start[:2] + np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    return np.column_stack([xy, wrap_angle(yaw)])


def relative_motions(poses: np.ndarray) -> np.ndarray:
    """``(N - 1, 3)`` motions ``T_{k-1}_k`` between consecutive poses ``(N, 3)``."""
    p = check_poses(poses, "poses")
    return compose(inverse(p[:-1]), p[1:])


def path_length(xy: np.ndarray) -> float:
    """Length in metres of the polyline through ``(N, 2|3)`` positions, skipping NaN steps."""
    arr = np.asarray(xy, dtype=np.float64)[:, :2]
    steps = np.hypot(*np.diff(arr, axis=0).T) if len(arr) > 1 else np.zeros(0)
    return float(np.nansum(steps))


def arc_length(xy: np.ndarray) -> np.ndarray:
    """``(N,)`` metres travelled along ``(N, 2|3)`` positions from the first one; a step to
    or from an unknown (NaN) position counts 0, and unknown rows get NaN."""
    arr = np.asarray(xy, dtype=np.float64)[:, :2]
    steps = np.hypot(*np.diff(arr, axis=0).T) if len(arr) > 1 else np.zeros(0)
    along = np.concatenate([[0.0], np.cumsum(np.nan_to_num(steps))])
    along[~np.isfinite(arr).all(axis=1)] = np.nan
    return along


def travel_headings(xy: np.ndarray, baseline: float = 2.0) -> np.ndarray:
    """``(N,)`` direction of travel in radians (``atan2`` of the displacement, the world
    frame) at each of ``(N, 2|3)`` positions in driving order.

    The direction at arc length ``s`` is that of the chord between the path's points at
    ``s - baseline`` and ``s + baseline`` metres (clipped to the path's ends), so a
    stationary row takes the direction of the motion around it and lateral jitter
    shorter than the baseline is smoothed out. Unknown rows, and every row of a path
    shorter than ``baseline``, get NaN.
    """
    arr = np.asarray(xy, dtype=np.float64)[:, :2]
    if not (math.isfinite(baseline) and baseline > 0):
        raise InputError(f"baseline must be a finite number of metres > 0, got {baseline}")
    out = np.full(len(arr), np.nan)
    known = np.flatnonzero(np.isfinite(arr).all(axis=1))
    if len(known) < 2:
        return out
    along = arc_length(arr[known])
    if along[-1] < baseline:
        return out
    moving = np.concatenate([[True], np.diff(along) > 0])  # strictly increasing for interp
    s, path = along[moving], arr[known][moving]
    lo = np.clip(along - baseline, 0.0, s[-1])
    hi = np.clip(along + baseline, 0.0, s[-1])
    dx = np.interp(hi, s, path[:, 0]) - np.interp(lo, s, path[:, 0])
    dy = np.interp(hi, s, path[:, 1]) - np.interp(lo, s, path[:, 1])
    out[known] = np.arctan2(dy, dx)
    return out


def resample_path(xy: np.ndarray, spacing: float) -> np.ndarray:
    """Indices ``(M,)`` of positions ``(N, 2|3)`` at least ``spacing`` metres apart along the
    path, so that stops and slow stretches do not dominate a registration."""
    arr = np.asarray(xy, dtype=np.float64)[:, :2]
    steps = np.hypot(*np.diff(arr, axis=0).T) if len(arr) > 1 else np.zeros(0)
    along = np.concatenate([[0.0], np.cumsum(np.nan_to_num(steps))])
    keep = np.concatenate([[True], np.diff(np.floor(along / check_radius(spacing))) > 0])
    return np.flatnonzero(keep & np.isfinite(arr).all(axis=1))


def densify_path(xy: np.ndarray, spacing: float) -> np.ndarray:
    """``(M, 2)`` points along the polyline through ``(N, 2|3)`` positions, at most
    ``spacing`` metres apart (vertices kept, long steps split); NaN positions dropped."""
    arr = np.asarray(xy, dtype=np.float64)[:, :2]
    arr = arr[np.isfinite(arr).all(axis=1)]
    if len(arr) < 2:
        return arr.copy()
    steps = np.diff(arr, axis=0)
    pieces = np.maximum(1, np.ceil(np.hypot(*steps.T) / check_radius(spacing))).astype(int)
    seg = np.repeat(np.arange(len(steps)), pieces)
    frac = np.arange(len(seg)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    points = arr[seg] + steps[seg] * (frac / pieces[seg])[:, None]
    return np.concatenate([points, arr[-1:]])


def even_path(xy: np.ndarray, step: float) -> np.ndarray:
    """``(M, 2)`` points about ``step`` metres apart (at most ``step``) along the polyline
    through ``(N, 2|3)`` positions in metres: stops and repeated points collapse
    (:func:`resample_path`), long gaps are filled (:func:`densify_path`); NaN positions
    are dropped."""
    return densify_path(xy[resample_path(xy, step)], step)


@dataclass(frozen=True)
class Registration:
    """Result of :func:`register_paths`.

    Attributes:
        T_target_source: ``(3,)`` SE(2) pose mapping source points onto the target.
        residuals: ``(M,)`` metres from each transformed source point to the target path.
        inlier_fraction: share of residuals within the kernel scale.
        iterations: ICP iterations run.
    """

    T_target_source: np.ndarray
    residuals: np.ndarray
    inlier_fraction: float
    iterations: int


def _point_to_line_step(
    moved: np.ndarray, closest: np.ndarray, normals: np.ndarray, w: np.ndarray
) -> np.ndarray:
    """SE(2) ``(3,)`` update minimising ``sum w (n . (T p - q))^2``, linearised in yaw."""
    centre = w @ moved / w.sum()
    a = moved - centre
    residual = np.einsum("ij,ij->i", normals, moved - closest)
    jac = np.column_stack([normals, normals[:, 1] * a[:, 0] - normals[:, 0] * a[:, 1]])
    lhs = jac.T @ (jac * w[:, None]) + 1e-9 * np.eye(3)  # damped: straight paths
    dx, dy, dyaw = np.linalg.solve(lhs, -(jac.T @ (w * residual)))
    c, s = np.cos(dyaw), np.sin(dyaw)
    rotated = np.array([c * centre[0] - s * centre[1], s * centre[0] + c * centre[1]])
    t = centre + np.array([dx, dy]) - rotated
    return np.array([t[0], t[1], dyaw])


def _path_normals(path: np.ndarray) -> np.ndarray:
    """Unit normals ``(N, 2)`` of an ordered polyline (from its neighbouring points)."""
    tangent = np.gradient(path, axis=0) if len(path) > 1 else np.array([[1.0, 0.0]])
    norm = np.hypot(*tangent.T)
    tangent = np.where(norm[:, None] > 0, tangent / np.maximum(norm, 1e-12)[:, None], [1, 0])
    return np.column_stack([-tangent[:, 1], tangent[:, 0]])


def register_paths(
    source_xy: np.ndarray,
    target_xy: np.ndarray,
    T_init: np.ndarray | None = None,
    scale: float = 5.0,
    max_iterations: int = 200,
    tolerance: float = 1e-4,
) -> Registration:
    """Robust point-to-line ICP in SE(2): align source positions onto a target path.

    Each iteration pairs every source point with its nearest target point (scipy cKDTree)
    and solves a weighted least-squares problem for the distances along the target path's
    normal there, with Cauchy weights ``1 / (1 + (r / s)^2)`` of the point distances ``r``,
    so stretches that one path drove and the other did not barely pull. The kernel scale
    ``s`` starts at the initial median residual (if larger than ``scale``) and halves each
    time the estimate settles, down to ``scale``: a coarse start does not lock in a wrong
    local minimum. Settled means the update moves no point by more than ``tolerance`` m.

    Args:
        source_xy: ``(M, 2|3)`` source positions, metres (subsample them first).
        target_xy: ``(N, 2|3)`` the target path in driving order, metres, densely sampled
            (see :func:`densify_path`); its local direction gives the normals.
        T_init: ``(3,)`` initial guess of ``T_target_source``; identity by default.
        scale: final robust kernel scale, metres.
        max_iterations: ICP iterations at most, over all scales.
    """
    src = check_positions(source_xy, "source_xy")
    target = check_positions(target_xy, "target_xy")
    tree = cKDTree(target)
    normals = _path_normals(target)
    scale = check_radius(scale)
    T = np.zeros(3) if T_init is None else check_poses(T_init, "T_init").reshape(3).copy()
    extent = float(np.max(np.abs(src - src.mean(axis=0))))
    current = max(scale, float(np.median(tree.query(transform_points(T, src), k=1)[0])))
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        moved = transform_points(T, src)
        dist, idx = tree.query(moved, k=1)
        weights = 1.0 / (1.0 + (dist / current) ** 2)
        delta = _point_to_line_step(moved, target[idx], normals[idx], weights)
        T = compose(delta, T)
        if np.hypot(delta[0], delta[1]) + abs(delta[2]) * extent < tolerance:
            if current <= scale:
                break
            current = max(scale, current / 2)
    residuals, _ = tree.query(transform_points(T, src), k=1)
    return Registration(
        T_target_source=T,
        residuals=residuals,
        inlier_fraction=float(np.mean(residuals <= scale)) if len(residuals) else 0.0,
        iterations=iterations,
    )
