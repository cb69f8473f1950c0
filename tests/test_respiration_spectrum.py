"""The streaming Lomb–Scargle sums and the motion separation pieces, against references."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lombscargle

from skills.physiology.breathing_spectrum import SpectralSums, parabolic_peak
from skills.physiology.motion_separation import laplacian_band, merge_spans


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), freq=st.floats(0.1, 1.0), offset=st.floats(-5.0, 5.0))
def test_streaming_power_matches_scipy_floating_mean_lomb_scargle(seed: int, freq: float, offset: float) -> None:
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 20.0, 180))  # uneven stamps
    y = offset + np.sin(2 * np.pi * freq * t + 0.7) + 0.3 * rng.standard_normal(t.size)
    omega = 2 * np.pi * np.linspace(0.08, 1.0, 93)
    sums = SpectralSums(omega, 1)
    for part in np.array_split(np.arange(t.size), 5):  # streamed in batches
        sums.add(t[part], y[part, None])
    explained, variance = sums.power()
    ours = explained[0] / variance[0]
    reference = lombscargle(t, y, omega, floating_mean=True, normalize=True)
    np.testing.assert_allclose(ours, reference, atol=1e-6)
    assert abs(omega[np.argmax(ours)] / (2 * np.pi) - freq) < 0.03


def test_block_sums_add_and_subtract_exactly() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(300) / 15.0
    y = rng.standard_normal((300, 4))
    omega = np.linspace(0.5, 6.0, 40)
    whole, first, second = SpectralSums(omega, 4), SpectralSums(omega, 4), SpectralSums(omega, 4)
    whole.add(t, y)
    first.add(t[:120], y[:120])
    second.add(t[120:], y[120:])
    joined = first.copy()
    joined += second
    np.testing.assert_allclose(joined.power()[0], whole.power()[0], rtol=1e-9, atol=1e-12)
    whole -= first
    np.testing.assert_allclose(whole.power()[0], second.power()[0], rtol=1e-9, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(centre=st.floats(3.0, 6.0), width=st.floats(0.5, 3.0))
def test_parabolic_peak_recovers_a_sampled_parabola(centre: float, width: float) -> None:
    x = np.arange(10, dtype=float)
    values = 10.0 - (x - centre) ** 2 / width
    pos, height = parabolic_peak(values, int(np.argmax(values)))
    assert pos == pytest.approx(centre, abs=1e-9) and height == pytest.approx(10.0, abs=1e-9)


def test_laplacian_band_is_a_zero_mean_band_at_the_coarse_size() -> None:
    rng = np.random.default_rng(1)
    gray = np.clip(128 + 40 * rng.standard_normal((120, 160)), 0, 255).astype(np.uint8)
    band = laplacian_band(gray, 3)
    assert band.shape == (15, 20) and band.dtype == np.uint8
    assert abs(float(band.mean()) - 128.0) < 6.0
    assert laplacian_band(np.full((120, 160), 200, np.uint8), 3).std() == 0.0
    with pytest.raises(ValueError, match="level"):
        laplacian_band(gray, -1)


def test_merge_spans_joins_close_samples() -> None:
    assert merge_spans([3.0, 1.0, 1.1, 1.2, 5.0, 5.05], gap_s=0.15) == [(1.0, 1.2), (3.0, 3.0), (5.0, 5.05)]
    assert merge_spans([], gap_s=0.1) == []
