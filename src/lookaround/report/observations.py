"""Whether the paper's four observations (section V) hold in a Table II.

Rule: an observation is a set of comparisons, each a candidate row against a baseline
row of Table II (the means over pairs), on two metrics, AUC and R@P=80 %. A comparison
is won when the candidate's value is strictly greater. Over all comparisons and both
metrics: every one won -> ``held``; none won -> ``not held``; some -> ``mixed``; no
comparison possible (a row is missing) -> ``untested``. Only rows present are compared.

The comparisons (r = representation, s = search):

1. learned embeddings beat raw scans: (vanilla or kradar, s) vs (raw-polar or
   raw-cartesian, s), for every s;
2. sequence search beats NN: (r, seqslam) and (r, lay) vs (r, nn), for every r;
3. kRadar beats vanilla: (kradar, s) vs (vanilla, s), for every s;
4. the mirrored search LAY boosts performance: (r, lay) vs (r, seqslam), for every r.

Beyond the paper (:func:`training_free_versus_networks`): per search, the best
training-free row against the best network row on AUC.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum

from lookaround.evaluate.metrics import PRSummary
from lookaround.registry import (
    NETWORKS,
    RAW_SCANS,
    REPRESENTATIONS,
    SEARCHES,
    SEQUENCE_SEARCHES,
)
from lookaround.report.tables import table_two

METRICS = (("AUC", "auc"), ("R@P=80%", "recall_at_p80"))
"""The metrics compared: (title, :class:`PRSummary` field)."""

RowName = tuple[str, str]


class Verdict(str, Enum):
    """The outcome of one observation."""

    HELD = "held"
    MIXED = "mixed"
    NOT_HELD = "not held"
    UNTESTED = "untested"


@dataclass(frozen=True)
class Comparison:
    """One candidate row against one baseline row on one metric."""

    candidate: RowName
    baseline: RowName
    metric: str
    candidate_value: float
    baseline_value: float

    @property
    def won(self) -> bool:
        return self.candidate_value > self.baseline_value


@dataclass(frozen=True)
class Observation:
    """One of the paper's observations, judged on a Table II."""

    number: int
    statement: str
    verdict: Verdict
    comparisons: tuple[Comparison, ...]


def _pairs_one() -> list[tuple[RowName, RowName]]:
    return [
        ((learned, s), (raw, s)) for s in SEARCHES for learned in NETWORKS for raw in RAW_SCANS
    ]


def _pairs_two() -> list[tuple[RowName, RowName]]:
    return [((r, s), (r, "nn")) for r in REPRESENTATIONS for s in SEQUENCE_SEARCHES]


def _pairs_three() -> list[tuple[RowName, RowName]]:
    return [(("kradar", s), ("vanilla", s)) for s in SEARCHES]


def _pairs_four() -> list[tuple[RowName, RowName]]:
    return [((r, "lay"), (r, "seqslam")) for r in REPRESENTATIONS]


OBSERVATIONS = (
    (1, "Learned embeddings beat raw polar and Cartesian scans.", _pairs_one),
    (2, "Sequence search (SeqSLAM, LAY) beats nearest-neighbour search.", _pairs_two),
    (3, "kRadar (rotation-invariant) beats the vanilla network.", _pairs_three),
    (4, "The mirrored search LAY boosts performance over SeqSLAM.", _pairs_four),
)
"""The paper's observations: (number, statement, the row pairs compared)."""


def _verdict(comparisons: list[Comparison]) -> Verdict:
    if not comparisons:
        return Verdict.UNTESTED
    wins = sum(c.won for c in comparisons)
    if wins == len(comparisons):
        return Verdict.HELD
    return Verdict.NOT_HELD if wins == 0 else Verdict.MIXED


def judge_observations(rows: Mapping[RowName, PRSummary]) -> list[Observation]:
    """Judge the four observations on Table II rows ``{(representation, search): means}``."""
    table_two(rows)  # validates the names and the compared numbers
    judged = []
    for number, statement, pairs in OBSERVATIONS:
        comparisons = [
            Comparison(
                candidate,
                baseline,
                title,
                getattr(rows[candidate], attribute),
                getattr(rows[baseline], attribute),
            )
            for candidate, baseline in pairs()
            if candidate in rows and baseline in rows
            for title, attribute in METRICS
        ]
        judged.append(Observation(number, statement, _verdict(comparisons), tuple(comparisons)))
    return judged


@dataclass(frozen=True)
class KindContest:
    """Under one search, the best training-free row against the best network row (AUC)."""

    search: str
    training_free: str
    network: str
    training_free_auc: float
    network_auc: float

    @property
    def won(self) -> bool:
        """Whether the training-free row's AUC is strictly greater."""
        return self.training_free_auc > self.network_auc


def training_free_versus_networks(rows: Mapping[RowName, PRSummary]) -> list[KindContest]:
    """Per search (table order) that has both a training-free and a network row: the
    highest-AUC row of each kind (:data:`lookaround.registry.KINDS`); none otherwise."""

    def best(kind: str, search: str) -> str | None:
        names = [r for r, info in REPRESENTATIONS.items()
                 if info.kind == kind and (r, search) in rows]  # fmt: skip
        return max(names, key=lambda r: rows[r, search].auc, default=None)

    contests = []
    for search in SEARCHES:
        free, network = best("training-free", search), best("network", search)
        if free is not None and network is not None:
            contests.append(KindContest(search, free, network, rows[free, search].auc,
                                        rows[network, search].auc))  # fmt: skip
    return contests
