import math

import numpy as np
import pytest
import torch
from represent_helpers import assignment_gradient_share, random_scans

from lookaround.core.errors import InputError
from lookaround.represent import NetConfig, make_net
from lookaround.represent.netvlad import NetVLAD


def test_output_size_and_unit_norm():
    layer = NetVLAD(dim=16, n_clusters=8)
    out = layer(torch.randn(3, 16, 4, 5))
    assert out.shape == (3, 128) and out.dtype == torch.float32
    torch.testing.assert_close(out.norm(dim=1), torch.ones(3))


def test_matches_the_formula_written_out():
    torch.manual_seed(0)
    layer = NetVLAD(dim=4, n_clusters=3)
    x = torch.randn(1, 4, 2, 3)
    local = x.reshape(4, -1).T
    local = local / local.norm(dim=1, keepdim=True)  # (P, C)
    logits = local @ layer.assign.weight[:, :, 0].T + layer.assign.bias
    a = torch.softmax(logits, dim=1)  # (P, K)
    v = torch.stack([(a[:, k, None] * (local - layer.centroids[k])).sum(0) for k in range(3)])
    v = v / v.norm(dim=1, keepdim=True)
    expected = (v.flatten() / v.flatten().norm())[None]
    torch.testing.assert_close(layer(x), expected, rtol=1e-5, atol=1e-6)


def test_kmeans_init_finds_the_clusters():
    rng = np.random.default_rng(0)
    centres = np.eye(8, dtype=np.float32)[:4]  # four orthogonal unit directions
    feats = np.repeat(centres, 50, axis=0) + 0.02 * rng.standard_normal((200, 8))
    layer = NetVLAD(dim=8, n_clusters=4)
    layer.init_centroids(feats, seed=0)
    found = layer.centroids.detach().numpy()
    match = np.linalg.norm(found[:, None] - centres[None], axis=2).min(axis=1)
    assert (match < 0.05).all()
    # the initial soft assignment picks each feature's own cluster
    x = torch.from_numpy(centres).T[None, :, :, None]  # (1, C, 4, 1)
    assign = torch.softmax(layer.assign(x[..., 0]), dim=1)[0]  # (K, P)
    assert (assign.max(dim=0).values > 0.9).all()
    assert sorted(assign.argmax(dim=0).tolist()) == [0, 1, 2, 3]


def test_kmeans_needs_enough_features():
    with pytest.raises(InputError, match="at least n_clusters=8"):
        NetVLAD(dim=4, n_clusters=8).init_centroids(np.ones((5, 4)))
    with pytest.raises(InputError, match=r"features must be \(M, 4\)"):
        NetVLAD(dim=4, n_clusters=2).init_centroids(np.ones((5, 3)))


@pytest.mark.parametrize("variant", ["kradar", "vanilla"])
@pytest.mark.parametrize(("width", "clusters"), [(0.25, 32), (0.125, 64)])
def test_network_descriptor_is_4096_from_k_times_c(variant, width, clusters):
    net = make_net(NetConfig(variant=variant, width=width, input_size=(64, 96),
                             descriptor_size=4096))  # fmt: skip
    assert net.netvlad.n_clusters == clusters
    assert net.dim == 4096 == clusters * net.trunk.out_channels
    scans = random_scans(12, 64, 96, seed=3)
    net.init_netvlad(list(scans), n_scans=12)  # a lazy indexable works as well as an array
    with torch.no_grad():
        out = net(torch.from_numpy(scans[:2]))
    assert out.shape == (2, 4096)
    torch.testing.assert_close(out.norm(dim=1), torch.ones(2))


def test_descriptor_size_must_be_a_multiple_of_the_channels():
    with pytest.raises(InputError, match="not a multiple of the trunk's 128 channels"):
        make_net(NetConfig(descriptor_size=1000, input_size=(64, 64)))


@pytest.mark.parametrize("variant", ["kradar", "vanilla"])
def test_the_default_networks_assignment_learns_from_the_start(variant):
    """The k-means start leaves NetVLAD's soft assignment a gradient: at least 1e-3 of the
    centroids' (a frozen one gets 1e-8 or less: kRadar with fewer range positions after
    its azimuth max-pool than clusters, e.g. 96 x 64 input and 16 clusters)."""
    share = assignment_gradient_share(NetConfig(variant=variant))
    assert math.isfinite(share) and share > 1e-3
