"""Planar geometry: positions, ground-truth distances between traversals.

Positions are ``(N, 2)`` metres in one world frame; ``(N, 3)`` SE(2) poses ``(x, y, yaw)``
are accepted wherever positions are and their yaw is ignored.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lookaround.errors import InputError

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


def distance_matrix(map_xy: np.ndarray, query_xy: np.ndarray) -> np.ndarray:
    """``(n_map, n_query)`` float64 Euclidean distances between positions, in metres."""
    a = check_positions(map_xy, "map_xy")
    b = check_positions(query_xy, "query_xy")
    out = np.empty((len(a), len(b)))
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
