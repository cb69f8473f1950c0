"""Arrhythmic breathing and apnoea from short-time spectra of the breathing cells (thesis 2.3).

The thesis' detector: an STFT per pixel, the dominant frequency in each time window, its standard deviation
over time (estimated from the median absolute deviation, so one segment locking onto a harmonic does not
count), a per-pixel threshold and the share of breathing-mask pixels above it. Here the "pixels" are the
flow cells of the robust estimator and each short-time spectrum is a Lomb–Scargle power over a segment of
time blocks (so removed motion spans are simply missing samples). The segment length follows the estimated
rate — at least ``min_cycles`` breaths, else one slow breath reads as a change of rate. An apnoea pause shows
as a segment whose breathing amplitude collapses against the window's typical amplitude.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from skills.physiology.breathing_spectrum import SpectralSums


@dataclass(frozen=True)
class ArrhythmiaParams:
    """Short-time analysis settings.

    ``segment_s`` are the candidate segment lengths (the shortest with ``min_cycles`` breaths at the
    estimated rate is used). A cell is irregular when the (MAD-based) standard deviation of its dominant rate
    over segments exceeds ``std_threshold_bpm`` and ``relative_std`` x the rate; the window is arrhythmic
    when more than ``cell_share`` of the breathing cells are. Apnoea: in segments holding ``apnoea_cycles`` breaths, some
    segment's median breathing amplitude is below ``apnoea_ratio`` x the median over segments.
    Segments with less than ``min_coverage`` of their frames (after motion removal) are not used.
    """

    segment_s: tuple[float, ...] = (6.0, 9.0, 12.0, 15.0)
    hop_s: float = 1.5
    min_cycles: float = 2.0
    min_segments: int = 3
    min_coverage: float = 0.7
    std_threshold_bpm: float = 1.0
    relative_std: float = 0.08
    cell_share: float = 0.65
    apnoea_ratio: float = 0.5
    apnoea_cycles: float = 1.5


@dataclass(frozen=True)
class SegmentSpectrum:
    """Per-cell dominant rate and breathing amplitude in one short-time segment."""

    centre_s: float
    length_s: float
    coverage: float
    dominant_bpm: np.ndarray
    amplitude: np.ndarray


@dataclass(frozen=True)
class RhythmVerdict:
    """Arrhythmia and apnoea flags (None when the window cannot tell) with the evidence behind them."""

    arrhythmic: bool | None
    apnoea: bool | None
    reason: str | None
    evidence: dict[str, Any]


def cell_power(sums: SpectralSums) -> tuple[np.ndarray, np.ndarray]:
    """(explained variance per cell and frequency, variance per cell), adding each cell's u and v flow."""
    explained, variance = sums.power()
    n_cells = variance.shape[0] // 2
    return explained[:n_cells] + explained[n_cells:], variance[:n_cells] + variance[n_cells:]


def segment_spectrum(sums: SpectralSums, freqs_bpm: np.ndarray, *, centre_s: float, length_s: float,
                     coverage: float) -> SegmentSpectrum:
    """Reduce one segment's sums to each cell's dominant rate (sub-bin) and amplitude."""
    explained, _ = cell_power(sums)
    idx = np.argmax(explained, axis=1)
    step = float(freqs_bpm[1] - freqs_bpm[0])
    lo = np.clip(idx - 1, 0, len(freqs_bpm) - 1)
    hi = np.clip(idx + 1, 0, len(freqs_bpm) - 1)
    rows = np.arange(len(idx))
    a, b, c = explained[rows, lo], explained[rows, idx], explained[rows, hi]
    denom = a - 2 * b + c
    inner = (idx > 0) & (idx < len(freqs_bpm) - 1) & (denom < 0)
    offset = np.where(inner, 0.5 * (a - c) / np.where(inner, denom, -1.0), 0.0)
    return SegmentSpectrum(centre_s=centre_s, length_s=length_s, coverage=coverage,
                           dominant_bpm=freqs_bpm[idx] + offset * step, amplitude=np.sqrt(b))


def judge_rhythm(segments: dict[float, list[SegmentSpectrum]], mask: np.ndarray, rate_bpm: float | None,
                 params: ArrhythmiaParams) -> RhythmVerdict:
    """Flag arrhythmic breathing and apnoea over the breathing ``mask`` (boolean per cell)."""
    if not mask.any():
        return RhythmVerdict(None, None, "no breathing cells to judge the rhythm on", {})
    evidence: dict[str, Any] = {}
    apnoea, apnoea_reason = _apnoea(segments, mask, rate_bpm, params, evidence)
    if rate_bpm is None:
        return RhythmVerdict(None, apnoea, "no confident rate to choose the rhythm segment length", evidence)
    usable = {length: [s for s in segs if s.coverage >= params.min_coverage] for length, segs in segments.items()}
    fitting = [length for length in sorted(usable) if length * rate_bpm / 60.0 >= params.min_cycles]
    length = next((ln for ln in fitting if len(usable[ln]) >= params.min_segments), None)
    if length is None:
        needed = params.min_cycles * 60.0 / rate_bpm
        return RhythmVerdict(None, apnoea, f"window too short for {params.min_segments} rhythm segments of "
                             f"{needed:.0f} s ({params.min_cycles} breaths at {rate_bpm:.0f} BPM)", evidence)
    dom = np.stack([s.dominant_bpm[mask] for s in usable[length]])  # (segments, cells)
    spread = robust_std(dom)
    threshold = max(params.std_threshold_bpm, params.relative_std * rate_bpm)
    share = float(np.mean(spread > threshold))
    evidence.update({"segment_s": length, "segments": int(dom.shape[0]),
                     "median_rate_std_bpm": round(float(np.median(spread)), 2),
                     "std_threshold_bpm": round(threshold, 2),
                     "irregular_cell_share": round(share, 3),
                     "dominant_rate_track_bpm": [round(float(v), 1) for v in np.median(dom, axis=1)]})
    return RhythmVerdict(share > params.cell_share, apnoea, apnoea_reason, evidence)


def robust_std(values: np.ndarray) -> np.ndarray:
    """Standard deviation over axis 0 estimated from the median absolute deviation.

    One segment whose peak jumps to a harmonic or to drift should not make a steady cell look irregular.
    """
    mad = np.median(np.abs(values - np.median(values, axis=0)), axis=0)
    return 1.4826 * mad


def _apnoea(segments: dict[float, list[SegmentSpectrum]], mask: np.ndarray, rate_bpm: float | None,
            params: ArrhythmiaParams, evidence: dict[str, Any]) -> tuple[bool | None, str | None]:
    """A pause: the breathing amplitude of some short segment collapses against the window's median.

    The segment is the shortest that holds ``apnoea_cycles`` breaths, so a slow breath's own trough is not
    mistaken for a pause.
    """
    lengths = sorted(segments)
    if rate_bpm is not None:
        lengths = [ln for ln in lengths if ln * rate_bpm / 60.0 >= params.apnoea_cycles] or lengths[-1:]
    shortest = lengths[0] if lengths else None
    segs = [s for s in segments.get(shortest, []) if s.coverage >= params.min_coverage] if shortest else []
    if len(segs) < params.min_segments:
        return None, "too few short segments to look for apnoea pauses"
    amp = np.array([float(np.median(s.amplitude[mask])) for s in segs])
    ratio = float(amp.min() / max(np.median(amp), 1e-12))
    evidence.update({"apnoea_amplitude_ratio": round(ratio, 3),
                     "weakest_segment_centre_s": round(segs[int(np.argmin(amp))].centre_s, 1)})
    return ratio < params.apnoea_ratio, None
