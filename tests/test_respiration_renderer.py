"""The chest-view renderer: deterministic, and its breathing and motion truth are what the config says."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.sim.chest_view import ChestView, ChestViewConfig, render_clip


def test_frames_are_a_pure_function_of_config_and_time() -> None:
    config = ChestViewConfig(rate_bpm=17.0, seed=4, noise=3.0, jpeg_quality=70, camera_shake=0.2)
    a, b = ChestView(config), ChestView(config)
    for t in (0.0, 1.234, 7.5):
        assert np.array_equal(a.frame(t), b.frame(t))
    frame = a.frame(2.0)
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert not np.array_equal(a.frame(0.0), a.frame(1.0))  # it breathes
    assert not np.array_equal(a.frame(1.0), ChestView(ChestViewConfig(rate_bpm=17.0, seed=5)).frame(1.0))


@settings(max_examples=40, deadline=None)
@given(rate=st.floats(3.0, 60.0), t0=st.floats(0.0, 500.0), span=st.floats(1.0, 60.0))
def test_regular_mean_rate_is_the_configured_rate(rate: float, t0: float, span: float) -> None:
    view = ChestView(ChestViewConfig(rate_bpm=rate, seed=1))
    assert view.mean_rate_bpm(t0, t0 + span) == pytest.approx(rate, rel=1e-9)


@settings(max_examples=25, deadline=None)
@given(t=st.floats(0.0, 200.0))
def test_breath_wave_is_bounded_and_phase_never_runs_backwards(t: float) -> None:
    view = ChestView(ChestViewConfig(rate_bpm=14.0, pattern="irregular", irregularity=0.5, seed=2))
    assert 0.0 <= view.breath_wave(t) <= 5.0
    assert view.breath_phase(t + 0.05) >= view.breath_phase(t)


def test_apnoea_pauses_breathing_and_lowers_the_mean_rate() -> None:
    config = ChestViewConfig(rate_bpm=20.0, pattern="apnoea", apnoea_every_s=9.0, apnoea_pause_s=6.0, seed=3)
    view = ChestView(config)
    # 3 breaths every 9 s + 6 s: 3 breaths per 15 s over whole cycles.
    assert view.mean_rate_bpm(0.0, 150.0) == pytest.approx(12.0, abs=0.05)
    waves = np.array([view.breath_wave(t) for t in np.arange(0.0, 30.0, 0.05)])
    flat = np.convolve(waves < 1e-9, np.ones(80), mode="valid")  # 4 s with no chest motion
    assert flat.max() == 80


def test_rocking_and_shift_move_the_body_only_when_configured() -> None:
    rock = ChestView(ChestViewConfig(body_motion="rocking", motion_start_s=3.0, motion_duration_s=4.0,
                                     motion_amplitude=0.08))
    assert rock.body_offset(2.0) == (0.0, 0.0, 0.0) and rock.body_offset(8.0) == (0.0, 0.0, 0.0)
    peak = max(abs(rock.body_offset(t)[0]) + abs(rock.body_offset(t)[1]) for t in np.arange(3.0, 7.0, 0.05))
    assert peak == pytest.approx(0.08 * 160, rel=0.3)
    shift = ChestView(ChestViewConfig(body_motion="shift", motion_start_s=3.0, motion_amplitude=0.1))
    dx, dy, _ = shift.body_offset(10.0)
    assert np.hypot(dx, dy) == pytest.approx(16.0, rel=1e-6) and shift.body_offset(2.9) == (0.0, 0.0, 0.0)


def test_render_clip_stamps_and_validation() -> None:
    frames, stamps = render_clip(ChestViewConfig(width=64, height=48), 24.0, 2.0, jitter_s=0.01)
    assert len(frames) == 48 and frames[0].shape == (48, 64, 3)
    assert np.all(np.diff(stamps) > 0) and abs(np.mean(np.diff(stamps)) - 1 / 24) < 2e-3
    with pytest.raises(ValueError, match="pattern"):
        ChestViewConfig(pattern="gasping")
    with pytest.raises(ValueError, match="body_motion"):
        ChestViewConfig(body_motion="dancing")
    with pytest.raises(ValueError, match="fps"):
        render_clip(ChestViewConfig(), 0.0, 1.0)
