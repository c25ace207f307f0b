"""Distance travelled by the vehicle's own odometry, for keyframes spaced by it.

The spaced searches (:mod:`lookaround.match.spacing`) choose keyframes every ``spacing``
metres of travel as a vehicle running the radar measures it, never by the ground truth:
Oxford's ``gt/radar_odometry.csv`` (radar odometry; a simulated day written to disk holds
its noisy odometry there too), a simulated day's own noisy odometry
(:meth:`lookaround.sim.SimulatedSequence.odometry_poses`), or a file of odometry
positions, such as ``lookaround odometry`` estimates from the scans themselves
(:mod:`lookaround.data.scan_odometry`). A format that records no odometry (MulRan's and
Boreas' poses are GPS/INS, KITTI's are ground truth) is an error naming the option that
asked for it.
"""

from __future__ import annotations

import os

import numpy as np

from lookaround.core.errors import InputError
from lookaround.core.geometry import arc_length
from lookaround.core.io import atomic_path, load_positions
from lookaround.data.formats import FORMATS
from lookaround.data.open import open_sequence
from lookaround.data.sequence import Sequence


def travelled(odometry_xy: np.ndarray) -> np.ndarray:
    """``(N,)`` metres travelled from the first scan along ``(N, 2|3)`` odometry positions.

    A scan the odometry does not reach (NaN, e.g. Oxford's last scan) has not been seen
    to move: it takes the distance of the scan before it (0 before the first known one).
    """
    along = arc_length(odometry_xy)
    return np.maximum.accumulate(np.where(np.isfinite(along), along, 0.0))


def has_odometry(sequence: Sequence) -> bool:
    """Whether the sequence's format records the vehicle's own odometry."""
    fmt = FORMATS.get(sequence.format)
    return fmt is not None and fmt.odometry is not None


def sequence_travelled(sequence: Sequence, argument: str = "spacing") -> np.ndarray:
    """``(N,)`` metres travelled by the sequence's own odometry (its format's
    :attr:`~lookaround.data.sequence.DatasetFormat.odometry`); InputError naming
    ``argument`` for a format that records none."""
    fmt = FORMATS.get(sequence.format)
    if fmt is None or fmt.odometry is None:
        display = sequence.format if fmt is None else fmt.display
        raise InputError(
            f"{argument}: {sequence.name} is a {display} sequence, which records no "
            "odometry; keyframes spaced by odometry need the vehicle's own (Oxford's "
            "gt/radar_odometry.csv, a simulated day, or a file of odometry positions: "
            "'lookaround odometry' estimates one from the scans)"
        )
    return travelled(fmt.odometry(sequence))


def read_travelled(path: str | os.PathLike, n_scans: int, argument: str) -> np.ndarray:
    """``(n_scans,)`` metres travelled by the odometry of ``path``: a sequence folder (its
    own odometry, :func:`sequence_travelled`) or a file of odometry positions, one per
    scan (``x y [yaw]`` text or ``.npy``, as :func:`lookaround.core.io.load_positions`
    reads). InputError naming ``argument`` and the path otherwise."""
    if os.path.isdir(path):
        found = sequence_travelled(open_sequence(path), argument)
    else:
        found = travelled(load_positions(path))
    if len(found) != n_scans:
        raise InputError(f"{argument}: {path} has odometry for {len(found)} scans, not {n_scans}")
    return found


def save_odometry(poses: np.ndarray, path: str | os.PathLike) -> None:
    """Write ``(N, 3)`` odometry poses (x, y metres, yaw radians) atomically: ``.npy``, or
    text ``x y yaw`` one scan a line, as :func:`read_travelled` reads them."""
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.isfinite(arr).all():
        raise InputError(f"odometry poses must be finite (N, 3) x y yaw, got {arr.shape}")
    with atomic_path(path) as tmp:
        if str(path).endswith(".npy"):
            with open(tmp, "wb") as f:
                np.save(f, arr)
        else:
            np.savetxt(tmp, arr, fmt="%.6f", header="x y yaw (metres, radians): odometry")
