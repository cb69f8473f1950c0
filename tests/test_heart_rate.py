"""Heart-rate skill: known answers on rendered face clips, silence without a pulse, bad input, the skill."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.frames import CameraFrame, Intrinsics
from hardware.sim.face_view import FaceViewConfig, render_clip
from skills.outcome import WindowSkill
from skills.physiology.heart_rate import (HeartRateConfig, HeartRateSkill, combine_pulses, estimate_heart_rate,
                                          skin_mask)
from skills.physiology.rppg_spectrum import bandpass, null_snr_db, peak_hz, snr_db, window_spectra

#: A face in ordinary conditions: pulse 0.4 % in green, slow light changes, sway, noise, JPEG 90.
ORDINARY = dict(pulse_amplitude=0.004, sensor_noise=1.5, head_motion_px=1.0, jpeg_quality=90)


@pytest.mark.parametrize(
    ("method", "bpm", "fps", "duration_s", "extra"),
    [
        ("pos", 48.0, 15.0, 20.0, {"skin_tone": 0.9}),
        ("pos", 180.0, 30.0, 10.0, {}),
        ("pos", 96.0, 20.0, 30.0, {"head_motion_px": 3.0, "lighting_change": 0.08}),
        ("chrom", 72.0, 20.0, 15.0, {}),
        ("green", 130.0, 25.0, 12.0, {"light_flicker": 0.0}),
    ],
)
def test_known_rate_on_rendered_clip(method: str, bpm: float, fps: float, duration_s: float, extra: dict) -> None:
    """Each method finds the rendered rate within 3 BPM (the scoring allows 5) and is confident about it."""
    config = FaceViewConfig(heart_rate_bpm=bpm, seed=int(bpm), **{**ORDINARY, **extra})
    frames, stamps = render_clip(config, fps, duration_s)
    est = estimate_heart_rate(frames, stamps, config=HeartRateConfig(method=method))
    assert est.bpm is not None, est.reason
    assert abs(est.bpm - bpm) < 3.0
    assert est.confidence >= 0.5
    assert est.diagnostics["patches"] >= 10


def test_irregular_timestamps_set_the_sample_rate() -> None:
    """Frames with jittered stamps are resampled on the stamps' clock, not assumed uniform."""
    from hardware.sim.face_view import FaceView

    config = FaceViewConfig(heart_rate_bpm=84.0, seed=3, **ORDINARY)
    view = FaceView(config)
    rng = np.random.default_rng(0)
    stamps = np.cumsum(rng.uniform(0.03, 0.07, size=300))  # ~20 fps with 40 % jitter
    frames = [view.frame(float(t)) for t in stamps]
    est = estimate_heart_rate(frames, stamps)
    assert est.bpm is not None, est.reason
    assert abs(est.bpm - 84.0) < 3.0


def test_silent_without_a_pulse() -> None:
    """A face with no pulse at all, under the same nuisances, gets no rate and says why."""
    config = FaceViewConfig(heart_rate_bpm=75.0, seed=11, **{**ORDINARY, "pulse_amplitude": 0.0})
    frames, stamps = render_clip(config, 20.0, 20.0)
    est = estimate_heart_rate(frames, stamps)
    assert est.bpm is None
    assert est.confidence < 0.5
    assert est.reason.startswith("low confidence")


def test_skin_mask_keeps_skin_and_drops_hair_eyes_background() -> None:
    """Skin selection against the renderer's ground truth, for a light and a dark skin tone."""
    from hardware.sim.face_view import FaceView

    for tone in (0.1, 0.9):
        view = FaceView(FaceViewConfig(skin_tone=tone, seed=5))
        truth = view.skin_region(1.0)
        mask = skin_mask(view.frame(1.0))
        precision = (mask & truth).sum() / mask.sum()
        recall = (mask & truth).sum() / truth.sum()
        assert precision > 0.95 and recall > 0.7, (tone, precision, recall)


def test_too_short_clip_is_a_null_rate_with_reason() -> None:
    frames, stamps = render_clip(FaceViewConfig(seed=1), 20.0, 4.0)
    est = estimate_heart_rate(frames, stamps)
    assert est.bpm is None and "too short" in est.reason


def test_uniform_grey_video_is_a_null_rate_with_reason() -> None:
    frames = np.full((200, 64, 64, 3), 128, np.uint8)
    est = estimate_heart_rate(frames, np.arange(200) / 20.0)
    assert est.bpm is None and "does not change" in est.reason


def test_video_without_skin_is_a_null_rate_with_reason() -> None:
    rng = np.random.default_rng(2)
    frames = rng.integers(0, 60, size=(200, 48, 48, 3), dtype=np.uint8)
    frames[..., 0] += 120  # blue-dominated: never skin
    est = estimate_heart_rate(frames, np.arange(200) / 20.0)
    assert est.bpm is None and "no skin" in est.reason


@pytest.mark.parametrize(
    ("frames", "stamps", "message"),
    [
        (np.zeros((10, 8, 8), np.uint8), np.arange(10.0), "H x W x 3 uint8"),
        (np.zeros((10, 8, 8, 3), np.uint8), np.arange(9.0), "10 frames but 9 timestamps"),
        (np.zeros((10, 8, 8, 3), np.uint8), np.r_[np.arange(9.0), 3.0], "strictly increasing"),
    ],
)
def test_malformed_input_raises_a_clear_error(frames: np.ndarray, stamps: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        estimate_heart_rate(frames, stamps)


def test_roi_outside_frame_raises() -> None:
    frames, stamps = render_clip(FaceViewConfig(seed=1), 20.0, 1.0)
    with pytest.raises(ValueError, match="does not fit"):
        estimate_heart_rate(frames, stamps, roi=(100, 100, 64, 64))


def test_unknown_method_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown rPPG method"):
        HeartRateConfig(method="ica")


def _camera_frames(frames: np.ndarray, stamps: np.ndarray) -> list[CameraFrame]:
    h, w = frames.shape[1:3]
    intr = Intrinsics(fx=200.0, fy=200.0, cx=w / 2, cy=h / 2, width=w, height=h)
    return [CameraFrame(stamp=float(t), image=f, intrinsics=intr, camera_to_world=np.eye(4), source="sim")
            for f, t in zip(frames, stamps)]


def test_skill_reports_hr_field_or_reason() -> None:
    """The face-window skill puts ``hr`` in the fields when confident, else a reason under ``hr``."""
    skill: WindowSkill = HeartRateSkill()
    assert skill.window == "face"
    frames, stamps = render_clip(FaceViewConfig(heart_rate_bpm=66.0, seed=8, **ORDINARY), 20.0, 15.0)
    outcome = skill.analyse(_camera_frames(frames, stamps))
    assert abs(outcome.fields["hr"] - 66.0) < 3.0 and outcome.confidence >= 0.5
    assert outcome.reasons == {}

    short = skill.analyse(_camera_frames(frames[:40], stamps[:40]))
    assert "hr" not in short.fields and "too short" in short.reasons["hr"]
    assert "hr" in skill.analyse([]).reasons



def test_a_window_that_begins_on_another_view_measures_the_face_frames() -> None:
    """Frames filmed before the camera settled on the face (another view, another size) are left out, not fatal."""
    frames, stamps = render_clip(FaceViewConfig(heart_rate_bpm=66.0, seed=8, **ORDINARY), 20.0, 15.0)
    wide = np.full((40, 360, 640, 3), 90, np.uint8)  # two seconds of the scene while the gimbal still turned
    early = _camera_frames(wide, stamps[:40] - 2.0)
    outcome = HeartRateSkill().analyse(early + _camera_frames(frames, stamps))
    assert abs(outcome.fields["hr"] - 66.0) < 3.0, outcome.reasons
    assert outcome.diagnostics["frames_of_another_view"] == 40

#: What makes real footage hard (see shared/data/rppg): the crop box jumps, auto exposure hunts.
JITTERY = dict(frame_jitter_px=2.0, exposure_jitter=0.2, head_motion_px=2.0)


def test_known_rate_through_crop_jitter_and_exposure_hunting() -> None:
    """Registration and the per-frame brightness normalisation recover a clear pulse from a view that
    jumps by pixels and swings 20 % in brightness every frame."""
    config = FaceViewConfig(heart_rate_bpm=78.0, seed=41, **{**ORDINARY, "pulse_amplitude": 0.005, **JITTERY})
    frames, stamps = render_clip(config, 15.0, 20.0)
    est = estimate_heart_rate(frames, stamps)
    assert est.bpm is not None, est.reason
    assert abs(est.bpm - 78.0) < 3.0


@pytest.mark.parametrize("pulse", [0.0, 0.003])
def test_silent_when_compression_destroys_the_pulse(pulse: float) -> None:
    """A face resolved by ~40 pixels, jittering, exposure hunting and JPEG 50: nothing left to measure,
    pulse or not, and the skill says so instead of guessing."""
    config = FaceViewConfig(heart_rate_bpm=95.0, seed=43, pulse_amplitude=pulse, source_scale=0.35,
                            jpeg_quality=50, sensor_noise=2.0, **{**JITTERY, "exposure_jitter": 0.3})
    frames, stamps = render_clip(config, 15.0, 20.0)
    est = estimate_heart_rate(frames, stamps)
    assert est.bpm is None and est.reason.startswith("low confidence"), (est.bpm, est.reason)


@settings(max_examples=20, deadline=None)
@given(st.integers(min_value=8, max_value=64), st.integers(min_value=0, max_value=2**16))
def test_combining_patches_adds_the_pulse_coherently(patches: int, seed: int) -> None:
    """N patches with one in-phase pulse and independent noise: the combined signal tracks the pulse
    better than any single patch, at least as well as a plain mean of N / 2 patches would (clipping gives
    up a little efficiency for robustness)."""
    rng = np.random.default_rng(seed)
    t = np.arange(400) / 20.0
    pulse = np.sin(2 * np.pi * 1.3 * t)
    noisy = pulse + rng.normal(0.0, 3.0, size=(patches, len(t)))
    combined = combine_pulses(noisy)
    single = max(abs(np.corrcoef(p, pulse)[0, 1]) for p in noisy)
    half_mean = np.sqrt(0.5) / np.sqrt(0.5 + 9.0 / (patches / 2))  # correlation of a mean of N / 2 patches
    assert np.corrcoef(combined, pulse)[0, 1] > max(single, half_mean)


def test_white_noise_scores_near_its_null_and_short_clips_peak_higher_by_chance() -> None:
    """The SNR null: white noise's peak SNR is higher for a short clip than for a long one, and a white
    noise signal lands within a few standard deviations of its own null."""
    band = (0.7, 3.5)
    short, long_ = null_snr_db(200, 20.0, band, 7.5, 1.0), null_snr_db(1200, 20.0, band, 10.0, 1.0)
    assert short[0] > long_[0] + 1.0 and short[1] > 0.0 and long_[1] > 0.0
    noise = bandpass(np.random.default_rng(9).standard_normal((1, 1200)), 20.0, band)
    spectra = window_spectra(noise, 20.0, band, window_s=10.0, step_s=1.0)
    welch = spectra.power.mean(axis=1)[0]
    snr = snr_db(spectra.freqs, welch, peak_hz(spectra.freqs, welch), spectra.half_width_hz)
    assert abs(snr - long_[0]) < 3.0 * long_[1]
