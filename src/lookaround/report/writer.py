"""The Markdown report: Tables I and II beside the paper's, the headline, the figures, and
the paper's observations judged pair by pair."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path
from lookaround.evaluate.grid import GridChoice
from lookaround.evaluate.ground_truth import Coverage
from lookaround.evaluate.metrics import PRSummary
from lookaround.evaluate.reverse import ReverseRevisits
from lookaround.report import observations, paper
from lookaround.report.observations import (
    PairMetrics,
    headline,
    judge_following,
    judge_invariance,
    judge_observations,
)
from lookaround.report.paired import LEVEL, RESAMPLES, PairedComparison
from lookaround.report.tables import (
    Recall,
    beside,
    display_name,
    table_one,
    table_two,
    to_markdown,
    write_table,
)


def _row(name: tuple[str, str]) -> str:
    return f"{display_name(name[0])} {display_name(name[1])}"


def _comparison(c: PairedComparison) -> str:
    """One comparison as a Markdown list item."""
    n = len(c.pairs)
    interval = (
        f"{LEVEL:.0%} interval [{c.low:+.3f}, {c.high:+.3f}]"
        if n > 1
        else "no interval (one pair)"
    )
    return (
        f"  - {_row(c.candidate)} vs {_row(c.baseline)}, {c.metric}: "
        f"{c.candidate_mean:.3f} vs {c.baseline_mean:.3f}, won on {c.wins} of {n} pairs "
        f"(lost {c.losses}), mean difference {c.mean_difference:+.3f}, "
        f"{interval}: **{c.outcome.value}**"
    )


def _observation_lines(judged: Sequence[observations.Observation], resamples: int) -> list[str]:
    lines = [
        "## The paper's observations",
        "",
        "Rule: each observation is a set of paired comparisons over the final pairs: per "
        "pair, the candidate row's metric minus the baseline row's; a comparison reports "
        f"the pairs won and a {LEVEL:.0%} bootstrap interval of the mean difference "
        f"({resamples} resamples of the pairs, seeded) and is **held** only when the "
        "interval lies above zero. An observation is held when every comparison is held, "
        "mixed when some are, not held when none is, undetermined when no comparison has "
        "an interval (one final pair), untested when its rows are missing. Observations "
        "1-4a compare AUC and R@P=80% over all test queries; 4b the reverse-revisit AUC "
        "and R@1 over the queries with a true map match driven the other way.",
        "",
    ]
    for observation in judged:
        comparisons = observation.comparisons
        held = sum(c.held for c in comparisons)
        count = f" ({held} of {len(comparisons)} comparisons held)" if comparisons else ""
        lines.append(
            f"- **{observation.number}.** {observation.statement} "
            f"**{observation.verdict.value}**{count}"
        )
        lines += [_comparison(c) for c in comparisons]
    return lines


def _invariance_lines(judged: observations.Observation) -> list[str]:
    comparisons = judged.comparisons
    held = sum(c.held for c in comparisons)
    count = f" ({held} of {len(comparisons)} comparisons held)" if comparisons else ""
    return [
        "",
        "## Beyond the paper: what rotation invariance buys",
        "",
        "Over the queries whose true map match was driven the other way, the share whose "
        "nearest map scan among those driven the other way lies within the radius (the "
        "table's opp. R@1): it leaves out the same-direction pass that the map often has "
        "at such places too, so it measures recognition across a turn of the vehicle alone.",
        "",
        f"- **{judged.number}.** {judged.statement} **{judged.verdict.value}**{count}",
        *[_comparison(c) for c in comparisons],
    ]


def _following_lines(judged: Sequence[observations.Observation]) -> list[str]:
    if not any(o.comparisons for o in judged):
        return []
    lines = [
        "",
        "## Beyond the paper: following the vehicle through stops",
        "",
        "Each search that follows the vehicle's stops and changes of speed against the "
        "paper's constant-speed search of the same direction, per representation, on AUC "
        "and R@P=80% over all test queries (Table II's coverage and matched precision tell "
        "apart what a search matches and how well).",
        "",
    ]
    for o in judged:
        held = sum(c.held for c in o.comparisons)
        count = f" ({held} of {len(o.comparisons)} comparisons held)" if o.comparisons else ""
        lines.append(f"- **{o.number}.** {o.statement} **{o.verdict.value}**{count}")
        lines += [_comparison(c) for c in o.comparisons]
    return lines


def _headline_lines(pairs: Sequence[PairMetrics], resamples: int, seed: int) -> list[str]:
    found = headline(pairs, resamples, seed)
    if found is None:
        return []
    c = found.comparison
    return [
        "## The headline: recall at 80 % precision, sequence search against NN",
        "",
        f'The paper: "{paper.HEADLINE}" over its nearest-neighbour approach; its Table '
        f"II has kRadar {display_name(found.paper_search)} {found.paper_sequence:.2f} vs kRadar "
        f"NN {found.paper_nn:.2f} "
        f"({found.paper_sequence - found.paper_nn:+.2f}).",
        "",
        f"Here: {_row(c.candidate)} (the kRadar sequence search of higher mean) "
        f"{c.candidate_mean:.2f} vs {_row(c.baseline)} {c.baseline_mean:.2f} "
        f"({c.mean_difference:+.2f}).",
        "",
        _comparison(c).strip().removeprefix("- "),
        "",
    ]


def write_report(
    out_dir: str | os.PathLike,
    rows: Mapping[tuple[str, str], PRSummary],
    choices: Mapping[tuple[str, str], GridChoice] | None = None,
    figures: Mapping[str, str | os.PathLike] | None = None,
    title: str = "Look Around You: results",
    notes: Sequence[str] = (),
    recall: Mapping[tuple[str, str], Recall] | None = None,
    *,
    pairs: Sequence[PairMetrics] = (),
    reverse: Mapping[tuple[str, str], ReverseRevisits] | None = None,
    coverage: Mapping[tuple[str, str], Coverage] | None = None,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> Path:
    """Write ``report.md`` (once, atomically) and the tables (``table1.*``, ``table2.*``,
    ``table2_paper.*``) into ``out_dir``.

    Args:
        rows: Table II, ``{(representation, search): mean summary over pairs}``.
        choices: Table I, the chosen R and W per (representation, sequence search); shown
            beside the paper's (:data:`lookaround.report.paper.TABLE_ONE`).
        figures: ``{caption: image path}`` (absolute, or relative to the working
            directory); linked relative to ``out_dir``, where ``report.md`` is.
        notes: Markdown lines of a final section, its heading included (e.g. the run's
            protocol); none by default.
        recall: Table II's Recall@N columns, ``{(representation, search): {N: mean}}``
            (:func:`lookaround.report.tables.table_two`); the observations never read them.
        pairs: the final pairs ``rows`` are the means of, one per row and pair: the
            observations and the headline are judged on them (untested without).
        reverse: Table II's reverse-revisit columns, ``{(representation, search): mean}``
            (:func:`lookaround.report.tables.average_reverse`).
        coverage: Table II's coverage columns, ``{(representation, search): mean}``
            (:func:`lookaround.report.tables.average_coverage`).
        resamples, seed: of every comparison's bootstrap.
    Returns the path of ``report.md``.
    """
    out = Path(out_dir)
    second = table_two(rows, recall, reverse, coverage)
    if pairs and set(observations.per_row(pairs)) != set(rows):
        raise InputError("pairs: their (representation, search) rows differ from rows'")
    versus_paper = beside(table_two(rows), paper.TABLE_TWO)
    judged = judge_observations(pairs, resamples, seed)
    first = table_one(choices) if choices else None
    write_table(second, out / "table2")
    write_table(versus_paper, out / "table2_paper")
    lines = [f"# {title}", ""]
    if first is not None:
        write_table(first, out / "table1")
        lines += [
            "## Table I: chosen R and W (scans), beside the paper's",
            "",
            to_markdown(beside(first, paper.TABLE_ONE)),
        ]
    lines += [
        "## Table II: means over trajectory pairs",
        "",
        to_markdown(second),
        "## Table II beside the paper's",
        "",
        "The paper's values (its Table II, means over 27 pairs of the Oxford Radar RobotCar "
        "dataset) beside ours, for the rows it has.",
        "",
        to_markdown(versus_paper),
        "Tables as CSV and LaTeX: "
        + ", ".join(
            f"[{name}]({name})"
            for name in (
                *(("table1.csv", "table1.tex") if first is not None else ()),
                "table2.csv",
                "table2.tex",
                "table2_paper.csv",
                "table2_paper.tex",
            )
        ),
        "",
    ]
    lines += _headline_lines(pairs, resamples, seed)
    if figures:
        lines += ["## Figures", ""]
        for caption, path in figures.items():
            path = Path(path)
            link = os.path.relpath(path.resolve(), out.resolve())  # relative to report.md
            lines += [f"![{caption}]({Path(link).as_posix()})", "", f"*{caption}*", ""]
    lines += _observation_lines(judged, resamples)
    lines += _invariance_lines(judge_invariance(pairs, resamples, seed))
    lines += _following_lines(judge_following(pairs, resamples, seed))
    contests = observations.training_free_versus_networks(rows)
    if contests:
        won = sum(c.won for c in contests)
        lines += [
            "",
            "## Training-free descriptors against the networks",
            "",
            f"Per search, the best training-free row against the best network row on AUC: "
            f"the training-free descriptors win under {won} of {len(contests)} searches.",
            "",
        ]
        lines += [
            f"- {display_name(c.search)}: {display_name(c.training_free)} "
            f"{c.training_free_auc:.3f} vs {display_name(c.network)} {c.network_auc:.3f} "
            f"({'training-free wins' if c.won else 'the network wins'}, "
            f"{c.training_free_auc - c.network_auc:+.3f})"
            for c in contests
        ]
    if notes:
        lines += ["", *notes]
    path = out / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path
