"""Breath counting when the tidal volume falls as the rate rises: fast shallow phases between slow deep ones.

Why: a fast phase moves the chest less than a share of the slow breaths' swing but as fast, so a hysteresis on
the displacement alone counts only the slow breaths (about half the mean rate) and sees a regular rhythm.
"""

from __future__ import annotations

import numpy as np

from skills.physiology.breath_count import BreathCountParams, count_breaths

BIN_S = 0.2


def alternating_cells(duration_s: float, fast_bpm: float, slow_bpm: float, fast_s: float, slow_s: float,
                      seed: int = 3) -> tuple[np.ndarray, float]:
    """Velocities (T, 8, 2) of chest cells whose phases alternate, each breath's depth one over its rate
    multiplier (the minute ventilation held), and the true breath count over the window."""
    rng = np.random.default_rng(seed)
    mid = 0.5 * (fast_bpm + slow_bpm)
    t = (np.arange(int(round(duration_s / BIN_S))) + 0.5) * BIN_S
    lift = np.zeros_like(t)
    count, start, fast = 0.0, -0.3, True
    while start < duration_s:
        rate, end = (fast_bpm, start + fast_s) if fast else (slow_bpm, start + slow_s)
        while start < end:
            length = 60.0 / rate * float(np.exp(0.04 * rng.standard_normal()))
            split = float(rng.uniform(0.3, 0.55))  # the inhalation's share varies breath to breath
            u = (t - start) / length
            v = np.where(u < split, 0.5 * u / split, 0.5 + 0.5 * (u - split) / (1.0 - split))
            inside = (u >= 0.0) & (u < 1.0)
            lift[inside] += mid / rate * 0.5 * (1.0 - np.cos(2 * np.pi * v[inside]))
            count += float(np.clip((duration_s - start) / length, 0.0, 1.0) - np.clip(-start / length, 0.0, 1.0))
            start += length
        fast = not fast
    cells = np.zeros((len(t), 8, 2))
    cells[:, :, 1] = -np.gradient(lift, BIN_S)[:, None] * np.linspace(0.6, 1.4, 8)[None]
    cells += rng.normal(0.0, 0.05, cells.shape)
    return cells, count


def test_fast_shallow_breaths_between_slow_deep_ones_are_counted_and_flagged() -> None:
    # 4 s at 40 BPM (depth 0.625) and 6 s at 10 BPM (depth 2.5) by turns over 40 s: 13.3 breaths, 20.0 BPM.
    # Counted on the displacement alone: 10.5 BPM (the slow breaths) and a regular rhythm (spread 0.05)
    cells, true_breaths = alternating_cells(40.0, 40.0, 10.0, 4.0, 6.0)
    count = count_breaths(cells, BIN_S, BreathCountParams(), rate_bpm=10.0)  # the deep breaths win the vote
    assert count is not None and count.coherence > 0.9
    truth_bpm = 60.0 * true_breaths / 40.0
    assert abs(truth_bpm - 20.0) <= 0.05
    assert abs(count.rate_bpm - truth_bpm) <= 1.0  # 19.8
    # two modes of the period (1.5 s and 6 s), the slow breaths a minority of them: the quartiles' spread
    assert count.irregular and count.period_cv > 0.6  # 1.03


def test_a_steady_breath_of_varying_inhalation_share_stays_regular() -> None:
    cells, true_breaths = alternating_cells(30.0, 18.0, 18.0, 5.0, 5.0)
    count = count_breaths(cells, BIN_S, BreathCountParams())
    assert count is not None
    assert abs(count.breaths - true_breaths) <= 0.5
    assert not count.irregular and not count.pause and count.period_cv < 0.15
