"""Simulated traversals: lazily formed scans along a driven route, with ground truth."""

from __future__ import annotations

import os
from collections.abc import Iterator
from collections.abc import Sequence as SequenceABC
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from lookaround.core.errors import InputError
from lookaround.core.geometry import chain_odometry
from lookaround.core.io import array_fingerprint
from lookaround.data import Trajectory, write_kitti_poses, write_oxford
from lookaround.sim import radar as scan_formation
from lookaround.sim.radar import form_scan
from lookaround.sim.radar_config import RadarConfig, Weather
from lookaround.sim.route import SCAN_PERIOD_US, noisy_odometry
from lookaround.sim.world import City, Scene, moving_traffic

SENSOR = "simulated Navtech-like FMCW radar"


@dataclass(frozen=True)
class SimulatedSequence:
    """One simulated traversal. Scans are formed on demand, deterministically.

    Attributes:
        name: e.g. ``"sim-seed0-day03"``.
        timestamps: ``(N,)`` int64 UNIX microseconds, one per scan (4 Hz).
        poses: ``(N, 3)`` ground-truth x, y (metres), yaw (radians, counter-clockwise) in
            the city's world frame.
        odometry: ``(N - 1, 3)`` noisy relative motion of scan k+1 in the frame of scan k.
        reversed_route: whether this day drives the route the other way.
    """

    name: str
    timestamps: np.ndarray
    poses: np.ndarray
    odometry: np.ndarray
    reversed_route: bool
    city: City = field(repr=False)
    day: int
    radar: RadarConfig
    weather: Weather
    seed: int
    traffic_rate: float = 1.5  # moving cars near the vehicle, on average
    motion_distortion: bool = False

    sensor = SENSOR
    pose_source = "ground truth"

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def trajectory(self) -> Trajectory:
        """The ground-truth trajectory."""
        return Trajectory(self.name, self.timestamps, self.poses, self.pose_source)

    def odometry_poses(self) -> np.ndarray:
        """``(N, 3)`` poses chained from the noisy :attr:`odometry` from the first true pose
        (what :func:`write_simulated` writes as ``gt/radar_odometry.csv``)."""
        return chain_odometry(self.odometry, self.poses[0])

    @property
    def range_resolution(self) -> float:
        """Metres per range bin."""
        return self.radar.range_resolution

    @property
    def n_azimuths(self) -> int:
        return self.radar.n_azimuths

    @property
    def n_bins(self) -> int:
        return self.radar.n_bins

    def iter_scans(
        self, indices: SequenceABC[int] | None = None, workers: int = 1
    ) -> Iterator[np.ndarray]:
        """Yield scan after scan (all by default), formed in ``workers`` processes."""
        order = list(range(len(self)) if indices is None else indices)
        if workers <= 1:
            yield from (self.scan(i) for i in order)
            return
        # each worker receives the sequence once and keeps its scene between scans
        with ProcessPoolExecutor(workers, initializer=_adopt, initargs=(self,)) as pool:
            yield from pool.map(_scan_of_adopted, order, chunksize=16)

    def azimuths(self, index: int) -> np.ndarray:
        """``(n_azimuths,)`` radians of each row of scan ``index``, relative to the heading."""
        self._check(index)
        return self.radar.azimuths

    @cached_property
    def fingerprint(self) -> str:
        """A key of everything the scans depend on: the city's arrays and configuration,
        the poses, timestamps, day, seed, radar, weather and traffic, and the version of
        the scan formation (:data:`lookaround.sim.radar.SCAN_MODEL`)."""
        city = self.city
        settings = (
            self.name,
            self.day,
            self.seed,
            self.radar,
            self.weather,
            self.traffic_rate,
            self.motion_distortion,
            city.config,
            city.seed,
            scan_formation.SCAN_MODEL,
        )
        return array_fingerprint(
            np.frombuffer(repr(settings).encode(), np.uint8),
            self.timestamps,
            self.poses,
            city.nodes,
            city.roads,
            city.segments,
            city.reflectivity,
            city.poles,
            city.trees,
            city.kerb_slots,
        )

    @cached_property
    def scene(self) -> Scene:
        return self.city.day(self.day)

    def scan(self, index: int) -> np.ndarray:
        """``(n_azimuths, n_bins)`` float32 power in [0, 1] of scan ``index``."""
        self._check(index)
        rng = np.random.default_rng([self.seed, 2, self.day, index])
        # traffic: cars that stay for 2 s (8 scans) then are replaced
        traffic_rng = np.random.default_rng([self.seed, 3, self.day, index // 8])
        n_cars = traffic_rng.poisson(self.traffic_rate)
        cars = moving_traffic(self.city, self.poses[index], traffic_rng, n_cars)
        pose = self._sweep_poses(index) if self.motion_distortion else self.poses[index]
        return form_scan(self.scene, pose, self.radar, rng, self.weather, transient=cars)

    def _sweep_poses(self, index: int) -> np.ndarray:
        """``(n_azimuths, 3)`` poses during the 250 ms sweep that starts at ``index``."""
        nxt = min(index + 1, len(self) - 1)
        prv = max(nxt - 1, 0)
        t = np.arange(self.radar.n_azimuths) / self.radar.n_azimuths
        delta = self.poses[nxt] - self.poses[prv]
        delta[2] = np.angle(np.exp(1j * delta[2]))
        return self.poses[index] + t[:, None] * delta[None, :]

    def _check(self, index: int) -> None:
        if not 0 <= index < len(self):
            raise IndexError(
                f"scan index {index} out of range for {self.name} ({len(self)} scans)"
            )


_adopted: SimulatedSequence | None = None  # the sequence of a worker process


def _adopt(sequence: SimulatedSequence) -> None:
    global _adopted
    _adopted = sequence


def _scan_of_adopted(index: int) -> np.ndarray:
    assert _adopted is not None, "_adopt runs first in every worker"
    return _adopted.scan(index)


def write_simulated(
    sequence: SimulatedSequence, root: str | os.PathLike, workers: int = 1
) -> Path:
    """Write a traversal in the Oxford Radar RobotCar layout, plus its ground truth.

    ``gt/radar_odometry.csv`` holds the noisy odometry (as a real sequence would) and
    ``gt/ground_truth_kitti.txt`` the true poses as KITTI 3x4 lines.
    """
    root = Path(root)
    odometry_poses = sequence.odometry_poses()
    write_kitti_poses(root / "gt" / "ground_truth_kitti.txt", sequence.poses)
    return write_oxford(
        root,
        sequence.timestamps,
        sequence.iter_scans(workers=workers),
        poses=odometry_poses,
        azimuths=sequence.radar.azimuths,
        range_resolution=sequence.range_resolution,
    )


def odometry_of(poses: np.ndarray, seed: int, day: int) -> np.ndarray:
    """Noisy odometry of a day, deterministic per (seed, day)."""
    if len(poses) < 2:
        raise InputError("a traversal needs at least 2 poses")
    return noisy_odometry(poses, np.random.default_rng([seed, 4, day]))


__all__ = ["SCAN_PERIOD_US", "SENSOR", "SimulatedSequence", "odometry_of", "write_simulated"]
