"""Known-answer tests: rendered chest clips with a known breathing rate, through both methods."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from hardware.sim.chest_view import ChestView, ChestViewConfig, render_clip
from skills.physiology.respiration import RespirationEstimator, estimate_respiration
from skills.physiology.respiration_thesis import ThesisParams


@lru_cache(maxsize=None)
def clip(rate: float, fps: float, duration: float, seed: int) -> tuple[list[np.ndarray], np.ndarray, float]:
    """A rendered still clip (cached so both methods see the same frames) and its true mean rate."""
    config = ChestViewConfig(rate_bpm=rate, seed=seed, depth=0.018, camera_shake=0.12, noise=2.0)
    frames, stamps = render_clip(config, fps, duration, jitter_s=0.1 / fps)
    return frames, stamps, ChestView(config).mean_rate_bpm(float(stamps[0]), float(stamps[-1]))


# (rate BPM, fps, window s): the span of 6-40 BPM, 15/24/30 fps and 12-30 s windows.
CASES = [(6.0, 15.0, 30.0), (11.0, 24.0, 12.0), (17.5, 30.0, 15.0), (24.0, 15.0, 20.0), (33.0, 24.0, 12.0),
         (40.0, 30.0, 14.0)]


@pytest.mark.parametrize(("rate", "fps", "duration"), CASES)
def test_robust_rate_within_one_and_a_half_bpm(rate: float, fps: float, duration: float) -> None:
    frames, stamps, truth = clip(rate, fps, duration, seed=int(rate * 10))
    result = estimate_respiration(frames, stamps, method="robust")
    assert result.rr_bpm is not None, result.reason
    assert abs(result.rr_bpm - truth) <= 1.5
    assert 0.3 <= result.confidence <= 1.0
    assert result.removed_spans_s == () or sum(b - a for a, b in result.removed_spans_s) < 1.5


@pytest.mark.parametrize(("rate", "fps", "duration"), CASES)
def test_thesis_rate_within_its_resolution(rate: float, fps: float, duration: float) -> None:
    """Algorithm 1 answers a histogram-bin centre of FFT-bin rates: within half of each bin plus 1 BPM."""
    frames, stamps, truth = clip(rate, fps, duration, seed=int(rate * 10))
    result = estimate_respiration(frames, stamps, method="thesis")
    params = ThesisParams()
    fft_bin = result.diagnostics["fft_bin_bpm"]
    hist_bin = (params.rr_max_bpm - params.rr_min_bpm) / params.bins
    assert result.rr_bpm is not None
    assert abs(result.rr_bpm - truth) <= 0.5 * fft_bin + 0.5 * hist_bin + 1.0


def test_robust_short_window_beats_the_fft_bin() -> None:
    """A 12 s window has 5 BPM FFT bins; the robust estimate still lands well inside ±3 BPM."""
    frames, stamps, truth = clip(27.4, 15.0, 12.0, seed=5)
    result = estimate_respiration(frames, stamps, method="robust")
    assert result.rr_bpm is not None
    assert abs(result.rr_bpm - truth) <= 1.0


def test_streaming_result_is_available_midway_and_memory_does_not_grow() -> None:
    """An early result (10 s) already has the rate; after the rhythm ring fills (15 s) the state is fixed."""
    frames, stamps, truth = clip(24.0, 15.0, 20.0, seed=240)
    estimator = RespirationEstimator()
    sizes = {}
    for i, (stamp, frame) in enumerate(zip(stamps, frames)):
        estimator.push(float(stamp), frame)
        if i == 150:
            early = estimator.result()
        if i in (240, len(frames) - 1):
            sizes[i] = estimator.state_nbytes()
    late = estimator.result()
    assert early.rr_bpm is not None and abs(early.rr_bpm - truth) <= 2.0
    assert late.rr_bpm is not None and abs(late.rr_bpm - truth) <= 1.5
    assert sizes[len(frames) - 1] <= 1.05 * sizes[240]
