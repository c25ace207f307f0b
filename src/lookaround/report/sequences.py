"""Presentation of radar sequences: summaries, scan pictures, alignment plots.

The commands ``lookaround info``, ``show`` and ``align`` call one function each.
"""

from __future__ import annotations

import os
from collections.abc import Sequence as SequenceABC
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes

from lookaround.core.plotting import new_figure, save_figure
from lookaround.data import Sequence, open_sequence, polar_to_cartesian
from lookaround.data.align import AlignmentSet, align_traversals, write_alignment
from lookaround.data.outputs import claim_output_folder


def describe_sequence(seq: Sequence) -> dict:
    """What ``lookaround info`` prints: format, size, duration, distance, resolution, poses."""
    info = {
        "name": seq.name,
        "format": seq.format,
        "path": str(seq.root),
        "sensor": seq.sensor,
        "scans": len(seq),
        "duration_s": round(seq.trajectory.duration_s, 3),
        "timestamps": "nominal 4 Hz (no time in the file)" if seq.format == "kitti" else "files",
        "distance_m": round(seq.trajectory.distance_driven(), 1),
        "pose_source": seq.pose_source,
        "poses_known": int(np.isfinite(seq.poses[:, :2]).all(axis=1).sum()),
        "scan_files": seq.has_scans,
    }
    if seq.has_scans:
        info.update(
            range_resolution_m=seq.range_resolution,
            azimuths=seq.n_azimuths,
            range_bins=seq.n_bins,
            max_range_m=round(seq.n_bins * seq.range_resolution, 2),
        )
    return info


def save_scan_figures(
    seq: Sequence, index: int, out_dir: str | os.PathLike, size: int = 800
) -> list[Path]:
    """Write the polar and the Cartesian picture of scan ``index`` as PNGs; return paths."""
    scan = seq.read(index)
    out_dir = Path(out_dir)
    stem = f"{seq.name}_{seq.timestamps[index]}"
    max_range = scan.power.shape[1] * seq.range_resolution

    fig, ax = new_figure(7.0, 4.0)
    ax.imshow(
        scan.power,
        aspect="auto",
        cmap="magma",
        origin="upper",
        extent=(0.0, max_range, np.degrees(scan.azimuths[-1]), np.degrees(scan.azimuths[0])),
    )
    ax.set_xlabel("range (m)")
    ax.set_ylabel("azimuth (deg, clockwise from forward)")
    ax.set_title(f"{seq.name} scan {index} (polar)")
    polar = save_figure(fig, out_dir / f"{stem}_polar.png")

    cart = polar_to_cartesian(
        scan.power, seq.range_resolution, scan.azimuths, size, 2 * max_range / size
    )
    fig, ax = new_figure(6.0, 6.0)
    ax.imshow(cart, cmap="magma", extent=(-max_range, max_range, -max_range, max_range))
    ax.set_xlabel("right (m)")
    ax.set_ylabel("forward (m)")
    ax.set_title(f"{seq.name} scan {index} (Cartesian)")
    cartesian = save_figure(fig, out_dir / f"{stem}_cartesian.png")
    return [polar, cartesian]


def plot_alignment(ax: Axes, result: AlignmentSet) -> Axes:
    """Draw the trimmed map path and every aligned query path, with the common point."""
    ax.plot(*result.map.xy.T, color="black", linewidth=2.0, label=f"{result.map.name} (map)")
    for a in result.alignments:
        ax.plot(*a.aligned.xy.T, linewidth=0.8, label=a.name)
    ax.plot(
        *result.map.xy[0],
        marker="*",
        markersize=14,
        color="red",
        linestyle="none",
        label="common stationary point",
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="x-small")
    return ax


def align_sequences(
    map_path: str | os.PathLike,
    query_paths: SequenceABC[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    force: bool = False,
) -> AlignmentSet:
    """Align traversals to a map traversal and write the results to ``out_dir``.

    Writes the outputs of :func:`lookaround.data.align.write_alignment` and
    ``alignment.png`` (:func:`plot_alignment`) into ``out_dir``, claimed as the output
    folder of ``align`` (:func:`lookaround.data.outputs.claim_output_folder`).
    """
    sources = [map_path, *query_paths]
    out_dir = claim_output_folder(out_dir, "align", sources, force=force)
    seqs = [open_sequence(p) for p in sources]
    result = align_traversals(seqs[0].trajectory, [s.trajectory for s in seqs[1:]])
    write_alignment(result, out_dir, sources)
    fig, ax = new_figure(8.0, 8.0)
    plot_alignment(ax, result)
    save_figure(fig, out_dir / "alignment.png")
    return result
