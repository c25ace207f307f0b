"""NetVLAD pooling (Arandjelovic et al. 2016) with k-means centroid initialisation (faiss).

Local descriptors ``x_i`` (one per spatial position of a ``(N, C, H, W)`` feature map) are
L2-normalised, softly assigned to ``K`` clusters with ``a_k(x) = softmax_k(w_k . x + b_k)``,
and their residuals summed: ``V_k = sum_i a_k(x_i) (x_i - c_k)``. Each ``V_k`` is
L2-normalised (intra-normalisation), the ``K x C`` matrix is flattened and L2-normalised
again. The descriptor size is exactly ``K * C``: no projection follows.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from lookaround.core.errors import InputError

ASSIGNMENT_RATIO = 100.0  # initial a_nearest / a_second_nearest, on average over features
_EPS = 1e-12


class NetVLAD(nn.Module):
    """NetVLAD layer: ``(N, C, H, W) -> (N, K * C)`` unit-norm float32 descriptors."""

    def __init__(self, dim: int, n_clusters: int) -> None:
        super().__init__()
        if dim < 1 or n_clusters < 1:
            raise InputError(f"NetVLAD needs dim, n_clusters >= 1, got {dim}, {n_clusters}")
        self.dim = dim
        self.n_clusters = n_clusters
        self.centroids = nn.Parameter(F.normalize(torch.randn(n_clusters, dim), dim=1))
        self.assign = nn.Conv1d(dim, n_clusters, kernel_size=1)
        self._set_assignment(self.centroids.detach(), alpha=1.0)

    @property
    def out_dim(self) -> int:
        """Descriptor size ``K * C``."""
        return self.n_clusters * self.dim

    def _set_assignment(self, centroids: torch.Tensor, alpha: float) -> None:
        # softmax over k of -alpha * |x - c_k|^2 = softmax of 2 alpha c_k.x - alpha |c_k|^2
        assert self.assign.bias is not None  # a Conv1d built with bias=True
        with torch.no_grad():
            self.assign.weight.copy_(2 * alpha * centroids[:, :, None])
            self.assign.bias.copy_(-alpha * (centroids**2).sum(dim=1))

    def init_centroids(self, features: np.ndarray, seed: int = 0, n_iter: int = 25) -> None:
        """Set centroids by k-means over ``(M, C)`` local features (normalised here).

        The assignment is initialised to ``softmax(-alpha |x - c_k|^2)`` with ``alpha``
        chosen so that, on average over the features, the nearest centroid gets
        ``ASSIGNMENT_RATIO`` times the weight of the second nearest.
        """
        x = np.asarray(features, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise InputError(f"features must be (M, {self.dim}), got shape {x.shape}")
        if len(x) < self.n_clusters:
            raise InputError(
                f"k-means needs at least n_clusters={self.n_clusters} features, got {len(x)}"
            )
        x = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), _EPS)
        centroids = kmeans(x, self.n_clusters, seed=seed, n_iter=n_iter)
        alpha = 1.0
        if self.n_clusters > 1:
            sq = 1.0 - 2.0 * x @ centroids.T + (centroids**2).sum(axis=1)  # |x - c_k|^2
            nearest_two = np.partition(sq, 1, axis=1)[:, :2]
            gap = float(np.mean(nearest_two[:, 1] - nearest_two[:, 0]))
            alpha = math.log(ASSIGNMENT_RATIO) / max(gap, 1e-6)
        c = torch.from_numpy(centroids)
        with torch.no_grad():
            self.centroids.copy_(c)
        self._set_assignment(c, alpha)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, c = x.shape[:2]
        if c != self.dim:
            raise InputError(f"NetVLAD expects {self.dim} channels, got {c}")
        x = F.normalize(x.reshape(n, c, -1), dim=1, eps=_EPS)  # (N, C, P)
        a = torch.softmax(self.assign(x), dim=1)  # (N, K, P)
        vlad = torch.bmm(a, x.transpose(1, 2)) - a.sum(dim=2, keepdim=True) * self.centroids
        vlad = F.normalize(vlad, dim=2, eps=_EPS)  # intra-normalisation, (N, K, C)
        return F.normalize(vlad.reshape(n, -1), dim=1, eps=_EPS)


def kmeans(x: np.ndarray, k: int, seed: int = 0, n_iter: int = 25) -> np.ndarray:
    """``(k, C)`` float32 k-means centroids of ``(M, C)`` points, by faiss (CPU)."""
    import faiss

    x = np.ascontiguousarray(x, dtype=np.float32)
    km = faiss.Kmeans(x.shape[1], k, niter=n_iter, seed=seed, verbose=False)
    km.cp.min_points_per_centroid = 1  # small training sets are fine: no faiss warning
    km.cp.max_points_per_centroid = max(256, -(-len(x) // k))
    km.train(x)
    return np.ascontiguousarray(km.centroids, dtype=np.float32)
