"""How much of the scene moves at a rate (issue 27): a breathing chest, a rocking body, a swelling close-up.

Synthetic cell signals on a 20 x 14 grid of 8 px cells at 5 Hz for 30 s, with camera shake on every cell,
so the extent figures are known: a chest breath moves about a twentieth of the cells, a rocking body about
two fifths, and a breath that fills the frame moves as many cells as rocking but swells. Then two rendered
clips: a body rocking across the camera turned about its axis (the body layer takes the rocking, vertical in
the image, for a lift; without the extent term the skill answers it, wrong, at confidence 0.89) and the
simulator's chest filling the frame (without the swelling's discount the term withholds its right rate).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from hardware.sim.chest_view import ChestView, ChestViewConfig, render_clip
from skills.physiology.motion_extent import RateExtent, rate_extent, rate_pattern
from skills.physiology.respiration import RobustParams, estimate_respiration

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from respiration_dev.clips import DevClip, DevScene  # noqa: E402

RATE_HZ = 15.0 / 60.0
GX, GY = np.meshgrid(np.arange(20) * 8.0 + 4.0, np.arange(14) * 8.0 + 4.0)
XY = np.column_stack([GX.ravel(), GY.ravel()])
T = np.arange(0.0, 30.0, 0.2) + 0.1
WAVE = np.cos(2 * np.pi * RATE_HZ * T)[:, None]
CENTRE = np.array([80.0, 56.0])


def shaken(seed: int) -> np.ndarray:
    """(T, cells, 2) velocities: flow noise per cell and a shake every cell shares."""
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, 0.1, (len(T), len(XY), 2)) + rng.normal(0.0, 0.3, (len(T), 1, 2))


def breath(sigma_px: float, swell: float, seed: int = 0) -> RateExtent:
    """A chest that lifts 1.5 px/s and swells by ``swell`` per px about its centre, Gaussian of ``sigma_px``."""
    v = shaken(seed)
    r = XY - CENTRE
    g = np.exp(-(r ** 2).sum(axis=1) / (2 * sigma_px ** 2))[None]
    v[:, :, 0] += swell * g * r[None, :, 0] * WAVE
    v[:, :, 1] += (1.5 * g + swell * g * r[None, :, 1]) * WAVE
    return rate_extent(rate_pattern(T, v, RATE_HZ), XY)


def rocking(seed: int = 0) -> RateExtent:
    """A body ellipse that rocks sideways 6 px/s at the rate over a still floor."""
    v = shaken(seed)
    body = (((XY - CENTRE) / [45.0, 50.0]) ** 2).sum(axis=1) < 1.0
    v[:, body, 0] += 6.0 * WAVE
    return rate_extent(rate_pattern(T, v, RATE_HZ), XY)


def test_a_breathing_chest_moves_few_cells_and_keeps_full_confidence() -> None:
    p = RobustParams()
    extent = breath(18.0, 0.03)
    assert extent.share == pytest.approx(0.05, abs=0.03)
    assert extent.sway_share(p.expansion_scale) <= p.extent_free  # the term stays 1


def test_a_rocking_body_moves_the_body_and_does_not_swell() -> None:
    p = RobustParams()
    extent = rocking()
    assert extent.share == pytest.approx(0.40, abs=0.05)
    assert extent.expansion < 0.005
    assert extent.sway_share(p.expansion_scale) >= 0.9 * p.extent_max  # the term is near 0


def test_a_breath_filling_the_frame_is_told_from_rocking_by_its_swelling() -> None:
    p = RobustParams()
    extent = breath(60.0, 0.03)
    assert extent.share >= 0.35  # as many cells as the rocking body
    assert extent.expansion >= p.expansion_scale  # but about a tenth of their energy is a swelling (0.13)
    assert extent.sway_share(p.expansion_scale) == 0.0
    lift_only = breath(60.0, 0.0)  # a close-up that only lifts is not told from rocking
    assert lift_only.expansion < 0.005 and lift_only.sway_share(p.expansion_scale) >= 0.35


def test_a_still_scene_has_no_extent() -> None:
    assert rate_extent(np.zeros((len(XY), 2), complex), XY) == RateExtent(0.0, 0.0)
    with pytest.raises(ValueError):
        rate_extent(np.zeros((len(XY), 2), complex), XY, level=0.0)


# ----------------------------------------------------------------------------- rendered clips
def test_a_body_rocking_vertically_in_a_turned_image_is_withheld_and_then_separated() -> None:
    scene = DevScene(DevClip("turned", 5560003, 160, 112, 10.0, 16.0))
    stamps = scene.stamps()
    result = estimate_respiration([scene.frame(float(t)) for t in stamps], stamps)
    truth = scene.truth(stamps)["rate"]
    assert truth == pytest.approx(9.5, abs=0.1)  # the vote lands at 42 BPM, in the breathing band
    direct = result.diagnostics["direct"]  # the direct vote is withheld: half the frame moves at its rate
    assert direct["rr_bpm"] == pytest.approx(42.3, abs=1.0) and direct["rate_extent"]["moving_share"] >= 0.45
    assert "whole body or scene moves" in direct["reason"]
    # then separated as the layer's rigid motion (vertical, so not by the sideways test): the breath (9.59)
    assert result.diagnostics["body_motion"]["separated_from_bpm"] == pytest.approx(42.3, abs=1.0)
    assert result.rr_bpm is not None and abs(result.rr_bpm - truth) <= 0.5


def test_a_chest_filling_the_frame_still_answers() -> None:
    config = ChestViewConfig(rate_bpm=14.0, zoom=1.5, seed=31)
    frames, stamps = render_clip(config, 15.0, 16.0, jitter_s=0.1 / 15.0)
    truth = ChestView(config).mean_rate_bpm(float(stamps[0]), float(stamps[-1]))
    result = estimate_respiration(frames, stamps)
    extent = result.diagnostics["rate_extent"]
    assert extent["moving_share"] >= 0.5  # as much of the frame moves as for rocking (0.58)
    assert extent["expansion"] >= RobustParams().expansion_scale  # but it swells (0.049)
    assert result.rr_bpm is not None and abs(result.rr_bpm - truth) <= 0.5
    assert result.confidence >= 0.8
