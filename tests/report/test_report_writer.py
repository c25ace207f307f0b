import re
from pathlib import Path

import numpy as np
import pytest
from report_helpers import Pair

from lookaround.core.errors import InputError
from lookaround.evaluate import GridChoice, PRSummary
from lookaround.report import new_figure
from lookaround.report.figures import plot_distance_matrix, save_figures
from lookaround.report.observations import Verdict, judge_observations
from lookaround.report.tables import read_table_csv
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


def paper_pairs(spread: float = 0.01) -> list[Pair]:
    """Three pairs per PAPER row whose means are the row (+-spread on two of them)."""
    return [
        Pair(r, s, f"q{i}", row(v.auc + d, v.recall_at_p80 + d))
        for (r, s), v in PAPER.items()
        for i, d in enumerate((-spread, 0.0, spread))
    ]


def verdicts(pairs) -> dict[str, Verdict]:
    return {o.number: o.verdict for o in judge_observations(pairs)}


def test_the_papers_table_two_as_three_identical_spreads_per_row():
    """Same spread on every row: the differences are constant over pairs, so every
    interval is the mean difference itself. No raw rows: 1 untested; LAY vs SeqSLAM for
    kRadar: +0.01 AUC, -0.01 R@P=80%: mixed; no reverse revisits: 4b untested."""
    got = verdicts(paper_pairs())
    assert got == {"1": Verdict.UNTESTED, "2": Verdict.HELD, "3": Verdict.HELD,
                   "4a": Verdict.MIXED, "4b": Verdict.UNTESTED}  # fmt: skip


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
    choices = {("kradar", "lay"): GridChoice(35, 40, 0.6, 0.7)}
    path = write_report(tmp_path, PAPER, choices=choices, figures={"Fig. 3: ground truth": png},
                        pairs=paper_pairs())  # fmt: skip
    text = path.read_text()
    assert path == tmp_path / "report.md"
    assert "| representation | search | R | R (paper) | W | W (paper) |" in text
    assert "| kRadar | LAY | 35 | 37 | 40 | 60 |" in text
    assert "| kRadar | LAY | 0.53 | 0.50 | 0.50 | 0.50 | 0.50 | 0.36 |" in text
    assert "![Fig. 3: ground truth](figures/fig3.png)" in text
    line = next(t for t in text.splitlines() if t.startswith("- **4a.** "))
    assert line == ("- **4a.** The mirrored search LAY boosts kRadar over SeqSLAM, on all test "
                    "queries. **mixed** (1 of 2 comparisons held)")  # fmt: skip
    assert "- **1.** Learned embeddings beat raw polar and Cartesian scans. **untested**\n" in text
    assert ("  - kRadar LAY vs kRadar SeqSLAM, R@P=80%: 0.360 vs 0.370, won on 0 of 3 pairs "
            "(lost 3), mean difference -0.010, 95% interval [-0.010, -0.010]: **below zero**"
            ) in text  # fmt: skip
    for name in ("table1.csv", "table1.tex", "table2.csv", "table2.md", "table2.tex",
                 "table2_paper.csv", "table2_paper.md", "table2_paper.tex"):  # fmt: skip
        assert (tmp_path / name).is_file()


def test_table_two_beside_the_papers_has_its_values_in_adjacent_columns(tmp_path):
    ours = {**{key: row(0.9, 0.8) for key in PAPER}, ("raw-polar", "nn"): row(0.2, 0.1)}
    text = write_report(tmp_path, ours).read_text()
    assert ("| representation | search | AUC | AUC (paper) | max F1 | max F1 (paper) | max F2 "
            "| max F2 (paper) | max F0.5 | max F0.5 (paper) | R@P=60% | R@P=60% (paper) "
            "| R@P=80% | R@P=80% (paper) |") in text  # fmt: skip
    assert ("| kRadar | NN | 0.90 | 0.37 | 0.50 | 0.41 | 0.50 | 0.40 | 0.50 | 0.41 | 0.50 "
            "| 0.16 | 0.80 | 0.06 |") in text  # fmt: skip
    assert (
        "| raw polar | NN | 0.20 | – | 0.50 | – | 0.50 | – | 0.50 | – | 0.50 | – | 0.10 | – |"
    ) in text  # fmt: skip: the paper has no raw-scan rows
    back = read_table_csv(tmp_path / "table2_paper.csv")
    values = dict(back.rows)[("vanilla", "lay")]
    assert values[1::2] == (0.46, 0.48, 0.36, 0.60, 0.39, 0.32)  # the paper's, verbatim
    assert values[0::2] == (0.9, 0.5, 0.5, 0.5, 0.5, 0.8)


def test_the_headline_is_reported_beside_the_papers(tmp_path):
    pairs = [Pair("kradar", s, f"q{i}", row(0.5, v))
             for s, values in (("nn", (0.05, 0.1, 0.0)), ("seqslam", (0.3, 0.4, 0.35)),
                               ("lay", (0.2, 0.3, 0.25)))
             for i, v in enumerate(values)]  # fmt: skip
    rows = {("kradar", s): row(0.5, 0.1) for s in ("nn", "seqslam", "lay")}
    text = write_report(tmp_path, rows, pairs=pairs).read_text()
    section = text[text.index("## The headline") :].split("\n## ")[0]
    assert "kRadar SeqSLAM 0.37 vs kRadar NN 0.06 (+0.31)" in section
    assert (
        "Here: kRadar SeqSLAM (the kRadar sequence search of higher mean) 0.35 vs "
        "kRadar NN 0.05 (+0.30)." in section
    )
    assert "won on 3 of 3 pairs (lost 0)" in section and "**held**" in section
    assert "## The headline" not in write_report(tmp_path / "none", PAPER).read_text()


def test_the_following_searches_are_judged_when_their_rows_are_there(tmp_path):
    pairs = [Pair("kradar", s, f"q{i}", row(v, v))
             for s, values in (("seqslam", (0.5, 0.6, 0.55)), ("seqslam-spaced", (0.8, 0.9, 0.85)))
             for i, v in enumerate(values)]  # fmt: skip
    rows = {("kradar", s): row(0.5, 0.1) for s in ("seqslam", "seqslam-spaced")}
    text = write_report(tmp_path, rows, pairs=pairs).read_text()
    section = text[text.index("## Beyond the paper: following the vehicle") :].split("\n## ")[0]
    assert "- **S1.** Keyframes spaced by odometry" in section and "**held**" in section
    assert "- **S2.** The speed-following searches" in section and "**untested**" in section
    only = {("kradar", "seqslam"): rows["kradar", "seqslam"]}
    plain = write_report(tmp_path / "plain", only, pairs=pairs[:3]).read_text()
    assert "following the vehicle" not in plain  # no new search: no section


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


def test_pairs_of_other_rows_than_the_tables_are_refused(tmp_path):
    with pytest.raises(InputError, match="pairs: their"):
        write_report(tmp_path, {("kradar", "nn"): row(0.1, 0.1)}, pairs=paper_pairs())
