"""The paper's teach-and-repeat protocol (section IV-B, IV-F): which traversals are
the map, the queries, the tuning pairs and the final pairs.

Traversals are numbered in dataset order. The map is the first traversal not reserved for
training; every other non-training traversal is a query localised against it on its test
portion (:mod:`lookaround.experiment.split`). A seeded random choice of queries tunes R
and W and is left out of the final numbers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lookaround.core.errors import InputError


def choose_map(n_traversals: int, training: Sequence[int], map_index: int | None = None) -> int:
    """The map traversal: ``map_index`` if given, else the first one not in ``training``."""
    if map_index is not None:
        if map_index in training or not 0 <= map_index < n_traversals:
            raise InputError(f"map traversal {map_index} is a training traversal or out of range")
        return map_index
    for index in range(n_traversals):
        if index not in training:
            return index
    raise InputError(f"all {n_traversals} traversals are reserved for training: no map is left")


def query_traversals(n_traversals: int, training: Sequence[int], map_index: int) -> list[int]:
    """Every traversal that is neither the map nor a training traversal, in order."""
    return [i for i in range(n_traversals) if i != map_index and i not in training]


def choose_tuning_pairs(queries: Sequence[int], n_pairs: int, seed: int) -> list[int]:
    """``n_pairs`` queries drawn without replacement with ``seed``, sorted.

    At least one query must remain for the final evaluation.
    """
    if not 1 <= n_pairs < len(queries):
        raise InputError(
            f"tuning_pairs = {n_pairs} must leave at least one of the {len(queries)} query "
            "traversals for the final evaluation"
        )
    rng = np.random.default_rng(seed)
    return sorted(int(q) for q in rng.choice(np.asarray(queries), size=n_pairs, replace=False))


def final_pairs(queries: Sequence[int], tuning: Sequence[int]) -> list[int]:
    """The queries evaluated in the final numbers: all but the tuning ones."""
    return [q for q in queries if q not in tuning]
