import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from reference import enhance_contrast_loop

from lookaround.core.errors import InputError
from lookaround.match import enhance_contrast


@settings(max_examples=60, deadline=None)
@given(
    D=arrays(
        np.float64,
        st.tuples(st.integers(1, 30), st.integers(1, 12)),
        elements=st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False),
    ),
    R=st.integers(2, 15),
)
@example(D=np.array([[0.0], [2.67549676e-162], [2.67549676e-162]]), R=2)  # spread underflows
def test_equals_the_per_row_loop(D, R):
    np.testing.assert_allclose(
        enhance_contrast(D, R), enhance_contrast_loop(D, R), rtol=1e-9, atol=1e-9
    )


def test_known_answer():
    D = np.array([[1.0], [2.0], [4.0]])
    # R=2: windows rows {0,1}, {0,1,2}, {1,2}
    z0 = (1 - 1.5) / np.std([1, 2], ddof=1)
    z1 = (2 - 7 / 3) / np.std([1, 2, 4], ddof=1)
    z2 = (4 - 3) / np.std([2, 4], ddof=1)
    expected = np.array([[z0], [z1], [z2]]) - min(z0, z1, z2)
    np.testing.assert_allclose(enhance_contrast(D, R=2), expected, rtol=1e-12)


def test_output_is_non_negative_with_zero_minimum():
    DD = enhance_contrast(np.random.default_rng(0).random((50, 40)), R=10)
    assert DD.min() == 0.0 and (DD >= 0).all()


def test_invariant_to_per_column_affine_changes():
    rng = np.random.default_rng(1)
    D = rng.random((40, 30))
    scaled = D * rng.uniform(0.5, 5.0, 30) + rng.normal(0, 10, 30)
    np.testing.assert_allclose(enhance_contrast(D, 8), enhance_contrast(scaled, 8), atol=1e-9)


def test_constant_windows_are_zero_not_nan():
    D = np.ones((20, 5))
    D[:, 2] = np.arange(20.0)  # one column with spread
    DD = enhance_contrast(D, R=4)
    assert np.isfinite(DD).all()
    ramp = D[:, 2]
    z = [
        (ramp[i] - ramp[max(0, i - 2) : i + 3].mean()) / ramp[max(0, i - 2) : i + 3].std(ddof=1)
        for i in range(20)
    ]
    # flat columns sit at 0 before the global minimum (the ramp's) is subtracted
    np.testing.assert_allclose(DD[:, 0], -min(z))
    np.testing.assert_allclose(DD[:, 1], -min(z))
    np.testing.assert_allclose(DD[:, 2], np.array(z) - min(z))
    np.testing.assert_array_equal(enhance_contrast(np.full((6, 3), 7.0), R=4), 0.0)


def test_single_map_row_is_all_zero():
    np.testing.assert_array_equal(enhance_contrast(np.array([[1.0, 5.0, 2.0]]), R=10), 0.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_is_a_value_error(bad):
    D = np.ones((5, 5))
    D[2, 1] = bad
    with pytest.raises(ValueError, match=r"D contains NaN or inf \(first at \[2, 1\]"):
        enhance_contrast(D)


@pytest.mark.parametrize("R", [0, 1, -3])
def test_window_below_two_is_rejected(R):
    with pytest.raises(InputError, match="R must be >= 2"):
        enhance_contrast(np.ones((5, 5)), R=R)


def test_bound_shift_is_column_separable_and_non_negative():
    rng = np.random.default_rng(3)
    D = rng.random((60, 12))
    D[:, 3] = 0.0
    D[20, 3] = -5.0  # the extreme case: one low value in a flat window
    bound = enhance_contrast(D, R=10, shift="bound")
    assert (bound >= -1e-12).all()
    assert bound.min() < 1e-9  # the bound is attained
    for j in range(12):  # a column enhanced alone gives the same values
        np.testing.assert_array_equal(
            enhance_contrast(D[:, j : j + 1], 10, "bound")[:, 0], bound[:, j]
        )
    minimum = enhance_contrast(D, R=10)
    np.testing.assert_allclose(bound - bound.min(), minimum, atol=1e-12)
    with pytest.raises(InputError, match="shift"):
        enhance_contrast(D, R=10, shift="median")
