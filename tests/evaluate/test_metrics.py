import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lookaround.core.errors import InputError
from lookaround.evaluate import (
    auc,
    f_beta,
    pr_curve,
    precision_at_recall,
    recall_at_precision,
    summarise,
)


def test_hand_computed_curve():
    # scores:   0.1  0.2  0.2  0.4  0.5  nan
    # correct:   T    F    T    T    F    T
    scores = np.array([0.1, 0.2, 0.2, 0.4, 0.5, np.nan])
    correct = np.array([True, False, True, True, False, True])
    curve = pr_curve(scores, correct, n_positives=5)
    np.testing.assert_array_equal(curve.threshold, [0.1, 0.2, 0.4, 0.5])
    np.testing.assert_allclose(curve.precision, [1.0, 2 / 3, 3 / 4, 3 / 5])
    np.testing.assert_allclose(curve.recall, [0.2, 0.4, 0.6, 0.6])
    # AUC: (0, 1) -> (0.2, 1) -> (0.4, 2/3) -> (0.6, 3/4) -> (0.6, 3/5)
    expected_auc = 0.2 * 1.0 + 0.2 * (1 + 2 / 3) / 2 + 0.2 * (2 / 3 + 3 / 4) / 2
    assert auc(curve) == pytest.approx(expected_auc)
    s = summarise(curve)
    f1 = [2 * p * r / (p + r) for p, r in zip(curve.precision, curve.recall, strict=True)]
    assert s.max_f1 == pytest.approx(max(f1))
    assert s.recall_at_p60 == pytest.approx(0.6)
    assert s.recall_at_p80 == pytest.approx(0.2)
    assert s.precision_at_r80 == 0.0
    assert precision_at_recall(curve, 0.4) == pytest.approx(3 / 4)


def test_f_beta_known_values():
    np.testing.assert_allclose(f_beta(0.5, 1.0, 1.0), 2 / 3)
    np.testing.assert_allclose(f_beta(0.5, 1.0, 2.0), 5 * 0.5 / (4 * 0.5 + 1))
    np.testing.assert_allclose(f_beta(0.5, 1.0, 0.5), 1.25 * 0.5 / (0.25 * 0.5 + 1))
    assert f_beta(0.0, 0.0, 1.0) == 0.0


def test_perfect_ranking_has_unit_auc_and_scores():
    scores = np.arange(10.0)
    curve = pr_curve(scores, np.ones(10, bool), n_positives=10)
    s = summarise(curve)
    assert s.auc == pytest.approx(1.0)
    assert s.max_f1 == s.max_f2 == s.max_f05 == pytest.approx(1.0)
    assert s.recall_at_p80 == 1.0


def test_nothing_accepted_gives_zeros():
    curve = pr_curve(np.full(4, np.nan), np.ones(4, bool), n_positives=4)
    assert curve.recall.size == 0
    s = summarise(curve)
    assert s.auc == 0 and s.max_f1 == 0 and s.recall_at_p60 == 0


@settings(max_examples=80, deadline=None)
@given(
    data=st.lists(st.tuples(st.integers(0, 6), st.booleans()), min_size=1, max_size=40),
    extra_positives=st.integers(0, 5),
)
def test_curve_properties(data, extra_positives):
    scores = np.array([float(s) for s, _ in data])
    correct = np.array([c for _, c in data])
    n_pos = int(correct.sum()) + extra_positives
    if n_pos == 0:
        return
    curve = pr_curve(scores, correct, n_pos)
    assert (np.diff(curve.recall) >= 0).all()
    assert (np.diff(curve.threshold) > 0).all()
    for t, p, r in zip(curve.threshold, curve.precision, curve.recall, strict=True):
        accepted = scores <= t
        assert p == pytest.approx(correct[accepted].mean())
        assert r == pytest.approx(correct[accepted].sum() / n_pos)
    s = summarise(curve)
    assert 0 <= s.auc <= curve.recall.max() + 1e-12
    assert s.recall_at_p80 <= s.recall_at_p60


def test_errors():
    with pytest.raises(InputError, match="no positives"):
        pr_curve(np.ones(3), np.zeros(3, bool), 0)
    with pytest.raises(InputError, match="differ in length"):
        pr_curve(np.ones(3), np.zeros(2, bool), 1)
    with pytest.raises(InputError, match="inf"):
        pr_curve(np.array([1.0, np.inf]), np.ones(2, bool), 2)
    with pytest.raises(InputError, match="more correct items"):
        pr_curve(np.ones(3), np.ones(3, bool), 2)


def test_recall_at_precision_none_reaching():
    curve = pr_curve(np.arange(4.0), np.array([False, True, False, False]), 1)
    assert recall_at_precision(curve, 0.6) == 0.0
    assert recall_at_precision(curve, 0.5) == 1.0
