import math
import re
from pathlib import Path

import numpy as np
import pytest

from lookaround.errors import InputError
from lookaround.evaluate import GridChoice, PRSummary
from lookaround.report import new_figure
from lookaround.report.figures import plot_distance_matrix, save_figures
from lookaround.report.observations import Verdict, judge_observations
from lookaround.report.writer import write_report


def row(auc: float, r80: float) -> PRSummary:
    return PRSummary(auc, 0.5, 0.5, 0.5, 0.5, r80, 0.5)


# The paper's Table II (AUC, R@P=80%); the paper calls SeqSLAM vs LAY "mixed".
PAPER = {
    ("vanilla", "nn"): row(0.26, 0.00),
    ("kradar", "nn"): row(0.37, 0.06),
    ("vanilla", "seqslam"): row(0.47, 0.31),
    ("kradar", "seqslam"): row(0.52, 0.37),
    ("vanilla", "lay"): row(0.46, 0.32),
    ("kradar", "lay"): row(0.53, 0.36),
}


def verdicts(rows) -> list[Verdict]:
    return [o.verdict for o in judge_observations(rows)]


def test_the_papers_table_two():
    # No raw-scan rows: observation 1 cannot be tested; LAY vs SeqSLAM wins 2 of 4.
    assert verdicts(PAPER) == [Verdict.UNTESTED, Verdict.HELD, Verdict.HELD, Verdict.MIXED]
    fourth = judge_observations(PAPER)[3]
    assert [c.won for c in fourth.comparisons] == [False, True, True, False]


def full_table(scale: dict[str, float], search_bonus: dict[str, float]) -> dict:
    return {
        (r, s): row(scale[r] + search_bonus[s], scale[r] + search_bonus[s])
        for r in scale
        for s in search_bonus
    }


SCALE = {"raw-polar": 0.1, "raw-cartesian": 0.12, "vanilla": 0.3, "kradar": 0.4}
BONUS = {"nn": 0.0, "seqslam": 0.2, "lay": 0.3}


def test_every_observation_holds_on_a_table_built_to_satisfy_them():
    assert verdicts(full_table(SCALE, BONUS)) == [Verdict.HELD] * 4
    first = judge_observations(full_table(SCALE, BONUS))[0]
    assert len(first.comparisons) == 3 * 4 * 2  # searches x (learned, raw) pairs x metrics


def test_every_observation_fails_on_the_reversed_table():
    reversed_scale = {"raw-polar": 0.5, "raw-cartesian": 0.5, "vanilla": 0.3, "kradar": 0.2}
    reversed_bonus = {"nn": 0.3, "seqslam": 0.2, "lay": 0.1}
    assert verdicts(full_table(reversed_scale, reversed_bonus)) == [Verdict.NOT_HELD] * 4


def test_a_tie_is_not_a_win():
    rows = {("vanilla", "lay"): row(0.4, 0.3), ("vanilla", "seqslam"): row(0.4, 0.3)}
    assert verdicts(rows)[3] is Verdict.NOT_HELD


def test_bad_rows_are_refused():
    with pytest.raises(InputError, match="representation 'lidar'"):
        judge_observations({("lidar", "nn"): row(0.1, 0.1)})
    with pytest.raises(InputError, match="AUC"):
        judge_observations({("kradar", "nn"): row(math.nan, 0.1)})


def test_figure_links_are_relative_to_the_report_not_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fig, ax = new_figure()
    plot_distance_matrix(ax, np.ones((3, 3)))
    (png,) = save_figures(fig, Path("runs") / "x" / "figures" / "fig3")
    elsewhere = tmp_path / "shared.png"
    elsewhere.write_bytes(png.read_bytes())
    path = write_report(Path("runs") / "x", PAPER, figures={"a": png, "b": elsewhere})
    links = re.findall(r"!\[[ab]\]\(([^)]+)\)", path.read_text())
    assert links == ["figures/fig3.png", "../../shared.png"]
    assert all((path.parent / link).is_file() for link in links)


def test_report_shows_tables_figures_and_verdicts(tmp_path):
    fig, ax = new_figure()
    plot_distance_matrix(ax, np.ones((3, 3)))
    (png,) = save_figures(fig, tmp_path / "figures" / "fig3")
    choices = {("kradar", "lay"): GridChoice(37, 60, 0.6, 0.7)}
    path = write_report(tmp_path, PAPER, choices=choices, figures={"Fig. 3: ground truth": png})
    text = path.read_text()
    assert path == tmp_path / "report.md"
    assert "| kRadar | LAY | 37 | 60 |" in text
    assert "| kRadar | LAY | 0.53 | 0.50 | 0.50 | 0.50 | 0.50 | 0.36 |" in text
    assert "![Fig. 3: ground truth](figures/fig3.png)" in text
    assert "4. The mirrored search LAY boosts performance over SeqSLAM. **mixed** (" in text
    line = next(t for t in text.splitlines() if t.startswith("4. "))
    block = text.split(line)[1].split("\n\n")[0]
    n_won, n_all = block.count("(won)"), block.count("(won)") + block.count("(not won)")
    assert line.endswith(f"**mixed** ({n_won} of {n_all} won)") and 0 < n_won < n_all
    assert "1. Learned embeddings beat raw polar and Cartesian scans. **untested**\n" in text
    assert "kRadar LAY vs kRadar SeqSLAM, R@P=80%: 0.360 vs 0.370 (not won)" in text
    for name in ("table1.csv", "table1.tex", "table2.csv", "table2.md", "table2.tex"):
        assert (tmp_path / name).is_file()


def test_notes_are_the_final_section_of_a_report_written_once(tmp_path):
    plain = write_report(tmp_path / "plain", PAPER).read_text()
    notes = ["## This run", "", "- Map: traversal 0."]
    path = write_report(tmp_path / "noted", PAPER, notes=notes)
    assert path.read_text() == plain + "\n" + "\n".join(notes) + "\n"
    assert sorted(p.name for p in path.parent.iterdir() if p.name.startswith(".")) == []


def test_recall_columns_appear_in_table_two_and_the_verdicts_ignore_them(tmp_path):
    plain = write_report(tmp_path / "plain", PAPER).read_text()
    worse = {key: {1: 0.9} if key[1] != "nn" else {1: 0.1, 5: 0.2, 10: 0.3, 25: 0.4}
             for key in PAPER}  # fmt: skip
    text = write_report(tmp_path / "recall", PAPER, recall=worse).read_text()
    assert "| R@P=80% | R@1 | R@5 | R@10 | R@25 |" in text
    assert (
        "| kRadar | NN | 0.37 | 0.50 | 0.50 | 0.50 | 0.50 | 0.06 | 0.10 | 0.20 | 0.30 | 0.40 |"
        in text
    )
    assert "| kRadar | LAY | 0.53 | 0.50 | 0.50 | 0.50 | 0.50 | 0.36 | 0.90 | – | – | – |" in text
    observations = text[text.index("## The paper's observations") :]
    assert observations == plain[plain.index("## The paper's observations") :]
    assert (tmp_path / "recall" / "table2.csv").read_text().splitlines()[-1].endswith(",0.9,,,")


def test_the_training_free_rows_are_set_against_the_networks_in_numbers(tmp_path):
    from lookaround.report.observations import training_free_versus_networks

    rows = {
        **PAPER,
        ("fft-vlad", "nn"): row(0.40, 0.1),  # beats kRadar's 0.37
        ("scan-context", "nn"): row(0.30, 0.1),
        ("fft-vlad", "seqslam"): row(0.50, 0.3),  # below kRadar's 0.52
        ("raw-polar", "lay"): row(0.9, 0.9),  # raw: neither kind
    }
    contests = training_free_versus_networks(rows)
    assert [(c.search, c.training_free, c.network, c.won) for c in contests] == [
        ("nn", "fft-vlad", "kradar", True),
        ("seqslam", "fft-vlad", "kradar", False),
    ]  # no training-free LAY row: no contest there
    assert training_free_versus_networks(PAPER) == []
    text = write_report(tmp_path, rows).read_text()
    assert "the training-free descriptors win under 1 of 2 searches" in text
    assert "- NN: FFT-VLAD 0.400 vs kRadar 0.370 (training-free wins, +0.030)" in text
    assert "- SeqSLAM: FFT-VLAD 0.500 vs kRadar 0.520 (the network wins, -0.020)" in text
    assert "against the networks" not in write_report(tmp_path / "paper", PAPER).read_text()
