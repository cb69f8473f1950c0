"""A reported breathing rate is backed by independent estimates that agree: two chest patches breathing 8 BPM
apart give no rate (and no flag) with a reason that says so, one patch gives its rate, a scene where nothing
breathes gives neither a rate nor a rhythm flag, and distress is not said when the rate's estimates straddle
a bound of the normal range."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skills.physiology.rate_agreement import RateEvidence, split_by_position
from skills.physiology.respiration import estimate_respiration, respiratory_distress
from skills.physiology.respiration_common import RespirationResult

FPS, DURATION_S, SIZE = 8.0, 15.0, (160, 112)


def patches_clip(patches: list[tuple[float, float, float]], seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """Frames of a textured scene where each patch (centre x as a share of the width, rate BPM, lift px) lifts
    its own Gaussian region as a breath at its rate; sensor noise on every frame."""
    rng = np.random.default_rng(seed)
    w, h = SIZE
    small = rng.uniform(40, 215, (h // 4, w // 4)).astype(np.float32)
    texture = cv2.GaussianBlur(cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC), (0, 0), 1.0)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    stamps = np.arange(int(DURATION_S * FPS)) / FPS
    frames = []
    for t in stamps:
        lift = np.zeros_like(xx)
        for share, rate, px in patches:
            g = np.exp(-((xx - share * w) ** 2 + (yy - 0.5 * h) ** 2) / (2 * (0.12 * w) ** 2))
            lift += px * g * np.float32(0.5 * (1 - np.cos(2 * np.pi * rate / 60.0 * t)))
        img = cv2.remap(texture, xx, yy + lift, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        img = img + rng.normal(0.0, 1.0, img.shape).astype(np.float32)
        frames.append(cv2.cvtColor(np.clip(img, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR))
    return frames, stamps


def test_two_patches_breathing_8_bpm_apart_give_no_rate_and_say_why() -> None:
    frames, stamps = patches_clip([(0.25, 12.0, 2.0), (0.75, 20.0, 1.6)])
    result = estimate_respiration(frames, stamps)
    assert result.rr_bpm is None
    assert result.reason is not None and "independent estimates of the rate disagree" in result.reason
    assert result.arrhythmic is None and result.apnoea is None
    est = result.diagnostics["rate_estimates"]
    assert sorted([est["half A vote"], est["half B vote"]]) == [pytest.approx(12.0, abs=1.0),
                                                                pytest.approx(20.0, abs=1.0)]


def test_one_patch_breathing_is_reported_within_one_bpm() -> None:
    frames, stamps = patches_clip([(0.5, 15.0, 2.0)])
    result = estimate_respiration(frames, stamps)
    assert result.rr_bpm == pytest.approx(15.0, abs=1.0), result.reason
    assert result.arrhythmic is False
    lo, hi = result.diagnostics["rate_span_bpm"]
    assert 14.0 <= lo <= hi <= 16.0
    assert respiratory_distress(result)[0] == 0


def test_a_scene_where_nothing_breathes_gives_no_rate_and_no_rhythm_flag() -> None:
    frames, stamps = patches_clip([])
    result = estimate_respiration(frames, stamps)
    assert result.rr_bpm is None and result.arrhythmic is None and result.apnoea is None
    assert respiratory_distress(result)[0] is None


def test_the_voters_split_in_two_halves_along_their_spread() -> None:
    xy = np.array([[0.0, 5.0], [1.0, 4.0], [2.0, 5.5], [10.0, 5.0], [11.0, 4.5], [12.0, 6.0], [1.5, 6.0]])
    a, b = split_by_position(xy)
    assert {frozenset(a), frozenset(b)} == {frozenset({0, 1, 6}), frozenset({3, 4, 5})}  # the median (x = 2) in neither
    evidence = RateEvidence({"half A vote": 12.0, "half B vote": 15.5, "breath count": 12.5})
    assert evidence.disagreeing(12.0, ("half A vote", "breath count"), 3.0) is None
    assert evidence.disagreeing(12.0, ("half A vote", "half B vote", "breath count"), 3.0) == ("half B vote", 15.5)


def _result(rr: float, span: tuple[float, float], arrhythmic: bool | None = False) -> RespirationResult:
    return RespirationResult(rr, 0.9, None, arrhythmic, None, False, (), "robust", {"rate_span_bpm": list(span)})


def test_distress_is_not_said_when_the_rate_estimates_straddle_a_bound() -> None:
    assert respiratory_distress(_result(30.4, (29.6, 30.4)))[0] is None
    assert respiratory_distress(_result(10.2, (9.7, 10.2)))[0] is None
    assert respiratory_distress(_result(31.0, (30.6, 31.2)))[0] == 1
    assert respiratory_distress(_result(20.0, (19.5, 20.3)))[0] == 0
    assert respiratory_distress(_result(30.4, (29.6, 30.4), arrhythmic=True))[0] == 1
