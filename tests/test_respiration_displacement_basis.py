"""The breath measured under a rocking body: the residual projected off the body's displacement (issue 27).

A synthetic cell-signal model (a body rocking sideways over a still floor, its edge cells carrying a flow
artefact that depends on where the body is, its chest breathing at another rate) and one rendered dev clip (a
torso rolling at 32 BPM, breathing at 9.9). Without the projection the artefact's harmonic outvotes the breath
and the rendered clip is withheld; with it the breath wins.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from skills.physiology.body_layer import BodyLayerParams, separate_body_motion
from skills.physiology.displacement_basis import displacement_basis, project_off_displacement
from skills.physiology.respiration import RobustParams, estimate_respiration

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from respiration_dev.clips import DevClip, DevScene  # noqa: E402

FREQS = np.linspace(5.0, 60.0, 111)
OMEGA = 2 * np.pi * FREQS / 60.0
BIN_S = 0.2


def rocking_cells(rock_bpm: float, breath_bpm: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 20 x 14 grid at 5 Hz for 30 s: the body rocks 8 px sideways (waxing amplitude, wandering frequency);
    the cells at its side edges also carry 0.4 X' tanh(X / 8 px), a flow artefact set by the body's position X;
    the chest breathes up at 1 px/s. The artefact's second harmonic is the strongest residual rate."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(20) * 8.0 + 4.0, np.arange(14) * 8.0 + 4.0)
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    t = np.arange(0.0, 30.0, BIN_S) + 0.5 * BIN_S
    theta = 2 * np.pi * rock_bpm / 60 * t + 0.5 * np.sin(2 * np.pi * 0.05 * t)
    x = 8.0 * (1 + 0.3 * np.sin(2 * np.pi * 0.07 * t)) * np.sin(theta)
    vx = np.gradient(x, BIN_S)
    body = ((xy[:, 0] - 80) / 45) ** 2 + ((xy[:, 1] - 56) / 50) ** 2 < 1.0
    chest = body & (np.hypot(xy[:, 0] - 80, xy[:, 1] - 45) < 22)
    edge = body & (np.abs(np.abs(xy[:, 0] - 80) - 38) < 10)
    v = rng.normal(0.0, 0.1, (len(t), len(xy), 2)) + rng.normal(0.0, 0.3, (len(t), 1, 2))
    v[:, body, 0] += vx[:, None]
    artefact = 0.4 * vx * np.tanh(x / 8.0)
    v[:, edge, 0] += artefact[:, None] * np.sign(xy[edge, 0] - 80)[None]
    v[:, edge, 1] += artefact[:, None]
    v[:, chest, 1] += np.cos(2 * np.pi * breath_bpm / 60 * t)[:, None]
    return t, v.astype(np.float32), xy


def index(bpm: float) -> int:
    return int(np.argmin(np.abs(FREQS - bpm)))


@pytest.mark.parametrize("rock_bpm, breath_bpm", [(24.0, 14.0), (18.0, 27.0), (12.0, 20.0)])
def test_the_position_borne_artefact_is_projected_off_and_the_breath_kept(rock_bpm: float, breath_bpm: float) -> None:
    t, v, xy = rocking_cells(rock_bpm, breath_bpm)
    motion = separate_body_motion(t, v, xy, OMEGA, BodyLayerParams())
    assert motion is not None
    raw = motion.residual_explained.sum(axis=0)
    # broken (no projection): the artefact's second harmonic outvotes the breath
    assert abs(FREQS[int(np.argmax(raw))] - 2 * rock_bpm) <= 0.5
    projected = motion.without_displacement(t, OMEGA, BIN_S, 3).residual_explained.sum(axis=0)
    assert abs(FREQS[int(np.argmax(projected))] - breath_bpm) <= 0.5
    assert projected[index(breath_bpm)] >= 0.85 * raw[index(breath_bpm)]  # the breath survives the projection
    assert projected[index(2 * rock_bpm)] <= 0.05 * raw[index(2 * rock_bpm)]


def test_the_basis_spans_the_rocking_and_its_slow_drift_but_not_the_band() -> None:
    t = np.arange(0.0, 30.0, BIN_S) + 0.5 * BIN_S
    rigid = np.zeros((len(t), 3))
    rigid[:, 0] = np.cos(2 * np.pi * 0.4 * t)  # sideways rocking at 24 BPM
    basis = displacement_basis(t, rigid, BIN_S, 3, slow_hz=5.0 / 60.0)
    assert basis.shape == (len(t), 2 * 30 * 5 // 60 + 1 + 4)  # slow cosines 0..5, then X' X^k for k = 0..3
    values = np.zeros((len(t), 2, 2))
    values[:, 0, 0] = 3.0 * rigid[:, 0] * np.sin(2 * np.pi * 0.4 * t) ** 2 + 0.5  # a cubic g(X) of the rocking
    values[:, 1, 1] = np.sin(2 * np.pi * 14.0 / 60 * t)  # a breath at 14 BPM
    out = project_off_displacement(t, values, rigid, BIN_S, 3, slow_hz=5.0 / 60.0)
    assert np.abs(out[:, 0, 0]).max() <= 1e-6
    assert np.std(out[:, 1, 1]) >= 0.97 * np.std(values[:, 1, 1])


def test_a_rolling_body_s_breath_is_measured_under_it() -> None:
    scene = DevScene(DevClip("roll", 5556003, 160, 112, 10.0, 27.0))  # the torso rolls at 32.5 BPM
    stamps = scene.stamps()
    frames = [scene.frame(float(t)) for t in stamps]
    truth = scene.truth(stamps)["rate"]
    assert abs(scene.motion["f"] * 60.0 - 32.5) <= 0.1 and abs(truth - 9.85) <= 0.01
    result = estimate_respiration(frames, stamps)
    assert result.rr_bpm is not None and abs(result.rr_bpm - truth) <= 3.0
    assert abs(result.diagnostics["body_motion"]["separated_from_bpm"] - 32.4) <= 1.0
    broken = estimate_respiration(frames, stamps, params=RobustParams(body=BodyLayerParams(displacement_order=-1)))
    assert broken.rr_bpm is None and "body motion" in broken.reason
