"""The searches' names: one home for the table order, display names and directions.

Torch-free and small, so that the report, the experiment files, the runner and the CLI all
read the same names from here (docs/extend/search.md adds one).
"""

from __future__ import annotations

from dataclasses import dataclass

from lookaround.core.errors import InputError


@dataclass(frozen=True)
class SearchInfo:
    """A per-query search.

    Attributes:
        display: the name in tables and figures.
        direction: the ``sequence_search`` direction (``"forward"``, ``"both"``), or None
            for a single-scan search (nearest neighbour), which has no R and W to tune.
    """

    display: str
    direction: str | None


SEARCHES: dict[str, SearchInfo] = {
    "nn": SearchInfo("NN", None),
    "seqslam": SearchInfo("SeqSLAM", "forward"),
    "lay": SearchInfo("LAY", "both"),
}
"""Search names, in table order (the paper's: NN, SeqSLAM, LAY)."""

SEQUENCE_SEARCHES: tuple[str, ...] = tuple(n for n, s in SEARCHES.items() if s.direction)
"""The searches that have R and W to tune (Table I)."""


def check_search(name: str, argument: str = "search") -> str:
    """``name`` if it is a registered search, else InputError naming ``argument``."""
    if name not in SEARCHES:
        raise InputError(f"{argument}: unknown search {name!r}; choose from {list(SEARCHES)}")
    return name


def search_direction(name: str) -> str:
    """The ``sequence_search`` direction of a sequence search (``"seqslam"``, ``"lay"``)."""
    direction = SEARCHES[check_search(name)].direction
    if direction is None:
        raise InputError(f"search {name!r} is not a sequence search; it has no direction")
    return direction
