import math

import pytest

from lookaround.errors import InputError
from lookaround.evaluate import GridChoice, PRSummary
from lookaround.report import tables
from lookaround.report.tables import (
    average_summaries,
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


ALL_ROWS = {
    (r, s): summary(0.1 * i + 0.01 * j)
    for i, r in enumerate(tables.REPRESENTATIONS)
    for j, s in enumerate(tables.SEARCHES)
}


def test_average_summaries_is_the_mean_over_pairs():
    per_pair = {("kradar", "lay"): [summary(0.2), summary(0.4), summary(0.9)]}
    mean = average_summaries(per_pair)[("kradar", "lay")]
    assert mean.auc == pytest.approx(0.5)
    assert mean.recall_at_p80 == pytest.approx(0.5 + 5 / 1000)
    assert mean.precision_at_r80 == pytest.approx(0.5 + 6 / 1000)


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
