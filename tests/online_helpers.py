"""Helpers for the online localiser tests."""

from __future__ import annotations

import numpy as np

from lookaround.data.scan import ScanConfig
from lookaround.online import ScanRecipe, save_map
from lookaround.represent.registry import RepresentationSpec


def stream(localiser, descriptors):
    """Feed ``descriptors`` one by one; ``(index, score, direction)`` arrays of the results."""
    out = [localiser.update(d) for d in descriptors]
    return (
        np.array([r.index for r in out]),
        np.array([r.score for r in out]),
        np.array([r.direction for r in out]),
    )


SYNTHETIC_SCANS = ScanRecipe(ScanConfig(), range_resolution=0.3024, n_azimuths=400, n_bins=512)
"""A scan recipe for maps of synthetic descriptors (no scans were read)."""


def store_synthetic(path, map_desc, map_xy, **kwargs):
    """Save a map of synthetic descriptors and their positions (yaw 0, 4 Hz timestamps)."""
    poses = np.column_stack([map_xy, np.zeros(len(map_xy))])
    options = {
        "representation": RepresentationSpec("raw-polar"),
        "representation_key": "synthetic-v1",
        "scans": SYNTHETIC_SCANS,
        "sequence": "teach",
        **kwargs,
    }
    return save_map(path, map_desc, poses, np.arange(len(poses), dtype=np.int64) * 250_000,
                    **options)  # fmt: skip
