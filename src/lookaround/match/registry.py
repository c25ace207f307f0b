"""The searches' names: one home for the table order, display names, directions and the
function each runs.

Torch-free and small, so that the report, the experiment files, the runner and the CLI all
read the same names from here. A new search is one :func:`register_search` call
(docs/extend/search.md).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

from lookaround.core.errors import InputError

if TYPE_CHECKING:
    import numpy as np

    from lookaround.match.matches import Matches
    from lookaround.match.settings import SearchConfig

SearchRun = Callable[["np.ndarray", "SearchConfig | None"], "Matches"]
"""A search: ``run(D, settings) -> Matches`` of a raw ``(n_map, n_query)`` difference
matrix (lower = more similar), one match per query column; ``settings`` is None for a
single-scan search, else the :class:`~lookaround.match.SearchConfig` to run with (its R,
W tuned by experiments)."""


@dataclass(frozen=True)
class SearchInfo:
    """A per-query search.

    Attributes:
        display: the name in tables and figures.
        direction: the ``sequence_search`` direction (``"forward"``, ``"backward"``,
            ``"both"``) of a sequence search, which takes :class:`SearchConfig` and has R
            and W to tune; None for a single-scan search (nearest neighbour), which gets no
            settings.
        run: what the search runs (:data:`SearchRun`): a callable, or ``"module:callable"``
            imported when the search first runs (keeps this module light); None: the
            built-in search of ``direction``, nearest neighbour or the contrast-enhanced
            ``sequence_search`` (:func:`lookaround.match.search_difference`).
        spaced: the search runs over keyframes of map and query spaced every
            ``settings.spacing`` metres of their odometry, each scan taking its keyframe's
            match (:mod:`lookaround.match.spacing`); it needs both odometries. A sequence
            search only.
        partial: the search always matches the columns near a query's ends with the part
            of the window they have (``SearchConfig.partial``, whatever its settings say);
            False: as its settings say. A sequence search only.
    """

    display: str
    direction: str | None
    run: str | SearchRun | None = None
    spaced: bool = False
    partial: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.display, str) or not self.display:
            raise InputError(f"display must be a non-empty string, got {self.display!r}")
        if self.direction not in (None, "forward", "backward", "both"):
            raise InputError(
                f"direction must be None, 'forward', 'backward' or 'both', got {self.direction!r}"
            )
        if self.spaced is not False and (self.spaced is not True or self.direction is None):
            raise InputError(
                f"spaced must be True or False, and True only for a sequence search, got "
                f"{self.spaced!r} with direction {self.direction!r}"
            )
        if self.partial is not False and (self.partial is not True or self.direction is None):
            raise InputError(
                f"partial must be True or False, and True only for a sequence search, got "
                f"{self.partial!r} with direction {self.direction!r}"
            )
        if self.run is None:
            return
        if isinstance(self.run, str):
            module, _, attribute = self.run.partition(":")
            if not module or not attribute:
                raise InputError(f"run must be 'module:callable', got {self.run!r}")
        elif not callable(self.run):
            raise InputError(
                f"run must be a callable or 'module:callable', got {type(self.run).__name__}"
            )

    def settings(self, settings: SearchConfig) -> SearchConfig:
        """The settings this search runs with: ``settings``, with partial windows when the
        search always cuts them (:attr:`partial`)."""
        return settings.replace(partial=True) if self.partial else settings

    def function(self) -> SearchRun | None:
        """The callable :attr:`run` names (imported now); None for a built-in search."""
        if not isinstance(self.run, str):
            return self.run
        module, _, attribute = self.run.partition(":")
        return cast("SearchRun", getattr(importlib.import_module(module), attribute))


FOLLOW = "lookaround.match.pipeline:search_follow"
"""The ``run`` of the speed-following searches."""

SEARCHES: dict[str, SearchInfo] = {
    "nn": SearchInfo("NN", None),
    "seqslam": SearchInfo("SeqSLAM", "forward"),
    "lay": SearchInfo("LAY", "both"),
    "seqslam-follow": SearchInfo("SeqSLAM-follow", "forward", FOLLOW),
    "lay-follow": SearchInfo("LAY-follow", "both", FOLLOW),
    "seqslam-spaced": SearchInfo("SeqSLAM-spaced", "forward", spaced=True, partial=True),
    "lay-spaced": SearchInfo("LAY-spaced", "both", spaced=True, partial=True),
}
"""Search names, in table order: the paper's (NN, SeqSLAM, LAY), the speed-following
SeqSLAM and LAY (``method="follow"``, :func:`lookaround.match.pipeline.search_follow`),
SeqSLAM and LAY over keyframes spaced by odometry (:mod:`lookaround.match.spacing`; their
windows are cut at segment ends, so every keyframe is matched), then registered ones."""

BUILT_IN: tuple[str, ...] = tuple(SEARCHES)
"""The searches that ship with lookaround (:func:`unregister_search` keeps them)."""

BY_NAME_ONLY: tuple[str, ...] = ("seqslam-follow", "lay-follow", "seqslam-spaced", "lay-spaced")
"""Built-in searches that run only where an experiment lists them (each adds a grid
search per representation; the spaced ones need odometry): :func:`default_searches` leaves
them out."""

SEQUENCE_SEARCHES: tuple[str, ...] = ("seqslam", "lay")
"""The paper's sequence searches (its Tables I and II have their numbers);
:func:`is_sequence_search` answers for every search that has R and W to tune."""


def register_search(name: str, info: SearchInfo) -> SearchInfo:
    """Add search ``name`` (after the built-in ones in table order); InputError if the name
    is taken or ``info`` is not a :class:`SearchInfo`."""
    if not isinstance(name, str) or not name or name.startswith("-"):
        raise InputError(f"name must be a non-empty string not starting with '-', got {name!r}")
    if not isinstance(info, SearchInfo):
        raise InputError(f"info must be a SearchInfo, got {type(info).__name__}")
    if name in SEARCHES:
        raise InputError(f"name: a search named {name!r} is registered already")
    SEARCHES[name] = info
    return info


def unregister_search(name: str) -> None:
    """Remove a search added by :func:`register_search` (the built-in ones stay)."""
    if name in BUILT_IN:
        raise InputError(f"name: {name!r} is a built-in search")
    SEARCHES.pop(check_search(name, "name"))


def default_searches() -> tuple[str, ...]:
    """The searches an experiment runs when it lists none: every registered one in table
    order but :data:`BY_NAME_ONLY`."""
    return tuple(name for name in SEARCHES if name not in BY_NAME_ONLY)


def check_search(name: str, argument: str = "search") -> str:
    """``name`` if it is a registered search, else InputError naming ``argument``."""
    if name not in SEARCHES:
        raise InputError(f"{argument}: unknown search {name!r}; choose from {list(SEARCHES)}")
    return name


def is_sequence_search(name: str) -> bool:
    """Whether search ``name`` is a sequence search (has a direction, and R and W)."""
    return SEARCHES[check_search(name)].direction is not None


def is_spaced_search(name: str) -> bool:
    """Whether search ``name`` runs over keyframes spaced by odometry (needs odometry)."""
    return SEARCHES[check_search(name)].spaced


def search_direction(name: str) -> str:
    """The ``sequence_search`` direction of a sequence search (``"seqslam"``, ``"lay"``)."""
    direction = SEARCHES[check_search(name)].direction
    if direction is None:
        raise InputError(f"search {name!r} is not a sequence search; it has no direction")
    return direction
