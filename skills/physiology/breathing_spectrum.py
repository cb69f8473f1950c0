"""A streaming, gap-tolerant periodogram: the generalised Lomb–Scargle power of many signals at once.

Why streaming: the respiration window must not keep a stack of every flow field. The floating-mean
Lomb–Scargle periodogram (Zechmeister & Kürster 2009) needs only running sums — per signal Σy, Σy² and
Σ y·e^{-iωt} per trial frequency, and per frequency the signal-independent Σe^{-iωt}, Σe^{-2iωt} — so memory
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
    t_sum: float = 0.0
    sum_y: np.ndarray = field(init=False)
    sum_yy: np.ndarray = field(init=False)
    sum_ye: np.ndarray = field(init=False)
    sum_e1: np.ndarray = field(init=False)
    sum_e2: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n_freq = len(self.omega)
        self.sum_y = np.zeros(self.n_signals)
        self.sum_yy = np.zeros(self.n_signals)
        self.sum_ye = np.zeros((self.n_signals, n_freq), np.complex128)
        self.sum_e1 = np.zeros(n_freq, np.complex128)
        self.sum_e2 = np.zeros(n_freq, np.complex128)

    def add(self, times: np.ndarray, values: np.ndarray) -> None:
        """Add a batch of samples: ``times`` (n,) seconds, ``values`` (n, n_signals)."""
        if len(times) == 0:
            return
        phase = np.exp(-1j * np.outer(times, self.omega))  # (n, F)
        self.count += len(times)
        self.t_sum += float(np.sum(times))
        self.sum_y += values.sum(axis=0)
        self.sum_yy += np.einsum("ij,ij->j", values, values)
        self.sum_ye += values.T @ phase
        self.sum_e1 += phase.sum(axis=0)
        self.sum_e2 += (phase * phase).sum(axis=0)

    def __iadd__(self, other: "SpectralSums") -> "SpectralSums":
        self.count += other.count
        self.t_sum += other.t_sum
        self.sum_y += other.sum_y
        self.sum_yy += other.sum_yy
        self.sum_ye += other.sum_ye
        self.sum_e1 += other.sum_e1
        self.sum_e2 += other.sum_e2
        return self

    def copy(self) -> "SpectralSums":
        """An independent copy (so a block total can be built without touching the blocks)."""
        out = SpectralSums(self.omega, self.n_signals)
        out += self
        return out

    def power(self) -> tuple[np.ndarray, np.ndarray]:
        """(explained variance per signal and frequency, total variance per signal).

        ``explained[s, j] / variance[s]`` is the share of signal ``s``'s variance that one sinusoid at
        ``omega[j]`` (with a free offset) explains: the normalised generalised Lomb–Scargle power.
        """
        n = max(self.count, 1)
        y = self.sum_y / n
        yy = np.maximum(self.sum_yy / n - y * y, 0.0)
        c = self.sum_e1.real / n
        s = -self.sum_e1.imag / n
        cc = 0.5 * (1.0 + self.sum_e2.real / n) - c * c
        ss = 0.5 * (1.0 - self.sum_e2.real / n) - s * s
        cs = -0.5 * self.sum_e2.imag / n - c * s
        yc = self.sum_ye.real / n - y[:, None] * c
        ys = -self.sum_ye.imag / n - y[:, None] * s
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
