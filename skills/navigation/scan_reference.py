"""What one scan's own ground says about the sensor (or renderer) that drew it: reflectivity texture and range noise.

A piece's reflectivity and surface roughness in absolute units say as much about the sensor as about the
piece: one renderer's reflectivity runs 20 % higher than another's, one textures each return by 6 %, another
by 10 %, one's range noise is twice another's. Left one generator out, trees fitted on absolute values misjudge
the held-out renderer's bodies wholesale (``bench/detection_fit.py --by-generator``). The ground is in every
scan and is one surface, so it measures each of these on the scan itself:

- ``texture``: the robust standard deviation of one return's log reflectivity about its neighbour's on the same
  ground ring (the pixel-to-pixel texture a flat single-material surface shows, ``median |d| / (0.6745 sqrt 2)``);
- ``noise_scale``: the range noise as a multiple of the nominal ``NOMINAL_NOISE_M + NOMINAL_NOISE_PER_M * range``:
  along a ground ring the range is smooth (the second difference of a plane's range over one column step is
  under 0.1 mm out to 20 m), so the second difference of neighbouring returns is noise, of standard deviation
  ``sqrt 6`` times one return's.

Medians throughout, so pebbles, tufts and the edges of pieces standing on the ground do not move them.
A piece's reflectivity level against the ground's was tried and left out: it says as much about the ground's
material (soil, asphalt, grass) as about the piece, and left one generator out the trees did as well without it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NOMINAL_NOISE_M = 0.01  # the range noise the shape features assumed before they measured it (metres)
NOMINAL_NOISE_PER_M = 0.0015  # its growth with range (metres per metre)
GROUND_BAND_M = 0.05  # a return this close to the fitted ground plane is ground
MIN_GROUND = 200  # fewer ground triples than this: the scan says too little, nominal values are used
MAX_SAMPLES = 20_000  # the medians are taken over at most this many ground returns


@dataclass(frozen=True)
class ScanReference:
    """The scan's own scales (see the module docstring); ``measured`` is False where the nominal ones stand."""

    texture: float = 0.1
    noise_scale: float = 1.0
    measured: bool = False

    def noise_m(self, range_m: float) -> float:
        """The scan's range noise (one return's standard deviation, metres) at ``range_m``."""
        return self.noise_scale * (NOMINAL_NOISE_M + NOMINAL_NOISE_PER_M * range_m)


NOMINAL = ScanReference()


def scan_reference(range_m: np.ndarray, reflectivity: np.ndarray, height: np.ndarray, valid: np.ndarray,
                   row_stride: int = 2) -> ScanReference:
    """The texture of ``reflectivity`` and the range noise, measured on the ground returns of one H x W
    scan (``height`` above the fitted ground plane, ``valid`` the returns in range); every ``row_stride``-th beam
    is enough. NOMINAL where fewer than ``MIN_GROUND`` ground triples are seen."""
    rows = slice(None, None, row_stride)
    r = range_m[rows]
    ground = valid[rows] & (np.abs(height[rows]) < GROUND_BAND_M)
    triple = ground[:, :-2] & ground[:, 1:-1] & ground[:, 2:]
    n = int(np.count_nonzero(triple))
    if n < MIN_GROUND:
        return NOMINAL
    step = max(1, n // MAX_SAMPLES)
    lr = np.log(np.maximum(reflectivity[rows], 1.0))
    mid = np.flatnonzero(triple)[::step]
    width = r.shape[1] - 2
    i, j = np.divmod(mid, width)
    j = j + 1  # the middle return of the triple
    centre = r[i, j].astype(np.float64)
    d2 = r[i, j - 1].astype(np.float64) - 2.0 * centre + r[i, j + 1]
    noise_scale = float(np.median(np.abs(d2) / (NOMINAL_NOISE_M + NOMINAL_NOISE_PER_M * centre)) / (0.6745 * np.sqrt(6.0)))
    texture = float(np.median(np.abs(lr[i, j + 1] - lr[i, j])) / (0.6745 * np.sqrt(2.0)))
    return ScanReference(texture=max(texture, 1e-3),
                         noise_scale=max(noise_scale, 1e-3), measured=True)
