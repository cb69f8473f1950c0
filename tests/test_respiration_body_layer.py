"""Rigid body motion, a large shift, irregular breathing and a breathing-free close-up, on dev-generator clips.

The clips come from ``bench/respiration_dev`` (a renderer apart from the simulator's chest view): a textured
body layer over a static floor, with a known mean breath count. Low resolution and short, to stay fast.
"""

from __future__ import annotations

import bisect
import sys
from pathlib import Path

import numpy as np
import pytest

from skills.physiology.body_layer import BodyLayerParams, separate_body_motion
from skills.physiology.breath_count import BreathCountParams, count_breaths
from skills.physiology.respiration import RespirationEstimator, RespirationResult, RobustParams, estimate_respiration
from skills.physiology.respiration_common import FrameChecks

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from respiration_dev.clips import DevClip, DevScene  # noqa: E402


def run(family: str, seed: int, duration_s: float, fps: float = 10.0) -> tuple[RespirationResult, dict, DevScene]:
    scene = DevScene(DevClip(family, seed, 160, 112, fps, duration_s))
    stamps = scene.stamps()
    result = estimate_respiration([scene.frame(float(t)) for t in stamps], stamps)
    return result, scene.truth(stamps), scene


def test_rocking_scene_is_right_or_withheld_never_wrong() -> None:
    result, truth, scene = run("rocking", 5551005, 12.0)  # the whole scene sways, harmonics and all
    assert scene.motion["kind"] == "rocking" and scene.frame_sway
    assert result.rr_bpm is None or abs(result.rr_bpm - truth["rate"]) <= 3.0
    # withheld by the separation, not by chance: the residual's peak is not separable from the body's motion,
    # the motion the whole swaying scene shares is at the rate and dwarfs what the projection leaves there, or
    # the whole scene moves at the rate (its extent)
    assert result.rr_bpm is None and any(why in result.reason for why in
                                         ("body motion", "every cell shares", "whole body or scene moves"))
    assert result.arrhythmic is None and result.apnoea is None
    # caught as the body's motion (the residual was voted on): its far parts share it (0.85 here)
    motion = result.diagnostics["body_motion"]
    assert "separated_from_bpm" in motion and motion["shared_at_rate"] >= BodyLayerParams().min_shared + 0.2


def test_a_tilted_still_chest_whose_breath_moves_the_layer_sideways_is_answered() -> None:
    result, truth, scene = run("tstill", 5561012, 16.0)  # the camera turned: the breath lifts the chest sideways
    motion = result.diagnostics["body_motion"]
    # what the rigid fit alone took for rocking: most of the layer's energy at the rate, all of it sideways
    assert motion["rigid_share_at_rate"] >= 0.7 and motion["sideways_share_at_rate"] >= 0.95
    assert motion["shared_at_rate"] <= 0.45  # but concentrated in the middle of the layer (0.39)
    assert "separated_from_bpm" not in motion
    assert result.rr_bpm is not None and abs(result.rr_bpm - truth["rate"]) <= 0.5  # 26.20 against 26.15


def test_shifted_body_keeps_its_rate_and_regular_rhythm() -> None:
    result, truth, scene = run("shift", 5552002, 16.0)
    assert scene.motion["kind"] == "shift" and result.removed_spans_s
    assert result.rr_bpm is not None and abs(result.rr_bpm - truth["rate"]) <= 3.0
    assert result.arrhythmic is False


def test_irregular_breathing_is_flagged_and_the_rate_is_the_mean_count() -> None:
    result, truth, _ = run("irregular", 5553004, 20.0)
    assert result.arrhythmic is True
    assert result.rr_bpm is not None and abs(result.rr_bpm - truth["rate"]) <= 3.0
    assert result.rr_bpm == pytest.approx(result.diagnostics["rhythm"]["breath_count"]["count_rate_bpm"], abs=0.01)


def test_forehead_close_up_is_not_flagged_and_gives_no_rate() -> None:
    result, truth, _ = run("nosignal", 5555005, 20.0)  # the camera's shake leaves flow artefacts that vote
    assert truth["rate"] is None
    assert result.rr_bpm is None and result.arrhythmic is None and result.apnoea is None
    assert result.confidence < RobustParams().flag_confidence
    # a separation term, not chance, rejects it: the shake moves every cell, the whole frame moves at the rate
    assert "every cell shares" in result.reason or "whole body or scene moves" in result.reason


# ----------------------------------------------------------------------------- synthetic cell signals
FREQS = np.linspace(5.0, 60.0, 111)
OMEGA = 2 * np.pi * FREQS / 60.0


def synthetic_cells(rock_bpm: float, breath_bpm: float, *, rock_px_s: float = 6.0, breath_px_s: float = 1.5,
                    seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 20 x 14 grid at 5 Hz: floor cells still, a body ellipse rocking sideways, its chest breathing up."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(20) * 8.0 + 4.0, np.arange(14) * 8.0 + 4.0)
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    body = ((xy[:, 0] - 80) / 45) ** 2 + ((xy[:, 1] - 56) / 50) ** 2 < 1.0
    chest = body & (np.hypot(xy[:, 0] - 80, xy[:, 1] - 45) < 22)
    t = np.arange(0.0, 30.0, 0.2) + 0.1
    v = rng.normal(0.0, 0.1, (len(t), len(xy), 2))
    v += rng.normal(0.0, 0.3, (len(t), 1, 2))  # camera shake: every cell
    v[:, body, 0] += rock_px_s * np.sin(2 * np.pi * rock_bpm / 60 * t)[:, None]
    v[:, chest, 1] += breath_px_s * np.cos(2 * np.pi * breath_bpm / 60 * t)[:, None]
    return t, v, xy, body


def index(bpm: float) -> int:
    return int(np.argmin(np.abs(FREQS - bpm)))


def test_rigid_fit_lives_on_the_body_layer_and_leaves_the_breath() -> None:
    t, v, xy, body = synthetic_cells(rock_bpm=24.0, breath_bpm=14.0)
    motion = separate_body_motion(t, v, xy, OMEGA, BodyLayerParams())
    assert motion is not None
    assert np.mean(motion.body == body) >= 0.95  # the floor is not in the body layer
    rock, breath = motion.at(index(24.0)), motion.at(index(14.0))
    assert rock.is_body_motion(BodyLayerParams()) and rock.rigid_share > 0.9 and rock.sideways_share > 0.95
    sway = motion.sway_share(BodyLayerParams())
    assert sway[index(24.0)] > 0.9 and sway[index(14.0)] < 0.2
    assert not breath.is_body_motion(BodyLayerParams())
    # the residual's strongest rate, over the body cells, is the breath's
    assert abs(FREQS[int(np.argmax(motion.residual_explained.sum(axis=0)))] - 14.0) <= 0.5


def test_a_breath_that_lifts_the_whole_chest_is_not_taken_for_rocking() -> None:
    t, v, xy, body = synthetic_cells(rock_bpm=40.0, breath_bpm=16.0, rock_px_s=0.0, breath_px_s=2.0)
    v[:, body, 1] += 1.0 * np.cos(2 * np.pi * 16.0 / 60 * t)[:, None]  # the whole body rises with the breath
    motion = separate_body_motion(t, v, xy, OMEGA, BodyLayerParams())
    assert motion is not None and not motion.at(index(16.0)).is_body_motion(BodyLayerParams())


def test_a_concentrated_sideways_lift_is_a_breath_and_a_rigid_rocking_with_a_turn_is_not() -> None:
    t, v, xy, _ = synthetic_cells(rock_bpm=40.0, breath_bpm=16.0, rock_px_s=0.0, breath_px_s=0.0)
    lift = np.exp(-((xy[:, 0] - 80) ** 2 + (xy[:, 1] - 50) ** 2) / (2 * 20.0 ** 2))  # a chest, seen tilted
    v[:, :, 0] += 2.0 * lift[None] * np.cos(2 * np.pi * 16.0 / 60 * t)[:, None]
    p = BodyLayerParams()
    breath = separate_body_motion(t, v, xy, OMEGA, p)
    assert breath is not None
    at = breath.at(index(16.0))
    assert at.rigid_share >= p.rigid_share and at.sideways_share >= 0.99  # rigid-looking and sideways
    assert at.shared == pytest.approx(0.42, abs=0.08) and not at.is_body_motion(p)
    assert breath.sway_share(p)[index(16.0)] == 0.0
    t, v, xy, body = synthetic_cells(rock_bpm=24.0, breath_bpm=14.0)
    turn = 0.05 * np.sin(2 * np.pi * 24.0 / 60 * t + 0.7) * 2 * np.pi * 24.0 / 60  # rad/s, about a pivot below
    r = xy[body] - np.array([80.0, 200.0])
    v[:, body, 0] -= turn[:, None] * r[None, :, 1]
    v[:, body, 1] += turn[:, None] * r[None, :, 0]
    rocking = separate_body_motion(t, v, xy, OMEGA, p)
    assert rocking is not None
    at = rocking.at(index(24.0))
    assert at.shared == pytest.approx(1.0, abs=0.02) and at.is_body_motion(p)


def waveform_velocities(rates_bpm: list[tuple[float, float]], pause: tuple[float, float] | None = None,
                        bin_s: float = 0.2) -> tuple[np.ndarray, float]:
    """Cells' velocities of a breath whose rate changes by phase; returns (T, 6, 2) and the true count."""
    t = np.arange(0.0, sum(d for d, _ in rates_bpm), bin_s)
    rate = np.concatenate([np.full(int(round(d / bin_s)), r) for d, r in rates_bpm])[:len(t)]
    if pause is not None:
        rate[(t >= pause[0]) & (t < pause[1])] = 0.0
    phase = np.cumsum(rate / 60.0 * bin_s)
    disp = 1.0 - np.cos(2 * np.pi * phase)
    vel = np.gradient(disp, bin_s)
    v = np.zeros((len(t), 6, 2))
    v[:, :, 1] = vel[:, None] * np.linspace(0.5, 1.5, 6)[None]
    v += np.random.default_rng(1).normal(0.0, 0.05, v.shape)
    return v, float(phase[-1])


def test_breaths_are_counted_over_slow_fast_and_paused_phases() -> None:
    v, true_breaths = waveform_velocities([(6.0, 10.0), (6.0, 30.0), (6.0, 16.0), (6.0, 12.0)], pause=(12.0, 15.0))
    count = count_breaths(v, 0.2, BreathCountParams())
    assert count is not None
    assert abs(count.breaths - true_breaths) <= 0.75
    assert abs(count.rate_bpm - 60.0 * true_breaths / 24.0) <= 2.0
    assert count.irregular or count.pause


def test_a_steady_breath_counts_as_regular() -> None:
    v, true_breaths = waveform_velocities([(24.0, 15.0)])
    count = count_breaths(v, 0.2, BreathCountParams())
    assert count is not None and not count.irregular and not count.pause
    assert abs(count.breaths - true_breaths) <= 0.75


def test_a_removed_span_inside_a_steady_breath_is_not_a_pause() -> None:
    v, _ = waveform_velocities([(30.0, 15.0)])
    v[60:85] = np.nan  # 5 s removed (a large shift): no evidence either way, not a 7 s pause between breaths
    count = count_breaths(v, 0.2, BreathCountParams())
    assert count is not None and not count.pause and count.longest_pause_s < 4.0


# ----------------------------------------------------------------------------- a breath inside the rocking's band
def rocking_cells(breath_bpm: float | None, rock_bpm: float = 17.0, fps: float = 10.0, duration_s: float = 30.0,
                  seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Per frame pair (stamps, cell velocities px/s on the estimator's 14 x 20 grid at 160 x 112): a body ellipse
    rocking rigidly (6 px sideways and a 0.03 rad turn about a pivot below the frame, lagging), a chest that
    lifts 1 px (a Gaussian over its cells), camera shake and flow noise on every cell."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(20) * 8.0 + 4.0, np.arange(14) * 8.0 + 4.0)
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    body = ((xy[:, 0] - 80) / 45) ** 2 + ((xy[:, 1] - 56) / 50) ** 2 < 1.0
    lift = np.exp(-((xy[:, 0] - 80) ** 2 + (xy[:, 1] - 48) ** 2) / (2 * 14.0 ** 2))
    stamps = np.arange(int(duration_s * fps)) / fps
    tau = 0.5 * (stamps[1:] + stamps[:-1])
    w_rock = 2 * np.pi * rock_bpm / 60
    v = rng.normal(0.0, 0.2, (len(tau), len(xy), 2)) + rng.normal(0.0, 0.3, (len(tau), 1, 2))
    v[:, body, 0] += (6.0 * w_rock * np.cos(w_rock * tau))[:, None]
    turn = 0.03 * w_rock * np.cos(w_rock * tau - 0.6)  # rad/s about (80, 200)
    r = xy[body] - np.array([80.0, 200.0])
    v[:, body, 0] -= turn[:, None] * r[None, :, 1]
    v[:, body, 1] += turn[:, None] * r[None, :, 0]
    if breath_bpm is not None:
        w = 2 * np.pi * breath_bpm / 60
        v[:, :, 1] -= (1.0 * w * np.cos(w * tau))[:, None] * lift[None]  # the chest rises (up in the image)
    return stamps, v


def estimate_from_cells(stamps: np.ndarray, v: np.ndarray) -> RespirationResult:
    """The robust estimator fed the cells' velocities as the flow of each frame pair would give them."""
    estimator = RespirationEstimator()
    estimator.checks = FrameChecks(frames=len(stamps), pairs=len(stamps) - 1, first_stamp=float(stamps[0]),
                                   last_stamp=float(stamps[-1]))
    estimator._start(np.zeros((112, 160), np.uint8), float(stamps[0]))
    for k in range(1, len(stamps)):
        bisect.insort(estimator._detector.scores, 0.0)
        estimator._fold(float(stamps[k]), float(stamps[k - 1]), v[k - 1], 0.0)
    return estimator.result()


def test_a_breath_inside_the_rocking_band_is_measured_and_the_rocking_alone_gives_no_rate() -> None:
    result = estimate_from_cells(*rocking_cells(breath_bpm=15.0))  # the rocking 2 BPM from the breath
    motion = result.diagnostics["body_motion"]
    assert motion["separated_from_bpm"] == pytest.approx(17.0, abs=0.5)  # the winner was the rocking
    # inside the band the rocking occupies, voted on because the residual there is concentrated on the chest
    assert motion["unmasked_in_band"] and motion["concentration"] == pytest.approx(4.1, abs=0.5)
    assert result.rr_bpm is not None and abs(result.rr_bpm - 15.0) <= 1.0
    for seed in range(3):  # pure flow noise in the residual: its concentration is about 1 (0.8-1.2), no rate
        result = estimate_from_cells(*rocking_cells(breath_bpm=None, seed=seed))
        assert result.rr_bpm is None and result.arrhythmic is None and "body motion" in result.reason
