"""Random road after ISO 8608: a sum of harmonics with the class's displacement PSD.

ISO 8608 gives the one-sided displacement power spectral density over spatial frequency n
[cycles/m] as Gd(n) = Gd(n0) (n / n0)^(-w), n0 = 0.1 cycles/m, waviness w = 2, with Gd(n0) the
geometric mean of the class: A 16e-6, B 64e-6, ..., H 262144e-6 m^3 (a factor 4 per class).

The road is the harmonic sum (spatial frequencies n_i log-spaced over [n_min, n_max], bin
widths dn_i, phases uniform from ``seed``)

    h(x) = sum_i A_i cos(2 pi n_i x + phi_i),   A_i = sqrt(2 Gd(n_i) dn_i),

so its variance is sum_i Gd(n_i) dn_i, close to the integral of Gd over [n_min, n_max]. At
vehicle speed v, x = v (t - start) and the height rate is the analytic derivative. A
raised-cosine fade-in over ``fade_in`` seconds starts the road at r = r' = 0, so the plant
starts at rest on its equilibrium. The same parameters and seed give the same road.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quarter_car_plant.numeric_types import FloatArray, FloatOrArray, Real
from road_profile.profiles import as_times, finite, require, shaped_like_input

REFERENCE_SPATIAL_FREQUENCY = 0.1  # n0 [cycles/m]
CLASS_PSD_AT_REFERENCE = {  # Gd(n0) [m^3], geometric mean of each class
    name: 16e-6 * 4.0**index for index, name in enumerate("ABCDEFGH")
}
_CHUNK = 4096  # time samples per block, so (samples x harmonics) temporaries stay small


@dataclass(frozen=True)
class ISO8608Road:
    """Reproducible random road of an ISO 8608 class at a constant vehicle speed."""

    road_class: str = field(default="C", metadata={"unit": "", "doc": "ISO 8608 class, A (smooth) to H"})
    speed: float = field(default=20.0, metadata={"unit": "m/s", "doc": "vehicle speed"})
    seed: int = field(default=0, metadata={"unit": "", "doc": "random seed of the phases"})
    harmonics: int = field(default=200, metadata={"unit": "", "doc": "number of harmonics"})
    min_spatial_frequency: float = field(
        default=0.011, metadata={"unit": "cycles/m", "doc": "lowest spatial frequency"}
    )
    max_spatial_frequency: float = field(
        default=2.83, metadata={"unit": "cycles/m", "doc": "highest spatial frequency"}
    )
    waviness: float = field(default=2.0, metadata={"unit": "", "doc": "PSD exponent w"})
    fade_in: float = field(default=0.5, metadata={"unit": "s", "doc": "raised-cosine fade-in time; 0 = none"})
    start: float = field(default=0.0, metadata={"unit": "s", "doc": "time the road (and its fade-in) begins"})

    def __post_init__(self) -> None:
        require(
            self.road_class in CLASS_PSD_AT_REFERENCE,
            f"iso8608 road_class must be one of {', '.join(CLASS_PSD_AT_REFERENCE)}, got {self.road_class!r}",
        )
        real = ("speed", "min_spatial_frequency", "max_spatial_frequency", "waviness", "fade_in", "start")
        for name in real:
            finite(f"iso8608 {name}", getattr(self, name))
        require(self.speed > 0.0, f"iso8608 speed must be > 0 m/s, got {self.speed!r}")
        require(self.fade_in >= 0.0, f"iso8608 fade_in must be >= 0 s, got {self.fade_in!r}")
        require(self.waviness > 0.0, f"iso8608 waviness must be > 0, got {self.waviness!r}")
        for name in ("seed", "harmonics"):
            value = getattr(self, name)
            require(
                isinstance(value, int) and not isinstance(value, bool),
                f"iso8608 {name} must be an integer, got {value!r}",
            )
        require(self.seed >= 0, f"iso8608 seed must be >= 0, got {self.seed!r}")
        require(self.harmonics >= 1, f"iso8608 harmonics must be >= 1, got {self.harmonics!r}")
        require(
            0.0 < self.min_spatial_frequency < self.max_spatial_frequency,
            "iso8608 needs 0 < min_spatial_frequency < max_spatial_frequency, got "
            f"{self.min_spatial_frequency!r}, {self.max_spatial_frequency!r}",
        )
        edges = np.geomspace(self.min_spatial_frequency, self.max_spatial_frequency, self.harmonics + 1)
        n = np.sqrt(edges[:-1] * edges[1:])
        psd = self.psd(n)
        amplitudes = np.sqrt(2.0 * psd * np.diff(edges))
        phases = np.random.default_rng(self.seed).uniform(0.0, 2.0 * math.pi, self.harmonics)
        # frozen dataclass: the derived tables are set once here
        object.__setattr__(self, "_spatial_frequencies", n)
        object.__setattr__(self, "_amplitudes", amplitudes)
        object.__setattr__(self, "_phases", phases)

    def psd(self, n: Real) -> FloatArray:
        """Gd(n) [m^3] of this class at spatial frequency n [cycles/m]."""
        g0 = CLASS_PSD_AT_REFERENCE[self.road_class]
        return g0 * (np.asarray(n, dtype=float) / REFERENCE_SPATIAL_FREQUENCY) ** (-self.waviness)

    @property
    def spatial_frequencies(self) -> FloatArray:
        """The harmonics' spatial frequencies n_i [cycles/m] (a copy)."""
        return np.array(self._spatial_frequencies)  # type: ignore[attr-defined]  # set in __post_init__

    @property
    def amplitudes(self) -> FloatArray:
        """The harmonics' amplitudes A_i [m] (a copy)."""
        return np.array(self._amplitudes)  # type: ignore[attr-defined]

    @property
    def variance(self) -> float:
        """Height variance of the harmonic sum without fade-in [m^2]."""
        return float(0.5 * np.sum(self._amplitudes**2))  # type: ignore[attr-defined]

    def sample(self, t: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """(height [m], height rate [m/s]) at time(s) t [s]: floats for a float t, else arrays."""
        times = as_times(t)
        flat = times.reshape(-1)
        height = np.empty_like(flat)
        rate = np.empty_like(flat)
        omega = 2.0 * math.pi * self.speed * self._spatial_frequencies  # type: ignore[attr-defined]
        amp = self._amplitudes  # type: ignore[attr-defined]
        for lo in range(0, flat.size, _CHUNK):
            tau = flat[lo:lo + _CHUNK] - self.start
            arg = np.outer(tau, omega) + self._phases  # type: ignore[attr-defined]
            # row sums, not a matrix product: each sample is summed in the same order however
            # many samples are taken at once, so a node sampling one t matches a whole array
            h = np.sum(np.cos(arg) * amp, axis=1)
            hd = -np.sum(np.sin(arg) * (amp * omega), axis=1)
            w, wd = self._fade(tau)
            height[lo:lo + _CHUNK] = w * h
            rate[lo:lo + _CHUNK] = wd * h + w * hd
        return shaped_like_input(t, height.reshape(times.shape), rate.reshape(times.shape))

    def _fade(self, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Fade-in weight and its time derivative at time since start tau."""
        if self.fade_in == 0.0:
            return (tau >= 0.0).astype(float), np.zeros_like(tau)
        omega = math.pi / self.fade_in
        rising = (tau >= 0.0) & (tau < self.fade_in)
        w = np.where(tau >= self.fade_in, 1.0, np.where(rising, 0.5 * (1.0 - np.cos(omega * tau)), 0.0))
        wd = np.where(rising, 0.5 * omega * np.sin(omega * tau), 0.0)
        return w, wd
