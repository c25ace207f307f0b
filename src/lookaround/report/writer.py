"""The Markdown report: Tables I and II, the figures, and the four observations judged."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from lookaround.evaluate.grid import GridChoice
from lookaround.evaluate.metrics import PRSummary
from lookaround.io import atomic_path
from lookaround.report import observations
from lookaround.report.observations import judge_observations
from lookaround.report.tables import (
    Recall,
    display_name,
    table_one,
    table_two,
    to_markdown,
    write_table,
)


def _row(name: tuple[str, str]) -> str:
    return f"{display_name(name[0])} {display_name(name[1])}"


def write_report(
    out_dir: str | os.PathLike,
    rows: Mapping[tuple[str, str], PRSummary],
    choices: Mapping[tuple[str, str], GridChoice] | None = None,
    figures: Mapping[str, str | os.PathLike] | None = None,
    title: str = "Look Around You: results",
    notes: Sequence[str] = (),
    recall: Mapping[tuple[str, str], Recall] | None = None,
) -> Path:
    """Write ``report.md`` (once, atomically) and the tables (``table1.*``, ``table2.*``)
    into ``out_dir``.

    Args:
        rows: Table II, ``{(representation, search): mean summary over pairs}``.
        choices: Table I, the chosen R and W per (representation, sequence search).
        figures: ``{caption: image path}`` (absolute, or relative to the working
            directory); linked relative to ``out_dir``, where ``report.md`` is.
        notes: Markdown lines of a final section, its heading included (e.g. the run's
            protocol); none by default.
        recall: Table II's extra columns, ``{(representation, search): {N: mean Recall@N}}``
            (:func:`lookaround.report.tables.table_two`); the observations never read them.
    Returns the path of ``report.md``.
    """
    out = Path(out_dir)
    second = table_two(rows, recall)
    judged = judge_observations(rows)
    first = table_one(choices) if choices else None
    write_table(second, out / "table2")
    lines = [f"# {title}", ""]
    if first is not None:
        write_table(first, out / "table1")
        lines += ["## Table I: chosen R and W (scans)", "", to_markdown(first)]
    lines += [
        "## Table II: means over trajectory pairs",
        "",
        to_markdown(second),
        "Tables as CSV and LaTeX: "
        + ", ".join(
            f"[{name}]({name})"
            for name in (
                *(("table1.csv", "table1.tex") if first is not None else ()),
                "table2.csv",
                "table2.tex",
            )
        ),
        "",
    ]
    if figures:
        lines += ["## Figures", ""]
        for caption, path in figures.items():
            path = Path(path)
            link = os.path.relpath(path.resolve(), out.resolve())  # relative to report.md
            lines += [f"![{caption}]({Path(link).as_posix()})", "", f"*{caption}*", ""]
    lines += [
        "## The paper's observations",
        "",
        "Rule: each observation compares candidate rows of Table II with baseline rows on "
        + " and ".join(title for title, _ in observations.METRICS)
        + "; a comparison is won when the candidate is strictly greater. All won: held; "
        "none won: not held; some won: mixed; no rows to compare: untested.",
        "",
    ]
    for observation in judged:
        comparisons = observation.comparisons
        won = sum(c.won for c in comparisons)
        count = f" ({won} of {len(comparisons)} won)" if comparisons else ""
        lines.append(
            f"{observation.number}. {observation.statement} **{observation.verdict.value}**"
            + count
        )
        lines += [
            f"   - {_row(c.candidate)} vs {_row(c.baseline)}, {c.metric}: "
            f"{c.candidate_value:.3f} vs {c.baseline_value:.3f} ({'won' if c.won else 'not won'})"
            for c in observation.comparisons
        ]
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
