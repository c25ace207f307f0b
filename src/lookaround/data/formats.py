"""The dataset-format registry: every format :func:`lookaround.data.open_sequence` opens,
in the order detection tries them, and the one rule that says what a path is.

A format is one module that declares a :class:`~lookaround.data.sequence.DatasetFormat`
(``FORMAT``) and one entry here (docs/extend/dataset-format.md); a user's own format is
added at run time with :func:`register_format`. The output rules
(:mod:`lookaround.data.outputs`) ask :func:`sequence_format` too, so a folder that opens as
a sequence is never written into.
"""

from __future__ import annotations

import os
from pathlib import Path

from lookaround.core.errors import DataError, InputError
from lookaround.data import boreas, kitti, mulran, oxford
from lookaround.data.sequence import DatasetFormat

FORMATS: dict[str, DatasetFormat] = {
    f.name: f for f in (mulran.FORMAT, boreas.FORMAT, oxford.FORMAT, kitti.FORMAT)
}
"""The formats by name, in detection order: the first whose ``detect`` accepts a path wins
(Boreas before Oxford: a Boreas folder has ``radar/`` too)."""

BUILT_IN = tuple(FORMATS)
"""The names of the formats lookaround brings (they cannot be unregistered)."""


def register_format(fmt: DatasetFormat) -> DatasetFormat:
    """Add a format; detection tries it before the built-in ones, so a layout more specific
    than theirs is recognised as itself. InputError if the name is taken."""
    if not isinstance(fmt, DatasetFormat):
        raise InputError(f"register_format takes a DatasetFormat, got {type(fmt).__name__}")
    if fmt.name in FORMATS:
        raise InputError(f"a dataset format named {fmt.name!r} is registered already")
    items = list(FORMATS.items())
    FORMATS.clear()
    FORMATS.update([(fmt.name, fmt), *items])
    return fmt


def unregister_format(name: str) -> None:
    """Remove a format added by :func:`register_format` (the built-in ones stay)."""
    if name in BUILT_IN:
        raise InputError(f"{name!r} is a built-in dataset format")
    FORMATS.pop(check_format(name).name)


def check_format(name: str, argument: str = "format") -> DatasetFormat:
    """The registered format ``name``; DataError naming ``argument`` otherwise."""
    if not isinstance(name, str) or name not in FORMATS:
        raise DataError(
            f"{argument}: unknown dataset format {name!r}; choose from {list(FORMATS)}"
        )
    return FORMATS[name]


def sequence_format(path: str | os.PathLike) -> DatasetFormat | None:
    """The format that recognises ``path`` (a folder or a file), or None."""
    path = Path(path)
    for fmt in FORMATS.values():
        if fmt.folder == path.is_dir() and fmt.detect(path):
            return fmt
    return None


def detect_format(path: str | os.PathLike) -> str:
    """The name of the format of ``path``, recognised from the files present (no scan is
    decoded); DataError naming the path when no format recognises it."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"sequence not found: {path}")
    fmt = sequence_format(path)
    if fmt is not None:
        return fmt.name
    kinds = [f for f in FORMATS.values() if f.folder == path.is_dir()]
    expected = "; ".join(f"{f.display}: {f.hint}" for f in kinds if f.hint)
    if path.is_dir():
        raise DataError(f"{path}: not a recognised sequence (expected {expected})")
    raise DataError(f"{path}: no dataset format opens this file (expected {expected})")
