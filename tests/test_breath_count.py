"""Breath counting on chest cells whose breaths are known one by one: slow, fast and paused phases, a steady
breath, an apnoea pause, a shift's step, cells with no breath at all and windows partly removed as large motion."""

from __future__ import annotations

import numpy as np

from skills.physiology.breath_count import BreathCountParams, count_breaths

BIN_S = 0.2


def breath_train(phases: list[tuple[float, float]], start_s: float = 0.0, jitter: float = 0.0,
                 seed: int = 0) -> list[tuple[float, float]]:
    """Breaths as (start, length) s from phases of (duration s, rate BPM; 0 = a pause)."""
    rng = np.random.default_rng(seed)
    breaths, t = [], start_s
    for duration, rate in phases:
        end = t + duration
        if rate == 0.0:
            t = end
            continue
        while t < end - 1e-9:
            length = 60.0 / rate * float(np.exp(jitter * rng.standard_normal()))
            breaths.append((t, length))
            t += length
    return breaths


def chest_cells(breaths: list[tuple[float, float]], duration_s: float, *, noise: float = 0.05,
                seed: int = 1) -> tuple[np.ndarray, float]:
    """Velocities (T, 8, 2) of chest cells lifting with ``breaths`` (a quick inhalation, a slower exhalation,
    as the dev generator's chest) and the true breath count over the window, part-breaths included."""
    t = (np.arange(int(round(duration_s / BIN_S))) + 0.5) * BIN_S
    lift = np.zeros_like(t)
    count = 0.0
    for start, length in breaths:
        u = (t - start) / length
        inside = (u >= 0.0) & (u < 1.0)
        v = np.where(u < 0.4, 0.5 * u / 0.4, 0.5 + 0.5 * (u - 0.4) / 0.6)
        lift[inside] += 0.5 * (1.0 - np.cos(2 * np.pi * v[inside]))
        count += float(np.clip((duration_s - start) / length, 0.0, 1.0) - np.clip(-start / length, 0.0, 1.0))
    velocity = np.gradient(lift, BIN_S)
    cells = np.zeros((len(t), 8, 2))
    cells[:, :, 1] = -velocity[:, None] * np.linspace(0.6, 1.4, 8)[None]  # the chest rises: up in the image
    cells += np.random.default_rng(seed).normal(0.0, noise, cells.shape)
    return cells, count


def test_slow_fast_and_paused_phases_count_their_own_breaths_and_are_flagged() -> None:
    breaths = breath_train([(12.0, 9.0), (8.0, 30.0), (4.5, 0.0), (12.0, 16.0)], jitter=0.05)
    cells, true_breaths = chest_cells(breaths, 36.0)
    count = count_breaths(cells, BIN_S, BreathCountParams())
    assert count is not None
    truth_bpm = 60.0 * true_breaths / 36.0  # 14.3 BPM: none of the phases' rates
    assert abs(count.rate_bpm - truth_bpm) <= 2.0
    assert count.irregular or count.pause
    assert count.pause and abs(count.longest_pause_s - 4.5) <= 1.5
    assert count.coherence > 0.9


def test_a_steady_breath_is_counted_and_not_flagged() -> None:
    breaths = breath_train([(40.0, 15.0)], start_s=-1.3, jitter=0.04, seed=3)
    cells, true_breaths = chest_cells(breaths, 30.0)
    count = count_breaths(cells, BIN_S, BreathCountParams())
    assert count is not None
    assert abs(count.rate_bpm - 60.0 * true_breaths / 30.0) <= 1.0
    assert not count.irregular and not count.pause and count.period_cv < 0.15
    assert count.apnoea_spans_s == ()


def test_an_apnoea_pause_is_reported_as_its_span() -> None:
    breaths = breath_train([(10.0, 15.0), (11.0, 0.0), (10.0, 15.0)], start_s=0.5)  # no breath 10.5-21.5 s
    cells, true_breaths = chest_cells(breaths, 31.0)
    count = count_breaths(cells, BIN_S, BreathCountParams())
    assert count is not None and count.pause
    assert len(count.apnoea_spans_s) == 1
    start, end = count.apnoea_spans_s[0]
    assert abs(start - 10.5) <= 1.0 and abs(end - 21.5) <= 1.0
    assert abs(count.rate_bpm - 60.0 * true_breaths / 31.0) <= 2.0


def test_a_step_left_by_a_shift_is_not_a_pause() -> None:
    breaths = breath_train([(40.0, 24.0)], jitter=0.03, seed=5)
    cells, _ = chest_cells(breaths, 30.0)
    cells[75:80, :, 1] += 6.0  # the body moves 6 px up in one second: a step larger than any breath
    count = count_breaths(cells, BIN_S, BreathCountParams())
    assert count is not None and not count.pause and not count.irregular


def test_cells_that_do_not_breathe_are_not_one_coherent_waveform() -> None:
    cells = np.random.default_rng(7).normal(0.0, 1.0, (150, 8, 2))
    count = count_breaths(cells, BIN_S, BreathCountParams())
    assert count is None or count.coherence < BreathCountParams().min_coherence


def test_a_window_mostly_removed_still_counts_the_breaths_it_kept() -> None:
    breaths = breath_train([(60.0, 15.0)], jitter=0.03, seed=9)
    cells, _ = chest_cells(breaths, 48.0)
    cells[50:190] = np.nan  # 10-38 s removed as large motion: 20 s of 48 kept, the removed zeros a majority
    count = count_breaths(cells, BIN_S, BreathCountParams())
    assert count is not None and count.coherence > 0.9
    assert abs(count.kept_s - 20.0) <= 1e-9
    assert abs(count.rate_bpm - 15.0) <= 1.0


def test_an_edge_of_removed_bins_is_no_pause_and_counts_no_breath() -> None:
    breaths = breath_train([(50.0, 15.0)], start_s=-0.7, jitter=0.03, seed=4)
    for removed, offset_s in ((slice(None, 50), 10.0), (slice(-50, None), 0.0)):  # the first 10 s, the last 10 s
        cells, _ = chest_cells(breaths, 40.0)
        cells[removed] = np.nan
        _, kept_breaths = chest_cells([(s - offset_s, n) for s, n in breaths], 30.0)
        count = count_breaths(cells, BIN_S, BreathCountParams())
        assert count is not None
        assert count.apnoea_spans_s == () and not count.pause
        assert abs(count.rate_bpm - 60.0 * kept_breaths / 30.0) <= 0.25
