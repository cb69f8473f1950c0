"""Mains flicker seen through a rolling shutter: the lamp's aliased band pattern and the rates its flow fakes.

Why: a lamp pulsing at twice the mains frequency (100 or 120 Hz), read row by row by a rolling shutter, lights
each row at its own phase of the pulse; sampled at the frame rate (and a camera clock a little off), the phase
steps by a fraction of a cycle per frame, so horizontal brightness bands roll slowly up or down the frame. Dense
flow reads the moving bands as vertical motion, at the bands' temporal rate and, since flow is not linear in
the brightness, at its harmonics, each aliased again by the frame rate; on a plain shirt that fake motion can
outvote a breath.

The physics that tells the bands apart: the lamp modulates the whole frame, so the modulation is a function
of the image row and time only — every column strip carries the same row profile — and it is one spectral
line (a travelling wave in row and frame index). A breath moves texture locally and changes a row's mean
brightness little, and a moving body changes only the columns it covers. So each frame's row profile of mean
brightness is kept per column strip (a few hundred bytes a frame); the travelling wave's peak in the
(frame, row) spectrum of the strips' mean must clear the periodogram's false-alarm level, and the strips must
agree on its complex amplitude, and its phase must turn down the frame (a band that rolls; a whole frame that
brightens and dims moves nothing); its harmonics, folded by the frame rate, are the rates to remove from the vote.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class FlickerParams:
    """``rows`` x ``strips``: each frame's brightness profile (rows down, column strips across).
    ``harmonics``: how many multiples of the bands' frame-rate alias the flow is taken to carry.
    ``min_coherence``: how alike the strips' complex amplitudes at the peak must be (|mean| / mean |.|; 1 when
    every strip sees the same band, as a lamp gives). ``false_alarm``: the chance that a periodogram of noise
    alone would put a peak this high anywhere in the (frame, row) spectrum. ``min_frames``: fewer frames say
    nothing about a line. ``min_band_cycles``: the line's phase must turn this far down the frame (a rolling
    shutter reads 0.3-0.9 of a frame's time, 0.5-9 lamp cycles at 12-60 fps); a lighting drift has one phase.
    ``min_depth``: the least relative brightness modulation taken for a lamp (lamps flicker by a few to 15 %;
    a breath or a moving body changes a row's mean by a fraction of a percent, dev: 0.2 % on a hips clip)."""

    rows: int = 32
    strips: int = 4
    harmonics: int = 3
    min_coherence: float = 0.8
    false_alarm: float = 0.05
    min_frames: int = 64
    min_band_cycles: float = 0.25
    min_depth: float = 0.005


@dataclass(frozen=True)
class FlickerLine:
    """The detected band pattern: ``alias`` cycles per frame in (-0.5, 0.5], ``depth`` the relative brightness
    modulation, ``coherence`` of the strips, ``snr`` the peak over its neighbouring frame frequencies' mean power."""

    alias: float
    depth: float
    coherence: float
    snr: float

    def rates_bpm(self, fps: float, harmonics: int) -> np.ndarray:
        """The rates (BPM, >= 0) at which the bands' flow appears: k x alias folded by the frame rate."""
        k = np.arange(1, harmonics + 1)
        folded = (k * self.alias + 0.5) % 1.0 - 0.5
        return np.abs(folded) * fps * 60.0


class RowBrightness:
    """Each frame's row profile of mean brightness per column strip, kept for the flicker test."""

    def __init__(self, params: FlickerParams | None = None) -> None:
        self.params = params or FlickerParams()
        self._profiles: list[np.ndarray] = []

    def add(self, gray: np.ndarray) -> None:
        """Fold one analysis-size grey frame (one INTER_AREA resize: a few microseconds)."""
        p = self.params
        self._profiles.append(cv2.resize(gray, (p.strips, p.rows), interpolation=cv2.INTER_AREA).astype(np.float32))

    def clear(self) -> None:
        """Forget the frames (the frame size changed)."""
        self._profiles = []

    @property
    def frames(self) -> int:
        return len(self._profiles)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self._profiles)

    def line(self) -> FlickerLine | None:
        """The rolling band pattern, or None when no travelling line clears the false-alarm level with strips
        that agree."""
        return detect_flicker(np.stack(self._profiles) if self._profiles else np.empty((0, 0, 0)), self.params)


def detect_flicker(profiles: np.ndarray, params: FlickerParams) -> FlickerLine | None:
    """The band pattern in ``profiles`` (frames x rows x strips of mean brightness), see the module docstring."""
    n = profiles.shape[0]
    if n < params.min_frames:
        return None
    mean = profiles.mean(axis=0)
    relative = profiles / np.maximum(mean, 1.0) - 1.0  # the lamp multiplies the radiance: relative modulation
    relative -= relative.mean(axis=0)
    window = np.hanning(n)[:, None, None]
    spectra = np.fft.fft2(relative * window, axes=(0, 1))  # (frame freq, row freq, strip)
    common = spectra.mean(axis=2)
    power = np.abs(common) ** 2
    freqs = np.fft.fftfreq(n)
    power[np.abs(freqs) * n < 2] = 0.0  # the window's leakage of slow drifts sits in the bins next to DC
    if not np.any(power > 0):
        return None
    i, r = np.unravel_index(int(np.argmax(power)), power.shape)
    floor = _local_floor(power[:, r], i)
    if floor <= 0.0:
        return None
    snr = float(power[i, r]) / floor
    bins = int(np.count_nonzero(power))
    if snr < np.log(bins / params.false_alarm):  # an exponential periodogram's maximum over ``bins`` cells
        return None
    if abs(_band_cycles(relative.mean(axis=2), window[:, 0, 0], i)) < params.min_band_cycles:
        return None  # one phase on every row: the whole frame brightening and dimming, which moves nothing
    amplitudes = spectra[i, r, :]
    coherence = float(np.abs(amplitudes.mean()) / max(float(np.abs(amplitudes).mean()), 1e-12))
    if coherence < params.min_coherence:
        return None
    alias = float(freqs[i]) + _parabolic_offset(power[:, r], i) / n
    depth = 2.0 * float(np.abs(common[i, r])) / (window.sum() * profiles.shape[1])  # a travelling wave's amplitude
    if depth < params.min_depth:
        return None
    return FlickerLine(alias=alias, depth=depth, coherence=coherence, snr=snr)


def _band_cycles(relative: np.ndarray, window: np.ndarray, i: int) -> float:
    """How many cycles the line's phase turns through from the top row to the bottom (frames x rows signal,
    frame-frequency bin ``i``): the rolling shutter's readout time x the lamp's pulse rate."""
    n = relative.shape[0]
    per_row = (relative * window[:, None]).T @ np.exp(-2j * np.pi * i * np.arange(n) / n)
    step = np.angle(np.sum(per_row[1:] * np.conj(per_row[:-1])))
    return float(step * (len(per_row) - 1) / (2 * np.pi))


def _local_floor(power: np.ndarray, i: int, reach: int = 8) -> float:
    """Mean power of the frame-frequency bins 2 to ``reach`` away from the peak (the window's main lobe left
    out): a lamp's line stands far above it, a slow lighting drift (a red spectrum near DC) does not."""
    n = len(power)
    offsets = np.r_[-reach:-1, 2:reach + 1]
    near = power[(i + offsets) % n]
    near = near[near > 0]
    return float(near.mean()) if len(near) else 0.0


def _parabolic_offset(power: np.ndarray, i: int) -> float:
    """The peak's offset from bin ``i`` (in bins) by a parabola through its neighbours (wrapping)."""
    a, b, c = power[i - 1], power[i], power[(i + 1) % len(power)]
    denom = a - 2 * b + c
    return float(np.clip(0.5 * (a - c) / denom, -0.5, 0.5)) if denom < 0 else 0.0
