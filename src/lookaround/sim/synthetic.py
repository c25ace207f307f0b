"""Synthetic descriptor sequences with known ground truth, for demos, tests and benchmarks.

Not a radar simulator: each place along a smooth route gets a descriptor drawn from a smooth
random field of position (so it is rotation invariant by construction), plus noise that
differs between traversals. The query traversal drives the first part of the route in the
map's direction and the rest in the opposite direction, and stretches of the route are
perceptually aliased (weak place signal), as in the urban canyons of the paper's data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lookaround.core.checks import check_seed, positive_int
from lookaround.core.errors import InputError

_ALIASED_PLACE_WEIGHT = 0.3  # share of the place signal left on aliased stretches
_ALIASED_STRETCH = 100.0  # metres: the route is aliased or not in pieces of this length


@dataclass(frozen=True)
class SyntheticPair:
    """A map and a query traversal of one route.

    Attributes:
        map_xy: ``(n_map, 2)`` positions in metres.
        query_xy: ``(n_query, 2)`` positions in metres.
        map_desc: ``(n_map, d)`` float32 descriptors.
        query_desc: ``(n_query, d)`` float32 descriptors.
        query_reversed: ``(n_query,)`` bool, True where the query drives against the map.
    """

    map_xy: np.ndarray
    query_xy: np.ndarray
    map_desc: np.ndarray
    query_desc: np.ndarray
    query_reversed: np.ndarray


def synthetic_pair(
    n_map: int = 1000,
    *,
    spacing: float = 2.5,
    reverse_fraction: float = 0.35,
    dim: int = 64,
    noise: float = 1.25,
    aliased_fraction: float = 0.3,
    seed: int = 0,
) -> SyntheticPair:
    """Generate a map traversal and a query traversal with a reversed stretch.

    Args:
        n_map: number of map scans.
        spacing: mean distance driven between scans, metres (Oxford: ~2.5 m at 4 Hz).
        reverse_fraction: fraction of the route that the query drives in reverse.
        dim: descriptor size.
        noise: per-scan noise standard deviation relative to the place signal.
        aliased_fraction: fraction of the route whose place signal is weak.
        seed: random seed; the output is deterministic for a seed.
    """
    n_map = positive_int(n_map, "n_map", minimum=10)
    seed = check_seed(seed)
    dim = positive_int(dim, "dim")
    if not spacing > 0:
        raise InputError(f"spacing must be > 0 metres, got {spacing}")
    if not 0 <= reverse_fraction < 1:
        raise InputError(f"reverse_fraction must be in [0, 1), got {reverse_fraction}")
    if not 0 <= aliased_fraction < 1:
        raise InputError(f"aliased_fraction must be in [0, 1), got {aliased_fraction}")
    if not noise >= 0:
        raise InputError(f"noise must be >= 0, got {noise}")
    rng = np.random.default_rng(seed)
    length = n_map * spacing
    route = _route(length, rng)

    map_s = _arc_positions(0.0, length, n_map, rng)
    split = (1.0 - reverse_fraction) * length
    n_forward = max(1, int(round((1.0 - reverse_fraction) * n_map)))
    forward_s = _arc_positions(0.0, split, n_forward, rng)
    backward_s = length - _arc_positions(0.0, length - split, n_map - n_forward, rng)
    query_s = np.concatenate([forward_s, backward_s])
    query_reversed = np.arange(len(query_s)) >= len(forward_s)

    map_xy = _along(route, map_s, lateral=0.0)
    query_xy = _along(route, query_s, lateral=rng.normal(0.0, 1.0, len(query_s)))

    field = _PlaceField(dim, rng)
    common = _PlaceField(dim, rng)  # evaluated on shrunk coordinates: nearly constant
    aliased = _aliasing(length, aliased_fraction, rng)
    map_desc = _descriptors(field, common, aliased, map_xy, map_s, noise, rng)
    query_desc = _descriptors(field, common, aliased, query_xy, query_s, noise, rng)
    return SyntheticPair(map_xy, query_xy, map_desc, query_desc, query_reversed)


def _route(length: float, rng: np.random.Generator) -> np.ndarray:
    """``(K, 2)`` polyline sampled every metre, heading a smoothed random walk."""
    n = int(np.ceil(length)) + 2
    turn = np.convolve(rng.normal(0.0, 0.08, n), np.ones(25) / 25, mode="same")
    heading = np.cumsum(turn)
    steps = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])[:n]


def _arc_positions(start: float, stop: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n,)`` arc lengths from ``start`` to ``stop``, varying speed, with a few stops."""
    if n == 0:
        return np.zeros(0)
    speed = np.convolve(rng.normal(1.0, 0.4, n + 40), np.ones(40) / 40, mode="same")[20 : 20 + n]
    speed = np.clip(speed, 0.3, None)
    for _ in range(max(1, n // 400)):  # stops at junctions
        at = rng.integers(0, n)
        speed[at : at + rng.integers(3, 12)] = 0.02
    s = np.concatenate([[0.0], np.cumsum(speed[:-1])])
    s *= (stop - start) / max(s[-1], 1e-9) if n > 1 else 0.0
    return start + s


def _along(route: np.ndarray, s: np.ndarray, lateral: np.ndarray | float) -> np.ndarray:
    """Points at arc lengths ``s`` (metres) along ``route``, shifted sideways by ``lateral``."""
    i = np.clip(s.astype(int), 0, len(route) - 2)
    t = (s - i)[:, None]
    p = route[i] * (1 - t) + route[i + 1] * t
    tangent = route[i + 1] - route[i]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return p + normal * np.asarray(lateral, dtype=float).reshape(-1, 1)


class _PlaceField:
    """Smooth random vector field of position: random Fourier features."""

    def __init__(self, dim: int, rng: np.random.Generator) -> None:
        wavelength = rng.uniform(15.0, 60.0, dim)
        angle = rng.uniform(0.0, 2 * np.pi, dim)
        self.freq = (2 * np.pi / wavelength)[None, :] * np.stack([np.cos(angle), np.sin(angle)])
        self.phase = rng.uniform(0.0, 2 * np.pi, dim)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        return np.sqrt(2.0) * np.cos(xy @ self.freq + self.phase)


def _aliasing(length: float, aliased_fraction: float, rng: np.random.Generator):
    """Function of arc length: True on the perceptually aliased stretches."""
    n_segments = max(1, int(length // _ALIASED_STRETCH))
    weak = rng.random(n_segments) < aliased_fraction

    def aliased(s: np.ndarray) -> np.ndarray:
        return weak[np.clip((s // _ALIASED_STRETCH).astype(int), 0, n_segments - 1)]

    return aliased


def _descriptors(field, common, aliased, xy, s, noise, rng) -> np.ndarray:
    """Place signal (mostly a pattern shared by all aliased stretches there) plus noise."""
    signal = field(xy)
    weak = aliased(s)
    signal[weak] = _ALIASED_PLACE_WEIGHT * signal[weak] + np.sqrt(
        1 - _ALIASED_PLACE_WEIGHT**2
    ) * common(xy[weak] * 0.2)
    day = rng.normal(0.0, 0.3 * noise, signal.shape[1])  # appearance change of the day
    out = signal + day + rng.normal(0.0, noise, signal.shape)
    return out.astype(np.float32)
