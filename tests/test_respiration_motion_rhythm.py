"""Body motion, breathing rhythm, the chest-window skill and unusable windows, on rendered clips."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.frames import CameraFrame, Intrinsics
from hardware.sim.chest_view import ChestView, ChestViewConfig, render_clip
from skills.outcome import WindowSkill
from skills.physiology.respiration import RespirationSkill, estimate_respiration

FPS = 15.0


def rendered(duration: float, **kw) -> tuple[list[np.ndarray], np.ndarray, float]:
    config = ChestViewConfig(**kw)
    frames, stamps = render_clip(config, FPS, duration, jitter_s=0.1 / FPS)
    return frames, stamps, ChestView(config).mean_rate_bpm(float(stamps[0]), float(stamps[-1]))


def camera_frames(frames: list[np.ndarray], stamps: np.ndarray) -> list[CameraFrame]:
    h, w = frames[0].shape[:2]
    k = Intrinsics(fx=200.0, fy=200.0, cx=w / 2, cy=h / 2, width=w, height=h)
    return [CameraFrame(stamp=float(t), image=f, intrinsics=k, camera_to_world=np.eye(4), source="sim")
            for t, f in zip(stamps, frames)]


def test_rocking_fools_the_thesis_but_not_robust() -> None:
    frames, stamps, truth = rendered(20.0, rate_bpm=14.0, body_motion="rocking", motion_rate_bpm=42.0,
                                     motion_amplitude=0.08, motion_start_s=5.0, motion_duration_s=7.0, seed=11)
    thesis = estimate_respiration(frames, stamps, method="thesis")
    robust = estimate_respiration(frames, stamps, method="robust")
    assert thesis.rr_bpm is not None and abs(thesis.rr_bpm - truth) > 3.0
    assert robust.rr_bpm is not None and abs(robust.rr_bpm - truth) <= 3.0
    removed = sum(b - a for a, b in robust.removed_spans_s)
    start, end = robust.removed_spans_s[0][0], robust.removed_spans_s[-1][1]
    assert 5.0 <= removed <= 9.5 and start <= 5.8 and end >= 11.5  # the 7 s bout starting at 5 s


def test_sudden_shift_is_removed_and_the_rate_kept() -> None:
    frames, stamps, truth = rendered(20.0, rate_bpm=12.0, body_motion="shift", motion_amplitude=0.12,
                                     motion_start_s=9.0, seed=12)
    result = estimate_respiration(frames, stamps, method="robust")
    assert result.rr_bpm is not None and abs(result.rr_bpm - truth) <= 1.5
    assert any(a <= 9.3 and b >= 9.3 for a, b in result.removed_spans_s)


def test_irregular_breathing_is_flagged_and_regular_is_not() -> None:
    irregular = estimate_respiration(*rendered(24.0, rate_bpm=16.0, pattern="irregular", irregularity=0.45,
                                               seed=21)[:2])
    regular = estimate_respiration(*rendered(24.0, rate_bpm=16.0, seed=22)[:2])
    assert irregular.arrhythmic is True
    assert irregular.diagnostics["rhythm"]["irregular_cell_share"] > 0.5
    assert regular.arrhythmic is False
    assert regular.diagnostics["rhythm"]["median_rate_std_bpm"] < 1.0


def test_chest_window_skill_reports_rate_and_no_distress() -> None:
    frames, stamps, truth = rendered(16.0, rate_bpm=18.0, seed=23)
    skill: WindowSkill = RespirationSkill()
    assert skill.window == "chest"
    outcome = skill.analyse(camera_frames(frames, stamps))
    assert abs(outcome.fields["rr"] - truth) <= 1.5
    assert outcome.fields["respiratory_distress"] == 0
    assert 0.3 <= outcome.confidence <= 1.0 and outcome.reasons == {}


def test_fast_breathing_is_distress() -> None:
    frames, stamps, truth = rendered(12.0, rate_bpm=36.0, seed=24)
    outcome = RespirationSkill().analyse(camera_frames(frames, stamps))
    assert abs(outcome.fields["rr"] - truth) <= 1.5
    assert outcome.fields["respiratory_distress"] == 1
    assert "outside" in outcome.diagnostics["distress_reason"]


def test_apnoea_is_distress_and_the_rate_is_the_mean_count() -> None:
    frames, stamps, truth = rendered(26.0, rate_bpm=18.0, pattern="apnoea", apnoea_every_s=9.0,
                                     apnoea_pause_s=9.0, seed=25)
    outcome = RespirationSkill().analyse(camera_frames(frames, stamps))
    assert outcome.fields.get("respiratory_distress") == 1
    assert outcome.diagnostics["apnoea"] is True
    # the breaths counted over the window (pauses included), what the scorer's average compares against
    assert abs(outcome.fields["rr"] - truth) <= 3.0 and abs(outcome.fields["rr"] - 18.0) > 3.0


@pytest.fixture(scope="module")
def still_frames() -> tuple[list[np.ndarray], np.ndarray]:
    frames, stamps, _ = rendered(10.0, rate_bpm=20.0, seed=26)
    return frames, stamps


@pytest.mark.parametrize("method", ["robust", "thesis"])
def test_unusable_windows_give_a_reason_never_a_number(still_frames, method: str) -> None:
    frames, stamps = still_frames
    short = estimate_respiration(frames[:60], stamps[:60], method=method)
    assert short.rr_bpm is None and "shorter" in short.reason
    single = estimate_respiration(frames[:1], stamps[:1], method=method)
    assert single.rr_bpm is None and "at least 2 frames" in single.reason
    black = estimate_respiration([np.zeros_like(frames[0])] * 120, stamps[:120], method=method)
    assert black.rr_bpm is None and "black" in black.reason
    frozen = estimate_respiration([frames[0]] * 120, stamps[:120], method=method)
    assert frozen.rr_bpm is None and "frozen" in frozen.reason


def test_a_scene_that_does_not_breathe_gives_no_rate() -> None:
    frames, stamps, _ = rendered(12.0, rate_bpm=20.0, depth=0.0, camera_shake=0.0, noise=3.0, seed=27)
    result = estimate_respiration(frames, stamps, method="robust")
    assert result.rr_bpm is None and result.reason


def test_skill_turns_bad_frames_into_reasons() -> None:
    frames, stamps, _ = rendered(6.0, rate_bpm=20.0, seed=28)
    outcome = RespirationSkill(roi=(0, 0, 500, 500)).analyse(camera_frames(frames, stamps))
    assert outcome.fields == {} and "roi" in outcome.reasons["rr"]
    with pytest.raises(ValueError, match="method"):
        RespirationSkill(method="magic")
