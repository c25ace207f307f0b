"""Whether the paper's observations (section V) and its headline hold, pair by pair.

Each observation is a set of :class:`~lookaround.report.paired.PairedComparison`: a
candidate row against a baseline row of Table II over the final pairs both have, per
pair the difference of one metric, judged by its bootstrap 95 % interval (held only when
the interval lies above zero, :mod:`lookaround.report.paired`). Only rows present are
compared. The comparisons (r = representation, s = search), each on AUC and R@P=80 %:

1. learned embeddings beat raw scans: (each network, s) vs (each raw scan, s), every s;
2. sequence search beats NN: (r, seqslam) and (r, lay) vs (r, nn), every r;
3. kRadar beats vanilla: (kradar, s) vs (vanilla, s), every s, and likewise the shipped
   pair (kradar-pretrained vs vanilla-pretrained);
4a. LAY boosts kRadar over SeqSLAM on all test queries: (kradar, lay) vs (kradar, seqslam);
4b. the same on reverse revisits (:mod:`lookaround.evaluate.reverse`), on the
    reverse-revisit AUC and recall, over the pairs that have reverse-revisit queries.

The observation's verdict (:func:`verdict`): *held* when every comparison is held;
*mixed* when some are and some are not; *not held* when none is and at least one has an
interval; *undetermined* when no comparison has an interval (one final pair);
*untested* when there is no comparison (a row is missing).

The headline (:func:`headline`): R@P=80 % of kRadar with its best sequence search (the
higher mean) against kRadar NN, beside the paper's 0.37 vs 0.06.

Beyond the paper: :func:`judge_invariance`, what rotation invariance buys: under NN,
kRadar's (and the shipped kRadar's) opposite-direction recall (over the queries whose true
match was driven the
other way, the nearest map scan among those driven the other way is within the radius,
:mod:`lookaround.evaluate.reverse`) against vanilla's and every other representation that
is not rotation invariant (``RepresentationInfo.rotation_invariant``);
:func:`judge_following`, searches that follow the vehicle through stops (the spaced and
the speed-following ones) against the constant-speed search of the same direction, per
representation, on AUC and R@P=80 %; and :func:`training_free_versus_networks`: per
search, the best training-free row against the best network row on mean AUC.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

from lookaround.core.errors import InputError
from lookaround.evaluate.metrics import PRSummary
from lookaround.evaluate.reverse import ReverseRevisits
from lookaround.match.registry import (
    BUILT_IN,
    FOLLOW,
    SEARCHES,
    SEQUENCE_SEARCHES,
    check_search,
)
from lookaround.report import paper
from lookaround.report.paired import RESAMPLES, Outcome, PairedComparison, compare_pairs
from lookaround.represent.registry import (
    NETWORKS,
    RAW_SCANS,
    REPRESENTATIONS,
    check_representation,
)

RowName = tuple[str, str]


class PairMetrics(Protocol):
    """One row's final numbers on one map/query pair
    (:class:`lookaround.experiment.PairResult` is one). Read-only, so that a frozen
    dataclass matches it."""

    @property
    def representation(self) -> str: ...
    @property
    def search(self) -> str: ...
    @property
    def query_name(self) -> str: ...
    @property
    def summary(self) -> PRSummary: ...
    @property
    def reverse(self) -> ReverseRevisits: ...


Metric = tuple[str, Callable[[PairMetrics], float | None]]
"""(title, the value of a pair, None where it has none)."""

ALL_QUERIES: tuple[Metric, ...] = (
    ("AUC", lambda p: p.summary.auc),
    ("R@P=80%", lambda p: p.summary.recall_at_p80),
)
"""The metrics of observations 1-4a: over every test query of a pair."""

REVERSE: tuple[Metric, ...] = (
    ("reverse AUC", lambda p: p.reverse.auc if p.reverse.defined else None),
    ("reverse R@1", lambda p: p.reverse.recall if p.reverse.defined else None),
)
"""The metrics of observation 4b: over a pair's reverse-revisit queries (pairs without
any are left out)."""

OPPOSITE_DIRECTION: tuple[Metric, ...] = (
    (
        "opposite-direction R@1",
        lambda p: (
            p.reverse.opposite_recall
            if p.reverse.defined and math.isfinite(p.reverse.opposite_recall)
            else None
        ),
    ),
)
"""The metric of :func:`judge_invariance` (pairs that did not measure it are left out)."""


class Verdict(str, Enum):
    """The outcome of one observation."""

    HELD = "held"
    MIXED = "mixed"
    NOT_HELD = "not held"
    UNDETERMINED = "undetermined"
    UNTESTED = "untested"


@dataclass(frozen=True)
class Observation:
    """One of the paper's observations, judged on the final pairs."""

    number: str
    statement: str
    verdict: Verdict
    comparisons: tuple[PairedComparison, ...]


def _pairs_one() -> list[tuple[RowName, RowName]]:
    return [((n, s), (raw, s)) for s in SEARCHES for n in NETWORKS for raw in RAW_SCANS]


def _pairs_two() -> list[tuple[RowName, RowName]]:
    return [((r, s), (r, "nn")) for r in REPRESENTATIONS for s in SEQUENCE_SEARCHES]


def _twins() -> list[tuple[str, str]]:
    """``(rotation-invariant network, its twin without the invariance)``: kRadar and
    vanilla, as the experiment trains them and as they ship
    (``RepresentationInfo.twin``)."""
    return [(n, info.twin) for n, info in REPRESENTATIONS.items() if info.twin is not None]


def _pairs_three() -> list[tuple[RowName, RowName]]:
    return [((k, s), (v, s)) for k, v in _twins() for s in SEARCHES]


def _pairs_four() -> list[tuple[RowName, RowName]]:
    return [(("kradar", "lay"), ("kradar", "seqslam"))]


OBSERVATIONS = (
    ("1", "Learned embeddings beat raw polar and Cartesian scans.", _pairs_one, ALL_QUERIES),
    (
        "2",
        "Sequence search (SeqSLAM, LAY) beats nearest-neighbour search.",
        _pairs_two,
        ALL_QUERIES,
    ),
    ("3", "kRadar (rotation-invariant) beats the vanilla network.", _pairs_three, ALL_QUERIES),
    (
        "4a",
        "The mirrored search LAY boosts kRadar over SeqSLAM, on all test queries.",
        _pairs_four,
        ALL_QUERIES,
    ),
    (
        "4b",
        "The mirrored search LAY boosts kRadar over SeqSLAM, on reverse revisits.",
        _pairs_four,
        REVERSE,
    ),
)
"""The observations: (number, statement, the row pairs compared, the metrics)."""


def _pairs_invariance() -> list[tuple[RowName, RowName]]:
    return [
        ((k, "nn"), (r, "nn"))
        for k, _ in _twins()
        for r, info in REPRESENTATIONS.items()
        if not info.rotation_invariant
    ]


INVARIANCE = (
    "I",
    "kRadar's rotation invariance recognises places driven the other way: under NN its "
    "opposite-direction recall beats vanilla's and every non-invariant representation's.",
    _pairs_invariance,
    OPPOSITE_DIRECTION,
)
"""Beyond the paper: what rotation invariance buys (:func:`judge_invariance`)."""


def _constant_speed(search: str) -> str:
    """The paper's sequence search of the same direction as ``search``."""
    direction = SEARCHES[search].direction
    return next(s for s in SEQUENCE_SEARCHES if SEARCHES[s].direction == direction)


def _pairs_spaced() -> list[tuple[RowName, RowName]]:
    return [
        ((r, s), (r, _constant_speed(s)))
        for s in BUILT_IN
        if SEARCHES[s].spaced
        for r in REPRESENTATIONS
    ]


def _pairs_speed_following() -> list[tuple[RowName, RowName]]:
    return [
        ((r, s), (r, _constant_speed(s)))
        for s in BUILT_IN
        if SEARCHES[s].run == FOLLOW
        for r in REPRESENTATIONS
    ]


FOLLOWING = (
    (
        "S1",
        "Keyframes spaced by odometry (SeqSLAM-spaced, LAY-spaced) beat the constant-speed "
        "search of the same direction.",
        _pairs_spaced,
        ALL_QUERIES,
    ),
    (
        "S2",
        "The speed-following searches (SeqSLAM-follow, LAY-follow) beat the constant-speed "
        "search of the same direction.",
        _pairs_speed_following,
        ALL_QUERIES,
    ),
)
"""Beyond the paper: searches that follow the vehicle through stops and speed changes
against the paper's constant-speed ones, per representation (:func:`judge_following`)."""


def verdict(comparisons: Sequence[PairedComparison]) -> Verdict:
    """The observation's verdict from its comparisons (the module's rule)."""
    if not comparisons:
        return Verdict.UNTESTED
    held = sum(c.held for c in comparisons)
    if held == len(comparisons):
        return Verdict.HELD
    if held:
        return Verdict.MIXED
    if all(c.outcome is Outcome.UNDEFINED for c in comparisons):
        return Verdict.UNDETERMINED
    return Verdict.NOT_HELD


def per_row(pairs: Sequence[PairMetrics]) -> dict[RowName, dict[str, PairMetrics]]:
    """``{(representation, search): {query name: pair}}``; InputError on an unknown name
    or a pair given twice."""
    rows: dict[RowName, dict[str, PairMetrics]] = {}
    for p in pairs:
        key = (check_representation(p.representation, "pairs"), check_search(p.search, "pairs"))
        mine = rows.setdefault(key, {})
        if p.query_name in mine:
            raise InputError(f"pairs: {key} on query {p.query_name} is given twice")
        mine[p.query_name] = p
    return rows


def _compare(
    rows: Mapping[RowName, Mapping[str, PairMetrics]],
    candidate: RowName,
    baseline: RowName,
    metric: Metric,
    resamples: int,
    seed: int,
) -> PairedComparison | None:
    title, value = metric

    def values(row: RowName) -> dict[str, float]:
        found = {q: value(p) for q, p in rows[row].items()}
        return {q: v for q, v in found.items() if v is not None}

    return compare_pairs(
        candidate, baseline, title, values(candidate), values(baseline), resamples, seed
    )


def judge_observations(
    pairs: Sequence[PairMetrics], resamples: int = RESAMPLES, seed: int = 0
) -> list[Observation]:
    """Judge the observations on the final pairs (one :class:`PairMetrics` per row and
    pair); the bootstrap of every comparison uses ``resamples`` and ``seed``."""
    rows = per_row(pairs)
    return [_judge(rows, *observation, resamples, seed) for observation in OBSERVATIONS]


def judge_invariance(
    pairs: Sequence[PairMetrics], resamples: int = RESAMPLES, seed: int = 0
) -> Observation:
    """Beyond the paper, :data:`INVARIANCE` judged like an observation on the final pairs."""
    return _judge(per_row(pairs), *INVARIANCE, resamples, seed)


def judge_following(
    pairs: Sequence[PairMetrics], resamples: int = RESAMPLES, seed: int = 0
) -> list[Observation]:
    """Beyond the paper, :data:`FOLLOWING` judged like the observations on the final pairs."""
    rows = per_row(pairs)
    return [_judge(rows, *judged, resamples, seed) for judged in FOLLOWING]


def _judge(
    rows: Mapping[RowName, Mapping[str, PairMetrics]],
    number: str,
    statement: str,
    row_pairs: Callable[[], list[tuple[RowName, RowName]]],
    metrics: tuple[Metric, ...],
    resamples: int,
    seed: int,
) -> Observation:
    comparisons = [
        found
        for candidate, baseline in row_pairs()
        if candidate in rows and baseline in rows
        for metric in metrics
        if (found := _compare(rows, candidate, baseline, metric, resamples, seed))
    ]
    return Observation(number, statement, verdict(comparisons), tuple(comparisons))


@dataclass(frozen=True)
class Headline:
    """The paper's headline on our pairs: kRadar's best sequence search against kRadar NN
    on R@P=80 %, and the paper's values of the same rows."""

    comparison: PairedComparison
    paper_search: str
    paper_sequence: float
    paper_nn: float


def headline(
    pairs: Sequence[PairMetrics], resamples: int = RESAMPLES, seed: int = 0
) -> Headline | None:
    """kRadar with the sequence search of higher mean R@P=80 % over the final pairs against
    kRadar NN (None without those rows); the paper's numbers are its best kRadar
    sequence row (SeqSLAM, 0.37) and kRadar NN (0.06)."""
    rows = per_row(pairs)
    searches = [s for s in SEQUENCE_SEARCHES if ("kradar", s) in rows]
    if ("kradar", "nn") not in rows or not searches:
        return None

    def mean(key: RowName) -> float:
        values = [p.summary.recall_at_p80 for p in rows[key].values()]
        return sum(values) / len(values)

    best = max(searches, key=lambda s: mean(("kradar", s)))
    found = _compare(rows, ("kradar", best), ("kradar", "nn"), ALL_QUERIES[1], resamples, seed)
    if found is None:
        return None
    column = ALL_QUERIES[1][0]
    theirs = max(SEQUENCE_SEARCHES, key=lambda s: paper.TABLE_TWO["kradar", s][column])
    return Headline(
        found,
        theirs,
        paper.TABLE_TWO["kradar", theirs][column],
        paper.TABLE_TWO["kradar", "nn"][column],
    )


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
    highest-AUC row of each kind (:data:`lookaround.represent.registry.KINDS`); none otherwise."""

    def best(kind: str, search: str) -> str | None:
        names = [
            r for r, info in REPRESENTATIONS.items() if info.kind == kind and (r, search) in rows
        ]
        return max(names, key=lambda r: rows[r, search].auc, default=None)

    contests = []
    for search in SEARCHES:
        free, network = best("training-free", search), best("network", search)
        if free is not None and network is not None:
            contests.append(
                KindContest(
                    search, free, network, rows[free, search].auc, rows[network, search].auc
                )
            )
    return contests
