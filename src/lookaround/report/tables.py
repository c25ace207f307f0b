"""The paper's tables: Table I (chosen R, W) and Table II (summary metrics).

A :class:`Table` is written as Markdown, CSV or LaTeX (booktabs). CSV cells hold the
registry names (``kradar``, ``lay``) and every number at full precision, so a CSV reads
back to the same numbers; Markdown and LaTeX show the display names, rounded. A cell that
is undefined for its row (a sequence search's Recall@5) is NaN in a :class:`Table`: empty
in CSV (read back as NaN), an en dash in Markdown and LaTeX.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path
from lookaround.evaluate.grid import GridChoice
from lookaround.evaluate.ground_truth import Coverage
from lookaround.evaluate.metrics import PRSummary
from lookaround.evaluate.recall import RECALL_NS
from lookaround.evaluate.reverse import ReverseRevisits
from lookaround.match.registry import SEARCHES, check_search, is_sequence_search
from lookaround.report.names import display_name
from lookaround.represent.registry import REPRESENTATIONS, check_representation

COLUMNS = (
    ("AUC", "auc"),
    ("max F1", "max_f1"),
    ("max F2", "max_f2"),
    ("max F0.5", "max_f05"),
    ("R@P=60%", "recall_at_p60"),
    ("R@P=80%", "recall_at_p80"),
)
"""Table II columns: (title, :class:`PRSummary` field)."""

RECALL_COLUMNS = tuple((f"R@{n}", n) for n in RECALL_NS)
"""Table II's extra columns: (title, N of Recall@N)."""

REVERSE_COLUMNS = (("rev. R@1", "recall"), ("rev. AUC", "auc"), ("opp. R@1", "opposite_recall"))
"""Table II's reverse-revisit columns: (title, :class:`ReverseRevisits` field)."""

COVERAGE_COLUMNS = (("coverage", "coverage"), ("matched prec.", "precision"))
"""Table II's last columns: (title, :class:`~lookaround.evaluate.Coverage` field): the share
of query scans a search matches at all, and the share of those it matches within the
radius (NN: of its top-1 match)."""

Recall = Mapping[int, float]
"""``{N: Recall@N}`` of one row; a sequence search has only N = 1."""

Row = tuple[tuple[str, ...], tuple[float, ...]]


@dataclass(frozen=True)
class Table:
    """A table of named rows of numbers.

    Attributes:
        labels: titles of the name columns, e.g. ``("representation", "search")``.
        columns: titles of the number columns.
        rows: ``(names, values)`` per row, ``len(names) == len(labels)`` and
            ``len(values) == len(columns)``; names are registry names; NaN marks a value
            undefined for its row.
        digits: decimals shown in Markdown and LaTeX.
    """

    labels: tuple[str, ...]
    columns: tuple[str, ...]
    rows: tuple[Row, ...]
    digits: int = 2

    def __post_init__(self) -> None:
        for names, values in self.rows:
            if len(names) != len(self.labels) or len(values) != len(self.columns):
                raise InputError(
                    f"rows: row {names} has {len(names)} names and {len(values)} values; "
                    f"expected {len(self.labels)} and {len(self.columns)}"
                )


def _check_row_name(key: object, argument: str) -> tuple[str, str]:
    if not (isinstance(key, tuple) and len(key) == 2):
        raise InputError(f"{argument}: keys must be (representation, search), got {key!r}")
    representation, search = key
    return check_representation(representation, argument), check_search(search, argument)


def _table_order(key: tuple[str, str]) -> tuple[int, int]:
    """The paper's order: by search (NN, SeqSLAM, LAY), then representation."""
    return list(SEARCHES).index(key[1]), list(REPRESENTATIONS).index(key[0])


def average_summaries(
    per_pair: Mapping[tuple[str, str], Sequence[PRSummary]],
) -> dict[tuple[str, str], PRSummary]:
    """Mean of every summary field over trajectory pairs, per (representation, search).

    Args:
        per_pair: ``{(representation, search): [one PRSummary per pair]}``.
    """
    dicts = {key: [s.to_dict() for s in summaries] for key, summaries in per_pair.items()}
    means = _pair_means(dicts, "summaries", str)
    return {key: PRSummary(**mean) for key, mean in means.items()}


def average_recalls(
    per_pair: Mapping[tuple[str, str], Sequence[Recall]],
) -> dict[tuple[str, str], dict[int, float]]:
    """Mean Recall@N over trajectory pairs, per (representation, search) and N.

    Args:
        per_pair: ``{(representation, search): [one {N: Recall@N} per pair]}``; every pair
            of a row has the same N.
    """
    sorted_n = {
        key: [dict(sorted(r.items())) for r in recalls] for key, recalls in per_pair.items()
    }
    return _pair_means(
        sorted_n,
        "recalls",
        lambda n: f"Recall@{n}",
        " (no query has a map scan within the radius)",
    )


def average_reverse(
    per_pair: Mapping[tuple[str, str], Sequence[ReverseRevisits]],
) -> dict[tuple[str, str], ReverseRevisits]:
    """Per (representation, search), the reverse-revisit recall, AUC and
    opposite-direction recall averaged over the pairs that have reverse-revisit queries
    (the last over those that measured it; NaN where none has), ``n_queries`` their total.

    Args:
        per_pair: ``{(representation, search): [one ReverseRevisits per pair]}``.
    """
    if not per_pair:
        raise InputError("per_pair is empty: no (representation, search) rows to average")
    means = {}
    for key, pairs in per_pair.items():
        _check_row_name(key, "per_pair")
        defined = [p for p in pairs if p.defined]
        n = sum(p.n_queries for p in defined)
        if not defined:
            means[key] = ReverseRevisits(0, math.nan, math.nan)
            continue
        means[key] = ReverseRevisits(
            n,
            math.fsum(p.recall for p in defined) / len(defined),
            math.fsum(p.auc for p in defined) / len(defined),
            _finite_mean([p.opposite_recall for p in defined]),
        )
    return means


def _finite_mean(values: Sequence[float]) -> float:
    """The mean of the finite ``values``, NaN when none is."""
    finite = [v for v in values if math.isfinite(v)]
    return math.fsum(finite) / len(finite) if finite else math.nan


def average_coverage(
    per_pair: Mapping[tuple[str, str], Sequence[Coverage]],
) -> dict[tuple[str, str], Coverage]:
    """Per (representation, search), the mean coverage over its pairs and the mean
    precision of the matched scans over the pairs that matched any (NaN where none did).

    Args:
        per_pair: ``{(representation, search): [one Coverage per pair]}``.
    """
    if not per_pair:
        raise InputError("per_pair is empty: no (representation, search) rows to average")
    means = {}
    for key, pairs in per_pair.items():
        _check_row_name(key, "per_pair")
        if len(pairs) == 0:
            raise InputError(f"per_pair[{key!r}] holds no pair coverage")
        means[key] = Coverage(
            math.fsum(p.coverage for p in pairs) / len(pairs),
            _finite_mean([p.precision for p in pairs]),
        )
    return means


def _pair_means(
    per_pair: Mapping[tuple[str, str], Sequence[Mapping]],
    what: str,
    label: Callable[[object], str],
    hint: str = "",
) -> dict[tuple[str, str], dict]:
    """Per (representation, search), the mean over its pairs of each named value; every
    pair of a row names the same values, each finite (else an error naming ``label``)."""
    if not per_pair:
        raise InputError("per_pair is empty: no (representation, search) rows to average")
    means = {}
    for key, pairs in per_pair.items():
        _check_row_name(key, "per_pair")
        if len(pairs) == 0:
            raise InputError(f"per_pair[{key!r}] holds no pair {what}")
        names = list(pairs[0])
        if any(list(pair) != names for pair in pairs):
            raise InputError(f"per_pair[{key!r}]: the pairs differ in their N")
        mean = {}
        for name in names:
            values = [pair[name] for pair in pairs]
            bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
            if bad:
                raise InputError(
                    f"per_pair[{key!r}]: {label(name)} is not finite in pair {bad[0]}{hint}"
                )
            mean[name] = math.fsum(values) / len(values)
        means[key] = mean
    return means


def table_two(
    rows: Mapping[tuple[str, str], PRSummary],
    recall: Mapping[tuple[str, str], Recall] | None = None,
    reverse: Mapping[tuple[str, str], ReverseRevisits] | None = None,
    coverage: Mapping[tuple[str, str], Coverage] | None = None,
) -> Table:
    """Table II: one row per (representation, search), the paper's six columns, with
    ``recall`` the extra columns :data:`RECALL_COLUMNS` (NaN where a row has no such N),
    with ``reverse`` the columns :data:`REVERSE_COLUMNS` (NaN where a row has no
    reverse-revisit query), and with ``coverage`` the columns :data:`COVERAGE_COLUMNS`
    (the precision NaN where a row matched no scan).

    Args:
        rows: ``{(representation, search): mean summary}``.
        recall: ``{(representation, search): {N: mean Recall@N}}``, the same keys as rows.
        reverse: ``{(representation, search): mean ReverseRevisits}``
            (:func:`average_reverse`), the same keys as rows.
        coverage: ``{(representation, search): mean Coverage}`` (:func:`average_coverage`),
            the same keys as rows.
    """
    if not rows:
        raise InputError("rows is empty: Table II needs at least one row")
    if recall is not None and set(recall) != set(rows):
        raise InputError("recall: its (representation, search) rows differ from rows'")
    if reverse is not None and set(reverse) != set(rows):
        raise InputError("reverse: its (representation, search) rows differ from rows'")
    if coverage is not None and set(coverage) != set(rows):
        raise InputError("coverage: its (representation, search) rows differ from rows'")
    entries = []
    for key, summary in rows.items():
        _check_row_name(key, "rows")
        values = tuple(float(getattr(summary, attribute)) for _, attribute in COLUMNS)
        for (title, _), value in zip(COLUMNS, values, strict=True):
            if not math.isfinite(value):
                raise InputError(f"rows[{key!r}]: {title} is not finite ({value})")
        if recall is not None:
            extra = recall[key]
            for n, value in extra.items():
                if n not in RECALL_NS:
                    raise InputError(f"recall[{key!r}]: Recall@{n} is not a column of Table II")
                if not math.isfinite(value):
                    raise InputError(f"recall[{key!r}]: Recall@{n} is not finite ({value})")
            values += tuple(float(extra.get(n, math.nan)) for _, n in RECALL_COLUMNS)
        if reverse is not None:
            values += tuple(float(getattr(reverse[key], field)) for _, field in REVERSE_COLUMNS)
        if coverage is not None:
            values += tuple(float(getattr(coverage[key], f)) for _, f in COVERAGE_COLUMNS)
        entries.append((key, values))
    entries.sort(key=lambda entry: _table_order(entry[0]))
    titles = [title for title, _ in COLUMNS]
    if recall is not None:
        titles += [title for title, _ in RECALL_COLUMNS]
    if reverse is not None:
        titles += [title for title, _ in REVERSE_COLUMNS]
    if coverage is not None:
        titles += [title for title, _ in COVERAGE_COLUMNS]
    return Table(labels=("representation", "search"), columns=tuple(titles), rows=tuple(entries))


def table_one(choices: Mapping[tuple[str, str], GridChoice]) -> Table:
    """Table I: the chosen R and W (scans) per (representation, sequence search)."""
    if not choices:
        raise InputError("choices is empty: Table I needs at least one tuned row")
    entries = []
    for key, choice in choices.items():
        representation, search = _check_row_name(key, "choices")
        if not is_sequence_search(search):
            raise InputError(f"choices: search {search!r} has no R or W; use a sequence search")
        entries.append((key, (float(choice.R), float(choice.W))))
    entries.sort(key=lambda entry: _table_order(entry[0]))
    return Table(
        labels=("representation", "search"), columns=("R", "W"), rows=tuple(entries), digits=0
    )


def beside(
    table: Table,
    reference: Mapping[tuple[str, ...], Mapping[str, float]],
    label: str = "paper",
) -> Table:
    """``table`` with each of its columns that ``reference`` has followed by a column
    ``"<title> (<label>)"`` of the reference's values, NaN for the rows it lacks; the other
    columns are left out.

    Args:
        reference: ``{row names: {column title: value}}``, e.g.
            :data:`lookaround.report.paper.TABLE_TWO`.
    """
    named = {title for values in reference.values() for title in values}
    keep = [i for i, title in enumerate(table.columns) if title in named]
    if not keep:
        raise InputError(
            f"reference: none of its columns is a column of the table {list(table.columns)}"
        )
    columns = tuple(t for i in keep for t in (table.columns[i], f"{table.columns[i]} ({label})"))
    rows = []
    for names, values in table.rows:
        theirs = reference.get(names, {})
        cells: list[float] = []
        for i in keep:
            cells += [values[i], float(theirs.get(table.columns[i], math.nan))]
        rows.append((names, tuple(cells)))
    return Table(labels=table.labels, columns=columns, rows=tuple(rows), digits=table.digits)


def _shown(value: float, digits: int, undefined: str) -> str:
    return undefined if math.isnan(value) else f"{value:.{digits}f}"


def to_markdown(table: Table) -> str:
    """Markdown (GitHub pipe table) with display names and ``digits`` decimals; an undefined
    (NaN) value shows as an en dash."""
    header = [*table.labels, *table.columns]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for names, values in table.rows:
        cells = [display_name(n) for n in names] + [_shown(v, table.digits, "–") for v in values]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _number(value: float) -> str:
    if math.isnan(value):
        return ""
    return str(int(value)) if float(value).is_integer() else repr(float(value))


def to_csv(table: Table) -> str:
    """CSV with a header row, registry names and numbers at full precision; an undefined
    (NaN) value is an empty cell."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([*table.labels, *table.columns])
    for names, values in table.rows:
        writer.writerow([*names, *(_number(v) for v in values)])
    return buffer.getvalue()


_LATEX_SPECIAL = {c: "\\" + c for c in "%&#_$"}


def _latex(text: str) -> str:
    return "".join(_LATEX_SPECIAL.get(c, c) for c in text)


def to_latex(table: Table) -> str:
    """A booktabs ``tabular`` (``\\toprule``, ``\\midrule``, ``\\bottomrule``), one line a row;
    an undefined (NaN) value is an en dash (``--``)."""
    spec = "l" * len(table.labels) + "r" * len(table.columns)
    lines = [
        f"\\begin{{tabular}}{{{spec}}}",
        "\\toprule",
        " & ".join(_latex(t) for t in (*table.labels, *table.columns)) + " \\\\",
        "\\midrule",
    ]
    for names, values in table.rows:
        cells = [_latex(display_name(n)) for n in names] + [
            _shown(v, table.digits, "--") for v in values
        ]
        lines.append(" & ".join(cells) + " \\\\")
    lines += ["\\bottomrule", "\\end{tabular}"]
    return "\n".join(lines) + "\n"


FORMATS: dict[str, Callable[[Table], str]] = {"md": to_markdown, "csv": to_csv, "tex": to_latex}
"""Table file formats by suffix."""


def write_table(
    table: Table, stem: str | os.PathLike, formats: Sequence[str] = ("md", "csv", "tex")
) -> list[Path]:
    """Write ``table`` atomically to ``stem.md``, ``stem.csv``, ``stem.tex``; return the paths."""
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise InputError(f"formats: unknown {unknown}; choose from {list(FORMATS)}")
    paths = []
    for suffix in formats:
        path = Path(f"{os.fspath(stem)}.{suffix}")
        with atomic_path(path) as tmp:
            tmp.write_text(FORMATS[suffix](table))
        paths.append(path)
    return paths


def read_table_csv(path: str | os.PathLike, n_labels: int = 2) -> Table:
    """Read a CSV written by :func:`write_table`; the first ``n_labels`` columns are names,
    an empty number cell is NaN (undefined)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"path: table file not found: {path}")
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    if not lines or len(lines[0]) <= n_labels:
        raise InputError(f"path: {path} has no header with more than {n_labels} columns")
    header, body = lines[0], lines[1:]
    rows = []
    for number, cells in enumerate(body, start=2):
        if len(cells) != len(header):
            raise InputError(
                f"path: {path} line {number} has {len(cells)} cells, not {len(header)}"
            )
        try:
            values = tuple(float(c) if c else math.nan for c in cells[n_labels:])
        except ValueError as error:
            raise InputError(f"path: {path} line {number}: {error}") from None
        rows.append((tuple(cells[:n_labels]), values))
    return Table(
        labels=tuple(header[:n_labels]), columns=tuple(header[n_labels:]), rows=tuple(rows)
    )


def metrics_table(rows: Mapping[str, PRSummary], first_column: str = "method") -> str:
    """Markdown table, one row per named summary, the paper's Table II columns."""
    table = Table(
        labels=(first_column,),
        columns=tuple(title for title, _ in COLUMNS),
        rows=tuple(
            ((name,), tuple(getattr(s, attribute) for _, attribute in COLUMNS))
            for name, s in rows.items()
        ),
    )
    return to_markdown(table).rstrip("\n")
