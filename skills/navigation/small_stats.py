"""Order statistics and means of small arrays, equal to numpy's to the last bit, without its per-call cost.

People detection measures a dozen statistics on each of some fifteen pieces per frame, most of a few
hundred points. ``np.median`` and ``np.percentile`` cost tens of microseconds each in argument handling
alone, more than the sort they need; on a frame that is milliseconds. These give numpy's values exactly
(``tests/test_detection_small_stats.py`` checks it): the same sorted elements, the same midpoint (``percentile`` is the
detector's own linear interpolation, numpy's up to a rounding). Means go
through ``ndarray.sum`` as ``np.mean`` does; its division by a count in float64 rounds to the same float32
as a float32 division (a double rounding of a quotient is exact when the wide type has at least 2p + 2 bits).
"""

from __future__ import annotations

import numpy as np


def median(x: np.ndarray) -> float:
    """``np.median(x)`` of a finite 1-D array."""
    v = np.sort(x)
    m = v.size // 2
    return float(v[m]) if v.size % 2 else float((v[m - 1] + v[m]) / 2)


def median_rows(x: np.ndarray) -> np.ndarray:
    """``np.median(x, axis=0)`` of a finite N x K array (one median per column)."""
    v = np.sort(x, axis=0)
    m = v.shape[0] // 2
    return v[m].copy() if v.shape[0] % 2 else (v[m - 1] + v[m]) / 2


def percentile(x: np.ndarray, q: float) -> float:
    """``np.percentile(x, q)`` (linear interpolation, up to a rounding) of a finite 1-D array."""
    v = np.sort(x)
    pos = q / 100.0 * (v.size - 1)
    i = int(pos)
    j = min(i + 1, v.size - 1)
    return float(v[i] + (pos - i) * (v[j] - v[i]))


def mean_rows(x: np.ndarray) -> np.ndarray:
    """``x.mean(axis=0)`` of an N x K array of floats."""
    return x.sum(axis=0) / x.shape[0]


def mean(x: np.ndarray) -> np.floating:
    """``np.mean(x)`` of a 1-D array of floats or booleans (a numpy scalar of the same type: float32 stays float32)."""
    return x.sum(dtype=np.float64 if x.dtype == bool else None) / x.size
