"""The motion every cell shares, judged where its flow artefacts can vote (resp14).

A swaying camera moves every cell at the sway's rate, many times the breath's amplitude. Before the body's
displacement is projected out, its position-borne artefacts can land anywhere in the band, so the common
motion's band peak counts against a breath at another rate; after it, only the common motion at the voted
rate can still vote. Synthetic stored cell signals (0.2 s bins), no rendering: fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from skills.physiology.respiration import RespirationEstimator

SHARE_TERM = "the motion every cell shares dwarfs the breathing"


def _scene(breath_bpm: float = 29.0, sway_bpm: float = 48.0, sway: float = 20.0, breath: float = 1.0):
    """(times, velocities (T, 30 cells, 2), voters (T, 5, 2)): all cells sway sideways at ``sway_bpm`` (px/s),
    the five chest voters carry a vertical breath at ``breath_bpm`` and none of the sway (it was separated)."""
    rng = np.random.default_rng(7)
    times = np.arange(100) * 0.2 + 0.1  # a 20 s window
    common = sway * np.sin(2 * np.pi * sway_bpm / 60.0 * times)
    velocities = 0.05 * rng.standard_normal((len(times), 30, 2))
    velocities[:, :, 0] += common[:, None]
    voters = 0.05 * rng.standard_normal((len(times), 5, 2))
    voters[:, :, 1] += breath * np.sin(2 * np.pi * breath_bpm / 60.0 * times)[:, None]
    return times, velocities, voters


def _estimator() -> RespirationEstimator:
    est = RespirationEstimator()
    ys, xs = np.mgrid[0:5, 0:6]
    est._cell_xy = np.column_stack([xs.ravel() * 8.0 + 4.0, ys.ravel() * 8.0 + 4.0])
    return est


def test_a_sway_at_another_rate_counts_only_before_the_projection() -> None:
    est = _estimator()
    times, velocities, voters = _scene()
    j = int(np.argmin(np.abs(est._freqs - 29.0)))
    band = est._common_ratio(times, velocities, voters, j)
    at_rate = est._common_ratio(times, velocities, voters, j, at_rate_only=True)
    assert band == pytest.approx(400.0, rel=0.15)  # (20 / 1)^2: the sway's peak over the breath's
    assert at_rate == pytest.approx(1.24, abs=0.3)  # the sway's spectral leakage at the breath's rate (20 s window)
    direct = est._separation_terms(times, velocities, voters, j, 29.0, None, {})[SHARE_TERM]
    projected = est._separation_terms(times, velocities, voters, j, 29.0, None, {}, projected=True)[SHARE_TERM]
    assert direct == pytest.approx(1.0 / (1.0 + band / 20.0), rel=1e-6) and direct < 0.06
    assert projected == pytest.approx(1.0 / (1.0 + at_rate / 20.0), rel=1e-6) and projected > 0.9


def test_a_sway_at_the_voted_rate_still_dwarfs_the_breath_after_the_projection() -> None:
    est = _estimator()
    times, velocities, voters = _scene(sway_bpm=29.0)  # the common motion is at the voted rate itself
    j = int(np.argmin(np.abs(est._freqs - 29.0)))
    band = est._common_ratio(times, velocities, voters, j)
    at_rate = est._common_ratio(times, velocities, voters, j, at_rate_only=True)
    assert at_rate == pytest.approx(band, rel=1e-6) and at_rate == pytest.approx(400.0, rel=0.15)
    projected = est._separation_terms(times, velocities, voters, j, 29.0, None, {}, projected=True)[SHARE_TERM]
    assert projected < 0.06
