"""Configuration of the simulated radar (:class:`RadarConfig`) and of one day's
conditions (:class:`Weather`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lookaround.core.checks import positive_int
from lookaround.core.errors import InputError

MAX_AZIMUTHS = 8192  # azimuths per turn (the Navtech sensors of the datasets: 400)
MAX_BINS = 16384  # range bins per azimuth (Oxford's CTS350-X: 3768)
FWHM_PER_SIGMA = 2 * np.sqrt(2 * np.log(2))  # a Gaussian's -3 dB width over its sd


@dataclass(frozen=True)
class RadarConfig:
    """Sensor and scan-formation parameters (defaults tuned against real Oxford scans).

    Powers are linear, in units of the mean receiver noise power of a range cell.
    """

    n_azimuths: int = 400
    n_bins: int = 512
    range_resolution: float = 0.3024  # metres per output bin (7 native bins of 0.0432 m)
    native_resolution: float = 0.0432  # metres per bin of the sensor itself (CTS350-X)
    rotation_hz: float = 4.0
    beam_width: float = np.deg2rad(1.8)  # -3 dB width of the one-way main lobe, radians
    azimuth_sidelobe_db: float = -28.0  # antenna sidelobes next to the main lobe
    azimuth_sidelobe_width: float = np.deg2rad(2.0)  # their decay scale, radians
    range_lobe: float = 0.14  # metres: sd of the range main lobe (power): speckle_cell / sqrt 2
    range_sidelobe_db: float = -42.0  # range sidelobes (window, phase noise) next to a peak
    range_sidelobe_width: float = 0.6  # their decay scale, metres
    target_gain: float = 2.1e5  # power of a unit target at 10 m
    range_exponent: float = 1.3  # power falls as range ** -exponent
    # a point target falls one more power of range than a surface filling the beam (r^-4
    # against r^-3 in the radar equation); at this range both laws give the same power
    point_reference_range: float = 30.0
    highpass_range: float = 10.0  # metres: corner of the receiver's 2nd-order high-pass
    wall_glint_sigma: float = 1.8  # log-spread of a wall's return from cell to cell
    wall_glint_cell: float = 0.8  # metres along a wall over which its return is constant
    wall_coherence: float = 0.5  # specular (steady) share of a wall's return, the rest speckles
    point_coherence: float = 0.5  # steady share of point targets' return, the rest speckles
    ghost_gain: float = 0.03  # multipath ghost power relative to the direct return
    mirror_gain: float = 0.1  # two-way specular share of a facade: what it shows mirrored
    mirror_reach: float = 60.0  # metres: farthest facade that mirrors, and reach behind it
    clutter_gain: float = 0.4  # near-range ground clutter at 0 m, decaying over 20 m
    antenna_height: float = 2.0  # metres above the ground: the ground's grazing angle
    # depression angle of the fan beam's lower half-power edge (two-way): the ground at
    # range r is seen at 1 / (1 + (r0 / r)^4) of its power, r0 = antenna_height / tan(this)
    ground_beam_edge: float = np.deg2rad(2.5)
    # the sensor's own returns (leakage, radome) in the vehicle's frame: their mean profile
    # as (metres, dB above the noise) knots, interpolated in dB, none beyond the last knot
    # (an empty tuple: none at all), and the sd (dB) and correlation length (azimuths) of
    # their fixed azimuth pattern out to / beyond SELF_RETURN_SPLIT metres
    self_return_profile: tuple[tuple[float, float], ...] = (
        (0.0, 11.5),
        (0.22, 11.5),
        (0.45, 16.5),
        (0.7, 20.0),
        (1.1, 19.0),
        (1.3, 16.0),
        (1.5, 7.5),
        (1.6, 6.5),
        (2.1, 7.0),
        (2.4, 3.5),
        (2.7, 0.0),
        (3.0, -6.0),
    )
    self_return_pattern_db: tuple[float, float] = (3.4, 2.8)
    self_return_pattern_azimuths: tuple[float, float] = (6.0, 1.0)
    phase_noise_gain: float = 0.17  # the leakage's phase-noise skirt, past the high-pass
    phase_noise_range: float = 70.0  # metres beyond which the skirt falls as range ** -2
    saturation_power: float = 2.0e6  # summed power of a chirp that clips with probability 1/e
    streak_fraction: float = 2.0e-6  # power per bin of a clipped chirp's streak per unit power
    interference_rate: float = 1.0  # interfering chirps per scan, on average
    interference_power: float = 30.0  # median power per bin of an interfering chirp
    gain_jitter_db: float = 0.45  # sd of each azimuth's receiver gain, dB
    gain_jitter_azimuths: float = 0.7  # correlation length of that gain, azimuths
    speckle_cell: float = 0.2  # metres: amplitude correlation length along range
    noise_counts: float = 2.05  # mean noise power in the sensor's integer power counts
    diffuse_looks: int = 2  # independent looks averaged into a bin's diffuse power
    # share of the diffuse amplitude's power uncorrelated from native bin to native bin
    uncorrelated_share: float = 0.01
    db_per_unit: float = 129.4  # output 1.0 = this many dB above one power count

    def check(self) -> None:
        positive_int(self.n_azimuths, "radar n_azimuths", 8, MAX_AZIMUTHS)
        positive_int(self.n_bins, "radar n_bins", 8, MAX_BINS)
        positive = (
            "range_resolution",
            "native_resolution",
            "rotation_hz",
            "beam_width",
            "azimuth_sidelobe_width",
            "range_lobe",
            "range_sidelobe_width",
            "target_gain",
            "highpass_range",
            "phase_noise_range",
            "wall_glint_cell",
            "saturation_power",
            "speckle_cell",
            "noise_counts",
            "db_per_unit",
            "mirror_reach",
            "antenna_height",
            "point_reference_range",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"{name} must be > 0, got {getattr(self, name)}")
        non_negative = (
            "wall_glint_sigma",
            "ghost_gain",
            "mirror_gain",
            "clutter_gain",
            "phase_noise_gain",
            "streak_fraction",
            "interference_rate",
            "interference_power",
            "gain_jitter_db",
            "gain_jitter_azimuths",
        )
        for name in non_negative:
            if not getattr(self, name) >= 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0 < self.ground_beam_edge <= np.pi / 2:
            raise InputError(
                f"ground_beam_edge must be in (0, pi/2] radians, got {self.ground_beam_edge}"
            )
        if not (isinstance(self.diffuse_looks, int) and self.diffuse_looks >= 1):
            raise InputError(f"diffuse_looks must be an integer >= 1, got {self.diffuse_looks}")
        if not 0 <= self.uncorrelated_share < 1:
            raise InputError(
                f"uncorrelated_share must be in [0, 1), got {self.uncorrelated_share}"
            )
        if self.gain_jitter_db > 3.0:
            raise InputError(f"gain_jitter_db must be at most 3 dB, got {self.gain_jitter_db}")
        knots = np.asarray(self.self_return_profile, dtype=float)
        if knots.size and not (
            knots.ndim == 2
            and knots.shape[1] == 2
            and np.all(np.isfinite(knots))
            and np.all(np.diff(knots[:, 0]) > 0)
            and knots[0, 0] >= 0
        ):
            raise InputError(
                "self_return_profile must be (metres, dB) knots at increasing ranges from "
                f">= 0 m, got {self.self_return_profile}"
            )
        for name in ("self_return_pattern_db", "self_return_pattern_azimuths"):
            values = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if values.shape != (2,) or not np.all(values >= 0):
                raise InputError(f"{name} must be two values >= 0, got {getattr(self, name)}")
        for name in ("wall_coherence", "point_coherence"):
            if not 0 <= getattr(self, name) <= 1:
                raise InputError(f"{name} must be in [0, 1], got {getattr(self, name)}")

    @property
    def two_way_beam_width(self) -> float:
        """-3 dB width (radians) of the pattern a return's azimuth profile shows: the
        two-way pattern (it passes the antenna twice: ``beam_width / sqrt 2`` for a
        Gaussian lobe) smeared by the turn of one azimuth step while the antenna measures
        that azimuth (a uniform spread of variance ``step ** 2 / 12``)."""
        sigma = self.beam_width / np.sqrt(2.0) / FWHM_PER_SIGMA
        step = 2 * np.pi / self.n_azimuths
        return float(np.sqrt(sigma**2 + step**2 / 12) * FWHM_PER_SIGMA)

    @property
    def ground_edge_range(self) -> float:
        """Metres: the ground nearer than this lies below the fan beam's lower half-power
        edge, ``antenna_height / tan(ground_beam_edge)``."""
        return self.antenna_height / np.tan(self.ground_beam_edge)

    @property
    def max_range(self) -> float:
        return self.n_bins * self.range_resolution

    @property
    def azimuths(self) -> np.ndarray:
        """``(n_azimuths,)`` radians clockwise from the vehicle's heading."""
        return 2 * np.pi * np.arange(self.n_azimuths) / self.n_azimuths

    @property
    def native_per_bin(self) -> int:
        """Native sensor bins mean-pooled into one output bin (at least 1)."""
        return max(1, round(self.range_resolution / self.native_resolution))


RAIN_ATTENUATION = (0.938, 0.776)
"""``(k, alpha)``: one-way specific attenuation of rain at 77 GHz, ``k R ** alpha`` dB/km
for a rain rate ``R`` in mm/h (ITU-R P.838's coefficients for horizontal polarisation at
70 and 80 GHz, interpolated in log frequency: 0.94 dB/km at 1 mm/h, 2.8 at 4 mm/h)."""
WET_RADOME_LOSS = (3.0, 15.1)
"""``(dB, mm/h)``: the two-way transmission loss of a radome under a continuous water film
at a rain rate (measured by Kurri and Huuskonen, J. Atmos. Oceanic Technol. 25, 2008, on
a weathered radome); the film's thickness, and so the loss in dB, grows as the cube root
of the rain rate (a film draining under gravity)."""


@dataclass(frozen=True)
class Weather:
    """Conditions of one day.

    Attributes:
        noise_db: receiver noise above its nominal level (the receiver's temperature), dB.
        attenuation_db_per_km: one-way attenuation of the air (rain), applied both ways.
        radome_loss_db: two-way loss of a wet radome: every return from outside the sensor
            is this much weaker, while the receiver noise, which arises behind the radome,
            is not (in the sensor's dB output the scene shifts down, the floor stays).
    """

    noise_db: float = 0.0
    attenuation_db_per_km: float = 0.0
    radome_loss_db: float = 0.0

    def __post_init__(self) -> None:
        for name in ("noise_db", "attenuation_db_per_km", "radome_loss_db"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"Weather.{name} must be finite and >= 0, got {value}")

    @classmethod
    def rain(cls, rate_mm_h: float, noise_db: float = 0.0) -> Weather:
        """A day of rain at ``rate_mm_h``: the air's attenuation (:data:`RAIN_ATTENUATION`)
        and the wet radome's loss (:data:`WET_RADOME_LOSS`); no noise is added (the rain in
        the beam is as warm as the walls and ground it hides)."""
        if not (np.isfinite(rate_mm_h) and rate_mm_h >= 0):
            raise InputError(f"the rain rate must be finite and >= 0 mm/h, got {rate_mm_h}")
        k, alpha = RAIN_ATTENUATION
        loss, at = WET_RADOME_LOSS
        return cls(noise_db, k * rate_mm_h**alpha, loss * (rate_mm_h / at) ** (1 / 3))

    @property
    def wet(self) -> bool:
        """Whether it rains (the air attenuates or the radome is wet)."""
        return self.attenuation_db_per_km > 0 or self.radome_loss_db > 0


FAIR_WEATHER = Weather()
"""A dry day: no extra noise, no attenuation."""
