"""Plugins: modules named by the ``LOOKAROUND_PLUGINS`` environment variable, imported at
the start of the command line and of an experiment's worker tasks, so that the
representations, dataset formats and searches they register at import are known wherever
lookaround runs (docs/extend/)."""

from __future__ import annotations

import importlib
import os

from lookaround.core.errors import InputError

PLUGINS_VARIABLE = "LOOKAROUND_PLUGINS"
"""The environment variable: importable module names separated by commas."""


def plugin_modules() -> list[str]:
    """The module names :data:`PLUGINS_VARIABLE` lists, in order (none when unset)."""
    value = os.environ.get(PLUGINS_VARIABLE, "")
    return [name.strip() for name in value.split(",") if name.strip()]


def load_plugins() -> list[str]:
    """Import every module of :func:`plugin_modules` (each once per process: a module
    already imported is not run again); return their names. InputError naming the variable
    and the module when one cannot be imported."""
    names = plugin_modules()
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError as error:
            raise InputError(
                f"{PLUGINS_VARIABLE}: cannot import plugin {name!r}: {error}"
            ) from error
    return names
