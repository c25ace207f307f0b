"""Side effects of the data package: summaries, scan figures, alignment outputs on disk."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence as SequenceABC
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes

from lookaround.data.align import AlignmentSet, align_traversals
from lookaround.data.cartesian import polar_to_cartesian
from lookaround.data.errors import DataError
from lookaround.data.kitti import write_kitti_poses
from lookaround.data.open import open_sequence
from lookaround.data.poses import read_kitti_poses
from lookaround.data.sequence import Sequence
from lookaround.io import save_json
from lookaround.report.plots import new_figure, save_figure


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
) -> AlignmentSet:
    """Align traversals to a map traversal and write the results to ``out_dir``.

    Writes ``alignment.json`` (offsets, trims, residuals), ``<name>_aligned.txt`` (KITTI
    poses of each trimmed traversal in the map frame, the map's included) and
    ``alignment.png``.
    """
    out_dir = Path(out_dir)
    seqs = [open_sequence(p) for p in (map_path, *query_paths)]
    result = align_traversals(seqs[0].trajectory, [s.trajectory for s in seqs[1:]])
    write_kitti_poses(aligned_pose_path(out_dir, result.map.name), result.map.poses)
    for a in result.alignments:
        write_kitti_poses(aligned_pose_path(out_dir, a.name), a.aligned.poses)
    save_json(
        {
            "map": result.map.name,
            "map_start": result.map_start,
            "queries": [a.summary() for a in result.alignments],
        },
        out_dir / "alignment.json",
    )
    fig, ax = new_figure(8.0, 8.0)
    plot_alignment(ax, result)
    save_figure(fig, out_dir / "alignment.png")
    return result


def aligned_pose_path(out_dir: str | os.PathLike, name: str) -> Path:
    """Where :func:`align_sequences` writes traversal ``name``'s aligned poses."""
    return Path(out_dir) / f"{name}_aligned.txt"


def read_aligned_poses(alignment: str | os.PathLike, name: str, n_scans: int) -> np.ndarray:
    """One pose per scan of traversal ``name`` in the map frame of an ``alignment.json``.

    Reads the ``<name>_aligned.txt`` beside ``alignment.json`` and puts its rows at the
    scans from the traversal's trim start on (``map_start`` for the map, ``query_start``
    for a query); the scans before the common point, which the alignment dropped, get NaN.

    Args:
        alignment: the ``alignment.json`` written by ``lookaround align``.
        name: the traversal's name (its sequence folder's name).
        n_scans: scans in the traversal's sequence.
    Returns ``(n_scans, 3)`` float64 ``(x, y, yaw)``, metres and radians.
    """
    path = Path(alignment)
    try:
        summary = json.loads(path.read_text())
        starts = {summary["map"]: summary["map_start"]}
        starts.update({q["name"]: q["query_start"] for q in summary["queries"]})
    except FileNotFoundError:
        raise DataError(f"alignment file not found: {path}") from None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise DataError(f"{path} is not readable JSON: {error}") from None
    except (KeyError, TypeError) as error:
        raise DataError(f"{path} is not an alignment.json of lookaround align: {error}") from None
    if name not in starts:
        raise DataError(f"{path} has no traversal {name!r}; it aligned {sorted(starts)}")
    start = starts[name]
    trimmed = read_kitti_poses(aligned_pose_path(path.parent, name))
    if not isinstance(start, int) or start < 0 or len(trimmed) != n_scans - start:
        raise DataError(
            f"{aligned_pose_path(path.parent, name)}: {len(trimmed)} poses, but {name} has "
            f"{n_scans} scans and {path.name} starts it at scan {start!r}: was another "
            "sequence aligned under this name?"
        )
    poses = np.full((n_scans, 3), np.nan)
    poses[start:] = trimmed
    return poses
