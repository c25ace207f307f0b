"""What the report tests share: one (representation, search) row on one map/query pair."""

from __future__ import annotations

import math
from dataclasses import dataclass

from lookaround.evaluate import PRSummary, ReverseRevisits


@dataclass(frozen=True)
class Pair:
    """A row on one pair, as :class:`lookaround.report.observations.PairMetrics`."""

    representation: str
    search: str
    query_name: str
    summary: PRSummary
    reverse: ReverseRevisits = ReverseRevisits(0, math.nan, math.nan)
