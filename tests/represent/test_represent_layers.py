import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hypothesis import given
from hypothesis import strategies as st

from lookaround.represent.layers import (
    AzimuthMaxPool,
    BlurPool2d,
    PolarConv2d,
    binomial_kernel,
    circular_rows,
    max2x2_stride1,
)


def polar_padded(x: torch.Tensor, h: int) -> torch.Tensor:
    """Reference padding: numpy wrap along azimuth, constant zeros along range."""
    a = np.pad(x.numpy(), ((0, 0), (0, 0), (h, h), (0, 0)), mode="wrap")
    return torch.from_numpy(np.pad(a, ((0, 0), (0, 0), (0, 0), (h, h))))


@pytest.mark.parametrize("kernel_size", [1, 3, 5])
@pytest.mark.parametrize("n_az", [1, 2, 3, 6, 16])
@pytest.mark.parametrize("grad", [False, True])
def test_polar_conv_equals_convolution_of_explicitly_padded_input(kernel_size, n_az, grad):
    torch.manual_seed(0)
    conv = PolarConv2d(3, 4, kernel_size)
    x = torch.randn(2, 3, n_az, 7)
    ref = F.conv2d(polar_padded(x, kernel_size // 2), conv.weight, conv.bias)
    with torch.set_grad_enabled(grad):
        torch.testing.assert_close(conv(x), ref, rtol=1e-5, atol=1e-6)


@given(n_rows=st.integers(1, 9), start=st.integers(-20, 20), length=st.integers(1, 30))
def test_circular_rows_are_the_rows_modulo_the_azimuth_count(n_rows, start, length):
    x = torch.arange(2 * n_rows * 3, dtype=torch.float32).reshape(1, 2, n_rows, 3)
    out = circular_rows(x, start, start + length)
    expected = torch.stack([x[..., i % n_rows, :] for i in range(start, start + length)], -2)
    assert out.shape == (1, 2, length, 3)
    torch.testing.assert_close(out, expected.reshape(out.shape), rtol=0, atol=0)


@pytest.mark.parametrize("grad", [False, True])
def test_max2x2_stride1_against_loop(grad):
    x = torch.rand(1, 2, 6, 5, requires_grad=grad)
    out = max2x2_stride1(x).detach()
    x = x.detach()
    for i in range(6):
        for j in range(5):
            window = x[..., [i, (i + 1) % 6], :][..., :, j : min(j + 2, 5)]
            torch.testing.assert_close(out[..., i, j], window.amax(dim=(-2, -1)))


@pytest.mark.parametrize("blur_size", [1, 3, 5, 7])
@pytest.mark.parametrize("n_az", [4, 8, 16])
@pytest.mark.parametrize("grad", [False, True])
def test_blurpool_equals_max_then_strided_blur_of_padded_input(blur_size, n_az, grad):
    blur = BlurPool2d(2, blur_size)
    x = torch.rand(3, 2, n_az, 9)
    h = blur_size // 2
    ref = F.conv2d(polar_padded(max2x2_stride1(x), h), blur.kernel, stride=2, groups=2)
    with torch.set_grad_enabled(grad):
        out = blur(x)
    assert out.shape == (3, 2, n_az // 2, 5)
    torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-6)


def test_binomial_kernel():
    k = binomial_kernel(3)
    expected = torch.tensor([[1, 2, 1], [2, 4, 2], [1, 2, 1]], dtype=torch.float32) / 16
    torch.testing.assert_close(k, expected)
    assert binomial_kernel(5).sum().item() == pytest.approx(1.0)


def test_blurpool_shift_equivariance_and_odd_rows_rejected():
    blur = BlurPool2d(1)
    x = torch.rand(1, 1, 12, 6)
    torch.testing.assert_close(blur(torch.roll(x, 4, dims=-2)), torch.roll(blur(x), 2, dims=-2))
    with pytest.raises(ValueError, match="even number of azimuth rows"):
        blur(torch.rand(1, 1, 7, 6))


def test_azimuth_max_pool():
    x = torch.randn(2, 3, 5, 4)
    out = AzimuthMaxPool()(x)
    assert out.shape == (2, 3, 1, 4)
    torch.testing.assert_close(out[:, :, 0], x.max(dim=2).values)
