"""Breaths counted on the breathing waveform: the window's mean rate, the rhythm's spread, pauses and apnoea.

Why: when breathing alternates slow, fast and paused phases, the spectral peak is the dominant phase (or a
harmonic of it), while the scorer compares against breaths per minute averaged over the window. The voting
cells' velocities are integrated to displacement, band-passed to the breathing band and reduced to one
waveform on one spatial pattern (the cells' pattern at the voted rate, or their first principal component):
the chest's cells move together in slow, fast and paused phases alike, so the pattern holds whatever the
phase's rate, and how much of the cells' motion it explains (its coherence) says whether the waveform is
breathing at all. A breath is a rise and a fall each larger than a share of the median breath's swing (a
hysteresis set by the waveform's own amplitude) or whose flow reaches a share of the median breath's flow
(a fast phase is shallow: tidal volume falls as the rate rises), so slow, fast and paused phases each count
their own breaths; the intervals between the turning points are the rhythm's evidence: their spread and the longest
pause, and the pauses long enough to be apnoea are reported as spans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt


@dataclass(frozen=True)
class BreathCountParams:
    """``band_hz``: the waveform's pass band (5-60 BPM). ``swing_share``: a turning point counts once the
    waveform has moved back this share of the median breath's swing (or its flow this share of the median
    breath's flow swing, halved). ``irregular_cv``: breath-period spread (interquartile range over 1.349 x
    the median) above which the rhythm is irregular; ``pause_ratio``: a breath period
    this many times the median one (and a pause of at least ``min_pause_s`` beyond it) is a pause; a pause of
    at least ``apnoea_s`` is an apnoea. ``min_coherence``: the share of the cells' band-passed motion the
    waveform must explain before its rhythm is evidence (noise moves the cells each its own way).
    ``max_swing``: a swing this many times the median breath's is not a breath but a step (a shift).
    """

    band_hz: tuple[float, float] = (5.0 / 60.0, 1.0)
    swing_share: float = 0.35
    min_breaths: int = 2
    irregular_cv: float = 0.3
    pause_ratio: float = 1.75
    min_pause_s: float = 2.0
    apnoea_s: float = 8.0
    min_coherence: float = 0.5
    max_swing: float = 2.5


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
    coherence: float
    apnoea_spans_s: tuple[tuple[float, float], ...]

    def evidence(self) -> dict[str, object]:
        """JSON-ready diagnostics."""
        return {"count_rate_bpm": round(self.rate_bpm, 2), "breaths": round(self.breaths, 2),
                "kept_s": round(self.kept_s, 1), "period_cv": round(self.period_cv, 3),
                "longest_pause_s": round(self.longest_pause_s, 1), "irregular": self.irregular,
                "pause": self.pause, "coherence": round(self.coherence, 3),
                "apnoea_spans_s": [[round(a, 1), round(b, 1)] for a, b in self.apnoea_spans_s]}


def breathing_waveform(velocities: np.ndarray, bin_s: float, band_hz: tuple[float, float],
                       rate_bpm: float | None = None) -> tuple[np.ndarray, float]:
    """(waveform (T,), coherence) from cells' velocities (T, cells, 2; NaN = removed).

    Clip (a shift's few fast bins would otherwise be a step that rings for seconds), integrate, band-pass to
    the breathing band and project on one spatial pattern: the first principal component, or with
    ``rate_bpm`` the cells' pattern at that rate (the chest's: slow, fast and paused phases all lift the same
    cells, while a rocking that the vote rejected moves others and hardly enters). The coherence is the share
    of the cells' band-passed variance the waveform explains: noise moves each cell its own way.
    """
    raw = velocities.reshape(len(velocities), -1)
    kept = ~np.isnan(raw).any(axis=1)
    v = np.nan_to_num(raw, nan=0.0)
    ref = v[kept] if kept.sum() >= 2 else v  # the removed bins' zeros would shrink the bound to nothing
    bound = 4.0 * 1.4826 * np.median(np.abs(ref - np.median(ref, axis=0)), axis=0)
    v = np.clip(v, -bound, bound)
    disp = np.cumsum(v, axis=0) * bin_s
    nyquist = 0.5 / bin_s
    sos = butter(2, [band_hz[0] / nyquist, min(band_hz[1] / nyquist, 0.95)], btype="band", output="sos")
    padlen = min(3 * 13, len(disp) - 1)
    filtered = sosfiltfilt(sos, disp - disp.mean(axis=0), axis=0, padlen=padlen)
    if rate_bpm is None:
        pattern = np.linalg.svd(filtered, full_matrices=False)[2][0]
    else:
        t = (np.arange(len(filtered)) + 0.5) * bin_s
        z = filtered.T @ np.exp(-2j * np.pi * rate_bpm / 60.0 * t)  # each column's complex amplitude at the rate
        pattern = np.real(z * np.exp(-0.5j * np.angle(np.sum(z * z))))  # the best real (standing) pattern
    wave = filtered @ (pattern / max(float(np.linalg.norm(pattern)), 1e-12))
    total = float(np.sum(filtered ** 2))
    return wave, float(np.sum(wave ** 2) / total) if total > 0.0 else 0.0


def turning_points(wave: np.ndarray, kept: np.ndarray, swing: float, flow: np.ndarray | None = None,
                   flow_level: float = np.inf) -> np.ndarray:
    """Indices of the alternating peaks and troughs whose rise and fall each exceed ``swing``, or (with
    ``flow``, the waveform's rate of change) whose fall or rise reaches a flow of ``flow_level``.

    Why both: tidal volume falls as the rate rises (a fast phase is shallow, a slow one deep, the flow alike),
    so a fast shallow breath moves the chest less than a share of the median breath's swing but as fast; a
    slow breath of ordinary depth, or a drift, moves slowly but far. The flow's level is set by the typical
    breath's flow, which noise in a pause does not reach.
    """
    points: list[int] = []
    idx = np.flatnonzero(kept)
    if len(idx) == 0:
        return np.asarray(points, int)
    fast = np.zeros(len(wave), bool) if flow is None else np.abs(flow) > flow_level
    hi = lo = int(idx[0])
    direction = 0  # +1 rising towards a peak, -1 falling towards a trough, 0 not yet known
    for i in idx:
        w = wave[i]
        if w > wave[hi]:
            hi = int(i)
        if w < wave[lo]:
            lo = int(i)
        # the first turning point's earlier extreme may be the window's first sample, which a fast flow just
        # after it says nothing about: from there the waveform must move the whole swing
        edge = direction == 0 and idx[0] in (lo, hi)
        falling = wave[hi] - w > swing or (fast[i] and flow[i] < 0.0 and hi < i and not edge)
        rising = w - wave[lo] > swing or (fast[i] and flow[i] > 0.0 and lo < i and not edge)
        if direction >= 0 and falling and (direction > 0 or hi > lo):
            if direction == 0 and lo < hi:
                points.append(lo)
            points.append(hi)
            direction, lo = -1, int(i)
        elif direction <= 0 and rising and (direction < 0 or lo > hi):
            if direction == 0 and hi < lo:
                points.append(hi)
            points.append(lo)
            direction, hi = 1, int(i)
    return np.asarray(points, int)


def median_swing(wave: np.ndarray, kept: np.ndarray, share: float, flow: np.ndarray | None = None,
                 flow_level: float = np.inf) -> float | None:
    """``share`` of the median breath's swing of ``wave`` (its turning points as ``turning_points`` with
    ``flow``): the hysteresis follows the typical breath, not the few deepest (from the 5-95 % spread, three
    times); None when ``wave`` is flat or holds too few turning points."""
    spread = float(np.percentile(wave[kept], 95) - np.percentile(wave[kept], 5)) if kept.any() else 0.0
    if spread <= 0.0:
        return None
    swing = share * spread
    for _ in range(3):
        points = turning_points(wave, kept, swing, flow, flow_level)
        if len(points) < 3:
            return None
        swing = share * float(np.median(np.abs(np.diff(wave[points]))))
    return swing


def count_breaths(velocities: np.ndarray, bin_s: float, params: BreathCountParams,
                  rate_bpm: float | None = None) -> BreathCount | None:
    """Count breaths on the cells' waveform; None when it holds fewer than ``min_breaths``."""
    if len(velocities) < 20:
        return None
    kept = ~np.isnan(velocities).any(axis=(1, 2))
    wave, coherence = breathing_waveform(velocities, bin_s, params.band_hz, rate_bpm)
    flow = np.gradient(wave) / bin_s
    flow_swing = median_swing(flow, kept, params.swing_share)
    if flow_swing is None:
        return None
    # a breath's flow swings from inhalation to exhalation: half the flow's hysteresis is its level either way
    flow_level = 0.5 * flow_swing
    swing = median_swing(wave, kept, params.swing_share, flow, flow_level)
    if swing is None:
        return None
    points = turning_points(wave, kept, swing, flow, flow_level)
    if 0.5 * (len(points) - 1) < params.min_breaths:
        return None
    times = (points + 0.5) * bin_s
    removed_before = np.cumsum(~kept)  # removed bins up to each bin
    swings = np.abs(np.diff(wave[points]))
    # an interval holding removed bins, or a swing far beyond the median breath's (a shift's step the motion
    # removal let through), is no evidence of the rhythm either way; the median over the window's time, as a
    # fast shallow phase holds many small swings and a slow deep one a few large ones
    typical = weighted_quantile(swings, np.diff(times), 0.5)
    whole = (removed_before[points[1:]] == removed_before[points[:-1]]) & (swings <= params.max_swing * typical)
    halves = np.diff(times)
    half = float(np.median(halves[whole])) if whole.any() else float(np.median(halves))
    # the part-breaths before the first turning point and after the last, over the kept time only
    lead = times[0] - float(removed_before[points[0]]) * bin_s
    tail = len(wave) * bin_s - times[-1] - float(removed_before[-1] - removed_before[points[-1]]) * bin_s
    breaths = 0.5 * (len(times) - 1 + min(1.0, lead / half) + min(1.0, tail / half))
    periods = (times[2:] - times[:-2])[whole[1:] & whole[:-1]]
    if len(periods) == 0:
        return None
    med = float(np.median(periods))
    # the spread from the quartiles: alternating phases make two modes of the period, and a robust spread that
    # needs half the breaths to spread (the median absolute deviation) sees only the larger mode; a fast phase
    # holds many breaths, so the slow breaths between are a minority of them
    q25, q50, q75 = np.percentile(periods, (25.0, 50.0, 75.0))
    cv = float(q75 - q25) / (1.349 * max(float(q50), 1e-9))
    # a pause: a breath period (peak to peak or trough to trough) that much longer than the median one, or
    # an edge of the window that long without a turning point (half a median period is the breath's own)
    clean = (removed_before[points[0]] == 0, removed_before[-1] == removed_before[points[-1]])
    edges = [s for s, k in ((lead, clean[0]), (tail, clean[1])) if k]
    excess = np.concatenate([periods - med, np.asarray(edges) - 0.5 * med])
    longest = float(max(np.max(excess), 0.0))
    pause = longest >= max(params.min_pause_s, (params.pause_ratio - 1.0) * med)
    spans = _apnoea_spans(times, whole, med, lead if clean[0] else 0.0, tail if clean[1] else 0.0, len(wave) * bin_s,
                          params.apnoea_s)  # an edge holding removed bins is no evidence of a pause
    kept_s = float(kept.sum()) * bin_s
    return BreathCount(float(60.0 * breaths / kept_s), float(breaths), kept_s, cv, longest,
                       cv > params.irregular_cv, bool(pause) or bool(spans), coherence, spans)


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """The value below which a share ``q`` of the total weight lies (the lower one on a tie)."""
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cumulative, q * cumulative[-1])])


def _apnoea_spans(times: np.ndarray, whole: np.ndarray, med: float, lead: float, tail: float, end_s: float,
                  apnoea_s: float) -> tuple[tuple[float, float], ...]:
    """Spans with no breath for at least ``apnoea_s``: a period between two same-kind turning points longer
    than the median by that much (the breaths on either side take half a median period each), or an edge.

    Of the two kinds (peaks, troughs) the one whose periods hold the longest pauses is used: the other kind's
    turning point falls somewhere inside the flat pause and splits it.
    """
    best: list[tuple[float, float]] = []
    for kind in (0, 1):
        spans: list[tuple[float, float]] = []
        for k in range(kind, len(times) - 2, 2):
            if whole[k] and whole[k + 1] and times[k + 2] - times[k] - med >= apnoea_s:
                spans.append((float(times[k] + 0.5 * med), float(times[k + 2] - 0.5 * med)))
        if sum(b - a for a, b in spans) > sum(b - a for a, b in best):
            best = spans
    if lead - 0.5 * med >= apnoea_s:
        best.insert(0, (0.0, float(times[0] - 0.5 * med)))
    if tail - 0.5 * med >= apnoea_s:
        best.append((float(times[-1] + 0.5 * med), end_s))
    return tuple(best)
