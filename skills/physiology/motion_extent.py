"""How much of the scene moves at the voted rate: a breath moves the chest, rocking moves the body (issue 27).

Why: rocking is not always a rigid sideways motion of the image. When the camera is turned about its axis
(the body lies any way in the image) a rocking across the body may be vertical in the image, where the body
layer takes it for the breath's lift; a torso rolling about its long axis is foreshortened and its shading
changes; a swaying camera moves the near body more than the far floor. Each leaves motion at the rocking rate
that votes like breathing and that a translation and rotation of the body layer does not explain. What they
share, whatever the direction or the model of the motion, is its extent: at the rocking rate the whole body
(or the whole frame) moves, while at a breathing rate only the chest does and the floor, the legs and the far
side of the body are still.

So, at the voted rate, every cell's complex amplitude (u and v) is fitted to the decimated cell store (a
sinusoid per signal, clipped so a shift's few fast bins do not leak into it), and the moving share is the
share of cells whose energy at the rate is at least ``level`` of the strongest few cells' (the 98th
percentile): about a tenth of the cells for a breathing chest, a third or more for a rocking body or scene.
No direction, segmentation or motion model is assumed.
"""

from __future__ import annotations

import numpy as np


def rate_pattern(times: np.ndarray, velocities: np.ndarray, freq_hz: float) -> np.ndarray:
    """Each cell's complex amplitude (cells, 2) at ``freq_hz`` from velocities (T, cells, 2; NaN = removed bin).

    A least-squares sinusoid per signal on the kept bins, after clipping each signal at 4 robust standard
    deviations (a shift's few fast bins are broadband and would otherwise be "at the rate" everywhere).
    """
    kept = ~np.isnan(velocities).any(axis=(1, 2))
    if kept.sum() < 4:
        return np.zeros(velocities.shape[1:], complex)
    t = times[kept]
    v = velocities[kept].astype(np.float64)
    med = np.median(v, axis=0)
    bound = 4.0 * 1.4826 * np.median(np.abs(v - med), axis=0)
    v = np.clip(v, med - bound, med + bound)
    v = v - v.mean(axis=0)
    arg = 2 * np.pi * freq_hz * t
    basis = np.column_stack([np.cos(arg), np.sin(arg)])
    basis -= basis.mean(axis=0)
    coef, *_ = np.linalg.lstsq(basis, v.reshape(len(t), -1), rcond=None)  # (2, cells * 2)
    return (coef[0] - 1j * coef[1]).reshape(velocities.shape[1], 2)


def moving_share(pattern: np.ndarray, *, level: float = 0.5, reference: float = 98.0) -> float:
    """Share of cells whose energy in ``pattern`` (cells, 2) is at least ``level`` x its ``reference`` percentile."""
    if not 0.0 < level <= 1.0:
        raise ValueError(f"level must be in (0, 1], got {level}")
    energy = (np.abs(pattern) ** 2).sum(axis=1)
    top = float(np.percentile(energy, reference))
    if top <= 0.0:
        return 0.0
    return float(np.mean(energy >= level * top))
