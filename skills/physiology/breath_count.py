"""Breaths counted on the separated breathing waveform: the window's mean rate when the rhythm is irregular.

Why: when breathing alternates slow, fast and paused phases, the spectral peak is the dominant phase (or a
harmonic of it), while the scorer compares against breaths per minute averaged over the window. The
breathing cells' velocities are integrated to displacement, band-passed, and reduced to one waveform (their
first principal component); breaths are its hysteresis zero crossings (two per breath), and the intervals
between them are the rhythm's evidence: their spread and the longest pause.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt


@dataclass(frozen=True)
class BreathCountParams:
    """``band_hz``: the waveform's pass band. ``hysteresis``: a crossing counts only after the waveform
    passes this share of its robust amplitude on the other side. ``irregular_cv``: breath-period spread
    (robust coefficient of variation) above which the rhythm is irregular; ``pause_ratio``: a gap between
    crossings this many times the median half-breath (and at least ``min_pause_s``) is a pause; one of at
    least ``apnoea_s`` is an apnoea.
    """

    band_hz: tuple[float, float] = (0.06, 1.1)
    hysteresis: float = 0.3
    min_breaths: int = 3
    irregular_cv: float = 0.3
    pause_ratio: float = 3.0
    min_pause_s: float = 4.0
    apnoea_s: float = 8.0


@dataclass(frozen=True)
class BreathCount:
    """Breaths counted over the kept part of the window and the interval evidence."""

    rate_bpm: float
    breaths: float
    kept_s: float
    period_cv: float
    longest_pause_s: float
    irregular: bool
    pause: bool

    def evidence(self) -> dict[str, float | bool]:
        """JSON-ready diagnostics."""
        return {"count_rate_bpm": round(self.rate_bpm, 2), "breaths": self.breaths, "kept_s": round(self.kept_s, 1),
                "period_cv": round(self.period_cv, 3), "longest_pause_s": round(self.longest_pause_s, 1),
                "irregular": self.irregular, "pause": self.pause}


def breathing_waveform(velocities: np.ndarray, bin_s: float, band_hz: tuple[float, float],
                       rate_bpm: float | None = None) -> np.ndarray:
    """One waveform (T,) from cells' velocities (T, cells, 2; NaN = removed): clip, integrate, band-pass, project.

    With ``rate_bpm`` the projection is the cells' spatial pattern at that rate (a matched filter: a shift
    or a drift that moves the cells in another pattern hardly enters) and the pass band starts at 0.3 x the
    rate (slow drift under the breath would hide crossings); without, the first principal component.
    """
    v = np.nan_to_num(velocities.reshape(len(velocities), -1), nan=0.0)
    bound = 4.0 * 1.4826 * np.median(np.abs(v - np.median(v, axis=0)), axis=0)
    v = np.clip(v, -bound, bound)  # a shift's few fast bins would otherwise be a step that rings for seconds
    disp = np.cumsum(v, axis=0) * bin_s
    nyquist = 0.5 / bin_s
    low = band_hz[0] if rate_bpm is None else max(band_hz[0], 0.3 * rate_bpm / 60.0)  # drift rides slower
    sos = butter(2, [low / nyquist, min(band_hz[1] / nyquist, 0.95)], btype="band", output="sos")
    padlen = min(3 * 13, len(disp) - 1)
    filtered = sosfiltfilt(sos, disp - disp.mean(axis=0), axis=0, padlen=padlen)
    if rate_bpm is None:
        u, s, _ = np.linalg.svd(filtered, full_matrices=False)
        return u[:, 0] * s[0]
    t = (np.arange(len(filtered)) + 0.5) * bin_s
    z = filtered.T @ np.exp(-2j * np.pi * rate_bpm / 60.0 * t)  # each column's complex amplitude at the rate
    pattern = np.real(z * np.exp(-0.5j * np.angle(np.sum(z * z))))  # the best real (standing) pattern
    return filtered @ (pattern / max(float(np.linalg.norm(pattern)), 1e-12))


def count_breaths(velocities: np.ndarray, bin_s: float, params: BreathCountParams,
                  rate_bpm: float | None = None) -> BreathCount | None:
    """Count breaths on the cells' waveform (matched to ``rate_bpm``'s spatial pattern when given); None when
    it holds fewer than ``min_breaths``."""
    if len(velocities) < 20:
        return None
    kept = ~np.isnan(velocities).any(axis=(1, 2))
    wave = breathing_waveform(velocities, bin_s, params.band_hz, rate_bpm)
    level = params.hysteresis * 1.4826 * float(np.median(np.abs(wave[kept])))
    if level <= 0.0:
        return None
    state, crossings = 0, []
    for i, w in enumerate(wave):
        if not kept[i]:
            continue
        side = 1 if w > level else -1 if w < -level else 0
        if side and side != state:
            if state:
                crossings.append(i * bin_s)
            state = side
    kept_s = float(kept.sum()) * bin_s
    if 0.5 * len(crossings) < params.min_breaths:
        return None
    times = np.asarray(crossings)
    removed_before = np.cumsum(~kept)  # removed bins up to each bin: an interval holding some is no evidence
    index = np.minimum((times / bin_s).astype(int), len(kept) - 1)
    whole = removed_before[index[1:]] == removed_before[index[:-1]]
    halves = np.diff(times)
    half = float(np.median(halves[whole])) if whole.any() else float(np.median(halves))
    lead, tail = times[0], len(wave) * bin_s - times[-1]  # the part-breaths before the first, after the last
    breaths = 0.5 * (len(times) - 1 + min(1.0, lead / half) + min(1.0, tail / half))
    periods = (times[2:] - times[:-2])[whole[1:] & whole[:-1]]
    if len(periods) == 0:
        return None
    med = float(np.median(periods))
    cv = 1.4826 * float(np.median(np.abs(periods - med))) / max(med, 1e-9)
    edges = [s for s, k in ((lead, removed_before[index[0]] == 0),
                            (tail, removed_before[-1] == removed_before[index[-1]])) if k]
    longest = float(max(np.max(halves[whole], initial=0.0), *edges, 0.0))
    pause = longest >= max(params.min_pause_s, params.pause_ratio * half)
    return BreathCount(float(60.0 * breaths / kept_s), float(breaths), kept_s, cv, longest, cv > params.irregular_cv,
                       bool(pause))
