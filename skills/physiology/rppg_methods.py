"""Classical rPPG projections: RGB skin traces in, one pulse signal per trace out.

All three methods take traces shaped ``(patches, samples, 3)`` in RGB order, sampled uniformly at
``fs`` Hz, and return ``(patches, samples)`` pulse signals (unfiltered; the caller band-passes). They need
no model, which is why the issue asks for them: POS (Wang et al. 2017) and CHROM (de Haan & Jeanne 2013)
cancel the intensity and specular changes that dominate the raw colour, GREEN (Verkruysse et al. 2008) is
the simplest baseline.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy import signal

PulseMethod = Callable[[np.ndarray, float], np.ndarray]

#: Projection window for POS/CHROM: long enough for one beat at 42 BPM, short enough to follow lighting.
PROJECTION_WINDOW_S = 1.6


def _normalised(rgb: np.ndarray) -> np.ndarray:
    """Divide each channel by its temporal mean so skin tone and light level drop out (Cn = C / mu)."""
    mean = rgb.mean(axis=1, keepdims=True)
    return rgb / np.maximum(mean, 1e-9)


def _overlap_add(rgb: np.ndarray, fs: float, project: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Apply ``project`` to Hann-weighted sliding windows and overlap-add, as POS and CHROM prescribe.

    Short windows let the projection adapt to changing light; the Hann taper with 50 % overlap sums to a
    constant, so the stitched signal has no window-rate ripple.
    """
    n = rgb.shape[1]
    length = max(int(round(PROJECTION_WINDOW_S * fs)), 4)
    length += length % 2
    if n <= length:
        return project(_normalised(rgb))
    step = length // 2
    taper = signal.windows.hann(length, sym=False)
    out = np.zeros(rgb.shape[:2])
    starts = list(range(0, n - length + 1, step))
    if starts[-1] != n - length:
        starts.append(n - length)
    weight = np.zeros(n)
    for start in starts:
        chunk = project(_normalised(rgb[:, start : start + length]))
        chunk = chunk - chunk.mean(axis=1, keepdims=True)
        out[:, start : start + length] += chunk * taper
        weight[start : start + length] += taper
    return out / np.maximum(weight, 1e-9)


def _pos_project(cn: np.ndarray) -> np.ndarray:
    """POS: project onto the plane orthogonal to skin tone, then alpha-tune the two axes."""
    r, g, b = cn[..., 0], cn[..., 1], cn[..., 2]
    s1 = g - b
    s2 = g + b - 2.0 * r
    alpha = s1.std(axis=1, keepdims=True) / np.maximum(s2.std(axis=1, keepdims=True), 1e-12)
    return s1 + alpha * s2


def _chrom_project(cn: np.ndarray) -> np.ndarray:
    """CHROM: two chrominance signals with the white-light specular component cancelled, alpha-tuned."""
    r, g, b = cn[..., 0], cn[..., 1], cn[..., 2]
    x = 3.0 * r - 2.0 * g
    y = 1.5 * r + g - 1.5 * b
    x = x - x.mean(axis=1, keepdims=True)
    y = y - y.mean(axis=1, keepdims=True)
    alpha = x.std(axis=1, keepdims=True) / np.maximum(y.std(axis=1, keepdims=True), 1e-12)
    return x - alpha * y


def pos(rgb: np.ndarray, fs: float) -> np.ndarray:
    """Plane-orthogonal-to-skin pulse signal (the default: best of the classical methods on PURE/UBFC)."""
    return _overlap_add(rgb, fs, _pos_project)


def chrom(rgb: np.ndarray, fs: float) -> np.ndarray:
    """Chrominance-based pulse signal."""
    return _overlap_add(rgb, fs, _chrom_project)


def green(rgb: np.ndarray, fs: float) -> np.ndarray:
    """Green-channel pulse signal (blood absorbs green most), negated so systole points up."""
    del fs  # GREEN needs no window; the signature matches the other methods.
    return -(_normalised(rgb)[..., 1] - 1.0)


METHODS: dict[str, PulseMethod] = {"pos": pos, "chrom": chrom, "green": green}
