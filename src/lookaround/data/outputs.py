"""Where commands may write: never over their inputs, a stored map or a sequence, and into
an output folder only when it is theirs.

- :func:`check_output_file`: an output file must not be one of the command's inputs, lie
  inside an input folder, or lie inside a stored map (a folder with ``map.json``) or a
  sequence folder (one that a registered dataset format recognises,
  :mod:`lookaround.data.formats`). Always refused; ``--force`` does not lift it.
- :func:`claim_output_folder`: an output folder carries a marker file, :data:`MARKER`,
  naming the command that writes it. A missing or empty folder is claimed (marker
  written); a folder with the same command's marker is reused; a non-empty folder without
  it, or another command's, is refused unless ``force``, which claims it for this command
  (files of the names the command writes are then replaced; nothing else is touched).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from lookaround.core.errors import InputError
from lookaround.core.io import check_regular_output, save_json
from lookaround.data.formats import sequence_format

MARKER = ".lookaround"
"""The marker file of an output folder: JSON ``{"tool": "lookaround", "command": ...}``."""

MAP_FILE = "map.json"


def protected_folder(folder: Path) -> str | None:
    """What ``folder`` is if nothing may be written inside it: ``"stored map"``,
    ``"sequence"`` (a folder a registered dataset format opens,
    :func:`lookaround.data.formats.sequence_format`); None otherwise."""
    if (folder / MAP_FILE).is_file():
        return "stored map"
    fmt = sequence_format(folder) if folder.is_dir() else None
    return "sequence" if fmt is not None else None


def check_output_file(
    out: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = (), what: str = "--out"
) -> Path:
    """``out`` as a Path if a command reading ``inputs`` may write it, else InputError.

    Refused: ``out`` is (resolves to, or is a link to) one of ``inputs``, lies inside an
    input folder, or inside a stored map or a sequence folder (:func:`protected_folder`),
    or exists and is not a regular file (a folder, a link, a FIFO, a device:
    :func:`lookaround.core.io.check_regular_output`).
    """
    out = Path(out)
    target = resolve(out, what)
    for given, source in _resolved(inputs):
        if target == source or (target.exists() and source.exists() and target.samefile(source)):
            raise InputError(f"{what} {out} is also an input ({given}); choose another path")
        if source.is_dir() and source in target.parents:
            raise InputError(f"{what} {out} lies inside the input folder {given}")
    _check_not_protected(out, target.parents, what)
    return check_regular_output(out, what)


def _resolved(
    inputs: Iterable[str | os.PathLike | None],
) -> Iterator[tuple[str | os.PathLike, Path]]:
    """Each given input (None skipped) with its resolved path."""
    for given in inputs:
        if given is not None:
            yield given, resolve(given, "input")


def resolve(path: str | os.PathLike, what: str) -> Path:
    """``path`` made absolute with its links followed; InputError naming it (and ``what``
    it is) when its links form a loop."""
    try:
        return Path(path).resolve()
    except (RuntimeError, OSError) as error:  # a loop: RuntimeError before Python 3.13
        raise InputError(f"{what} {path} cannot be resolved: {error}") from None


def claim_output_folder(
    out: str | os.PathLike,
    command: str,
    inputs: Iterable[str | os.PathLike | None] = (),
    *,
    force: bool = False,
    what: str = "--out",
    writes: str | None = None,
) -> Path:
    """Make ``out`` the output folder of ``command`` (e.g. ``"run"``), creating it.

    Raises InputError when ``out`` is an input or inside one, is or lies inside a stored
    map or a sequence (``out`` itself may be what the command writes: ``writes="stored
    map"`` for ``map build``), or holds files but no :data:`MARKER` of ``command`` (unless
    ``force``).
    """
    out = Path(out)
    target = resolve(out, what)
    for given, source in _resolved(inputs):
        if source == target or source in target.parents:
            raise InputError(f"{what} {out} is, or lies inside, the input {given}")
    _check_not_protected(out, target.parents, what)
    kind = protected_folder(target)
    if kind is not None and kind != writes:
        raise InputError(f"{what} {out} is a {kind}; write elsewhere")
    if out.is_file():
        raise InputError(f"{what} {out} is a file, not a folder")
    owner = marker_command(out)
    if owner != command and out.is_dir() and any(out.iterdir()) and not force:
        origin = f"was written by 'lookaround {owner}'" if owner else "lookaround did not write"
        raise InputError(
            f"{what} {out} is not empty and {origin}: choose a new folder, or pass "
            f"--force to write the files of 'lookaround {command}' into it"
        )
    if owner != command:
        save_json({"tool": "lookaround", "command": command}, out / MARKER)
    return out


def marker_command(folder: str | os.PathLike) -> str | None:
    """The command named by ``folder``'s :data:`MARKER`; None if it has none (or another
    tool's)."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("tool") != "lookaround":
        return None
    command = data.get("command")
    return command if isinstance(command, str) else None


def _check_not_protected(out: Path, folders: Iterable[Path], what: str) -> None:
    for folder in folders:
        kind = protected_folder(folder)
        if kind is not None:
            raise InputError(f"{what} {out} lies inside the {kind} {folder}; write elsewhere")
