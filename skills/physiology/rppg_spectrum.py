"""Spectral side of rPPG: band-pass, sliding-window spectra, sub-bin peak, SNR and its white-noise null.

A pulse signal's rate is the peak of its Welch spectrum (the average of normalised sliding-window
spectra, so one burst of motion cannot dominate and each window counts alike); how far that peak stands
out is de Haan's SNR, judged against what the same analysis gives for white noise.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import signal


@dataclass(frozen=True)
class WindowSpectra:
    """Normalised in-band power per signal and sliding window, plus when each window is centred."""

    freqs: np.ndarray  # (F,) Hz, inside the band
    power: np.ndarray  # (signals, windows, F), each row sums to 1
    centres_s: np.ndarray  # (windows,) seconds from the first sample
    window_s: float

    @property
    def half_width_hz(self) -> float:
        """Half-width of a spectral peak for a window this long (the Hann main lobe's -6 dB half-width)."""
        return 1.0 / self.window_s


def bandpass(x: np.ndarray, fs: float, band: tuple[float, float]) -> np.ndarray:
    """Zero-phase Butterworth band-pass along the last axis."""
    sos = signal.butter(3, [band[0], band[1]], btype="bandpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, x, axis=-1)


def window_spectra(x: np.ndarray, fs: float, band: tuple[float, float], window_s: float, step_s: float
                   ) -> WindowSpectra:
    """Hann-windowed spectra of sliding windows of every row of ``x`` (zero-padded to ~0.5 BPM bins)."""
    n = x.shape[-1]
    length = min(n, int(round(window_s * fs)))
    step = max(1, int(round(step_s * fs)))
    starts = np.arange(0, n - length + 1, step)
    segments = np.stack([x[:, s : s + length] for s in starts], axis=1)
    nfft = max(int(2 ** np.ceil(np.log2(fs * 120.0))), length)
    freqs, power = signal.periodogram(segments, fs=fs, window="hann", nfft=nfft, detrend="constant", axis=-1)
    inband = (freqs >= band[0]) & (freqs <= band[1])
    power = power[..., inband]
    power = power / np.maximum(power.sum(axis=-1, keepdims=True), 1e-30)
    return WindowSpectra(freqs[inband], power, (starts + length / 2.0) / fs, length / fs)


def peak_hz(freqs: np.ndarray, power: np.ndarray) -> float:
    """Frequency of the spectral maximum, refined by a parabola through the log power of its neighbours."""
    k = int(np.argmax(power))
    if 0 < k < len(power) - 1:
        a, b, c = np.log(np.maximum(power[k - 1 : k + 2], 1e-30))
        denom = a - 2.0 * b + c
        offset = 0.5 * (a - c) / denom if denom < 0 else 0.0
        return float(freqs[k] + np.clip(offset, -0.5, 0.5) * (freqs[1] - freqs[0]))
    return float(freqs[k])


def peak_share(freqs: np.ndarray, power: np.ndarray, f0: np.ndarray | float, half_width_hz: float) -> np.ndarray:
    """Share of (normalised) band power within ``half_width_hz`` of f0 and of its first harmonic.

    This is de Haan's SNR numerator over the total; ``snr_db`` turns it into the usual decibels.
    """
    f0 = np.asarray(f0, dtype=float)[..., None]
    near = (np.abs(freqs - f0) <= half_width_hz) | (np.abs(freqs - 2.0 * f0) <= half_width_hz)
    total = power.sum(axis=-1)
    return np.clip((power * near).sum(axis=-1) / np.maximum(total, 1e-30), 1e-9, 1.0 - 1e-9)


def snr_db(freqs: np.ndarray, power: np.ndarray, f0: float, half_width_hz: float) -> float:
    """Pulse-to-rest power ratio of a spectrum in dB (de Haan & Jeanne 2013)."""
    share = float(peak_share(freqs, power, f0, half_width_hz))
    return float(10.0 * np.log10(share / (1.0 - share)))


@functools.lru_cache(maxsize=64)
def null_snr_db(samples: int, fs: float, band: tuple[float, float], window_s: float, step_s: float,
                draws: int = 96) -> tuple[float, float]:
    """Mean and std of the peak SNR (dB) that pure white noise reaches through the same analysis.

    How peaked a spectrum looks by chance depends on the clip: a short clip has few, wide bins and its
    highest noise peak holds a large share of the band, a long one averages many windows and flattens.
    Measuring the observed SNR against this null makes one threshold mean the same for every clip length
    and frame rate. Deterministic (fixed seed), and cached because a mission asks for the same shapes.
    """
    rng = np.random.default_rng(0)
    snr = []
    for _ in range(0, draws, 8):  # a few draws at a time: long clips have many windows
        noise = bandpass(rng.standard_normal((8, samples)), fs, band)
        spectra = window_spectra(noise, fs, band, window_s=window_s, step_s=step_s)
        welch = spectra.power.mean(axis=1)
        share = peak_share(spectra.freqs, welch, spectra.freqs[np.argmax(welch, axis=1)], spectra.half_width_hz)
        snr.append(10.0 * np.log10(share / (1.0 - share)))
    values = np.concatenate(snr)
    return float(values.mean()), float(values.std())
