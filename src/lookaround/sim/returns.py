"""Returns of the scene into range bins: the walls' (with the nearest wall's multipath
ghost), the point targets' (the ground's scatterers among them) and the rough ground's
continuum."""

from __future__ import annotations

import numba
import numpy as np

from lookaround.sim.rays import crossing, passing

# the compiler's fast-math licences that keep inf and nan meaning what they mean
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


@numba.njit(cache=True)
def add_wall_returns(power, ranges, strength, smear, resolution, ghost_gain):  # pragma: no cover
    """Wall returns (spread behind the hit over the footprint's range extent, the same
    energy however far) and the nearest wall's multipath ghost, evaluated only on the bins
    they reach."""
    n_az, n_bins = power.shape
    sigma = 0.7 * resolution
    for i in range(n_az):
        for k in range(ranges.shape[1]):
            r = ranges[i, k]
            if not r < n_bins * resolution or strength[i, k] <= 0:
                continue
            tail = max(smear[i, k], sigma)
            first = max(0, int((r - 3 * sigma) / resolution))
            last = min(n_bins, int((r + 3 * tail) / resolution) + 1)
            for b in range(first, last):
                delta = (b + 0.5) * resolution - r
                spread = sigma if delta < 0 else tail
                power[i, b] += strength[i, k] * sigma / tail * np.exp(-0.5 * (delta / spread) ** 2)
        r = ranges[i, 0]
        g = 2 * r
        if not g < n_bins * resolution:
            continue
        first = max(0, int((g - 3 * sigma) / resolution))
        last = min(n_bins, int((g + 3 * sigma) / resolution) + 1)
        for b in range(first, last):
            delta = (b + 0.5) * resolution - g
            power[i, b] += ghost_gain * 4 * strength[i, 0] * np.exp(-0.5 * (delta / sigma) ** 2)


# atan(z) = z P(z ** 2) on 0 <= z <= 1, least squares at Chebyshev nodes: within 7e-9 rad
_ATAN_COEFFICIENTS = (
    0.9999998712,
    -0.33332524,
    0.1998488469,
    -0.1415480604,
    0.104775392,
    -0.07194384542,
    0.03934541314,
    -0.01415234803,
    0.002398139012,
)


@numba.njit(cache=True, inline="always")
def atan2(y, x):  # pragma: no cover
    """``np.arctan2(y, x)`` within 7e-9 rad (radians, in [-pi, pi]): a polynomial on the
    octant, then the octant's symmetry; cheaper than numba's ``arctan2`` and vectorisable."""
    ax, ay = abs(x), abs(y)
    big, small = max(ax, ay), min(ax, ay)
    z = small / big if big > 0 else 0.0
    z2 = z * z
    c = _ATAN_COEFFICIENTS
    a = z * (
        c[0]
        + z2
        * (
            c[1]
            + z2
            * (
                c[2]
                + z2 * (c[3] + z2 * (c[4] + z2 * (c[5] + z2 * (c[6] + z2 * (c[7] + z2 * c[8])))))
            )
        )
    )
    if ay > ax:
        a = np.pi / 2 - a
    if x < 0:
        a = np.pi - a
    return -a if y < 0 else a


@numba.njit(cache=True, fastmath=_FAST)
def add_ground_continuum(
    power, ranges, which, transmission, clearance, sigma0, resolution, height, edge_range
):  # pragma: no cover
    """The rough ground's continuum, added to ``power`` ``(n_az, n_bins)``: each bin of
    each row gets ``sigma0`` (cross-section per square metre at normal incidence) times
    its cell's ground area ``r * (2 pi / n_az) * resolution`` at its range ``r``, as the
    ground's scatterers of :func:`splat_points` are seen: times the sine of the grazing
    angle ``height / sqrt(height ** 2 + r ** 2)``, the elevation pattern
    ``1 / (1 + (edge_range / r) ** 4)`` and what passes each of the row's walls nearer
    than ``r`` (``which`` ``(n_az, K)`` indices into ``transmission`` and ``clearance``,
    at ``ranges``): all of the beam where the ray down to the ground clears the wall's
    top (a car nearer than ``clearance / height`` of ``r``), its ``transmission``
    otherwise."""
    n_az, n_bins = power.shape
    cell = 2 * np.pi / n_az * resolution
    seen = np.empty(n_bins)  # each bin's return with nothing in front
    for b in range(n_bins):
        r = (b + 0.5) * resolution
        below = edge_range / r
        below *= below
        grazing = height / np.sqrt(height * height + r * r)
        seen[b] = sigma0 * r * cell * grazing / (1 + below * below)
    through = np.empty(n_bins)
    for i in range(n_az):
        through[:] = 1.0
        for k in range(which.shape[1]):
            s = which[i, k]
            if s < 0:
                continue
            # hidden: the bins beyond the wall whose ray down passes below its top
            first = max(0, int(np.ceil(ranges[i, k] / resolution - 0.5)))
            if (first + 0.5) * resolution <= ranges[i, k]:
                first += 1
            last = n_bins
            if clearance[s] > 0:  # a car: the rays down to the ground beyond r * c / h pass
                reach = ranges[i, k] * height / clearance[s] / resolution - 0.5
                if reach < n_bins:
                    last = int(np.floor(reach)) + 1
            for b in range(first, last):
                through[b] *= transmission[s]
        for b in range(n_bins):
            power[i, b] += seen[b] * through[b]


@numba.njit(cache=True, fastmath=_FAST)
def splat_points(
    power,
    origins,
    yaw,
    ids,
    points,
    rcs,
    first_ground,
    ranges,
    which,
    segments,
    transmission,
    clearance,
    point_heights,
    resolution,
    height,
    edge_range,
):  # pragma: no cover
    """Point targets ``points[ids]``, weakened by the walls in front of them. Each point's
    power goes to the bin of its range, in the row of its azimuth seen from the middle
    pose (heading ``yaw``), its range from that row's pose; it is weakened by what passes
    each of that row's walls in front of it (``which`` ``(n_az, K)`` indices into
    ``segments``, at ``ranges``, from :func:`lookaround.sim.rays.wall_hits`;
    :func:`lookaround.sim.rays.passing` of their ``transmission`` and ``clearance``, the
    metres their top lies below the antenna): a point lower than the antenna
    (``point_heights``, metres) is seen along its one ray, which passes a wall in full
    where it clears the wall's top and its ``transmission`` otherwise; a taller one by the
    fan beam above the wall's top. Whether a wall lies in front of a point is
    decided on the line of sight to the point, not on the row's beam axis: at grazing
    incidence the axis meets a wall metres nearer or farther than the point's own bearing
    does, half an azimuth step away. Points from ``first_ground`` on lie on the ground,
    spread thin and weak: for them the beam axis decides, the one ray down to the point
    passes a wall in full where it clears the wall's top (a car nearer than ``clearance /
    height`` of the point's range) and its ``transmission`` otherwise, and they return
    ``rcs`` times the sine of their grazing angle, ``height / sqrt(height ** 2 + r ** 2)``
    (rough ground: constant gamma), times the elevation pattern's
    ``1 / (1 + (edge_range / r) ** 4)``: the ground nearer than ``edge_range`` metres lies
    below the fan beam's lower half-power edge."""
    n_az, n_bins = power.shape
    mid = n_az // 2
    cx, cy = origins[mid, 0], origins[mid, 1]
    # no row's pose lies farther than `moved` from the middle one: points beyond `reach`
    # of it lie beyond the last bin of every row
    moved = 0.0
    for i in range(n_az):
        moved = max(moved, np.hypot(origins[i, 0] - cx, origins[i, 1] - cy))
    reach = n_bins * resolution + moved
    # per row and wall, for the ground: its transmission, and where the ray down to a
    # ground point at r clears its top (``drop >= r * clear`` hides the point)
    n_walls = which.shape[1]
    passes = np.ones((n_az, n_walls))
    drop = np.zeros((n_az, n_walls))
    clear = np.zeros((n_az, n_walls))
    for i in range(n_az):
        for k in range(n_walls):
            s = which[i, k]
            if s >= 0:
                passes[i, k] = transmission[s]
                drop[i, k] = ranges[i, k] * height
                clear[i, k] = clearance[s]
    tan_edge = height / edge_range
    turn = 2 * np.pi
    # those within reach (about two thirds of a square of index cells), gathered first
    # and in their order, so that the bearings' loop vectorises
    m = len(ids)
    kept = np.empty(m, dtype=np.int64)
    xs, ys = np.empty(m), np.empty(m)
    n_kept = 0
    for n in range(m):
        x, y = points[ids[n], 0] - cx, points[ids[n], 1] - cy
        if x * x + y * y <= reach * reach:
            kept[n_kept], xs[n_kept], ys[n_kept] = ids[n], x, y
            n_kept += 1
    bearing = np.empty(n_kept)
    for n in range(n_kept):
        bearing[n] = atan2(ys[n], xs[n])
    for n in range(n_kept):
        p = kept[n]
        azimuth = yaw - bearing[n]
        azimuth -= turn * np.floor(azimuth / turn)
        i = int(np.floor(azimuth / turn * n_az + 0.5))
        if i == n_az:
            i = 0
        dx, dy = points[p, 0] - origins[i, 0], points[p, 1] - origins[i, 1]
        r = np.sqrt(dx * dx + dy * dy)
        b = int(r / resolution)
        if b >= n_bins or r <= 0.5:
            continue
        if p >= first_ground:
            through = 1.0  # past the walls nearer than the point along the row
            for k in range(n_walls):
                # the ray down to the point clears a car's roof only when the car is near
                if ranges[i, k] < r and drop[i, k] >= r * clear[i, k]:
                    through *= passes[i, k]
            below = edge_range / r
            below *= below
            seen = through * (height / np.sqrt(height * height + r * r)) / (1.0 + below * below)
        else:
            seen = 1.0
            low = height - point_heights[p]  # > 0: the ray to the point descends
            for k in range(n_walls):
                s = which[i, k]
                if s < 0:
                    break
                ax, ay = segments[s, 0, 0], segments[s, 0, 1]
                ex, ey = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
                # t along the line of sight (1 at the point), u along the wall
                t, u = crossing(origins[i, 0], origins[i, 1], dx, dy, ax, ay, ex, ey)
                if 0.0 <= u <= 1.0 and 0.0 < t * r < r - 0.02:  # > 2 cm in front of it
                    if low <= 0.0:  # a tall target: the beam above the wall's top
                        seen *= passing(transmission[s], clearance[s], t * r, tan_edge)
                    elif low * t >= clearance[s]:  # the one ray meets the wall below its top
                        seen *= transmission[s]
        power[i, b] += rcs[p] * seen
