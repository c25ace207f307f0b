"""The settings of a sequence search, validated once.

:class:`SearchConfig` is what the batch search (:func:`lookaround.match.sequence_search`),
the online localiser, its candidate stage, the experiment runner and the CLI take or
build: W, R, the velocity range, the score window, the direction, the method and the
window placement. It makes ``W`` even and derives the trajectories' row offsets, so no
caller repeats either.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from lookaround.core.checks import positive_int
from lookaround.core.errors import InputError


class Direction(str, Enum):
    """Which trajectories the search considers."""

    FORWARD = "forward"  # SeqSLAM: query and map advance together
    BACKWARD = "backward"  # the map is traversed in the opposite direction
    BOTH = "both"  # the paper's mirrored search (LAY)


class Method(str, Enum):
    """How trajectory costs are computed."""

    EXACT = "exact"
    LINES = "lines"
    FOLLOW = "follow"  # the cheapest monotone path: the vehicle's speed may change


def velocity_moves(W: int, vmin: float, vmax: float) -> np.ndarray:
    """Integer moves ``m`` (rows per ``W`` columns) searched: ``int(vmin*W) .. int(vmax*W)``."""
    return np.arange(int(vmin * W), int(vmax * W) + 1, dtype=np.int64)


def trajectory_offsets(W: int, vmin: float, vmax: float) -> np.ndarray:
    """``(n_velocities, W + 1)`` int64 row offsets ``floor(k * v)``, ``v = m / W``, from a
    trajectory's first row.

    Evaluated in float64 as pySeqSLAM does, so that the trajectories are the same ones.
    """
    moves = velocity_moves(W, vmin, vmax)
    k = np.arange(W + 1, dtype=np.int64)
    return np.floor(k[None, :] * (moves[:, None].astype(np.float64) / W)).astype(np.int64)


def check_spacing(value: object, name: str = "spacing") -> float:
    """``value`` as metres between keyframes (a finite number > 0), else InputError naming
    ``name``."""
    number = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
    spacing = float(value) if number else np.nan  # type: ignore[arg-type]
    if not (np.isfinite(spacing) and spacing > 0):
        raise InputError(f"{name} must be finite and > 0 metres, got {value!r}")
    return spacing


def _check_names(fields: dict[str, Any], n_positional: int) -> None:
    """InputError naming any of ``fields`` that is not a :class:`SearchConfig` field,
    or positional arguments beyond its fields."""
    known = [f.name for f in dataclasses.fields(SearchConfig)]
    unknown = sorted(set(fields) - set(known))
    if unknown:
        raise InputError(f"unknown search settings {unknown}; known: {known}")
    if n_positional > len(known):
        raise InputError(f"SearchConfig takes at most {len(known)} settings: {known}")


DEFAULT_RWINDOW = 10
"""Rows excluded around the best match when the second best is sought (SeqSLAM's 10)."""

DEFAULT_SPACING = 2.5
"""Metres of odometry between the spaced searches' keyframes: above the 90th percentile of
a moving scan's step at 4 Hz (2.05-2.45 m on the 27 real Oxford routes, 1.74-2.25 m on the
demo's days; ``benchmarks/odometry_drift.py``), so a keyframe falls in nearly every 2.5 m
of travel whatever the speed."""


@dataclass(frozen=True)
class SearchConfig:
    """A sequence search, checked on construction.

    Attributes:
        W: sequence length in query scans, made even (``W += W % 2``).
        R: contrast-enhancement window in map rows, >= 2.
        vmin, vmax: map rows travelled per query scan, finite, ``0 <= vmin <= vmax``.
        rwindow: rows around the best match excluded when looking for the second best.
        direction: forward (SeqSLAM), backward, or both (LAY).
        method: exact trajectories, digital lines whose cost does not depend on ``W``, or
            ``follow``: the cheapest path whose every query step advances ``0 ..
            max_step`` map rows (``vmin``, ``vmax`` unused), so stops and speed changes
            are followed.
        n_velocities: slopes of the lines method (ignored by the others).
        max_step: the follow method's largest move per query scan, in map rows (>= 1).
        step_penalty: the follow method's cost per change of move between consecutive
            query scans (>= 0, in the units of the enhanced difference matrix).
        partial: match the columns within half a window of the query's ends (causal: the
            first ``W``) with the part of the window they have, instead of leaving them
            unmatched (methods ``exact`` and ``follow``).
        causal: the window is the ``W + 1`` columns ending at the query (online use)
            instead of the centred ``q - W/2 .. q + W/2``.
        spacing: the spaced searches' keyframe spacing, metres of odometry (finite, > 0;
            :mod:`lookaround.match.spacing`; the other searches ignore it). Their ``W``,
            ``R``, ``vmin``, ``vmax`` and ``rwindow`` count keyframes, not scans.
    """

    W: int = 10
    R: int = 10
    vmin: float = 0.8
    vmax: float = 1.2
    rwindow: int = DEFAULT_RWINDOW
    direction: Direction = Direction.BOTH
    method: Method = Method.EXACT
    n_velocities: int = 5
    causal: bool = False
    max_step: int = 2
    step_penalty: float = 0.0
    partial: bool = False
    spacing: float = DEFAULT_SPACING

    def __new__(cls, *args: Any, **fields: Any) -> SearchConfig:
        _check_names(fields, len(args))
        return super().__new__(cls)

    def __post_init__(self) -> None:
        W = positive_int(self.W, "W")
        set_ = object.__setattr__  # frozen: normalise the fields once, here
        set_(self, "W", W + W % 2)
        set_(self, "R", positive_int(self.R, "R", minimum=2))
        set_(self, "rwindow", positive_int(self.rwindow, "rwindow", minimum=0))
        set_(self, "n_velocities", positive_int(self.n_velocities, "n_velocities"))
        for name, enum in (("direction", Direction), ("method", Method)):
            try:
                set_(self, name, enum(getattr(self, name)))
            except ValueError:
                choices = [e.value for e in enum]
                raise InputError(
                    f"{name} must be one of {choices}, got {getattr(self, name)!r}"
                ) from None
        for name in ("vmin", "vmax"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise InputError(f"{name} must be a number, got {value!r}")
        if not isinstance(self.causal, (bool, np.bool_)):
            raise InputError(f"causal must be True or False, got {self.causal!r}")
        vmin, vmax = float(self.vmin), float(self.vmax)
        if not (np.isfinite(vmin) and np.isfinite(vmax) and 0 <= vmin <= vmax):
            raise InputError(f"need finite 0 <= vmin <= vmax, got vmin={vmin}, vmax={vmax}")
        set_(self, "vmin", vmin)
        set_(self, "vmax", vmax)
        set_(self, "causal", bool(self.causal))
        set_(self, "max_step", positive_int(self.max_step, "max_step"))
        try:
            penalty = float(self.step_penalty)
        except (TypeError, ValueError):
            penalty = np.nan
        if not (np.isfinite(penalty) and penalty >= 0):
            raise InputError(f"step_penalty must be finite and >= 0, got {self.step_penalty!r}")
        set_(self, "step_penalty", penalty)
        set_(self, "partial", bool(self.partial))
        set_(self, "spacing", check_spacing(self.spacing))
        if self.partial and self.method is Method.LINES:
            raise InputError("partial: partial windows need method 'exact' or 'follow'")

    @classmethod
    def build(cls, settings: SearchConfig | None = None, **fields: Any) -> SearchConfig:
        """``settings`` (default ``SearchConfig()``) with ``fields`` replaced, checked."""
        base = cls() if settings is None else settings
        if not isinstance(base, SearchConfig):
            raise InputError(f"settings must be a SearchConfig, got {type(base).__name__}")
        return base.replace(**fields) if fields else base

    def replace(self, **changes: Any) -> SearchConfig:
        """A copy with ``changes`` applied (and checked); unknown names are an InputError."""
        return dataclasses.replace(self, **changes)  # checked by __new__ and __post_init__

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (enums as their values); :meth:`from_dict` reads it back."""
        out = dataclasses.asdict(self)
        out["direction"], out["method"] = self.direction.value, self.method.value
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SearchConfig:
        """The settings of a :meth:`to_dict` dict (checked; unknown keys are an InputError)."""
        return cls.build(None, **data)

    @property
    def half(self) -> int:
        """``h = W / 2``: the centred window spans columns ``q - h .. q + h``."""
        return self.W // 2

    @property
    def directions(self) -> tuple[Direction, ...]:
        """The trajectory sets searched, forward first: one, or both for ``BOTH``."""
        if self.direction is Direction.BOTH:
            return (Direction.FORWARD, Direction.BACKWARD)
        return (self.direction,)

    @property
    def signs(self) -> np.ndarray:
        """``(n_sets,)`` int8 row direction of each trajectory set: +1 forward, -1 back."""
        return np.array([1 if d is Direction.FORWARD else -1 for d in self.directions], np.int8)

    def anchor_offsets(self) -> np.ndarray:
        """``(n_sets, n_velocities, W + 1)`` int64 rows of every exact trajectory relative
        to its profile row ("anchor"), oldest column first.

        The anchor is the start row (one direction, centred), the centre row (both
        directions, centred) or the row at the query column (causal).
        """
        base = trajectory_offsets(self.W, self.vmin, self.vmax)
        h = self.half
        if self.causal:
            ends = base[:, -1:]
            sets = {Direction.FORWARD: base - ends, Direction.BACKWARD: ends - base}
        elif self.direction is Direction.BOTH:
            sets = {Direction.FORWARD: base - h, Direction.BACKWARD: h - base}
        else:
            sets = {Direction.FORWARD: base, Direction.BACKWARD: -base}
        return np.ascontiguousarray(np.stack([sets[d] for d in self.directions]))

    def check_fits(self, n_map: int, n_query: int | None = None, where: str = "") -> None:
        """InputError naming W or R unless the search fits the data: ``R <= n_map`` map rows,
        the slowest trajectory (``floor(W * vmin) + 1`` rows; one for ``follow``) within the
        map, more than ``W/2`` map rows for the centred constant-speed search in both
        directions, rows outside the ``rwindow`` around any match (:meth:`check_rwindow`),
        and, when ``n_query`` is given, a window's ``W + 1`` scans within the query (unless
        ``partial``)."""
        at = f"{where}: " if where else ""
        if self.R > n_map:
            raise InputError(f"{at}R = {self.R} exceeds the map's {n_map} rows")
        follow = self.method is Method.FOLLOW  # a path may stay on one row
        span = 1 if follow else int(np.floor(self.W * self.vmin)) + 1
        if span > n_map:
            raise InputError(
                f"{at}W = {self.W}: its slowest trajectory (vmin = {self.vmin:g}) spans {span} "
                f"map rows, more than the map's {n_map}"
            )
        if self.direction is Direction.BOTH and not (self.causal or follow) and n_map <= self.half:
            raise InputError(
                f"{at}W = {self.W}: the search in both directions matches the row W/2 = "
                f"{self.half} rows from a trajectory's start, which needs more than "
                f"{self.half} map rows; the map has {n_map}"
            )
        self.check_rwindow(n_map, at)
        if n_query is not None and self.W + 1 > n_query and not self.partial:
            raise InputError(
                f"{at}W = {self.W}: a window is W + 1 = {self.W + 1} query scans, more than the "
                f"query's {n_query}"
            )

    def check_rwindow(self, n_map: int, at: str = "") -> None:
        """InputError naming rwindow when the rows ``[i - rwindow//2, i + rwindow//2)``
        excluded around a match ``i`` can cover all ``n_map`` map rows (no second best, so
        every score would be NaN): needs ``2 * (rwindow // 2) < n_map``."""
        if 2 * (self.rwindow // 2) >= n_map:
            raise InputError(
                f"{at}rwindow = {self.rwindow}: the rows excluded around a match, "
                f"[i - {self.rwindow // 2}, i + {self.rwindow // 2}), cover the map's {n_map} "
                f"rows, so no second best is left to score against; rwindow must be below "
                f"{n_map + n_map % 2}"
            )

    def slopes(self) -> np.ndarray:
        """``(n_slopes,)`` distinct line slopes of the lines method, ``vmin .. vmax``."""
        return np.unique(np.linspace(self.vmin, self.vmax, self.n_velocities))
