"""The paired verdicts on hand-made pair tables: all wins, all losses, a tie, one outlier."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from report_helpers import Pair

from lookaround.core.errors import InputError
from lookaround.evaluate import PRSummary, ReverseRevisits
from lookaround.report.observations import (
    Verdict,
    headline,
    judge_following,
    judge_invariance,
    judge_observations,
    verdict,
)
from lookaround.report.paired import Outcome, bootstrap_interval, compare_pairs


def summary(auc: float, r80: float) -> PRSummary:
    return PRSummary(auc, 0.5, 0.5, 0.5, 0.5, r80, 0.5)


def table(values: dict[tuple[str, str], list[float]]) -> list[Pair]:
    """One Pair per row and query, AUC = R@P=80% = the given value of that query."""
    return [Pair(r, s, f"q{i}", summary(v, v)) for (r, s), vs in values.items()
            for i, v in enumerate(vs)]  # fmt: skip


def observation(pairs, number):
    return next(o for o in judge_observations(pairs) if o.number == number)


LAY, SEQ = ("kradar", "lay"), ("kradar", "seqslam")


def test_all_wins_hold_with_an_interval_above_zero():
    pairs = table({LAY: [0.5, 0.6, 0.7, 0.55, 0.65], SEQ: [0.4, 0.5, 0.6, 0.5, 0.5]})
    fourth = observation(pairs, "4a")
    assert fourth.verdict is Verdict.HELD
    for c in fourth.comparisons:
        assert (c.wins, c.losses, len(c.pairs)) == (5, 0, 5)
        assert 0 < c.low <= c.mean_difference <= c.high
        assert c.mean_difference == pytest.approx(0.1)
        assert c.outcome is Outcome.ABOVE


def test_all_losses_are_not_held_and_below_zero():
    pairs = table({LAY: [0.4, 0.5, 0.6], SEQ: [0.5, 0.6, 0.8]})
    fourth = observation(pairs, "4a")
    assert fourth.verdict is Verdict.NOT_HELD
    assert all(c.wins == 0 and c.high < 0 and c.outcome is Outcome.BELOW
               for c in fourth.comparisons)  # fmt: skip


def test_a_tie_on_every_pair_is_not_held():
    pairs = table({LAY: [0.4, 0.5, 0.6], SEQ: [0.4, 0.5, 0.6]})
    fourth = observation(pairs, "4a")
    assert fourth.verdict is Verdict.NOT_HELD
    for c in fourth.comparisons:
        assert (c.wins, c.losses, c.low, c.high) == (0, 0, 0.0, 0.0)
        assert c.outcome is Outcome.SPANS


def test_one_huge_win_among_losses_is_not_held_though_the_mean_is_positive():
    candidate = [0.95] + [0.40] * 9
    baseline = [0.05] + [0.45] * 9
    pairs = table({LAY: candidate, SEQ: baseline})
    fourth = observation(pairs, "4a")
    for c in fourth.comparisons:
        assert c.mean_difference > 0  # a mean-only rule would call this a win
        assert (c.wins, c.losses) == (1, 9)
        assert c.low < 0 < c.high and not c.held
    assert fourth.verdict is Verdict.NOT_HELD


def test_one_final_pair_gives_no_interval_and_an_undetermined_verdict():
    pairs = table({LAY: [0.9], SEQ: [0.1]})
    fourth = observation(pairs, "4a")
    assert fourth.verdict is Verdict.UNDETERMINED
    for c in fourth.comparisons:
        assert c.wins == 1 and math.isnan(c.low) and math.isnan(c.high)
        assert c.outcome is Outcome.UNDEFINED and not c.held


def test_mixed_when_some_comparisons_hold():
    # kRadar beats vanilla clearly under NN, not at all under LAY
    pairs = table(
        {
            ("kradar", "nn"): [0.5, 0.6, 0.7],
            ("vanilla", "nn"): [0.1, 0.2, 0.3],
            ("kradar", "lay"): [0.5, 0.6, 0.7],
            ("vanilla", "lay"): [0.6, 0.7, 0.8],
        }
    )
    third = observation(pairs, "3")
    assert third.verdict is Verdict.MIXED
    assert [c.held for c in third.comparisons] == [True, True, False, False]


def test_only_rows_present_are_compared_and_missing_ones_leave_observations_untested():
    pairs = table({LAY: [0.5, 0.6], SEQ: [0.4, 0.5]})
    judged = {o.number: o for o in judge_observations(pairs)}
    assert [judged[n].verdict for n in ("1", "2", "3")] == [Verdict.UNTESTED] * 3
    assert all(judged[n].comparisons == () for n in ("1", "2", "3"))
    assert verdict([]) is Verdict.UNTESTED


def test_observation_comparisons_cover_every_network_raw_and_search_combination():
    reps = ("raw-polar", "raw-cartesian", "vanilla", "kradar", "fft-vlad")
    pairs = table({(r, s): [0.1, 0.2] for r in reps for s in ("nn", "seqslam", "lay")})
    judged = {o.number: o for o in judge_observations(pairs)}
    first = {(c.candidate, c.baseline) for c in judged["1"].comparisons}
    assert len(judged["1"].comparisons) == 3 * 2 * 2 * 2  # searches x networks x raw x metrics
    assert (("kradar", "lay"), ("raw-cartesian", "lay")) in first
    assert not any("fft-vlad" in (c[0], b[0]) for c, b in first)  # neither raw nor network
    second = {(c.candidate, c.baseline) for c in judged["2"].comparisons}
    assert second == {((r, s), (r, "nn")) for r in reps for s in ("seqslam", "lay")}
    assert {c.candidate for c in judged["4a"].comparisons} == {LAY}


def test_pairs_are_matched_by_name_and_only_shared_pairs_count():
    c = compare_pairs(LAY, SEQ, "AUC", {"a": 0.5, "b": 0.7, "c": 0.9}, {"c": 0.1, "a": 0.4})
    assert c.pairs == ("a", "c") and c.candidate_values == (0.5, 0.9)
    assert c.baseline_values == (0.4, 0.1)
    assert compare_pairs(LAY, SEQ, "AUC", {"a": 0.5}, {"b": 0.4}) is None


def reverse(n, recall, auc):
    return ReverseRevisits(n, recall, auc)


def test_reverse_revisits_use_only_the_pairs_that_have_them():
    """LAY finds the reverse revisits that SeqSLAM misses on the three pairs that have
    any; the fourth pair has none and is left out of 4b; over all queries they tie."""
    pairs = []
    for q, n in enumerate((5, 8, 3, 0)):
        lay = reverse(n, 0.8 + 0.05 * q, 0.7) if n else reverse(0, math.nan, math.nan)
        seq = reverse(n, 0.0, 0.02 * q) if n else reverse(0, math.nan, math.nan)
        pairs += [Pair("kradar", "lay", f"q{q}", summary(0.5, 0.4), lay),
                  Pair("kradar", "seqslam", f"q{q}", summary(0.5, 0.4), seq)]  # fmt: skip
    judged = {o.number: o for o in judge_observations(pairs)}
    assert judged["4a"].verdict is Verdict.NOT_HELD
    assert judged["4b"].verdict is Verdict.HELD
    assert [c.metric for c in judged["4b"].comparisons] == ["reverse AUC", "reverse R@1"]
    assert all(c.pairs == ("q0", "q1", "q2") for c in judged["4b"].comparisons)


def test_the_headline_takes_kradars_best_sequence_search_against_nn():
    pairs = table({("kradar", "nn"): [0.05, 0.1, 0.0], ("kradar", "seqslam"): [0.3, 0.4, 0.35],
                   ("kradar", "lay"): [0.4, 0.45, 0.4]})  # fmt: skip
    found = headline(pairs)
    assert found.comparison.candidate == ("kradar", "lay")
    assert found.comparison.baseline == ("kradar", "nn")
    assert found.comparison.metric == "R@P=80%" and found.comparison.held
    assert found.comparison.mean_difference == pytest.approx(0.8 / 3 + 0.1)
    assert (found.paper_search, found.paper_sequence, found.paper_nn) == ("seqslam", 0.37, 0.06)
    assert headline(table({("kradar", "nn"): [0.1]})) is None


def test_invariance_compares_kradar_nn_with_every_non_invariant_nn_row_on_opposite_recall():
    """kRadar NN finds the opposite pass on every pair, vanilla and raw polar rarely; Scan
    Context (rotation invariant by construction) is not a baseline; a pair that did not
    measure it (NaN) is left out."""

    def rows(representation, values):
        reverse = [ReverseRevisits(10, 0.1, 0.1, v) for v in values]
        return [Pair(representation, "nn", f"q{i}", summary(0.5, 0.5), r)
                for i, r in enumerate(reverse)]  # fmt: skip

    pairs = [
        *rows("kradar", [0.6, 0.7, 0.65, math.nan]),
        *rows("vanilla", [0.2, 0.1, 0.3, 0.9]),
        *rows("raw-polar", [0.1, 0.1, 0.2, 0.9]),
        *rows("scan-context", [0.9] * 4),
    ]
    judged = judge_invariance(pairs)
    assert [c.baseline for c in judged.comparisons] == [("raw-polar", "nn"), ("vanilla", "nn")]
    assert all(c.pairs == ("q0", "q1", "q2") for c in judged.comparisons)
    assert judged.verdict is Verdict.HELD
    flipped = [Pair(p.representation, "nn", p.query_name, p.summary,
                    ReverseRevisits(10, 0.1, 0.1, 1 - p.reverse.opposite_recall))
               for p in pairs]  # fmt: skip
    assert judge_invariance(flipped).verdict is Verdict.NOT_HELD
    assert judge_invariance(rows("kradar", [0.5, 0.6])).verdict is Verdict.UNTESTED


def test_following_compares_each_new_search_with_the_constant_speed_one_of_its_direction():
    """S1: the spaced searches against SeqSLAM / LAY (forward / both), per representation;
    S2: the speed-following ones likewise; a row that is absent is not compared."""
    pairs = table({
        ("kradar", "seqslam"): [0.6, 0.7, 0.5, 0.6], ("kradar", "lay"): [0.6, 0.7, 0.6, 0.6],
        ("kradar", "seqslam-spaced"): [0.9, 0.9, 0.8, 0.9],
        ("kradar", "lay-spaced"): [0.9, 0.95, 0.9, 0.9],
        ("kradar", "lay-follow"): [0.5, 0.6, 0.5, 0.5],
        ("raw-polar", "lay"): [0.5] * 4, ("raw-polar", "lay-spaced"): [0.4, 0.6, 0.6, 0.6],
    })  # fmt: skip
    spaced, follow = judge_following(pairs)
    assert (spaced.number, follow.number) == ("S1", "S2")
    assert {(c.candidate, c.baseline) for c in spaced.comparisons} == {
        (("kradar", "seqslam-spaced"), ("kradar", "seqslam")),
        (("kradar", "lay-spaced"), ("kradar", "lay")),
        (("raw-polar", "lay-spaced"), ("raw-polar", "lay")),
    }
    kradar = [c for c in spaced.comparisons if c.candidate[0] == "kradar"]
    assert all(c.held for c in kradar) and spaced.verdict is Verdict.MIXED  # raw lost a day
    assert {c.baseline for c in follow.comparisons} == {("kradar", "lay")}
    assert follow.verdict is Verdict.NOT_HELD
    assert judge_following(table({LAY: [0.5, 0.6]}))[0].verdict is Verdict.UNTESTED


def test_the_bootstrap_is_seeded_and_covers_the_mean():
    d = [0.1, -0.2, 0.3, 0.05, 0.0, 0.2]
    assert bootstrap_interval(d, seed=3) == bootstrap_interval(d, seed=3)
    low, high = bootstrap_interval(d)
    assert low < np.mean(d) < high
    assert min(d) <= low and high <= max(d)


@settings(max_examples=40, deadline=None)
@given(d=st.lists(st.floats(-1, 1), min_size=2, max_size=12))
def test_the_interval_is_ordered_and_within_the_differences(d):
    low, high = bootstrap_interval(d, resamples=500)
    assert min(d) - 1e-12 <= low <= high <= max(d) + 1e-12


def test_a_shift_of_every_difference_shifts_the_interval():
    d = np.array([0.1, -0.2, 0.3, 0.05])
    low, high = bootstrap_interval(d)
    shifted = bootstrap_interval(d + 0.5)
    assert shifted == pytest.approx((low + 0.5, high + 0.5))


@pytest.mark.parametrize(
    "call, argument",
    [
        (lambda: bootstrap_interval([0.1, math.nan]), "differences"),
        (lambda: bootstrap_interval([0.1, 0.2], resamples=0), "resamples"),
        (lambda: bootstrap_interval([0.1, 0.2], level=1.0), "level"),
        (lambda: judge_observations([Pair("lidar", "nn", "q", summary(0.1, 0.1))]), "lidar"),
        (lambda: judge_observations(table({LAY: [0.1]}) * 2), "given twice"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(InputError, match=argument):
        call()
