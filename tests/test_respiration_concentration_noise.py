"""``BodyMotion.noise_relative_concentration``: the concentration judged against the layer's own noise (resp18, dev ``hardrock``).

A plain or dark shirt gives the middle of the body layer little to track, so its flow noise is stronger than
at the textured edges; a rocking's leftover at the edges must still read as edge-heavy (below 1), a breath in
the middle as concentrated (above 1), and noise alone about 1, whatever the noise's own inner/outer ratio.
"""

from __future__ import annotations

import numpy as np
import pytest

from skills.physiology.body_layer import BodyMotion

RATES = 111  # 5-60 BPM at 0.5 BPM
J = 60  # the trial rate under test


def layer(inner_noise: float, inner_extra: float, outer_extra: float, seed: int = 0) -> BodyMotion:
    """A 400-cell layer whose residual periodogram is exponential noise (the inner half ``inner_noise`` times
    the outer's) plus ``inner_extra`` / ``outer_extra`` per cell at rate ``J``."""
    rng = np.random.default_rng(seed)
    inner = np.zeros(400, bool)
    inner[:200] = True
    explained = rng.exponential(1.0, (400, RATES)) * np.where(inner, inner_noise, 1.0)[:, None]
    explained[inner, J] += inner_extra
    explained[~inner, J] += outer_extra
    zeros = np.zeros(RATES)
    return BodyMotion(body=np.ones(400, bool), rigid_energy=zeros, sideways_energy=zeros,
                      residual_explained=explained, residual_variance=explained.sum(axis=1),
                      residual=np.zeros((10, 400, 2), np.float32), vertical_energy=zeros,
                      rigid=np.zeros((10, 3)), inner_energy=zeros, outer_energy=zeros, inner=inner)


def test_edge_leftover_on_a_noisy_middle_reads_edge_heavy_and_a_breath_concentrated() -> None:
    # expected values from the means (noise 2 per inner cell, 1 per outer, the noise's own ratio 2); the seeded
    # draw's sampling error over 200 cells a half is ~7 % of each mean, so the figures below are the draw's
    # the rocking's leftover, 3 per outer cell: 2 / 4 / 2 = 0.25 (the draw 0.21)
    assert layer(2.0, 0.0, 3.0).noise_relative_concentration(J) == pytest.approx(0.21, abs=0.03)
    # a smaller leftover, 0.5 per outer cell: "concentrated" by the raw ratio (2 / 1.5, min_concentration 1),
    # edge-heavy against the layer's own noise: 0.67 (the draw 0.55)
    small = layer(2.0, 0.0, 0.5)
    assert small.concentration(J) > 1.0 and small.noise_relative_concentration(J) == pytest.approx(0.55, abs=0.05)
    # a breath in the middle, 8 per inner cell, stays concentrated: 10 / 1 / 2 = 5 (the draw 4.7)
    assert layer(2.0, 8.0, 0.0).noise_relative_concentration(J) == pytest.approx(4.7, abs=0.3)
    for seed in range(3):  # noise alone: about 1 (the draws 0.81, 0.81, 1.00), though its raw ratio is about 2
        noise = layer(2.0, 0.0, 0.0, seed)
        assert noise.concentration(J) > 1.5 and noise.noise_relative_concentration(J) == pytest.approx(0.9, abs=0.15)
