"""The kradar descriptor is invariant to rotation (azimuth shifts): architectural, untrained."""

import numpy as np
import pytest
import torch
from represent_helpers import oxford_scans, random_scans

from lookaround.represent import TOTAL_STRIDE, NetConfig, make_net

SMALL = (128, 64)  # azimuths x range bins for the random-scan tests


def embed(net, scans: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return net(torch.from_numpy(np.ascontiguousarray(scans))).numpy()


def shift(scans: np.ndarray, rows: int) -> np.ndarray:
    return np.roll(scans, rows, axis=1)  # azimuth is axis 1 of (N, n_az, n_bins)


def relative_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - b, axis=1) / np.linalg.norm(a, axis=1)


@pytest.fixture(scope="module")
def scans():
    return random_scans(8, *SMALL, seed=1)


@pytest.mark.parametrize("seed", [0, 1])
def test_kradar_invariant_to_shifts_by_multiples_of_the_stride(scans, seed):
    net = make_net(NetConfig(variant="kradar", input_size=SMALL), seed=seed).eval()
    d = embed(net, scans)
    for k in (1, 2, 5, SMALL[0] // TOTAL_STRIDE - 1):
        assert relative_error(d, embed(net, shift(scans, k * TOTAL_STRIDE))).max() <= 1e-5


def test_kradar_any_shift_stays_much_closer_than_other_places(scans):
    net = make_net(NetConfig(variant="kradar", input_size=SMALL), seed=0).eval()
    net.init_netvlad(random_scans(16, *SMALL, seed=2))
    d = embed(net, scans)
    between = np.linalg.norm(d[:, None] - d[None], axis=2)
    nearest_other = np.where(np.eye(len(d), dtype=bool), np.inf, between).min(axis=1)
    for rows in range(1, TOTAL_STRIDE):
        moved = np.linalg.norm(embed(net, shift(scans, rows)) - d, axis=1)
        assert (moved < 0.5 * nearest_other).all(), rows


def test_vanilla_is_measurably_not_invariant(scans):
    net = make_net(NetConfig(variant="vanilla", input_size=SMALL), seed=0).eval()
    d = embed(net, scans)
    for k in (1, 2, 5):
        assert relative_error(d, embed(net, shift(scans, k * TOTAL_STRIDE))).min() > 1e-2


def test_real_oxford_scans_kradar_invariant_vanilla_not():
    real = oxford_scans(3)  # (3, 400, 3768): the default input size keeps all 400 azimuths
    kradar = make_net(NetConfig(variant="kradar"), seed=0).eval()
    vanilla = make_net(NetConfig(variant="vanilla"), seed=0).eval()
    d_k, d_v = embed(kradar, real), embed(vanilla, real)
    for k in (1, 10, 24):  # 14.4, 144 and 345.6 degrees
        moved = shift(real, k * TOTAL_STRIDE)
        assert relative_error(d_k, embed(kradar, moved)).max() <= 1e-5
        assert relative_error(d_v, embed(vanilla, moved)).min() > 1e-3


def test_kradar_rejects_azimuths_not_a_multiple_of_the_stride():
    from lookaround.core.errors import InputError

    with pytest.raises(InputError, match="multiple of 16"):
        NetConfig(variant="kradar", input_size=(100, 64))
