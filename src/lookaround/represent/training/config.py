"""The settings of a training run."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from lookaround.checks import check_seed, positive_int
from lookaround.errors import InputError
from lookaround.geometry import check_radius
from lookaround.represent.models import NetConfig

TRIPLET_TYPES = ("all", "hard", "semihard", "easy")


@dataclass(frozen=True)
class TrainConfig:
    """Training settings (stored in every checkpoint; a resumed run must use the same).

    Attributes:
        net: the architecture.
        epochs: total number of epochs (a resumed run trains up to this many).
        places_per_batch: groups (places) per batch, P.
        scans_per_place: scans per group, M; a batch holds P * M scans.
        batches_per_epoch: default ``max(1, N // (P * M))``, split between ranks.
        positive_radius: metres; scans this close are positives (15 m in the paper).
        negative_radius: metres; scans farther apart are negatives (> positive_radius).
        margin: triplet margin on L2 distances of unit descriptors (range 0 to 2).
        triplets: which triplets the miner keeps: all, hard, semihard or easy (violating
            the margin; see pytorch-metric-learning's TripletMarginMiner).
        lr: Adam learning rate.
        weight_decay: Adam weight decay.
        seed: fixes weights, k-means and batches.
        kmeans_scans: training scans whose trunk features initialise NetVLAD.
        device: "cpu", "cuda", or "auto" (cuda when available).
    """

    net: NetConfig = field(default_factory=NetConfig)
    epochs: int = 10
    places_per_batch: int = 8
    scans_per_place: int = 4
    batches_per_epoch: int | None = None
    positive_radius: float = 15.0
    negative_radius: float = 30.0
    margin: float = 0.1
    triplets: str = "semihard"
    lr: float = 1e-4
    weight_decay: float = 0.0
    seed: int = 0
    kmeans_scans: int = 256
    device: str = "auto"

    def __post_init__(self) -> None:
        positive_int(self.epochs, "epochs", minimum=0)
        check_seed(self.seed)
        positive_int(self.places_per_batch, "places_per_batch", minimum=2)
        positive_int(self.scans_per_place, "scans_per_place", minimum=2)
        if self.batches_per_epoch is not None:
            positive_int(self.batches_per_epoch, "batches_per_epoch")
        check_radius(self.positive_radius)
        if not self.negative_radius > self.positive_radius:
            raise InputError(
                f"negative_radius ({self.negative_radius} m) must exceed positive_radius "
                f"({self.positive_radius} m)"
            )
        if self.triplets not in TRIPLET_TYPES:
            raise InputError(f"triplets must be one of {TRIPLET_TYPES}, got {self.triplets!r}")
        if not (self.margin > 0 and self.lr > 0 and self.weight_decay >= 0):
            raise InputError("margin and lr must be > 0 and weight_decay >= 0")
        if self.device not in ("auto", "cpu", "cuda"):
            raise InputError(f"device must be auto, cpu or cuda, got {self.device!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        d = asdict(self)
        d["net"] = self.net.to_dict()
        return d
