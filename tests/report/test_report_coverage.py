"""Coverage and the precision of the matched scans: per pair, their means and Table II's
last columns."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.evaluate import Coverage, PRSummary, evaluate_matches, match_coverage
from lookaround.match import Matches
from lookaround.report import average_coverage, read_table_csv, table_two, write_table


def test_coverage_and_precision_count_the_matched_scans_apart():
    map_xy = np.column_stack([np.arange(10.0) * 10, np.zeros(10)])
    query_xy = map_xy[[0, 1, 2, 3, 4]]
    index = np.array([0, 5, -1, 3, -1])  # 3 matched, 2 of them right
    matches = Matches(index, np.where(index >= 0, 0.5, np.nan), np.sign(index + 1).astype(np.int8))
    evaluation = evaluate_matches(matches, map_xy, query_xy, radius=5.0)
    found = match_coverage(matches, evaluation.correct)
    assert found == Coverage(coverage=3 / 5, precision=2 / 3)
    none = Matches(np.full(5, -1), np.full(5, np.nan), np.zeros(5, np.int8))
    assert math.isnan(match_coverage(none, np.zeros(5, bool)).precision)
    with pytest.raises(InputError, match="correct has 4 values for 5 matches"):
        match_coverage(matches, np.zeros(4, bool))


def test_means_leave_out_the_pairs_without_a_match_from_the_precision():
    means = average_coverage(
        {("kradar", "lay"): [Coverage(0.5, 0.8), Coverage(1.0, 0.6), Coverage(0.0, math.nan)]}
    )
    assert means["kradar", "lay"].coverage == pytest.approx(0.5)
    assert means["kradar", "lay"].precision == pytest.approx(0.7)
    with pytest.raises(InputError, match="holds no pair coverage"):
        average_coverage({("kradar", "lay"): []})


def test_table_two_shows_coverage_and_precision_after_its_other_columns(tmp_path):
    rows = {
        ("kradar", "nn"): PRSummary(*(0.5,) * 7),
        ("kradar", "lay-spaced"): PRSummary(*(0.9,) * 7),
    }
    coverage = {
        ("kradar", "nn"): Coverage(1.0, 0.97),
        ("kradar", "lay-spaced"): Coverage(0.92, math.nan),
    }
    table = table_two(rows, coverage=coverage)
    assert table.columns == (*table_two(rows).columns, "coverage", "matched prec.")
    assert [names for names, _ in table.rows] == [("kradar", "nn"), ("kradar", "lay-spaced")]
    assert table.rows[0][1][-2:] == (1.0, 0.97)
    write_table(table, tmp_path / "t")
    assert "| kRadar | LAY-spaced | 0.90 |" in (tmp_path / "t.md").read_text()
    back = read_table_csv(tmp_path / "t.csv")
    assert back.rows[1][1][-2] == 0.92 and math.isnan(back.rows[1][1][-1])
    with pytest.raises(InputError, match="coverage: its"):
        table_two(rows, coverage={("kradar", "nn"): Coverage(1.0, 1.0)})
