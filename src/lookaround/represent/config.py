"""The settings of the networks and of their training, torch-free: the experiment files,
the stored maps and the checkpoints read and write them without loading PyTorch.

- :class:`NetConfig`: the architecture (stored in every checkpoint);
- :class:`TrainConfig`: a training run (stored in every checkpoint of the run).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from enum import Enum
from typing import Any

from lookaround.core.checks import check_seed, positive_int
from lookaround.core.errors import InputError
from lookaround.core.geometry import check_radius

TOTAL_STRIDE = 16  # four downsampling stages, after blocks 1 to 4
DEFAULT_WIDTH = 0.25


class Variant(str, Enum):
    """Which trunk: the paper's rotation-invariant one or the plain VGG-16."""

    KRADAR = "kradar"
    VANILLA = "vanilla"


DEFAULT_INPUT_SIZE = (400, 128)  # azimuths x range bins fed to the trunk
DEFAULT_DESCRIPTOR_SIZE = 1024
"""K * C of NetVLAD: K = 8 clusters at the default width (C = 128), the paper's K (its
4096 = 8 x 512 at width 1). kRadar keeps ``ceil(n_range_bins / 16)`` local features per
scan after its azimuth max-pool, 8 at the default input: with more clusters than that the
k-means start freezes the soft assignment (each cluster carried by one feature, its
gradient 1e-7 of the centroids')."""


@dataclass(frozen=True)
class NetConfig:
    """Architecture of an embedding network; stored in every checkpoint.

    Attributes:
        variant: ``"kradar"`` (rotation invariant) or ``"vanilla"``.
        width: channel multiplier of VGG-16 (1.0 = the paper's 64 ... 512 channels).
        input_size: ``(n_azimuths, n_range_bins)`` the scans are area-resized to before
            the trunk; for kradar ``n_azimuths`` must be a multiple of 16.
        descriptor_size: ``K * C`` of NetVLAD; ``C`` is the trunk's last channel count
            (512 * width), so ``K = descriptor_size / C`` must be a whole number.
    """

    variant: str = Variant.KRADAR.value
    width: float = DEFAULT_WIDTH
    input_size: tuple[int, int] = DEFAULT_INPUT_SIZE
    descriptor_size: int = DEFAULT_DESCRIPTOR_SIZE

    def __post_init__(self) -> None:
        try:
            variant = Variant(self.variant)
        except ValueError:
            names = [v.value for v in Variant]
            raise InputError(f"variant must be one of {names}, got {self.variant!r}") from None
        object.__setattr__(self, "variant", variant.value)
        object.__setattr__(self, "input_size", tuple(int(s) for s in self.input_size))
        n_az, n_bins = self.input_size
        if variant is Variant.KRADAR and (n_az < TOTAL_STRIDE or n_az % TOTAL_STRIDE):
            raise InputError(
                f"kradar input_size azimuths must be a multiple of {TOTAL_STRIDE}, got {n_az}"
            )
        if min(self.input_size) < TOTAL_STRIDE:
            raise InputError(
                f"input_size must be at least {TOTAL_STRIDE} x {TOTAL_STRIDE}, "
                f"got {self.input_size}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; :meth:`from_dict` inverts it."""
        d = asdict(self)
        d["input_size"] = list(self.input_size)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NetConfig:
        """Build from a dict written by :meth:`to_dict` (unknown keys are an error)."""
        unknown = set(d) - {f.name for f in fields(cls)}
        if unknown:
            raise InputError(f"unknown network config keys: {sorted(unknown)}")
        kwargs: dict[str, Any] = {k: tuple(v) if k == "input_size" else v for k, v in d.items()}
        return cls(**kwargs)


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
        validation_radius: metres; a validation query is found when its nearest map
            descriptor lies this close (recall@1 at 5 m: at the 15 m positive radius the
            untrained networks already find most valid queries, little room for a gain).
        margin: triplet margin on L2 distances of unit descriptors (range 0 to 2).
        triplets: which triplets the miner keeps (pytorch-metric-learning's
            TripletMarginMiner): "all" (the default: every one violating the margin, those
            whose negative is closer than the positive included), "hard" (only those),
            "semihard" (only those whose negative is farther than the positive, within the
            margin: it drops the hardest) or "easy" (only those meeting the margin).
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
    validation_radius: float = 5.0
    margin: float = 0.1
    triplets: str = "all"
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
        check_radius(self.validation_radius)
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
