"""Ray casting: which walls each azimuth's beam meets (nearest first, each seen through
the ones in front), what each returns to it, and what the nearest facade shows mirrored."""

from __future__ import annotations

import numba
import numpy as np

from lookaround.sim.radar_config import RadarConfig

MAX_HITS = 4  # walls along a beam that are seen (each behind the ones in front)


def wall_hits(
    origins: np.ndarray,
    directions: np.ndarray,
    segments: np.ndarray,
    reflectivity: np.ndarray,
    lobes: np.ndarray,
    transmission: np.ndarray,
    clearance: np.ndarray,
    keys: np.ndarray,
    config: RadarConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per azimuth the ``MAX_HITS`` nearest walls along the beam, nearest first, each seen
    through those in front of it (:func:`passing`; ``transmission`` and ``clearance``
    ``(S,)`` per wall); ``lobes`` ``(S,)``: 0 for a rough wall, else the sd (radians) of a
    smooth panel's specular lobe (:func:`_wall_seen`).

    Returns:
        ``ranges`` ``(n, K)`` metres (inf where fewer walls), ``strength`` ``(n, K)`` of
        each wall's return as seen (after the walls in front of it), ``smear`` ``(n, K)``
        range extent of the beam's footprint on it (metres), and ``which`` ``(n, K)`` the
        indices of those walls into ``segments`` (-1 where fewer).
    """
    n = len(origins)
    if len(segments) == 0:
        return (
            np.full((n, MAX_HITS), np.inf),
            np.zeros((n, MAX_HITS)),
            np.zeros((n, MAX_HITS)),
            np.full((n, MAX_HITS), -1, dtype=np.int64),
        )
    first, count = candidate_rays(origins, directions, segments)
    return cast_rays(
        origins,
        directions,
        segments,
        reflectivity,
        lobes,
        transmission,
        clearance,
        keys,
        first,
        count,
        np.tan(config.ground_beam_edge),
        config.beam_width,
        config.wall_glint_cell,
        config.wall_glint_sigma,
        MAX_HITS,
    )


def mirror_hits(
    origins: np.ndarray,
    directions: np.ndarray,
    segments: np.ndarray,
    reflectivity: np.ndarray,
    lobes: np.ndarray,
    keys: np.ndarray,
    first_range: np.ndarray,
    nearest: np.ndarray,
    config: RadarConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns seen in the mirror of each azimuth's nearest wall (facades reflect part of
    the beam specularly): the reflected beam's first wall within ``mirror_reach``, seen
    at the range of the whole path (``(n, 1)`` ranges, strengths, smears as
    :func:`wall_hits`), ``mirror_gain`` times the mirror's reflectivity weaker than if
    seen directly. Only walls within ``2 mirror_reach`` of the sweep are searched."""
    centre = origins.mean(axis=0)
    reach = config.mirror_reach
    near = np.linalg.norm(segments.mean(axis=1) - centre, axis=1) < 2 * reach + 10.0
    subset = np.flatnonzero(near)
    local = np.full(len(segments), -1, dtype=np.int64)
    local[subset] = np.arange(len(subset))
    mirror = np.where(nearest >= 0, local[np.maximum(nearest, 0)], -1)
    mirror[~(first_range < reach)] = -1
    return _cast_mirrored(
        origins,
        directions,
        np.ascontiguousarray(segments[subset]),
        reflectivity[subset],
        lobes[subset],
        keys[subset],
        first_range,
        mirror,
        config.mirror_gain,
        reach,
        config.beam_width,
        config.wall_glint_cell,
        config.wall_glint_sigma,
    )


@numba.njit(cache=True)
def _cast_mirrored(
    origins,
    directions,
    segments,
    reflectivity,
    lobes,
    keys,
    first_range,
    mirror,
    gain,
    reach,
    beam_width,
    glint_cell,
    glint_sigma,
):  # pragma: no cover
    n = origins.shape[0]
    ranges = np.full((n, 1), np.inf)
    strength = np.zeros((n, 1))
    smear = np.zeros((n, 1))
    for i in range(n):
        m = mirror[i]
        if m < 0:
            continue
        dx, dy = directions[i, 0], directions[i, 1]
        px = origins[i, 0] + first_range[i] * dx
        py = origins[i, 1] + first_range[i] * dy
        ex, ey = segments[m, 1, 0] - segments[m, 0, 0], segments[m, 1, 1] - segments[m, 0, 1]
        length = np.sqrt(ex * ex + ey * ey)
        nx, ny = -ey / length, ex / length
        dot = dx * nx + dy * ny
        rx, ry = dx - 2 * dot * nx, dy - 2 * dot * ny  # the reflected beam
        best, hit, where = reach, -1, 0.0
        for s in range(segments.shape[0]):
            if s == m:
                continue
            ax, ay = segments[s, 0, 0], segments[s, 0, 1]
            fx, fy = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
            t, u = crossing(px, py, rx, ry, ax, ay, fx, fy)
            if 0.3 < t < best and 0.0 <= u <= 1.0:
                best, hit, where = t, s, u
        if hit < 0:
            continue
        ranges[i, 0] = first_range[i] + best
        seen, smear[i, 0] = _wall_seen(
            segments,
            reflectivity,
            lobes,
            keys,
            hit,
            where,
            rx,
            ry,
            ranges[i, 0],
            beam_width,
            glint_cell,
            glint_sigma,
        )
        strength[i, 0] = gain * reflectivity[m] * seen
    return ranges, strength, smear


def candidate_rays(
    origins: np.ndarray, directions: np.ndarray, segments: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The azimuths whose beam can meet each of the ``(S, 2, 2)`` segments: the
    ``count`` ``(S,)`` rows from ``first`` ``(S,)`` on (modulo ``n_azimuths``).

    Seen from the poses' centre, a segment at distance ``rho`` spans an arc of directions;
    a beam from a pose at most ``spread`` from the centre meets it only within
    ``arcsin(spread / rho)`` of that arc. Beam directions fall by one azimuth step per row
    (plus the sweep's turn), so the arc maps to a run of rows. Segments within ``spread``
    (+ 0.5 m) of the centre may be met by any beam."""
    n = len(origins)
    step = 2 * np.pi / n
    centre = origins.mean(axis=0)
    spread = float(np.linalg.norm(origins - centre, axis=1).max())
    heading = np.arctan2(directions[:, 1], directions[:, 0])  # beam direction of each row
    # each row's direction against the ideal sweep heading[0] - i * step (the sweep's turn)
    drift = np.angle(np.exp(1j * (heading - heading[0] + step * np.arange(n))))
    a, b = segments[:, 0] - centre, segments[:, 1] - centre
    theta_a, theta_b = np.arctan2(a[:, 1], a[:, 0]), np.arctan2(b[:, 1], b[:, 0])
    arc = np.angle(np.exp(1j * (theta_b - theta_a)))  # signed, |arc| < pi
    low = theta_a + np.minimum(arc, 0.0)
    e = b - a
    u = np.clip(-np.sum(a * e, axis=1) / np.maximum(np.sum(e * e, axis=1), 1e-12), 0.0, 1.0)
    rho = np.linalg.norm(a + u[:, None] * e, axis=1)
    margin = np.arcsin(np.minimum(spread / np.maximum(rho, 1e-9), 1.0))
    margin += np.abs(drift).max() + step
    # rows i with heading[0] - i * step in [low - margin, low + |arc| + margin]
    start = np.floor((heading[0] - (low + np.abs(arc) + margin)) / step).astype(np.int64)
    stop = np.ceil((heading[0] - (low - margin)) / step).astype(np.int64)
    count = np.minimum(stop - start + 1, n)
    count[rho <= spread + 0.5] = n
    return np.mod(start, n), count


@numba.njit(cache=True, inline="always")
def crossing(ox, oy, dx, dy, ax, ay, ex, ey):  # pragma: no cover
    """Where the line ``(ox, oy) + t (dx, dy)`` meets the segment ``(ax, ay) + u (ex, ey)``:
    ``(t, u)``, or ``(inf, -1)`` when they are parallel."""
    denom = dx * ey - dy * ex
    if abs(denom) < 1e-12:
        return np.inf, -1.0
    wx, wy = ax - ox, ay - oy
    return (wx * ey - wy * ex) / denom, (wx * dy - wy * dx) / denom


@numba.njit(cache=True, inline="always")
def passing(transmission, clearance, distance, tan_edge):  # pragma: no cover
    """Two-way share of the beam's power that gets past a wall ``distance`` metres away
    to what stands behind it: its ``transmission`` (through it, through gaps), or, where
    its top lies ``clearance`` metres below the antenna (a car's roof; negative or -inf
    for a building), the share of the fan beam that passes over it, if that is more.

    The fan beam's two-way elevation pattern is taken symmetric about the horizon,
    ``1 / (1 + (e / e0)^4)`` at a small elevation ``e`` off it (``e0`` its half-power
    edge, ``tan_edge = tan e0``: the law by which the ground is lit, :func:`splat_points`
    of :mod:`lookaround.sim.returns`), and a tall target behind the wall sees the rays
    that descend less steeply than the roof line, ``atan(clearance / distance)``: their
    share ``G(u) = 1/2 + (sqrt 2 / pi) F(u)``, ``u = clearance / (distance tan_edge)``,
    ``F(u) = int_0^u dx / (1 + x^4)``. At 2.5 degrees and 0.5 m: 0.99 at 5 m, 0.92 at
    10 m, 0.75 at 20 m, 0.63 at 40 m, tending to 1/2 (the rays above the horizon) far away."""
    if clearance <= 0.0:
        return transmission
    u = clearance / (max(distance, 1e-6) * tan_edge)
    r2 = np.sqrt(2.0)
    f = np.log((u * u + r2 * u + 1.0) / (u * u - r2 * u + 1.0)) / (4.0 * r2) + (
        np.arctan(r2 * u + 1.0) + np.arctan(r2 * u - 1.0)
    ) / (2.0 * r2)
    return max(transmission, 0.5 + r2 / np.pi * f)


@numba.njit(cache=True)
def facade_glint(key, cell, sigma):  # pragma: no cover
    """Log-normal factor (mean 1, log-spread ``sigma``) fixed to wall ``key``'s ``cell``:
    a wall's facade detail is the same whenever it is seen."""
    z = np.uint64(key) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(cell + 0x632BE59BD9B4E019)
    normals = np.empty(2)
    for k in range(2):
        z = z + np.uint64(0x9E3779B97F4A7C15)
        x = z
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
        normals[k] = (float(x >> np.uint64(11)) + 0.5) / 9007199254740992.0
    gauss = np.sqrt(-2.0 * np.log(normals[0])) * np.cos(2 * np.pi * normals[1])
    return np.exp(sigma * gauss - 0.5 * sigma * sigma)


@numba.njit(cache=True)
def cast_rays(
    origins,
    directions,
    segments,
    reflectivity,
    lobes,
    transmission,
    clearance,
    keys,
    first,
    count,
    tan_edge,
    beam_width,
    glint_cell,
    glint_sigma,
    max_hits,
):  # pragma: no cover
    n = origins.shape[0]
    ranges = np.full((n, max_hits), np.inf)
    strength = np.zeros((n, max_hits))
    smear = np.zeros((n, max_hits))
    which = np.zeros((n, max_hits), dtype=np.int64)
    where = np.zeros((n, max_hits))
    hits = np.zeros(n, dtype=np.int64)
    for s in range(segments.shape[0]):
        ax, ay = segments[s, 0, 0], segments[s, 0, 1]
        ex, ey = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
        for c in range(count[s]):
            i = (first[s] + c) % n
            dx, dy = directions[i, 0], directions[i, 1]
            t, u = crossing(origins[i, 0], origins[i, 1], dx, dy, ax, ay, ex, ey)
            if not (0.5 < t and 0.0 <= u <= 1.0):
                continue
            found = hits[i]
            if found == max_hits and t >= ranges[i, max_hits - 1]:
                continue
            # insertion into the sorted list of the nearest hits
            k = min(found, max_hits - 1)
            while k > 0 and ranges[i, k - 1] > t:
                ranges[i, k] = ranges[i, k - 1]
                which[i, k] = which[i, k - 1]
                where[i, k] = where[i, k - 1]
                k -= 1
            ranges[i, k] = t
            which[i, k] = s
            where[i, k] = u
            hits[i] = min(found + 1, max_hits)
    for i in range(n):
        dx, dy = directions[i, 0], directions[i, 1]
        found = hits[i]
        through = 1.0  # two-way share of the power that gets past the walls in front
        for k in range(found):
            seg = which[i, k]
            seen, smear[i, k] = _wall_seen(
                segments,
                reflectivity,
                lobes,
                keys,
                seg,
                where[i, k],
                dx,
                dy,
                ranges[i, k],
                beam_width,
                glint_cell,
                glint_sigma,
            )
            strength[i, k] = through * seen
            through *= passing(transmission[seg], clearance[seg], ranges[i, k], tan_edge)
        which[i, found:] = -1
    return ranges, strength, smear, which


@numba.njit(cache=True, inline="always")
def _wall_seen(
    segments, reflectivity, lobes, keys, seg, where, dx, dy, r, beam_width, glint_cell, glint_sigma
):  # pragma: no cover
    """What wall ``seg`` returns to a beam along ``(dx, dy)`` (unit) that meets it at
    fraction ``where`` of its length, ``r`` metres away: its strength and the range smear
    of the beam's footprint on it (metres, at most 10). A rough wall (``lobes[seg]`` 0:
    brick, stone) returns its reflectivity times the incidence law ``0.3 + 0.7 cos^2``
    and the glint of that cell; a smooth panel (a car's painted metal, a mirror at a few
    millimetres) its reflectivity times its specular lobe ``exp(-theta^2 / 2 lobe^2)``
    at the angle ``theta`` from its normal."""
    ex = segments[seg, 1, 0] - segments[seg, 0, 0]
    ey = segments[seg, 1, 1] - segments[seg, 0, 1]
    length = np.sqrt(ex * ex + ey * ey)
    cos_inc = min(abs(dx * ey - dy * ex) / length, 1.0)
    grazing = np.sqrt(max(1.0 - cos_inc * cos_inc, 0.0)) / max(cos_inc, 0.05)
    smear = min(r * beam_width * grazing, 10.0)
    lobe = lobes[seg]
    if lobe > 0:
        theta = np.arccos(cos_inc)
        return reflectivity[seg] * np.exp(-0.5 * (theta / lobe) ** 2), smear
    glint = facade_glint(keys[seg], int(where * length / glint_cell), glint_sigma)
    incidence = 0.3 + 0.7 * cos_inc * cos_inc
    return reflectivity[seg] * incidence * glint, smear
