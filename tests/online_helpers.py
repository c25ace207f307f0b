"""Helpers for the online localiser tests."""

from __future__ import annotations

import numpy as np


def stream(localiser, descriptors):
    """Feed ``descriptors`` one by one; ``(index, score, direction)`` arrays of the results."""
    out = [localiser.update(d) for d in descriptors]
    return (
        np.array([r.index for r in out]),
        np.array([r.score for r in out]),
        np.array([r.direction for r in out]),
    )
