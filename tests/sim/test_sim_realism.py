"""The realism diagnostics that compare power distributions band by band."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lookaround.core.errors import InputError
from lookaround.sim.output import native_levels, pooled_output_table
from lookaround.sim.realism import (
    band_quantiles,
    band_weak_returns,
    floor_clustering,
    match_band_distributions,
    native_count_ratios,
    native_transitions,
    weak_returns,
)


def quantised(rng, shape, scale):
    """Scans whose powers are multiples of 1/255, as the sensor's, with many ties."""
    return np.minimum(np.round(rng.exponential(scale, shape) * 255), 255) / 255


def test_band_quantiles_known_answer():
    scans = np.zeros((2, 4, 6))
    scans[:, :, :3] = 0.1
    scans[:, :, 3:] = np.arange(3) / 10  # 0, 0.1, 0.2 in every row of the second band
    q = band_quantiles(scans, [0.0, 0.5, 1.0], band_bins=3)
    np.testing.assert_allclose(q, [[0.1, 0.1, 0.1], [0.0, 0.1, 0.2]])
    # the remainder past the last whole band is dropped
    assert band_quantiles(scans, [0.5], band_bins=4).shape == (1, 1)


def test_matching_gives_each_band_the_reference_distribution():
    rng = np.random.default_rng(3)
    scans = quantised(rng, (5, 40, 128), 0.03)
    reference = quantised(rng, (3, 40, 128), 0.06)
    reference[:, :, 64:] *= 0.5  # the second band darker than the first
    out = match_band_distributions(scans, reference, band_bins=64)
    qs = np.linspace(0.05, 0.95, 19)
    np.testing.assert_allclose(
        band_quantiles(out, qs), band_quantiles(reference, qs), atol=1.5 / 255
    )
    # before matching the bands differed from the reference by far more than that
    assert np.abs(band_quantiles(scans, qs) - band_quantiles(reference, qs)).max() > 10 / 255


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_matching_maps_the_ranks_inside_and_leaves_the_rest(seed, a, b):
    low, high = min(a, b), max(a, b)
    rng = np.random.default_rng(seed)
    scans = rng.random((2, 8, 20))  # distinct powers: every rank is exact
    reference = rng.random((3, 5, 20))
    out = match_band_distributions(scans, reference, band_bins=8, ranks=(low, high))
    for cut in (slice(0, 8), slice(8, 16)):
        x, y = scans[:, :, cut].ravel(), out[:, :, cut].ravel()
        rank = np.argsort(np.argsort(x)) / (x.size - 1)
        inside = (rank >= low) & (rank <= high)
        np.testing.assert_array_equal(y[~inside], x[~inside])
        np.testing.assert_allclose(y[inside], np.quantile(reference[:, :, cut], rank[inside]))
    # bins 16-19 lie past the last whole band
    np.testing.assert_array_equal(out[:, :, 16:], scans[:, :, 16:])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_matching_never_makes_a_stronger_bin_weaker(seed):
    rng = np.random.default_rng(seed)
    scans = quantised(rng, (2, 8, 16), 0.05)  # many ties, broken at random
    out = match_band_distributions(scans, rng.random((3, 5, 16)), band_bins=8)
    for cut in (slice(0, 8), slice(8, 16)):
        x, y = scans[:, :, cut].ravel(), out[:, :, cut].ravel()
        stronger = x[:, None] < x[None, :]
        assert np.all((y[:, None] <= y[None, :])[stronger])


def test_matching_a_set_onto_itself_changes_nothing():
    scans = quantised(np.random.default_rng(5), (3, 30, 64), 0.04)
    np.testing.assert_allclose(match_band_distributions(scans, scans, band_bins=32), scans)


def test_matching_is_reproducible_with_its_seed():
    rng = np.random.default_rng(9)
    scans, reference = quantised(rng, (2, 10, 16), 0.05), rng.random((2, 10, 16))
    first = match_band_distributions(scans, reference, band_bins=8, seed=4)
    np.testing.assert_array_equal(
        first, match_band_distributions(scans, reference, band_bins=8, seed=4)
    )


@pytest.mark.parametrize(
    "scans, reference, kwargs, message",
    [
        (np.zeros((2, 4, 8)), np.zeros((2, 4, 6)), {}, "range bins"),
        (np.zeros((4, 8)), np.zeros((2, 4, 8)), {}, "scans must be"),
        (np.zeros((2, 4, 8)), np.full((2, 4, 8), np.nan), {}, "reference contains NaN"),
        (np.zeros((2, 4, 8)), np.zeros((2, 4, 8)), {"band_bins": 0}, "band_bins"),
        (np.zeros((2, 4, 8)), np.zeros((2, 4, 8)), {"band_bins": 9}, "band_bins"),
        (np.zeros((2, 4, 8)), np.zeros((2, 4, 8)), {"ranks": (0.6, 0.4)}, "ranks"),
        (np.zeros((2, 4, 8)), np.zeros((2, 4, 8)), {"ranks": (-0.1, 1.0)}, "ranks"),
    ],
)
def test_matching_rejects_bad_input(scans, reference, kwargs, message):
    with pytest.raises(InputError, match=message):
        match_band_distributions(scans, reference, **{"band_bins": 4, **kwargs})


def test_band_quantiles_rejects_bad_quantiles():
    with pytest.raises(InputError, match="quantiles"):
        band_quantiles(np.zeros((1, 4, 8)), [0.5, 1.5], band_bins=4)
    with pytest.raises(InputError, match="scans must be"):
        band_quantiles(np.zeros((0, 4, 8)), [0.5], band_bins=4)


def test_weak_returns_known_answer():
    # output steps of 1/1785 (the mean of seven 8-bit native bins)
    steps = np.array([0, 0, 0, 6, 18, 19, 84, 85, 300, 0])
    floor, near, log_mean = weak_returns(steps / 1785)
    assert floor == pytest.approx(0.4) and near == pytest.approx(0.2)
    weak = [0, 0, 0, 6, 18, 19, 84, 0]
    assert log_mean == pytest.approx(np.mean(np.log1p(weak)))
    # no weak bin at all
    np.testing.assert_allclose(weak_returns(np.full(5, 0.5)), [0.0, 0.0, 0.0])
    with pytest.raises(InputError):
        weak_returns(np.zeros(0))


def test_band_weak_returns_per_band():
    scans = np.zeros((2, 3, 8))
    scans[:, :, 4:] = 12 / 1785  # the second band just above the floor
    out = band_weak_returns(scans, band_bins=4)
    np.testing.assert_allclose(out, [[1.0, 0.0, 0.0], [0.0, 1.0, np.log1p(12)]])
    with pytest.raises(InputError):
        band_weak_returns(scans, band_bins=9)


def load_benchmark(name: str):
    """A script of benchmarks/ as a module."""
    path = Path(__file__).resolve().parents[2] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("n_runs", [1, 3, 6, 30])
def test_sim_realism_figure_takes_any_number_of_runs(n_runs):
    bench = load_benchmark("sim_realism")
    rng = np.random.default_rng(n_runs)
    travelled = 2.0 * np.arange(bench.RUN)  # metres
    runs = [(quantised(rng, (bench.RUN, 40, 64), 0.03), travelled) for _ in range(n_runs)]
    scans = bench.one_scan_a_run(runs)
    assert len(scans) == n_runs
    chosen = bench.figure_scan(scans)
    assert chosen is scans[min(5, n_runs - 1)]
    stats = bench.mean_statistics(runs)
    figure = bench.realism_figure(scans[0], chosen, stats, {0: stats})
    assert len(figure.axes) == 8


def test_sim_realism_counts_the_lattice_steps_per_band(capsys):
    bench = load_benchmark("sim_realism")
    # one band of 64 bins: 8 bins at one native level of 2 counts (step 6), 4 at 3 counts
    # (step 9), 2 off the lattice (step 3); the rest at the floor
    steps = np.zeros((1, 2, 64), dtype=int)
    steps[0, 0, :8] = 6
    steps[0, 0, 8:12] = 9
    steps[0, 1, :2] = 3
    scans = steps / (255 * 7)
    bench.print_lattice_steps(scans, {0: np.zeros((1, 2, 64))})
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 3  # header, rule, the one band
    cells = [c.strip() for c in out[2].split("|")[1:-1]]
    assert cells[1] == f"{8 / 128:.4f} / 0.0000"  # step 6
    assert cells[2] == f"{4 / 128:.4f} / 0.0000"  # step 9
    assert cells[3] == "0.0000 / 0.0000"  # step 12
    assert cells[-1] == f"{2 / 128:.4f} / 0.0000"  # off the lattice


DB_PER_UNIT = 129.4
# native levels of 1..7 power counts at 129.4 dB a unit: round(2550 / 129.4 log10 c)
LEVEL = {1: 0, 2: 6, 3: 9, 4: 12, 5: 14, 6: 15, 7: 17}


def test_native_count_ratios_known_answer():
    # 8 bins at 2 counts, 4 at 3, 2 at 4, 1 at 5: each count twice as common as the next
    levels = [LEVEL[2]] * 8 + [LEVEL[3]] * 4 + [LEVEL[4]] * 2 + [LEVEL[5]] + [LEVEL[1]] * 5
    ratios = native_count_ratios(np.array(levels).reshape(4, 5), DB_PER_UNIT, (2, 3, 4))
    np.testing.assert_allclose(ratios, [2.0, 2.0, 2.0])
    with pytest.raises(InputError, match="share a native level"):
        native_count_ratios(np.array(levels), DB_PER_UNIT, (11,))  # 11 and 12 counts: 21


def test_native_transitions_known_answer():
    levels = np.array([[9, 0, 0, 9, 9, 6], [12, 6, 6, 6, 0, 0]])
    moves = native_transitions(levels, ((9, 0), (6, 6), (0, 0), (12, 6), (14, 0)))
    np.testing.assert_allclose(moves[:4], [1 / 3, 2 / 3, 2 / 3, 1.0])
    assert np.isnan(moves[4])  # no bin at level 14


def test_native_levels_of_one_look_follow_the_exponential_law():
    # one look of uniform diffuse power: counts floor(m E), E a unit exponential, so
    # P(level 0) = P(count < 2) = 1 - exp(-2 / m) and each count is exp(1 / m) times as
    # common as the next, whatever the correlation along range
    m = 2.05
    levels = native_levels(0.0, 200_000, 4.6, m, DB_PER_UNIT, looks=1, seed=3)
    assert set(np.unique(levels)) <= {0, 6, 9, 12} | set(range(14, 256))
    assert np.mean(levels == 0) == pytest.approx(1 - np.exp(-2 / m), abs=0.02)
    ratios = native_count_ratios(levels, DB_PER_UNIT, (2, 3, 4))
    np.testing.assert_allclose(ratios, np.exp(1 / m), rtol=0.06)


def test_native_levels_of_two_looks_are_smoother_and_fall_faster():
    # the mean of two looks: fewer deep drops from one bin to the next (9 -> 0), and the
    # share of c counts over c + 1 grows with c (Gamma(2) law), where one look's is flat
    args = (0.0, 200_000, 4.6, 2.05, DB_PER_UNIT)
    one, two = (native_levels(*args, looks=k, seed=4) for k in (1, 2))
    drop_one, drop_two = (native_transitions(x, ((9, 0),))[0] for x in (one, two))
    assert drop_two < drop_one / 4
    r1, r2 = (native_count_ratios(x, DB_PER_UNIT, (2, 5)) for x in (one, two))
    assert r2[1] > r2[0] * 1.1 and abs(r1[1] / r1[0] - 1) < 0.1
    with pytest.raises(InputError, match="looks"):
        native_levels(*args, looks=0)


def test_an_uncorrelated_share_breaks_up_the_native_floor_at_the_same_power():
    # a share of the diffuse power independent from native bin to native bin keeps the
    # mean (the share at the floor) but makes a floor bin's neighbour along range less
    # often at the floor too, and its pooled bins less often all at the floor
    args = (0.0, 200_000, 4.6, 2.6, DB_PER_UNIT)
    levels = {u: native_levels(*args, looks=2, seed=5, uncorrelated=u) for u in (0.0, 0.01, 0.05)}
    floors = [np.mean(x == 0) for x in levels.values()]
    assert max(floors) - min(floors) < 0.01
    pairs = [native_transitions(x, ((0, 0),))[0] for x in levels.values()]
    assert pairs[0] > pairs[1] + 0.01 > pairs[2] + 0.02
    clustered = [floor_clustering(x) for x in levels.values()]
    assert clustered[0] > clustered[1] > clustered[2]
    with pytest.raises(InputError, match="uncorrelated"):
        pooled_output_table(7, 4.6, 2.6, DB_PER_UNIT, 2, 1.0)


def test_floor_clustering_known_answer():
    # 14 native bins, pooled by 7: the first pooled bin all at the floor, the second with
    # 3 floor bins: 10 of 14 at the floor, 1 of 2 pooled bins -> (1 / 2) / (10 / 14)
    levels = np.array([0] * 7 + [0, 6, 0, 9, 0, 12, 6])
    assert floor_clustering(levels, 7) == pytest.approx((1 / 2) / (10 / 14))
    assert np.isnan(floor_clustering(np.full((2, 14), 6), 7))
    with pytest.raises(InputError, match="n_native"):
        floor_clustering(levels[:5], 7)


def test_floor_clustering_of_independent_bins_is_the_share_to_the_sixth():
    rng = np.random.default_rng(5)
    levels = np.where(rng.random((50, 7000)) < 0.6, 0, 6)
    assert floor_clustering(levels, 7) == pytest.approx(0.6**6, rel=0.05)
