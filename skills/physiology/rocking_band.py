"""Which rates of the projected residual cannot be told from the body's own motion (issue 27).

Why: projecting the body cells' residual off the body's displacement (``displacement_basis``) removes what a
rocking body's position leaves in the flow, but not everything near the rocking: a breath inside the band
the rocking occupies is partly removed with it, a non-rigid sway (a roll, a turn at the hips) leaves harmonics no
rigid displacement spans, and a breath seen through a moving view is modulated by it, leaving sidebands at
the rocking's rate minus and plus the breath's. These are the rates where the residual's vote is not evidence
of breathing, unless the residual there is concentrated where a breath is (``BodyMotion.concentration``).
"""

from __future__ import annotations

import numpy as np

HARMONICS = (0.5, 1.0, 2.0, 3.0, 4.0)


def rocking_band(freqs: np.ndarray, rigid_energy: np.ndarray, kept_s: float) -> np.ndarray:
    """Bool per trial rate (``freqs``, BPM): the band the body's rigid motion occupies and its harmonics.

    The band is the contiguous rates around the rigid fit's peak with at least half the peak's energy (its
    half-power width: wandering frequency included, the periodogram's sidelobes not), widened by the
    window's resolution (60 / kept_s BPM) on each side; its subharmonic and harmonics scale with it.
    """
    peak = int(np.argmax(rigid_energy))
    half = rigid_energy >= 0.5 * rigid_energy[peak]
    lo = hi = peak
    while lo > 0 and half[lo - 1]:
        lo -= 1
    while hi < len(freqs) - 1 and half[hi + 1]:
        hi += 1
    resolution = 60.0 / max(kept_s, 1e-6)
    out = np.zeros(len(freqs), bool)
    for k in HARMONICS:
        out |= (freqs >= k * (freqs[lo] - resolution)) & (freqs <= k * (freqs[hi] + resolution))
    return out


def is_flank(spectrum: np.ndarray, j: int) -> bool:
    """Whether rate index ``j`` of the voters' unmasked spectrum rises towards a neighbour: the vote's peak is
    then the flank of the masked band, not a breath of its own."""
    return bool(spectrum[j] < max(spectrum[max(j - 1, 0)], spectrum[min(j + 1, len(spectrum) - 1)]))


def intermodulation_ratio(freqs: np.ndarray, spectrum: np.ndarray, j: int, rock_bpm: float, kept_s: float) -> float:
    """The voters' spectrum at the rocking's rate minus or plus rate ``j`` (the strongest within the resolution,
    apart from ``j`` itself) over its value at ``j``: near 1, the two are a breath and its sideband and either
    can be the breath."""
    resolution = 60.0 / max(kept_s, 1e-6)
    rate = float(freqs[j])
    ratio = 0.0
    for partner in (abs(rock_bpm - rate), rock_bpm + rate):
        near = (np.abs(freqs - partner) <= resolution) & (np.abs(freqs - rate) > resolution)
        if near.any():
            ratio = max(ratio, float(spectrum[near].max()) / max(float(spectrum[j]), 1e-12))
    return ratio
