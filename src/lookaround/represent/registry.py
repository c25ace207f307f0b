"""The representations' names and one factory, :func:`build_representation`.

Torch-free and small, so that the report, the experiment files, the runner and the CLI all
read the same names from here. Adding a representation is its own module plus one entry in
:data:`REPRESENTATIONS`, or one :func:`register_representation` call (built lazily: a
network's module, and so PyTorch, is imported only when one is built;
docs/extend/representation.md).
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any

from lookaround.core.checks import check_seed
from lookaround.core.errors import InputError, LookaroundError

KINDS = ("raw", "network", "training-free")
"""The families of representations: the paper's observations compare ``"raw"`` and
``"network"``; ``"training-free"`` descriptors (ring key, VLAD, Scan Context) are
neither."""


@dataclass(frozen=True)
class RepresentationInfo:
    """A scan representation.

    Attributes:
        display: the name in tables and figures.
        builder: ``"module:callable"`` that builds it from keyword options.
        kind: ``"raw"`` (the scan itself, the paper's "radar scans directly"),
            ``"network"`` (trainable: takes a checkpoint, or an initialisation seed) or
            ``"training-free"`` (a hand-made descriptor of the scan).
        needs_range_resolution: takes ``range_resolution`` (metres per bin) as an option.
        needs_fitting: must be fitted on the map traversal before it embeds
            (``built.fit(map_scans)`` returns the fitted representation).
        rotation_invariant: its descriptor does not change when the vehicle turns (a
            circular shift of the scan's azimuth rows), by construction.
        pretrained: a network that ships trained (:mod:`lookaround.represent.pretrained`):
            it takes no checkpoint or seed and an experiment never trains it.
        twin: for a rotation-invariant network, the same network without the invariance
            (vanilla for kRadar): the paper's observation 3 compares the two.
    """

    display: str
    builder: str
    kind: str
    needs_range_resolution: bool = False
    needs_fitting: bool = False
    rotation_invariant: bool = False
    pretrained: bool = False
    twin: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if self.pretrained and self.kind != "network":
            raise ValueError("only a network can be pretrained")

    @property
    def network(self) -> bool:
        return self.kind == "network"


REPRESENTATIONS: dict[str, RepresentationInfo] = {
    "raw-polar": RepresentationInfo("raw polar", "lookaround.represent.raw:RawPolar", "raw"),
    "raw-cartesian": RepresentationInfo(
        "raw Cartesian",
        "lookaround.represent.raw:RawCartesian",
        "raw",
        needs_range_resolution=True,
    ),
    "ring-key": RepresentationInfo(
        "ring key",
        "lookaround.represent.training_free:RingKey",
        "training-free",
        needs_range_resolution=True,
        rotation_invariant=True,
    ),
    "vlad": RepresentationInfo(
        "VLAD",
        "lookaround.represent.training_free:VLAD",
        "training-free",
        needs_range_resolution=True,
        rotation_invariant=True,
        needs_fitting=True,
    ),
    "fft-vlad": RepresentationInfo(
        "FFT-VLAD",
        "lookaround.represent.training_free:FFTVLAD",
        "training-free",
        needs_range_resolution=True,
        rotation_invariant=True,
        needs_fitting=True,
    ),
    "scan-context": RepresentationInfo(
        "Scan Context",
        "lookaround.represent.training_free:ScanContext",
        "training-free",
        needs_range_resolution=True,
        rotation_invariant=True,
    ),
    "vanilla-pretrained": RepresentationInfo(
        "vanilla (pretrained)",
        "lookaround.represent.pretrained:build_vanilla_pretrained",
        "network",
        pretrained=True,
    ),
    "kradar-pretrained": RepresentationInfo(
        "kRadar (pretrained)",
        "lookaround.represent.pretrained:build_kradar_pretrained",
        "network",
        rotation_invariant=True,
        pretrained=True,
        twin="vanilla-pretrained",
    ),
    "vanilla": RepresentationInfo(
        "vanilla", "lookaround.represent.models:build_vanilla", "network"
    ),
    "kradar": RepresentationInfo(
        "kRadar",
        "lookaround.represent.models:build_kradar",
        "network",
        rotation_invariant=True,
        twin="vanilla",
    ),
}
"""Representation names, in table order: the raw scans, the training-free descriptors, the
networks (the shipped trained ones, then those the experiment trains, the paper's last)."""

NETWORKS: tuple[str, ...] = tuple(n for n, r in REPRESENTATIONS.items() if r.network)
"""Representations that are networks."""

TRAINABLE: tuple[str, ...] = tuple(n for n in NETWORKS if not REPRESENTATIONS[n].pretrained)
"""Networks that an experiment trains (or loads from a checkpoint): not the shipped ones."""

WEIGHTS = ("pretrained",)
"""Names of shipped weights: ``build_representation(name, weights=w)`` is the
representation ``f"{name}-{w}"``."""

RAW_SCANS: tuple[str, ...] = tuple(n for n, r in REPRESENTATIONS.items() if r.kind == "raw")
"""Representations that are the scans themselves."""

BUILT_IN: tuple[str, ...] = tuple(REPRESENTATIONS)
"""The representations that ship with lookaround (:func:`unregister_representation` keeps
them)."""


def register_representation(name: str, info: RepresentationInfo) -> RepresentationInfo:
    """Add representation ``name`` (after the built-in ones in table order); InputError if
    the name is taken, ``info`` is not a :class:`RepresentationInfo` or its builder is not
    ``"module:callable"``."""
    if not isinstance(name, str) or not name or name.startswith("-"):
        raise InputError(f"name must be a non-empty string not starting with '-', got {name!r}")
    if not isinstance(info, RepresentationInfo):
        raise InputError(f"info must be a RepresentationInfo, got {type(info).__name__}")
    module, _, attribute = str(info.builder).partition(":")
    if not isinstance(info.builder, str) or not module or not attribute:
        raise InputError(f"info.builder must be 'module:callable', got {info.builder!r}")
    if name in REPRESENTATIONS:
        raise InputError(f"name: a representation named {name!r} is registered already")
    REPRESENTATIONS[name] = info
    return info


def unregister_representation(name: str) -> None:
    """Remove a representation added by :func:`register_representation` (the built-in ones
    stay)."""
    if name in BUILT_IN:
        raise InputError(f"name: {name!r} is a built-in representation")
    REPRESENTATIONS.pop(check_representation(name, "name"))


@dataclass(frozen=True)
class RepresentationSpec:
    """One representation, as an experiment file or a stored map names it.

    Attributes:
        name: a key of :data:`REPRESENTATIONS`.
        checkpoint: networks only: a trained checkpoint (``.safetensors``); None = an
            untrained network whose weights come from ``seed``.
        seed: networks: the initialisation seed when there is no checkpoint; a
            representation that needs fitting: the seed of its fit.
        options: ``(name, value)`` keyword options of the builder of a representation
            that is not a network (e.g. ``(("clusters", 32),)`` for ``fft-vlad``), checked
            by :func:`check_options`; a network's come from its checkpoint.
    """

    name: str
    checkpoint: str | None = None
    seed: int = 0
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        check_representation(self.name)
        check_seed(self.seed)
        info = REPRESENTATIONS[self.name]
        if self.checkpoint is not None and not info.network:
            raise InputError(f"representation {self.name!r} is not a network: no checkpoint")
        if self.checkpoint is not None and info.pretrained:
            raise InputError(
                f"representation {self.name!r} ships trained: it takes no checkpoint (name "
                f"the untrained architecture, e.g. {self.name.rsplit('-', 1)[0]!r}, instead)"
            )
        options = tuple((str(k), v) for k, v in self.options)
        object.__setattr__(self, "options", options)
        check_options(self.name, dict(options))


def check_representation(name: str, argument: str = "representation") -> str:
    """``name`` if it is a registered representation, else InputError naming ``argument``."""
    if name not in REPRESENTATIONS:
        raise InputError(
            f"{argument}: unknown representation {name!r}; choose from {list(REPRESENTATIONS)}"
        )
    return name


NOT_OPTIONS = ("range_resolution", "vocabulary", "seed")
"""Builder arguments that are not options: set from the scans, the fit, the spec."""


def option_names(name: str) -> list[str]:
    """The keyword options of the builder of representation ``name``, sorted; none for a
    network (its options come from its checkpoint). Loads no PyTorch."""
    info = REPRESENTATIONS[check_representation(name)]
    if info.network:
        return []
    module, _, attribute = info.builder.partition(":")
    parameters = inspect.signature(getattr(importlib.import_module(module), attribute)).parameters
    return sorted(p for p in parameters if p not in NOT_OPTIONS and p != "self")


def check_options(name: str, options: dict[str, Any], argument: str = "options") -> None:
    """InputError naming ``argument`` unless ``options`` are keyword options of the
    builder of representation ``name`` (:func:`option_names`)."""
    known = option_names(name)
    for key in options:
        if key not in known:
            raise InputError(
                f"{argument}: {key!r} is not an option of {name}; its options: {known}"
            )


def build_representation(
    spec: RepresentationSpec | str,
    *,
    range_resolution: float | None = None,
    weights: str | None = None,
    **options: Any,
) -> Any:
    """The representation of ``spec`` (or of a bare name): a checkpoint's network, a shipped
    trained network, an untrained network seeded by ``spec.seed``, or a training-free one.

    Args:
        spec: what to build; a string is ``RepresentationSpec(name)``.
        weights: a network's shipped weights (one of :data:`WEIGHTS`):
            ``build_representation("kradar", weights="pretrained")`` is the representation
            ``kradar-pretrained``.
        range_resolution: metres per range bin of the scans it will embed: required by the
            representations that need it (:attr:`RepresentationInfo.needs_range_resolution`:
            ``raw-cartesian``, ``ring-key``, ``vlad``, ``fft-vlad``, ``scan-context``),
            ignored by the others.
        options: further keyword options of the representation's builder (e.g. a network's
            ``width``, ``input_size``; a thumbnail's ``size``).

    Returns:
        An object with ``name``, ``key``, ``dim`` and ``embed(scans) -> (N, dim)``
        (:class:`lookaround.represent.Representation`).

    Raises InputError naming the representation for a missing ``range_resolution``, an
    unknown option or an option of the wrong type.
    """
    if weights is not None:
        name = spec if isinstance(spec, str) else spec.name
        if weights not in WEIGHTS or f"{name}-{weights}" not in REPRESENTATIONS:
            shipped = sorted(n for n, r in REPRESENTATIONS.items() if r.pretrained)
            raise InputError(
                f"weights: {name!r} has no shipped weights {weights!r}; shipped: {shipped}"
            )
        if not isinstance(spec, str) and spec.checkpoint is not None:
            raise InputError(f"weights: {name!r} is given a checkpoint too: keep one")
        spec = f"{name}-{weights}"
    if isinstance(spec, str):
        spec = RepresentationSpec(spec)
    info = REPRESENTATIONS[check_representation(spec.name)]
    if spec.checkpoint is not None:
        if options:
            raise InputError(
                f"{spec.name}: options {sorted(options)} cannot be set on a trained "
                f"checkpoint ({spec.checkpoint})"
            )
        from lookaround.represent.models import NetworkRepresentation
        from lookaround.represent.netfile import load_model

        return NetworkRepresentation(load_model(spec.checkpoint))
    if not info.network:  # a fitted vocabulary or a seed is passed on as it is
        given = {key: value for key, value in options.items() if key not in NOT_OPTIONS}
        check_options(spec.name, given, "build_representation")
    if info.network and not info.pretrained:
        options = {"seed": spec.seed, **options}
    options = {**dict(spec.options), **options}
    if info.needs_range_resolution:
        if range_resolution is None:
            raise InputError(
                f"build_representation: {spec.name} needs range_resolution (metres per range "
                "bin of the scans it embeds, e.g. sequence.range_resolution)"
            )
        options = {"range_resolution": range_resolution, **options}
    module, _, attribute = info.builder.partition(":")
    try:
        return getattr(importlib.import_module(module), attribute)(**options)
    except LookaroundError:
        raise
    except (TypeError, ValueError) as error:  # an option of the wrong name or type
        raise InputError(f"build_representation: {spec.name} options {options}: {error}") from None
