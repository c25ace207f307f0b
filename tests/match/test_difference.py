import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.distance import cdist

from lookaround.core.errors import InputError
from lookaround.match import difference_matrix

descriptors = arrays(
    np.float64,
    st.tuples(st.integers(1, 12), st.just(6)),
    elements=st.floats(-100, 100, allow_nan=False, allow_subnormal=False),
)


@settings(max_examples=50, deadline=None)
@given(a=descriptors, b=descriptors)
def test_euclidean_equals_direct_differences(a, b):
    D = difference_matrix(a, b)
    assert D.shape == (len(a), len(b))
    np.testing.assert_allclose(D, cdist(a, b), rtol=1e-9, atol=1e-9)


def test_euclidean_keeps_precision_under_cancellation():
    # Large common offset and tiny differences: the naive expansion returns 0 or
    # negative values here; the result must keep ~1e-9 relative precision.
    rng = np.random.default_rng(0)
    base = 1e4 + rng.random((1, 256))
    a = base + 1e-6 * rng.standard_normal((50, 256))
    b = base + 1e-6 * rng.standard_normal((40, 256))
    D = difference_matrix(a, b)
    exact = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))
    assert (D > 0).all()
    np.testing.assert_allclose(D, exact, rtol=1e-9)
    np.testing.assert_array_equal(difference_matrix(a, a).diagonal(), 0.0)


def test_identical_descriptors_are_at_distance_zero():
    x = np.random.default_rng(1).random((20, 64)).astype(np.float32)
    D = difference_matrix(x, x)
    np.testing.assert_array_equal(np.diag(D), 0.0)
    assert (D >= 0).all()


def test_cosine_and_l1_match_scipy():
    rng = np.random.default_rng(2)
    a, b = rng.standard_normal((15, 8)), rng.standard_normal((9, 8))
    np.testing.assert_allclose(
        difference_matrix(a, b, "cosine"), cdist(a, b, "cosine"), atol=1e-12
    )
    np.testing.assert_allclose(difference_matrix(a, b, "l1"), cdist(a, b, "cityblock"))
    same = difference_matrix(a, 3.0 * a, "cosine")
    np.testing.assert_allclose(np.diag(same), 0.0, atol=1e-15)


def test_cosine_rejects_zero_vectors():
    with pytest.raises(InputError, match="query_desc row 1 is all zeros"):
        difference_matrix(np.ones((2, 3)), np.array([[1.0, 0, 0], [0, 0, 0]]), "cosine")


@pytest.mark.parametrize(
    "a, b, message",
    [
        (np.ones((3, 4)), np.ones((3, 5)), "different descriptor sizes: 4 != 5"),
        (np.ones(4), np.ones((3, 4)), r"map_desc must be a 2-D \(N, d\) descriptor array"),
        (np.ones((0, 4)), np.ones((3, 4)), "map_desc is empty"),
        (np.ones((3, 4)), np.full((3, 4), np.nan), "query_desc contains NaN or inf"),
        (np.ones((3, 4)), np.array([["a"] * 4] * 3), "query_desc must hold real numbers"),
    ],
)
def test_bad_descriptors_are_named(a, b, message):
    with pytest.raises(InputError, match=message):
        difference_matrix(a, b)


def test_unknown_metric():
    with pytest.raises(ValueError, match="manhattan"):
        difference_matrix(np.ones((2, 2)), np.ones((2, 2)), "manhattan")
