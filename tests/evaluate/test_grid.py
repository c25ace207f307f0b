import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.evaluate import (
    GridChoice,
    PRSummary,
    pr_curve,
    precision_at_recall,
    select_grid_point,
    select_grid_points,
)


def curve_with(precision_at_r80: float, n: int = 100):
    """A PR curve whose best precision at recall >= 0.8 is ``precision_at_r80``.

    The first 80 items are correct (recall 0.8 at precision 1 before any false
    positive); then false positives are added until precision falls to the target.
    """
    n_false = round(80 / precision_at_r80) - 80
    correct = np.r_[np.zeros(n_false, bool), np.ones(80, bool)]
    scores = np.arange(correct.size, dtype=float)
    return pr_curve(scores, correct, n_positives=n)


def summary_with(precision_at_r80: float, auc: float = 0.5) -> PRSummary:
    return PRSummary(auc, 0.5, 0.5, 0.5, 0.5, 0.5, precision_at_r80)


def test_constructed_curves_have_the_intended_precision():
    assert precision_at_recall(curve_with(0.5), 0.8) == pytest.approx(0.5)
    assert precision_at_recall(curve_with(0.8), 0.8) == pytest.approx(0.8)


def test_picks_the_known_best_point_of_curves():
    grid = {(R, W): curve_with(0.4) for R in (10, 20, 30) for W in (20, 40, 60)}
    grid[(20, 60)] = curve_with(0.8)
    grid[(30, 20)] = curve_with(0.5)
    choice = select_grid_point(grid)
    assert (choice.R, choice.W) == (20, 60)
    assert choice.precision_at_r80 == pytest.approx(0.8)


def test_accepts_summaries():
    grid = {(10, 20): summary_with(0.3), (5, 50): summary_with(0.7), (7, 30): summary_with(0.6)}
    assert select_grid_point(grid) == GridChoice(R=5, W=50, precision_at_r80=0.7, auc=0.5)


def test_ties_go_to_the_higher_auc_first():
    grid = {
        (10, 20): summary_with(0.6, auc=0.40),
        (20, 60): summary_with(0.6, auc=0.55),
        (5, 40): summary_with(0.6, auc=0.50),
        (30, 20): summary_with(0.5, auc=0.90),  # a higher AUC does not beat a higher P@R80
    }
    assert select_grid_point(grid) == GridChoice(R=20, W=60, precision_at_r80=0.6, auc=0.55)


def test_equal_auc_ties_go_to_the_smaller_w_then_the_smaller_r():
    grid = {
        (10, 60): summary_with(0.9),
        (30, 40): summary_with(0.9),
        (20, 40): summary_with(0.9),
        (5, 20): summary_with(0.1),
    }
    assert (select_grid_point(grid).R, select_grid_point(grid).W) == (20, 40)


def test_no_curve_reaching_80_percent_recall_picks_the_best_auc():
    def never(n_correct: int):  # recall never reaches 80 %: n_correct of 10 positives
        correct = np.r_[np.ones(n_correct, bool), np.zeros(2, bool)]
        return pr_curve(np.arange(correct.size, dtype=float), correct, n_positives=10)

    grid = {(9, 30): never(3), (4, 30): never(3), (2, 50): never(5), (1, 10): never(1)}
    choice = select_grid_point(grid)
    assert (choice.R, choice.W, choice.precision_at_r80) == (2, 50, 0.0)
    assert choice.auc > 0
    same = {(9, 30): never(3), (4, 30): never(3), (2, 50): never(3)}
    assert (select_grid_point(same).R, select_grid_point(same).W) == (4, 30)


def test_select_grid_points_tunes_each_row():
    grids = {
        ("kradar", "lay"): {(1, 2): summary_with(0.2), (3, 4): summary_with(0.6)},
        ("vanilla", "seqslam"): {(1, 2): summary_with(0.7), (3, 4): summary_with(0.6)},
    }
    chosen = select_grid_points(grids)
    assert chosen[("kradar", "lay")].R == 3
    assert chosen[("vanilla", "seqslam")].W == 2


@pytest.mark.parametrize(
    "grid, words",
    [
        ({}, "grid is empty"),
        ({(10,): summary_with(0.5)}, "(R, W) pairs"),
        ({(0, 10): summary_with(0.5)}, "(R, W) pairs"),
        ({(1.5, 10): summary_with(0.5)}, "(R, W) pairs"),
        ({(1, 10): summary_with(float("nan"))}, "non-finite"),
        ({(1, 10): 0.5}, "PRCurve or PRSummary"),
    ],
)
def test_bad_grids_are_named(grid, words):
    with pytest.raises(InputError, match="grid") as error:
        select_grid_point(grid)
    assert words in str(error.value)


def test_bad_grids_name_their_row():
    with pytest.raises(InputError, match=r"grids\[\('kradar', 'lay'\)\]: grid is empty"):
        select_grid_points({("kradar", "lay"): {}})
    with pytest.raises(InputError, match="grids is empty"):
        select_grid_points({})
