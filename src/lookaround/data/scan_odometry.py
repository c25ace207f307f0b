"""Odometry from the radar scans themselves, for sequences whose format records none.

The spaced searches (:mod:`lookaround.match.spacing`) need the distance the vehicle
travelled; Oxford records radar odometry, but MulRan's, Boreas' and KITTI-layout poses
are GPS/INS or ground truth. This estimates it from the scans alone, each scan registered
to the current **keyframe** scan (not to the scan before it):

1. the heading change: phase correlation of the two polar scans (azimuth x range), each
   range bin's mean over azimuth removed (the sensor's own rings do not turn with the
   scene), read along azimuth with a parabola through the peak for a fraction of a bin;
2. the translation: phase correlation of the two Cartesian images, the scan's image drawn
   turned back by that heading change, the ranges nearer than ``min_range`` blanked (the
   sensor's own returns move with it), a Hann window over both, sub-pixel by a parabola
   through the peak in each axis.

A scan whose offset from the keyframe differs by less than ``deadband`` metres from the
last reported scan's keeps that scan's pose, so a stopped vehicle adds no distance however
long it stands (while a creeping one still moves on, its offset from the keyframe
growing); once the vehicle is ``keyframe_distance`` from the keyframe (or has turned
``keyframe_turn``), the scan becomes the next keyframe. Poses are composed from keyframe
to keyframe in the first scan's frame (x forward, y left, yaw anticlockwise), so the
distance drifts with the sum of the keyframe steps' errors, not with every scan's.

A registration that would move the vehicle farther in one scan than it can go
(``max_step`` metres or ``max_step_turn`` degrees from the last scan's pose) found a
wrong correlation peak (a scan swamped by interference or clipping, a scene with little
structure): that scan moves on as the scan before it did, and the next one is registered
against the same keyframe.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import fft

from lookaround.core.checks import positive_int
from lookaround.core.errors import InputError
from lookaround.core.geometry import compose, inverse
from lookaround.data.cartesian import polar_to_cartesian
from lookaround.data.sequence import Sequence


@dataclass(frozen=True)
class ScanOdometryConfig:
    """How scans are registered (metres, degrees).

    Attributes:
        metres_per_pixel: the Cartesian images' pitch.
        size: their side, pixels (``size * metres_per_pixel`` metres across).
        min_range: ranges nearer than this are blanked (the sensor's own returns).
        deadband: a shift below this from the keyframe is no movement.
        keyframe_distance: the scan this far from the keyframe becomes the next one.
        keyframe_turn: so does the scan turned this many degrees from it.
        max_turn: the largest heading change from the keyframe searched, degrees.
        max_step: the farthest one scan can move from the last, metres (5 m: 20 m/s at
            4 Hz); a registration beyond it is refused.
        max_step_turn: the most one scan can turn from the last, degrees (45: 180 degrees
            a second at 4 Hz; the real Oxford drives' 99th percentile is 27 degrees a
            second, ``benchmarks/route_realism.py``).
    """

    metres_per_pixel: float = 0.5
    size: int = 256
    min_range: float = 6.0
    deadband: float = 0.15
    keyframe_distance: float = 4.0
    keyframe_turn: float = 10.0
    max_turn: float = 30.0
    max_step: float = 5.0
    max_step_turn: float = 45.0

    def __post_init__(self) -> None:
        positive_int(self.size, "size")
        for name in ("metres_per_pixel", "min_range", "deadband", "keyframe_distance",
                     "keyframe_turn", "max_turn", "max_step", "max_step_turn"):  # fmt: skip
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a positive number, got {value!r}")
        if self.deadband >= self.keyframe_distance:
            raise InputError(
                f"deadband ({self.deadband} m) must be below keyframe_distance "
                f"({self.keyframe_distance} m)"
            )


def phase_correlation(
    a: np.ndarray, b: np.ndarray, max_shift: tuple[float, ...] | None = None
) -> tuple[np.ndarray, float]:
    """The circular shift ``s`` (sub-pixel, per axis, in ``[-n/2, n/2)``) for which
    ``b`` is most like ``a`` rolled by ``s``, and the correlation peak's height (1 for an
    exact shifted copy, near 0 for unrelated images). ``a``, ``b``: same-shape arrays;
    ``max_shift``: the largest ``|s|`` per axis searched (None: any)."""
    fa, fb = fft.rfftn(a), fft.rfftn(b)
    cross = fb * np.conj(fa)
    cross /= np.maximum(np.abs(cross), 1e-12)
    surface = fft.irfftn(cross, s=a.shape)
    searched = surface
    if max_shift is not None:
        searched = surface.copy()
        for axis, (n, limit) in enumerate(zip(surface.shape, max_shift, strict=True)):
            offsets = (np.arange(n) + n // 2) % n - n // 2
            shape = [1] * surface.ndim
            shape[axis] = n
            searched = np.where((np.abs(offsets) <= limit).reshape(shape), searched, -np.inf)
    peak = np.unravel_index(int(np.argmax(searched)), surface.shape)
    shift = np.empty(len(peak))
    for axis, (k, n) in enumerate(zip(peak, surface.shape, strict=True)):
        index = list(peak)
        values = []
        for d in (-1, 0, 1):
            index[axis] = (k + d) % n
            values.append(surface[tuple(index)])
        lo, mid, hi = values
        curve = lo - 2 * mid + hi
        fraction = 0.5 * (lo - hi) / curve if curve < 0 else 0.0
        shift[axis] = (k + fraction + n / 2) % n - n / 2
    return shift, float(surface[peak])


class ScanRegistration:
    """The prepared images of one scan, to register later scans against.

    Args:
        power: ``(A, B)`` the scan's power, mean-pooled in range to about half a Cartesian
            pixel first where its bins are finer (Oxford's 0.0438 m bins by 5).
        azimuths: ``(A,)`` radians, clockwise from ahead.
        range_resolution: metres per bin.
        config: the registration's settings.
    """

    def __init__(
        self,
        power: np.ndarray,
        azimuths: np.ndarray,
        range_resolution: float,
        config: ScanOdometryConfig,
    ) -> None:
        self.config = config
        power = np.asarray(power, dtype=np.float64)
        pool = max(1, int(config.metres_per_pixel / 2 / range_resolution))
        if pool > 1:
            n = power.shape[1] // pool * pool
            power = power[:, :n].reshape(len(power), -1, pool).mean(axis=2)
        range_resolution *= pool
        self.range_resolution = range_resolution
        near = int(math.ceil(config.min_range / range_resolution))
        self.azimuths = np.asarray(azimuths, dtype=np.float64)
        polar = power - power.mean(axis=0, keepdims=True)
        polar[:, :near] = 0.0
        self.polar = polar
        self.power = power.copy()
        self.power[:, :near] = 0.0

    @cached_property
    def image(self) -> np.ndarray:
        """The Cartesian image as drawn (:meth:`cartesian` of no turn), made when the scan
        is first registered against: only keyframes need it."""
        return self.cartesian(0.0)

    def cartesian(self, turn: float) -> np.ndarray:
        """``(size, size)`` the Cartesian image drawn turned back by ``turn`` radians
        (anticlockwise positive), near ranges blanked, mean removed, Hann-windowed."""
        c = self.config
        image = polar_to_cartesian(
            self.power, self.range_resolution, self.azimuths - turn, c.size, c.metres_per_pixel
        ).astype(np.float64)
        image -= image.mean()
        window = np.hanning(c.size)
        return image * window[:, None] * window[None, :]

    def relative(self, later: ScanRegistration) -> tuple[float, float, float]:
        """``(dx, dy, dyaw)``: the later scan's pose in this scan's frame (metres ahead,
        metres to the left, radians anticlockwise)."""
        step = 2 * math.pi / len(self.azimuths)
        c = self.config
        limits = (math.radians(c.max_turn) / step, c.keyframe_distance * 2 / self.range_resolution)
        rows, _ = phase_correlation(self.polar, later.polar, limits)
        turn = rows[0] * step  # turning left, the scene's azimuths (clockwise) grow
        dx, dy, _ = self._translation(later, turn)
        return dx, dy, float(turn)

    def refined(self, later: ScanRegistration, turn: float) -> tuple[float, float, float]:
        """:meth:`relative` with the heading change refined about ``turn`` (radians): the
        turn whose Cartesian phase correlation peaks highest, over steps of a quarter of
        an azimuth bin within one bin either side, with a parabola through the best
        three. The polar estimate alone is biased by the translation (the scene's
        azimuths shift as the vehicle moves past it); this is not."""
        step = 2 * math.pi / len(self.azimuths) / 4
        turns = turn + step * np.arange(-4, 5)
        heights = np.array([self._translation(later, t)[2] for t in turns])
        k = int(np.clip(np.argmax(heights), 1, len(turns) - 2))
        lo, mid, hi = heights[k - 1 : k + 2]
        curve = lo - 2 * mid + hi
        best = turns[k] + (0.5 * (lo - hi) / curve * step if curve < 0 else 0.0)
        dx, dy, _ = self._translation(later, float(best))
        return dx, dy, float(best)

    def _translation(self, later: ScanRegistration, turn: float) -> tuple[float, float, float]:
        """``(dx, dy, peak height)`` of the later scan turned back by ``turn``."""
        (down, across), height = phase_correlation(self.image, later.cartesian(turn))
        mpp = self.config.metres_per_pixel
        # moving ahead brings the scene down the image; moving left moves it right
        return float(down * mpp), float(across * mpp), height


def estimate_poses(
    scans: Iterable[tuple[np.ndarray, np.ndarray]],
    range_resolution: float,
    config: ScanOdometryConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """``(N, 3)`` odometry poses ``x, y`` (metres), ``yaw`` (radians) of each scan in the
    first scan's frame (x ahead, y left), each scan registered to the current keyframe.

    Args:
        scans: ``(power (A, B), azimuths (A,) radians clockwise from ahead)`` of each
            scan in driving order (one sensor, one range resolution).
        range_resolution: metres per bin.
        config: the registration's settings (default :class:`ScanOdometryConfig`).
        progress: called with the number of scans done after each.
    """
    c = ScanOdometryConfig() if config is None else config
    if not (math.isfinite(range_resolution) and range_resolution > 0):
        raise InputError(f"range_resolution must be positive metres, got {range_resolution!r}")
    poses: list[np.ndarray] = []
    key: ScanRegistration | None = None
    key_pose = np.zeros(3)
    held = np.zeros(3)  # the last emitted pose in the keyframe's frame (metres, radians)
    turn_limit, step_turn = math.radians(c.keyframe_turn), math.radians(c.max_step_turn)
    for power, azimuths in scans:
        current = ScanRegistration(power, azimuths, range_resolution, c)
        if key is None:
            key, pose = current, key_pose.copy()
        else:
            offset = np.array(key.relative(current))
            if math.hypot(*(offset[:2] - held[:2])) < c.deadband:
                pose = poses[-1].copy()  # standing still: the scan's jitter is not travel
            else:
                new_key = _beyond(offset, c.keyframe_distance, turn_limit)
                if new_key:  # its pose is carried on: refine its heading
                    offset = np.array(key.refined(current, float(offset[2])))
                if _beyond(compose(inverse(held), offset), c.max_step, step_turn):
                    # a wrong peak: move on as the last scan did, from the same keyframe
                    before = poses[-2] if len(poses) > 1 else poses[-1]
                    offset = compose(held, compose(inverse(before), poses[-1]))
                    new_key = _beyond(offset, c.keyframe_distance, turn_limit)
                pose = compose(key_pose, offset)
                pose[2] = key_pose[2] + offset[2]  # unwrapped, as the poses are composed
                held = offset
                if new_key:
                    key, key_pose, held = current, pose, np.zeros(3)
        poses.append(pose)
        if progress is not None:
            progress(len(poses))
    if not poses:
        raise InputError("no scans to estimate odometry from")
    out = np.array(poses)
    out[:, 2] = np.angle(np.exp(1j * out[:, 2]))
    return out


def _beyond(offset: np.ndarray, distance: float, turn: float) -> bool:
    """Whether the ``(3,)`` pose offset (metres, radians) reaches ``distance`` or ``turn``."""
    return bool(math.hypot(offset[0], offset[1]) >= distance or abs(offset[2]) >= turn)


def sequence_scan_odometry(
    sequence: Sequence,
    config: ScanOdometryConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """``(N, 3)`` odometry poses of a sequence estimated from its own scans
    (:func:`estimate_poses`)."""
    scans = ((scan.power, scan.azimuths) for scan in map(sequence.read, range(len(sequence))))
    return estimate_poses(scans, float(sequence.range_resolution), config, progress)
