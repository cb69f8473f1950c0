"""Mains flicker through a rolling shutter: the band pattern is found, and its alias is no breathing rate."""

from __future__ import annotations

import cv2
import numpy as np

from skills.physiology.mains_flicker import FlickerParams, detect_flicker
from skills.physiology.respiration import estimate_respiration

FPS, SECONDS, W, H = 15.0, 12.0, 128, 96
BREATH_BPM = 12.0
LIFT, SHADE = 0.3, 120.0  # px, DN top to bottom
ALIAS = 0.04  # cycles per frame: the bands roll at 0.6 Hz = 36 BPM at 15 fps


def _bands(n: int, rows: int, alias: float, cycles: float = 3.0, depth: float = 0.1) -> np.ndarray:
    """The lamp's relative light per (frame, row): a travelling wave, ``cycles`` bands down the frame."""
    k, y = np.arange(n)[:, None], np.arange(rows)[None, :] / rows
    return 1.0 + depth * np.sin(2 * np.pi * (alias * k + cycles * y) + 0.7)


def test_detects_the_bands_alias_and_not_a_lighting_drift() -> None:
    """180 frames x 32 rows x 4 strips of a textured scene with 2 % noise: the bands' alias is measured within
    0.002 cycles/frame and the strips agree (coherence > 0.95); its harmonics fold to 36, 72 -> 72, 108 BPM
    (k x 0.04 x 15 x 60). A lighting drift (0.5-3 cycles over the window, the whole frame in one phase) gives no line."""
    rng = np.random.default_rng(1)
    n = int(FPS * SECONDS)
    scene = 80.0 + 40.0 * rng.random((1, 32, 4))
    noise = 1.0 + 0.02 * rng.standard_normal((n, 32, 4))
    line = detect_flicker(scene * _bands(n, 32, ALIAS)[:, :, None] * noise, FlickerParams())
    assert line is not None
    assert abs(line.alias - ALIAS) < 0.002 and line.coherence > 0.95
    assert abs(line.depth - 0.1) < 0.03
    assert np.allclose(line.rates_bpm(FPS, 3), [36.0, 72.0, 108.0], atol=2.0)
    for cycles in (0.5, 1.0, 3.0):  # the dev scenes' lighting drifts 0.1-5 cycles over a window, in phase on every row
        drift = 1.0 + 0.1 * np.sin(2 * np.pi * cycles * np.arange(n) / n)[:, None, None]
        assert detect_flicker(scene * drift * noise, FlickerParams()) is None


def _clip() -> tuple[list[np.ndarray], np.ndarray]:
    """A textured still chest (a 40 x 32 patch lifting 0.3 px at 12 BPM) on a plain shirt shaded top to bottom, lit by
    a lamp whose rolling bands alias to 36 BPM."""
    rng = np.random.default_rng(4)
    texture = cv2.GaussianBlur(rng.random((H + 8, W)).astype(np.float32), (0, 0), 1.5)
    texture = (texture - texture.mean()) / texture.std()
    shirt = 100.0 + SHADE * np.linspace(0, 1, H, dtype=np.float32)[:, None] * np.ones((1, W), np.float32)
    stamps = np.arange(int(FPS * SECONDS)) / FPS
    light = _bands(len(stamps), H, ALIAS, depth=0.12).astype(np.float32)
    frames = []
    for n, t in enumerate(stamps):
        lift = LIFT * np.sin(2 * np.pi * BREATH_BPM / 60.0 * t)
        shift = cv2.warpAffine(texture, np.float32([[1, 0, 0], [0, 1, 4 + lift]]), (W, H + 8))[:H]
        img = shirt.copy()
        img[32:64, 44:84] += 25.0 * shift[32:64, 44:84]
        img = img * light[n][:, None] + rng.normal(0.0, 1.0, img.shape).astype(np.float32)
        frames.append(np.clip(img, 0, 255).astype(np.uint8))
    return frames, stamps


def test_flicker_alias_is_not_reported_as_the_rate() -> None:
    """The bands' flow on the shaded shirt outvotes the chest: without the cue (``FlickerParams(harmonics=0)``)
    the answer is the alias, 36.0 BPM at confidence 0.58; with it the breath's 12.0 BPM at 1.00."""
    frames, stamps = _clip()
    result = estimate_respiration(frames, stamps)
    assert result.rr_bpm is not None and abs(result.rr_bpm - BREATH_BPM) <= 1.0
    assert result.confidence > 0.9
    assert abs(result.diagnostics["mains_flicker"]["rates_bpm"][0] - 36.0) < 2.0
