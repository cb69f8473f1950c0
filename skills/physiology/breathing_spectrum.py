"""A streaming, gap-tolerant periodogram: the generalised Lomb–Scargle power of many signals at once.

Why streaming: the respiration window must not keep a stack of every flow field. The floating-mean
Lomb–Scargle periodogram (Zechmeister & Kürster 2009) needs only running sums — per signal Σy, Σy² and
Σ y·cos ωt, Σ y·sin ωt per trial frequency, and per frequency the signal-independent Σcos, Σsin of ωt and 2ωt — so memory
is (signals x frequencies) whatever the window length, uneven stamps are exact, and dropped samples (removed
motion spans) are simply never added. Sums over disjoint time blocks add up, which is what the short-time
(arrhythmia) analysis uses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SpectralSums:
    """Running Lomb–Scargle sums of ``n_signals`` signals at the angular frequencies ``omega`` (rad/s)."""

    omega: np.ndarray
    n_signals: int
    count: int = 0
    sum_y: np.ndarray = field(init=False)
    sum_yy: np.ndarray = field(init=False)
    sum_yc: np.ndarray = field(init=False)
    sum_ys: np.ndarray = field(init=False)
    trig: np.ndarray = field(init=False)  # rows: Σcos ωt, Σsin ωt, Σcos 2ωt, Σsin 2ωt

    def __post_init__(self) -> None:
        n_freq = len(self.omega)
        self.sum_y = np.zeros(self.n_signals)
        self.sum_yy = np.zeros(self.n_signals)
        self.sum_yc = np.zeros((self.n_signals, n_freq))
        self.sum_ys = np.zeros((self.n_signals, n_freq))
        self.trig = np.zeros((4, n_freq))

    def add(self, times: np.ndarray, values: np.ndarray) -> None:
        """Add a batch of samples: ``times`` (n,) seconds, ``values`` (n, n_signals)."""
        if len(times) == 0:
            return
        arg = np.outer(times, self.omega)
        cos, sin = np.cos(arg), np.sin(arg)
        self.count += len(times)
        self.sum_y += values.sum(axis=0)
        self.sum_yy += np.einsum("ij,ij->j", values, values)
        self.sum_yc += values.T @ cos
        self.sum_ys += values.T @ sin
        self.trig += np.stack([cos.sum(axis=0), sin.sum(axis=0), (cos * cos - sin * sin).sum(axis=0),
                               2.0 * (cos * sin).sum(axis=0)])

    def _arrays(self) -> tuple[np.ndarray, ...]:
        return self.sum_y, self.sum_yy, self.sum_yc, self.sum_ys, self.trig

    def __iadd__(self, other: "SpectralSums") -> "SpectralSums":
        self.count += other.count
        for mine, theirs in zip(self._arrays(), other._arrays()):
            mine += theirs
        return self

    def __isub__(self, other: "SpectralSums") -> "SpectralSums":
        self.count -= other.count
        for mine, theirs in zip(self._arrays(), other._arrays()):
            mine -= theirs
        return self

    def copy(self) -> "SpectralSums":
        """An independent copy."""
        out = SpectralSums(self.omega, self.n_signals)
        out += self
        return out

    @property
    def nbytes(self) -> int:
        """Memory held by the sums."""
        return sum(a.nbytes for a in self._arrays())

    def power(self) -> tuple[np.ndarray, np.ndarray]:
        """(explained variance per signal and frequency, total variance per signal).

        ``explained[s, j] / variance[s]`` is the share of signal ``s``'s variance that one sinusoid at
        ``omega[j]`` (with a free offset) explains: the normalised generalised Lomb–Scargle power.
        """
        n = max(self.count, 1)
        y = self.sum_y / n
        yy = np.maximum(self.sum_yy / n - y * y, 0.0)
        c, s, c2, s2 = self.trig / n
        cc = 0.5 * (1.0 + c2) - c * c
        ss = 0.5 * (1.0 - c2) - s * s
        cs = 0.5 * s2 - c * s
        yc = self.sum_yc / n - y[:, None] * c
        ys = self.sum_ys / n - y[:, None] * s
        d = np.maximum(cc * ss - cs * cs, 1e-12)
        explained = (ss * yc * yc + cc * ys * ys - 2.0 * cs * yc * ys) / d
        return np.maximum(explained, 0.0), yy


def parabolic_peak(values: np.ndarray, index: int) -> tuple[float, float]:
    """Sub-bin peak position (fractional index) and height from a parabola through three neighbours."""
    if index <= 0 or index >= len(values) - 1:
        return float(index), float(values[index])
    a, b, c = float(values[index - 1]), float(values[index]), float(values[index + 1])
    denom = a - 2.0 * b + c
    if denom >= 0.0:
        return float(index), b
    offset = 0.5 * (a - c) / denom
    return index + offset, b - 0.25 * (a - c) * offset


def noise_floor(spectra: np.ndarray) -> np.ndarray:
    """Each spectrum's noise floor: its median over the band's rates. Why a median of the spectrum itself: the
    noise (sensor noise, compression, flow error) is measured on the clip, not assumed, and a breath, even an
    irregular one spread over a third of the band, leaves most rates to the noise. ``spectra`` (signals,
    rates) -> (signals,)."""
    return np.median(spectra, axis=1)
