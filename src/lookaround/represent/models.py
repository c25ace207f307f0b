"""The VGG-16/NetVLAD embedding networks (``vanilla``, ``kradar``) and their interface.

The names, display names and builders of every representation are in
:data:`lookaround.represent.registry.REPRESENTATIONS` (build one with
:func:`lookaround.represent.registry.build_representation`); the training-free thumbnails are in
:mod:`lookaround.represent.raw`. Every representation follows
:class:`lookaround.represent.interface.Representation`: polar scans
``(N, n_azimuths, n_range_bins)``, float32 power in [0, 1], to ``(N, d)`` float32
descriptors compared by Euclidean distance (lower = more similar).

- ``vanilla``: VGG-16 trunk with zero padding and max-pooling, then NetVLAD over all
  ``H/16 x W/16`` positions.
- ``kradar``: the rotation-invariant trunk (Kidnapped Radar), then NetVLAD over the
  ``ceil(W/16)`` range positions left after the azimuth max-pool.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from lookaround.core.errors import InputError
from lookaround.represent.config import NetConfig, Variant
from lookaround.represent.hashing import weights_sha256
from lookaround.represent.interface import IndexedScans
from lookaround.represent.netvlad import NetVLAD
from lookaround.represent.raw import check_scans
from lookaround.represent.vgg import VGG16Trunk


class EmbeddingNet(nn.Module):
    """Resize -> VGG-16 trunk (kradar or vanilla) -> NetVLAD.

    Shape: ``(N, n_az, n_bins)`` float32 in [0, 1] -> ``(N, descriptor_size)`` unit rows.
    """

    def __init__(self, config: NetConfig | None = None) -> None:
        super().__init__()
        self.config = config or NetConfig()
        self.trunk = VGG16Trunk(self.config.variant, self.config.width)
        channels = self.trunk.out_channels
        if self.config.descriptor_size % channels:
            raise InputError(
                f"descriptor_size {self.config.descriptor_size} is not a multiple of the "
                f"trunk's {channels} channels (width {self.config.width})"
            )
        self.netvlad = NetVLAD(channels, self.config.descriptor_size // channels)
        # channels-last convolutions are markedly faster on CPU (oneDNN), same results
        self.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # torch's stub lacks memory_format

    @property
    def dim(self) -> int:
        """Descriptor size."""
        return self.netvlad.out_dim

    def local_features(self, scans: torch.Tensor) -> torch.Tensor:
        """Trunk output ``(N, C, H', W')`` of ``(N, n_az, n_bins)`` scans (resized first)."""
        x = scans[:, None]
        if tuple(x.shape[-2:]) != self.config.input_size:
            x = F.adaptive_avg_pool2d(x, self.config.input_size)
        return self.trunk(x)

    def forward(self, scans: torch.Tensor) -> torch.Tensor:
        return self.netvlad(self.local_features(scans))

    def embed(self, scans: IndexedScans, batch_size: int = 16) -> np.ndarray:
        """``(N, dim)`` float32 unit rows of ``scans``, computed ``batch_size`` at a time in
        eval mode without gradients on the network's device (its mode is restored).

        ``scans``: an ``(N, n_az, n_bins)`` array in [0, 1] (checked once), or any
        indexable of ``(n_az, n_bins)`` scans (read and checked batch by batch).
        """
        x = check_scans(scans) if isinstance(scans, np.ndarray) else scans
        device = next(self.parameters()).device
        out = np.empty((len(x), self.dim), dtype=np.float32)
        was_training = self.training
        self.eval()
        with torch.no_grad():
            for top in range(0, len(x), batch_size):
                stop = min(top + batch_size, len(x))
                if isinstance(x, np.ndarray):
                    batch = x[top:stop]
                else:
                    batch = stack_scans(x, np.arange(top, stop))
                out[top:stop] = self(torch.from_numpy(batch).to(device)).cpu().numpy()
        self.train(was_training)
        return out

    def init_netvlad(
        self,
        scans: IndexedScans,
        n_scans: int = 256,
        max_features: int = 50_000,
        seed: int = 0,
        batch_size: int = 16,
    ) -> None:
        """Initialise NetVLAD centroids by k-means on trunk features of up to ``n_scans``.

        ``scans``: ``(N, n_az, n_bins)`` array or any indexable of ``(n_az, n_bins)`` scans.
        """
        rng = np.random.default_rng(seed)
        pick = np.sort(rng.permutation(len(scans))[:n_scans])
        feats = []
        was_training = self.training
        self.eval()
        with torch.no_grad():
            for top in range(0, len(pick), batch_size):
                batch = stack_scans(scans, pick[top : top + batch_size])
                f = self.local_features(torch.from_numpy(batch))
                feats.append(f.flatten(2).transpose(1, 2).reshape(-1, f.shape[1]).numpy())
        self.train(was_training)
        x = np.concatenate(feats)
        if len(x) > max_features:
            x = x[rng.choice(len(x), max_features, replace=False)]
        self.netvlad.init_centroids(x, seed=seed)


def stack_scans(scans: IndexedScans, index: np.ndarray) -> np.ndarray:
    """``(len(index), n_az, n_bins)`` float32 batch from an array or lazy indexable."""
    if isinstance(scans, np.ndarray):
        return check_scans(scans[np.asarray(index)])
    return check_scans(np.stack([np.asarray(scans[int(i)]) for i in index]))


class NetworkRepresentation:
    """An :class:`EmbeddingNet` behind the :class:`Representation` interface (CPU/GPU)."""

    def __init__(self, net: EmbeddingNet, batch_size: int = 16, device: str = "cpu") -> None:
        self.net = net.to(device).eval()
        self.name = net.config.variant
        self.dim = net.dim
        self.key = f"{self.name}-{weights_sha256(net.state_dict())[:16]}"
        self.batch_size = batch_size
        self.device = device

    def embed(self, scans: np.ndarray) -> np.ndarray:
        """``(N, n_az, n_bins)`` in [0, 1] -> ``(N, dim)`` float32 unit rows."""
        return self.net.embed(scans, self.batch_size)


def make_net(config: NetConfig, seed: int = 0) -> EmbeddingNet:
    """A freshly initialised (untrained) network; ``seed`` fixes its weights."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return EmbeddingNet(config)


def build_vanilla(
    seed: int = 0, batch_size: int = 16, device: str = "cpu", **config: Any
) -> NetworkRepresentation:
    """Untrained vanilla VGG-16/NetVLAD (weights from ``seed``); ``config``: NetConfig fields."""
    net = make_net(NetConfig(variant=Variant.VANILLA.value, **config), seed=seed)
    return NetworkRepresentation(net, batch_size=batch_size, device=device)


def build_kradar(
    seed: int = 0, batch_size: int = 16, device: str = "cpu", **config: Any
) -> NetworkRepresentation:
    """Untrained rotation-invariant kRadar network (weights from ``seed``); ``config``:
    NetConfig fields."""
    net = make_net(NetConfig(variant=Variant.KRADAR.value, **config), seed=seed)
    return NetworkRepresentation(net, batch_size=batch_size, device=device)
