"""The voters' noise floor: noise-peak voters neither agree nor disagree, and noise alone rarely clears it."""

from __future__ import annotations

import numpy as np

from skills.physiology.arrhythmia import cell_power
from skills.physiology.breathing_spectrum import SpectralSums, detection_level, noise_floor
from skills.physiology.respiration import RespirationEstimator, RobustParams

FPS, SECONDS = 15.0, 55.0


def _sums(signals: np.ndarray, freqs_bpm: np.ndarray) -> SpectralSums:
    times = np.arange(signals.shape[0]) / FPS
    sums = SpectralSums(2 * np.pi * freqs_bpm / 60.0, signals.shape[1])
    sums.add(times, signals)
    return sums


def _shares(explained: np.ndarray, freqs_bpm: np.ndarray) -> np.ndarray:
    step_hz = float(freqs_bpm[1] - freqs_bpm[0]) / 60.0
    return explained / (explained.sum(axis=1, keepdims=True) * step_hz * SECONDS)


def test_detection_level_is_the_bands_false_alarm_rate_on_noise() -> None:
    """White noise: log2(55 BPM x 55 s / 60 / 0.05) = 9.98; 10.5 % of noise spectra clear it (the 0.5 BPM grid
    samples the periodogram about twice per independent rate, so its maximum is a little higher than theirs)."""
    freqs = RobustParams().freqs_bpm
    level = detection_level(freqs, SECONDS, 0.05)
    assert abs(level - 9.98) < 0.01
    rng = np.random.default_rng(3)
    noise = rng.standard_normal((int(FPS * SECONDS), 600))
    explained, _ = _sums(noise, freqs).power()
    share = _shares(explained, freqs)
    cleared = share.max(axis=1) >= level * noise_floor(share)
    assert 0.05 <= cleared.mean() <= 0.15


def test_noise_peak_voters_do_not_disagree() -> None:
    """20 cells breathe at 33 BPM in white noise, 180 carry only noise rising 2.5x across the band (white plus
    differenced, as a dark clip's flow does): the top-fifth share gate lets 17-20 noise cells peaking at the
    band's top vote; on all voters 0.50-0.54 agree, on those that clear their floor 0.91 (seeds 7, 8). The floor
    is the band's median, so a steeper rise lets more noise voters clear it (0.61-0.71 at 4.8x)."""
    estimator = RespirationEstimator()
    freqs = estimator._freqs
    rng = np.random.default_rng(7)
    n, t = int(FPS * SECONDS), np.arange(int(FPS * SECONDS)) / FPS
    breath = 0.35 * np.sin(2 * np.pi * 33.0 / 60.0 * t)[:, None] + rng.standard_normal((n, 40))
    white = rng.standard_normal((n + 1, 360))
    noise = white[1:] + 2.5 * np.diff(white, axis=0)  # 1 + 2 x 2.5 x 3.5 (1 - cos(2 pi / 15)) = 2.5 at 60 BPM
    cells = np.concatenate([breath[:, :20], noise[:, :180], breath[:, 20:], noise[:, 180:]], axis=1)  # u then v
    explained, variance = cell_power(_sums(cells, freqs))
    mask, idx, _ = estimator._vote_mask(explained, variance, SECONDS)
    vote = estimator._vote(explained, variance, SECONDS, 1.0)
    assert vote is not None
    rr, _, _, terms = vote
    assert abs(rr - 33.0) <= 0.5
    all_agree = float(np.mean(np.abs(freqs[idx[mask]] - rr) <= 2.0))
    assert all_agree < 0.6
    assert terms["voters disagree on the rate"] >= 0.85
