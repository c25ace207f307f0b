import numpy as np
import pytest
import torch
import torch.nn.functional as F
from represent_helpers import random_scans

from lookaround.core.errors import InputError
from lookaround.represent import NetConfig, NetworkRepresentation, RawPolar, make_net
from lookaround.represent.raw import area_resize, check_scans
from lookaround.represent.registry import REPRESENTATIONS, build_representation


@pytest.mark.parametrize("size", [(40, 64), (50, 37), (100, 200), (64, 64)])
def test_area_resize_matches_torch_adaptive_average_pool(size):
    x = np.random.default_rng(0).random((2, 100, 200), dtype=np.float32)
    ref = F.adaptive_avg_pool2d(torch.from_numpy(x)[:, None], size)[:, 0].numpy()
    np.testing.assert_allclose(area_resize(x, size), ref, rtol=1e-5, atol=1e-6)


def test_raw_polar_thumbnail_known_answer():
    scan = np.zeros((1, 4, 4), dtype=np.float32)
    scan[0, :2, :2] = 1.0  # top-left block -> thumbnail [[1, 0], [0, 0]]
    out = RawPolar(thumbnail=(2, 2)).embed(scan)
    expected = np.array([0.75, -0.25, -0.25, -0.25]) / np.sqrt(0.75)
    np.testing.assert_allclose(out[0], expected, rtol=1e-6)
    assert RawPolar(thumbnail=(2, 2)).embed(np.full((1, 4, 4), 0.5, np.float32)).sum() == 0


def test_registry_names_and_one_interface():
    assert set(REPRESENTATIONS) == {
        "raw-polar",
        "raw-cartesian",
        "ring-key",
        "vlad",
        "fft-vlad",
        "scan-context",
        "vanilla-pretrained",
        "kradar-pretrained",
        "vanilla",
        "kradar",
    }
    scans = random_scans(3, 64, 48, seed=0)
    for name, options in [
        ("raw-polar", {}),
        ("raw-cartesian", {"range_resolution": 0.3}),
        ("vanilla", {"input_size": (64, 48)}),
        ("kradar", {"input_size": (64, 48), "width": 0.125}),
    ]:
        rep = build_representation(name, **options)
        out = rep.embed(scans)
        assert rep.name == name
        assert out.shape == (3, rep.dim) == (3, 4096 if name.startswith("raw") else 1024)
        assert out.dtype == np.float32
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, rtol=1e-5)


def test_network_representation_batches_agree_and_seed_fixes_weights():
    scans = random_scans(5, 64, 48, seed=0)
    a = build_representation("kradar", input_size=(64, 48), seed=3, batch_size=2).embed(scans)
    b = build_representation("kradar", input_size=(64, 48), seed=3, batch_size=5).embed(scans)
    c = build_representation("kradar", input_size=(64, 48), seed=4).embed(scans)
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    assert np.abs(a - c).max() > 1e-3


def test_network_resizes_any_scan_size_to_its_input():
    rep = build_representation("kradar", input_size=(64, 48), width=0.125)
    assert rep.embed(random_scans(2, 128, 300, seed=0)).shape == (2, 1024)


def test_bad_inputs_are_named():
    with pytest.raises(InputError, match=r"scans must be a non-empty \(N, n_azimuths"):
        check_scans(np.zeros((4, 4)))
    with pytest.raises(InputError, match=r"power in \[0, 1\]"):
        check_scans(np.full((1, 4, 4), 2.0))
    with pytest.raises(InputError, match="NaN"):
        check_scans(np.full((1, 4, 4), np.nan))
    with pytest.raises(InputError, match="unknown representation 'sift'"):
        build_representation("sift")
    with pytest.raises(InputError, match="variant must be one of"):
        NetConfig(variant="resnet")
    with pytest.raises(InputError, match="unknown network config keys"):
        NetConfig.from_dict({"variant": "kradar", "depth": 3})


def test_config_round_trip():
    config = NetConfig(variant="vanilla", width=0.5, input_size=(96, 80), descriptor_size=2048)
    assert NetConfig.from_dict(config.to_dict()) == config


def test_network_embeds_arrays_and_lazy_indexables_alike_and_keeps_its_mode():
    net = make_net(NetConfig(width=0.125, input_size=(64, 48), descriptor_size=1024), seed=0)
    scans = random_scans(5, 64, 48, seed=0)
    net.train()
    from_array = net.embed(scans, batch_size=2)
    from_list = net.embed(list(scans), batch_size=2)  # read scan by scan
    assert net.training  # restored after the eval-mode pass
    assert from_array.shape == (5, 1024) and from_array.dtype == np.float32
    np.testing.assert_array_equal(from_list, from_array)
    rep = NetworkRepresentation(net, batch_size=2)
    np.testing.assert_array_equal(rep.embed(scans), from_array)
    with torch.no_grad():
        direct = net.eval()(torch.from_numpy(scans[:2])).numpy()
    np.testing.assert_array_equal(from_array[:2], direct)
