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
A breath that fills a close-up moves half the cells too, but it swells: the share of the moving cells' energy
that one isotropic expansion explains discounts the extent (the simulator's chest close-ups: about 0.05;
rocking, vertical in the image or not: under 0.015). No direction or segmentation is assumed.
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class RateExtent:
    """How the scene moves at one rate: the share of cells that move, and how much of their motion is a swelling.

    ``share``: cells whose energy at the rate is at least ``level`` x the strongest few cells' (98th
    percentile). ``expansion``: the share of those cells' energy that one isotropic expansion about their
    centroid explains (complex: any phase). A breath that fills a close-up swells; a body, a roll of it or a
    camera that sways carries a large area along together.
    """

    share: float
    expansion: float

    def sway_share(self, expansion_scale: float) -> float:
        """The moving share discounted by the swelling: ``share`` x (1 - expansion / ``expansion_scale``), >= 0."""
        return self.share * float(np.clip(1.0 - self.expansion / expansion_scale, 0.0, 1.0))


def rate_extent(pattern: np.ndarray, cell_xy: np.ndarray, *, level: float = 0.5,
                reference: float = 98.0) -> RateExtent:
    """The extent of ``pattern`` (cells, 2 complex amplitudes at a rate) over cells at ``cell_xy`` (cells, 2)."""
    if not 0.0 < level <= 1.0:
        raise ValueError(f"level must be in (0, 1], got {level}")
    energy = (np.abs(pattern) ** 2).sum(axis=1)
    top = float(np.percentile(energy, reference))
    if top <= 0.0:
        return RateExtent(0.0, 0.0)
    moving = energy >= level * top
    z, xy = pattern[moving], cell_xy[moving]
    r = xy - xy.mean(axis=0)
    spread = float((r ** 2).sum())
    total = float(energy[moving].sum())
    if spread <= 0.0 or total <= 0.0:
        return RateExtent(float(moving.mean()), 0.0)
    gain = complex(((z - z.mean(axis=0)) * r).sum()) / spread  # z ~ mean + gain * r: the swelling's amplitude
    return RateExtent(float(moving.mean()), float(abs(gain) ** 2 * spread / total))
