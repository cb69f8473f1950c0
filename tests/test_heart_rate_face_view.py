"""Face-view renderer: deterministic in t, a realistic pulse that is strongest in green, real nuisances."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.sim.face_view import FaceView, FaceViewConfig, render_clip

VIEW = FaceView(FaceViewConfig(seed=4))


@settings(max_examples=15, deadline=None)
@given(st.floats(min_value=0.0, max_value=600.0, allow_nan=False))
def test_frame_is_a_pure_function_of_time(t: float) -> None:
    """Same (config, t) gives the same bytes, whatever was rendered before and from a fresh instance."""
    first = VIEW.frame(t)
    VIEW.frame(t + 1.234)
    assert first.shape == (128, 128, 3) and first.dtype == np.uint8
    assert np.array_equal(first, VIEW.frame(t))
    assert np.array_equal(first, FaceView(FaceViewConfig(seed=4)).frame(t))


def test_pulse_amplitude_is_realistic_and_strongest_in_green() -> None:
    """With every nuisance off, the skin's relative colour swing is ~2 x amplitude, ordered G > B > R."""
    config = FaceViewConfig(heart_rate_bpm=60.0, hrv_bpm=0.0, pulse_amplitude=0.003, lighting_change=0.0,
                            side_light=0.0, light_flicker=0.0, colour_drift=0.0, head_motion_px=0.0,
                            sensor_noise=0.0, jpeg_quality=None, seed=2)
    view = FaceView(config)
    skin = view.skin_region(0.0)
    means = np.array([view.frame(t).astype(float)[skin].mean(axis=0) for t in np.arange(0.0, 2.0, 0.05)])
    swing = (means.max(axis=0) - means.min(axis=0)) / means.mean(axis=0)  # B, G, R
    b, g, r = swing
    assert g == pytest.approx(2 * 0.003, rel=0.25)  # peak-to-peak of a unit-amplitude wave
    assert g > b > r > 0.0
    assert g < 0.01  # below 1 %: invisible to the eye, as real rPPG


def test_nuisances_change_the_picture_but_not_the_face_layout() -> None:
    """Head motion moves the skin region; lighting changes the level; noise differs frame to frame."""
    view = FaceView(FaceViewConfig(head_motion_px=3.0, lighting_change=0.08, seed=9))
    a, b = view.skin_region(0.0), view.skin_region(1.7)
    assert not np.array_equal(a, b) and abs(int(a.sum()) - int(b.sum())) < 0.05 * a.sum()
    frames, stamps = render_clip(FaceViewConfig(seed=9), fps=10.0, duration_s=2.0)
    assert frames.shape == (20, 128, 128, 3) and np.allclose(np.diff(stamps), 0.1)
    assert not np.array_equal(frames[0], frames[1])


def test_bad_config_is_rejected() -> None:
    with pytest.raises(ValueError, match="skin_tone"):
        FaceViewConfig(skin_tone=1.5)
    with pytest.raises(ValueError, match="heart_rate_bpm"):
        FaceViewConfig(heart_rate_bpm=0.0)
    with pytest.raises(ValueError, match="fps"):
        render_clip(FaceViewConfig(), fps=0.0, duration_s=1.0)


def test_real_footage_nuisances_are_per_frame_and_deterministic() -> None:
    """Exposure hunting swings the brightness frame to frame by about its std, crop jitter moves the
    whole view, a low source resolution removes fine detail; all of it is still a pure function of t."""
    calm = FaceViewConfig(lighting_change=0.0, side_light=0.0, light_flicker=0.0, head_motion_px=0.0,
                          sensor_noise=0.5, jpeg_quality=None, seed=6)
    view = FaceView(replace(calm, exposure_jitter=0.2))
    stamps = np.arange(60) / 15.0
    level = np.array([view.frame(float(t)).astype(float).mean() for t in stamps])
    swing = np.std(np.diff(np.log(level))) / np.sqrt(2.0)  # differences of independent draws
    assert swing == pytest.approx(0.2, rel=0.35)
    assert np.array_equal(view.frame(1.0), FaceView(replace(calm, exposure_jitter=0.2)).frame(1.0))

    jittery = FaceView(replace(calm, frame_jitter_px=3.0))
    grey = [jittery.frame(float(t)).astype(float).mean(axis=2) for t in stamps[:10]]
    assert np.mean([np.abs(a - b).mean() for a, b in zip(grey, grey[1:])]) > 2.0  # still: only noise moves

    sharp, blurred = FaceView(calm).frame(0.0), FaceView(replace(calm, source_scale=0.3)).frame(0.0)
    detail = [np.abs(np.diff(im.astype(float), axis=1)).mean() for im in (sharp, blurred)]
    assert blurred.shape == sharp.shape and detail[1] < 0.6 * detail[0]
    with pytest.raises(ValueError, match="source_scale"):
        FaceViewConfig(source_scale=0.0)
