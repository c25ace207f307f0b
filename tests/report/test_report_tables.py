import math

import pytest

from lookaround.core.errors import InputError
from lookaround.evaluate import GridChoice, PRSummary, ReverseRevisits
from lookaround.report import tables
from lookaround.report.tables import (
    average_recalls,
    average_reverse,
    average_summaries,
    beside,
    metrics_table,
    read_table_csv,
    table_one,
    table_two,
    to_latex,
    to_markdown,
    write_table,
)


def summary(base: float) -> PRSummary:
    """Distinct numbers in every field so a swapped column would show."""
    return PRSummary(*(base + k / 1000 for k in range(7)))


PAPER_SEARCHES = ("nn", "seqslam", "lay")
"""The rows' searches: the paper's, LAY last."""

ALL_ROWS = {
    (r, s): summary(0.1 * i + 0.01 * j)
    for i, r in enumerate(tables.REPRESENTATIONS)
    for j, s in enumerate(PAPER_SEARCHES)
}


def recall(search: str, base: float) -> dict[int, float]:
    """Recall@N as a row has it: every N for NN, only N = 1 for a sequence search."""
    ns = (1, 5, 10, 25) if search == "nn" else (1,)
    return {n: base + n / 1000 for n in ns}


ALL_RECALL = {(r, s): recall(s, 0.1 * i + 0.01 * j)
              for i, r in enumerate(tables.REPRESENTATIONS)
              for j, s in enumerate(PAPER_SEARCHES)}  # fmt: skip


def test_average_summaries_is_the_mean_over_pairs():
    per_pair = {("kradar", "lay"): [summary(0.2), summary(0.4), summary(0.9)]}
    mean = average_summaries(per_pair)[("kradar", "lay")]
    assert mean.auc == pytest.approx(0.5)
    assert mean.recall_at_p80 == pytest.approx(0.5 + 5 / 1000)
    assert mean.precision_at_r80 == pytest.approx(0.5 + 6 / 1000)


def test_average_recalls_is_the_mean_over_pairs_per_n():
    mean = average_recalls({("kradar", "nn"): [{1: 0.2, 5: 0.4}, {1: 0.6, 5: 1.0}],
                            ("kradar", "lay"): [{1: 0.3}, {1: 0.4}]})  # fmt: skip
    assert mean == {("kradar", "nn"): {1: pytest.approx(0.4), 5: pytest.approx(0.7)},
                    ("kradar", "lay"): {1: pytest.approx(0.35)}}  # fmt: skip


def test_table_two_rows_follow_the_paper_order_and_columns():
    table = table_two(dict(reversed(ALL_ROWS.items())))
    assert table.columns == ("AUC", "max F1", "max F2", "max F0.5", "R@P=60%", "R@P=80%")
    names = [names for names, _ in table.rows]
    assert names[: len(tables.REPRESENTATIONS)] == [(r, "nn") for r in tables.REPRESENTATIONS]
    assert names[-1] == ("kradar", "lay")
    values = dict(table.rows)[("vanilla", "seqslam")]
    expected = ALL_ROWS[("vanilla", "seqslam")]
    assert values == (
        expected.auc,
        expected.max_f1,
        expected.max_f2,
        expected.max_f05,
        expected.recall_at_p60,
        expected.recall_at_p80,
    )


def test_csv_round_trips_the_numbers(tmp_path):
    table = table_two(ALL_ROWS)
    (csv_path,) = write_table(table, tmp_path / "table2", formats=("csv",))
    assert csv_path == tmp_path / "table2.csv"
    back = read_table_csv(csv_path)
    assert back.labels == table.labels and back.columns == table.columns
    assert back.rows == table.rows  # exact: full precision on disk


def test_recall_columns_follow_the_six_and_are_undefined_where_a_row_has_no_such_n():
    table = table_two(ALL_ROWS, ALL_RECALL)
    assert table.columns[6:] == ("R@1", "R@5", "R@10", "R@25")
    values = dict(table.rows)
    assert values[("kradar", "nn")][:6] == dict(table_two(ALL_ROWS).rows)[("kradar", "nn")]
    assert values[("kradar", "nn")][6:] == tuple(ALL_RECALL[("kradar", "nn")].values())
    lay = values[("kradar", "lay")][6:]
    assert lay[0] == ALL_RECALL[("kradar", "lay")][1] and all(math.isnan(v) for v in lay[1:])
    markdown = to_markdown(table).splitlines()
    assert markdown[0].endswith("| R@P=80% | R@1 | R@5 | R@10 | R@25 |")
    assert markdown[-1].endswith(f"| {lay[0]:.2f} | – | – | – |")
    latex = to_latex(table).splitlines()
    assert latex[0] == r"\begin{tabular}{llrrrrrrrrrr}"
    assert latex[-3].endswith(f" & {lay[0]:.2f} & -- & -- & -- \\\\")


def test_csv_round_trips_undefined_recall_cells_as_nan(tmp_path):
    table = table_two(ALL_ROWS, ALL_RECALL)
    (csv_path,) = write_table(table, tmp_path / "table2", formats=("csv",))
    last = csv_path.read_text().splitlines()[-1]
    assert last.startswith("kradar,lay,") and last.endswith(",,,")
    back = read_table_csv(csv_path)
    assert back.labels == table.labels and back.columns == table.columns
    assert [names for names, _ in back.rows] == [names for names, _ in table.rows]
    for (_, got), (_, want) in zip(back.rows, table.rows, strict=True):
        assert [math.isnan(v) for v in got] == [math.isnan(v) for v in want]
        assert [v for v in got if not math.isnan(v)] == [v for v in want if not math.isnan(v)]


def test_reverse_columns_are_the_means_over_the_pairs_that_have_reverse_revisits(tmp_path):
    none = ReverseRevisits(0, math.nan, math.nan)
    per_pair = {
        ("kradar", "lay"): [ReverseRevisits(4, 0.5, 0.4), none, ReverseRevisits(6, 0.9, 0.8)],
        ("kradar", "seqslam"): [none, none, none],
    }
    means = average_reverse(per_pair)
    assert means[("kradar", "lay")] == ReverseRevisits(10, pytest.approx(0.7), pytest.approx(0.6))
    assert means[("kradar", "seqslam")].n_queries == 0
    rows = {key: summary(0.1) for key in per_pair}
    table = table_two(rows, reverse=means)
    assert table.columns[6:] == ("rev. R@1", "rev. AUC", "opp. R@1")
    values = dict(table.rows)
    assert values[("kradar", "lay")][6:8] == pytest.approx((0.7, 0.6))
    assert math.isnan(values[("kradar", "lay")][8])  # not measured for a sequence search
    assert all(math.isnan(v) for v in values[("kradar", "seqslam")][6:])
    assert to_markdown(table).splitlines()[2].endswith("| – | – |")  # SeqSLAM first
    both = table_two(rows, {key: {1: 0.5} for key in rows}, means)
    assert both.columns[6:] == ("R@1", "R@5", "R@10", "R@25", "rev. R@1", "rev. AUC", "opp. R@1")


def test_the_opposite_direction_recall_is_averaged_over_the_pairs_that_measured_it():
    per_pair = {
        ("kradar", "nn"): [
            ReverseRevisits(4, 0.5, 0.4, 0.25),
            ReverseRevisits(6, 0.9, 0.8, 0.75),
            ReverseRevisits(2, 0.5, 0.5),  # not measured: left out of that mean only
        ],
    }
    mean = average_reverse(per_pair)[("kradar", "nn")]
    assert (mean.n_queries, mean.opposite_recall) == (12, pytest.approx(0.5))
    assert mean.recall == pytest.approx(1.9 / 3)
    table = table_two({("kradar", "nn"): summary(0.1)}, reverse={("kradar", "nn"): mean})
    assert dict(table.rows)[("kradar", "nn")][8] == pytest.approx(0.5)


def test_beside_interleaves_the_reference_and_leaves_other_columns_out():
    table = table_two(ALL_ROWS, ALL_RECALL)
    reference = {("kradar", "nn"): {"AUC": 0.37, "R@1": 0.5}, ("vanilla", "lay"): {"AUC": 0.46}}
    got = beside(table, reference)
    assert got.columns == ("AUC", "AUC (paper)", "R@1", "R@1 (paper)")
    values = dict(got.rows)
    assert values[("kradar", "nn")] == (ALL_ROWS["kradar", "nn"].auc, 0.37,
                                        ALL_RECALL["kradar", "nn"][1], 0.5)  # fmt: skip
    assert values[("vanilla", "lay")][1] == 0.46 and math.isnan(values[("vanilla", "lay")][3])
    assert all(math.isnan(v[1]) for n, v in got.rows if n not in reference)
    with pytest.raises(InputError, match="reference: none of its columns"):
        beside(table, {("kradar", "nn"): {"F3": 0.1}})


def test_table_one_csv_round_trips_integers(tmp_path):
    choices = {
        ("kradar", "lay"): GridChoice(37, 60, 0.5, 0.6),
        ("vanilla", "seqslam"): GridChoice(34, 50, 0.4, 0.5),
    }
    table = table_one(choices)
    assert [n for n, _ in table.rows] == [("vanilla", "seqslam"), ("kradar", "lay")]
    write_table(table, tmp_path / "table1")
    text = (tmp_path / "table1.csv").read_text().splitlines()
    assert text == ["representation,search,R,W", "vanilla,seqslam,34,50", "kradar,lay,37,60"]
    assert read_table_csv(tmp_path / "table1.csv").rows == table.rows
    assert "| vanilla | SeqSLAM | 34 | 50 |" in (tmp_path / "table1.md").read_text()


def test_markdown_has_one_line_per_row_and_the_right_cells():
    table = table_two(ALL_ROWS)
    lines = to_markdown(table).splitlines()
    assert len(lines) == 2 + len(ALL_ROWS)
    assert lines[0] == (
        "| representation | search | AUC | max F1 | max F2 | max F0.5 | R@P=60% | R@P=80% |"
    )
    assert all(line.count("|") == 9 for line in lines)
    kradar_lay = ALL_ROWS[("kradar", "lay")]
    assert (
        lines[-1]
        == f"| kRadar | LAY | {kradar_lay.auc:.2f} | "
        + " | ".join(
            f"{v:.2f}"
            for v in (
                kradar_lay.max_f1,
                kradar_lay.max_f2,
                kradar_lay.max_f05,
                kradar_lay.recall_at_p60,
                kradar_lay.recall_at_p80,
            )
        )
        + " |"
    )


def test_latex_is_booktabs_with_one_line_per_row():
    table = table_two(ALL_ROWS)
    lines = to_latex(table).splitlines()
    assert lines[0] == r"\begin{tabular}{llrrrrrr}"
    assert lines[1] == r"\toprule" and lines[3] == r"\midrule"
    assert lines[-2:] == [r"\bottomrule", r"\end{tabular}"]
    assert r"R@P=60\%" in lines[2]
    body = lines[4:-2]
    assert len(body) == len(ALL_ROWS)
    assert all(line.endswith(r" \\") and line.count("&") == 7 for line in body)
    assert body[0].startswith("raw polar & NN & ")


def test_metrics_table_still_writes_the_demo_table():
    text = metrics_table({"SeqSLAM": summary(0.5)}, first_column="method")
    lines = text.splitlines()
    assert lines[0].startswith("| method | AUC |")
    assert lines[2] == "| SeqSLAM | 0.50 | 0.50 | 0.50 | 0.50 | 0.50 | 0.51 |"


@pytest.mark.parametrize(
    "call, argument",
    [
        (lambda: table_two({}), "rows"),
        (lambda: table_two({("lidar", "nn"): summary(0.1)}), "representation 'lidar'"),
        (lambda: table_two({("kradar", "bfs"): summary(0.1)}), "search 'bfs'"),
        (lambda: table_two({("kradar",): summary(0.1)}), "rows"),
        (
            lambda: table_two({("kradar", "nn"): PRSummary(math.nan, 0, 0, 0, 0, 0, 0)}),
            r"rows\[\('kradar', 'nn'\)\]: AUC",
        ),
        (lambda: average_summaries({}), "per_pair"),
        (lambda: average_summaries({("kradar", "lay"): []}), "per_pair"),
        (
            lambda: average_summaries(
                {("kradar", "lay"): [summary(0.1), PRSummary(0, 0, 0, 0, 0, math.nan, 0)]}
            ),
            "recall_at_p80 is not finite in pair 1",
        ),
        (
            lambda: average_recalls({("kradar", "nn"): [{1: 0.5}, {1: math.nan}]}),
            "Recall@1 is not finite in pair 1",
        ),
        (lambda: average_recalls({("kradar", "nn"): [{1: 0.5}, {5: 0.5}]}), "differ in their N"),
        (lambda: average_recalls({}), "per_pair"),
        (lambda: table_two(ALL_ROWS, {("kradar", "nn"): {1: 0.5}}), "recall: its"),
        (
            lambda: table_two({("kradar", "nn"): summary(0.1)}, {("kradar", "nn"): {2: 0.5}}),
            r"recall\[\('kradar', 'nn'\)\]: Recall@2 is not a column",
        ),
        (
            lambda: table_two({("kradar", "nn"): summary(0.1)}, {("kradar", "nn"): {1: math.nan}}),
            "Recall@1 is not finite",
        ),
        (lambda: table_two(ALL_ROWS, reverse={}), "reverse: its"),
        (lambda: average_reverse({}), "per_pair"),
        (lambda: table_one({}), "choices"),
        (
            lambda: table_one({("kradar", "nn"): GridChoice(1, 2, 0.5, 0.5)}),
            "choices: search 'nn'",
        ),
        (lambda: write_table(table_two(ALL_ROWS), "x", formats=("xlsx",)), "formats"),
        (lambda: read_table_csv("/nonexistent/table.csv"), "path"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(InputError, match=argument):
        call()


def test_mismatched_row_shape_is_refused():
    with pytest.raises(InputError, match="rows"):
        tables.Table(labels=("a",), columns=("x", "y"), rows=((("n",), (1.0,)),))
