"""Display names of the registered representations and searches, for tables and figures."""

from __future__ import annotations

from lookaround.match.registry import SEARCHES
from lookaround.represent.registry import REPRESENTATIONS


def display_name(name: str) -> str:
    """The display name of a registered representation or search (others unchanged)."""
    if name in REPRESENTATIONS:
        return REPRESENTATIONS[name].display
    if name in SEARCHES:
        return SEARCHES[name].display
    return name
