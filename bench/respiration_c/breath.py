"""Breath sequences: the generated waveform as a list of breaths, and the truth counted from that list.

A breath is an inhale (a half cosine up) then an exhale (a half cosine down raised to a power, so the exhale
is longer-tailed than the inhale when the power exceeds one) and a short end-expiratory rest; apnoea pauses
are gaps that belong to no breath. Because the waveform is built breath by breath, the truth needs no peak
picking: the rate is the number of breath cycles (fractions at the clip's ends) per minute of the clip.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

APNOEA_MIN_S = 10.0  # a gap without breathing at least this long is an apnoea span in the truth


@dataclass(frozen=True)
class Breath:
    """One breath: starts at ``start`` (s), rises for ``inhale`` s, falls for ``exhale`` s, rests ``rest`` s."""

    start: float
    inhale: float
    exhale: float
    rest: float
    amp: float  # peak of the waveform, 0..1 of the clip's breathing depth
    power: float  # exhale shape: ((1 + cos)/2) ** power

    @property
    def cycle_end(self) -> float:
        return self.start + self.inhale + self.exhale + self.rest


def waveform(breaths: list[Breath], t: np.ndarray | float) -> np.ndarray:
    """The breathing waveform (0 = end of exhale) at times ``t``."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    out = np.zeros_like(t)
    for b in breaths:
        u = (t - b.start) / b.inhale
        rise = (u >= 0) & (u < 1)
        out[rise] += b.amp * 0.5 * (1 - np.cos(np.pi * u[rise]))
        v = (t - b.start - b.inhale) / b.exhale
        fall = (v >= 0) & (v < 1)
        out[fall] += b.amp * (0.5 * (1 + np.cos(np.pi * v[fall]))) ** b.power
    return out


def breath_count(breaths: list[Breath], t0: float, t1: float) -> float:
    """Breath cycles within [t0, t1], each counted by the share of its cycle inside the interval."""
    count = 0.0
    for b in breaths:
        length = b.cycle_end - b.start
        overlap = min(t1, b.cycle_end) - max(t0, b.start)
        if overlap > 0:
            count += overlap / length
    return count


def apnoea_spans(breaths: list[Breath], t0: float, t1: float) -> list[tuple[float, float]]:
    """Gaps of at least APNOEA_MIN_S (within [t0, t1]) between one breath's end and the next one's start."""
    spans = []
    ordered = sorted(breaths, key=lambda b: b.start)
    for a, b in zip(ordered, ordered[1:]):
        lo, hi = max(t0, a.start + a.inhale + a.exhale), min(t1, b.start)
        if hi - lo >= APNOEA_MIN_S:
            spans.append((lo, hi))
    return spans


def _breath(rng: np.random.Generator, start: float, period: float, amp: float, p: dict[str, Any]) -> Breath:
    """A breath of about ``period`` s with the clip's inhale share and rest share, jittered per breath."""
    inhale_share = float(np.clip(p["inhale_share"] + rng.normal(0, 0.03), 0.25, 0.5))
    rest_share = float(np.clip(p["rest_share"] + rng.normal(0, 0.03), 0.0, 0.3))
    active = period * (1 - rest_share)
    return Breath(start, active * inhale_share, active * (1 - inhale_share), period * rest_share, amp,
                  float(np.clip(p["power"] + rng.normal(0, 0.1), 0.8, 2.2)))


def breaths_of(pattern: dict[str, Any], seed: int, t_end: float) -> list[Breath]:
    """The breath list for a clip's breathing ``pattern`` (drawn by the spec) over [-6 s, t_end + 6 s]."""
    rng = np.random.default_rng([seed, 7])
    kind = pattern["kind"]
    out: list[Breath] = []
    t = -float(rng.uniform(0, 6.0))
    stop = t_end + 6.0
    if kind == "none":
        return out
    if kind in ("regular", "apnoea"):
        period0 = 60.0 / pattern["rate_bpm"]
        pauses = [tuple(x) for x in pattern.get("pauses", [])]
        while t < stop:
            pause = next((p for p in pauses if p[0] <= t < p[1]), None)
            if pause is not None:
                t = pause[1]
                continue
            period = period0 * float(np.exp(rng.normal(0, pattern["period_cv"])))
            amp = float(np.clip(1 + rng.normal(0, pattern["amp_cv"]), 0.4, 1.5))
            b = _breath(rng, t, period, amp, pattern)
            nxt = next((p for p in pauses if t < p[0] < b.cycle_end), None)
            if nxt is not None:  # the breath before a pause ends at it (its rest shortened to fit)
                b = _breath(rng, t, min(period, nxt[0] - t), amp, pattern)
            out.append(b)
            t = b.cycle_end
        return out
    if kind == "cheyne_stokes":
        cycle, pause_s = pattern["cycle_s"], pattern["pause_s"]
        phase0 = float(rng.uniform(0, cycle))
        t0 = t - phase0
        while t0 < stop:
            active_end = t0 + cycle - pause_s
            tb = t0
            while tb < active_end:
                period = 60.0 / pattern["rate_bpm"] * float(np.exp(rng.normal(0, 0.06)))
                if tb + period > active_end:
                    break
                env = np.sin(np.pi * (tb + period / 2 - t0) / (cycle - pause_s))
                out.append(_breath(rng, tb, period, float(max(0.12, env)), pattern))
                tb += period
            t0 += cycle
        return out
    if kind == "clusters":
        while t < stop:
            for _ in range(int(rng.integers(pattern["min_breaths"], pattern["max_breaths"] + 1))):
                period = 60.0 / pattern["rate_bpm"] * float(np.exp(rng.normal(0, 0.07)))
                b = _breath(rng, t, period, float(np.clip(1 + rng.normal(0, 0.15), 0.5, 1.4)), pattern)
                out.append(b)
                t = b.cycle_end
            t += float(rng.uniform(*pattern["pause_s"]))
        return out
    if kind == "alternating":
        slow = True
        while t < stop:
            phase_end = t + float(rng.uniform(*pattern["phase_s"]))
            rate = pattern["slow_bpm"] if slow else pattern["fast_bpm"]
            while t < phase_end:
                period = 60.0 / rate * float(np.exp(rng.normal(0, 0.06)))
                amp = float(np.clip((1.0 if slow else 0.6) + rng.normal(0, 0.1), 0.3, 1.4))
                b = _breath(rng, t, period, amp, pattern)
                out.append(b)
                t = b.cycle_end
            if rng.uniform() < pattern["pause_chance"]:
                t += float(rng.uniform(3.0, 7.0))
            slow = not slow
        return out
    if kind == "ataxic":
        period0 = 60.0 / pattern["rate_bpm"]
        while t < stop:
            period = period0 * float(np.exp(rng.normal(0, pattern["period_cv"])))
            amp = float(np.clip(np.exp(rng.normal(0, pattern["amp_cv"])), 0.25, 2.0))
            b = _breath(rng, t, period, amp / 1.3, pattern)
            out.append(b)
            t = b.cycle_end
            if rng.uniform() < pattern["pause_chance"]:
                t += float(rng.uniform(2.0, 6.0))
        return out
    raise ValueError(f"unknown breathing pattern kind {kind!r}")
