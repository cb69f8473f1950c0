"""What the rigid fit leaves of a rocking body, removed by where the body is (issue 27).

Why: on a body that rocks, the per-bin rigid fit (``body_layer``) leaves residuals that are not random. Flow
artefacts at the moving body's edges, the floor it covers and uncovers and the texture's aliasing depend on
WHERE the body is, its displacement X(t) (the integral of the fitted translation), not on the breath. A cell's
artefact is then g(X(t)) for some smooth g, and in the velocity domain d/dt g(X(t)): for a polynomial g, the
span of X'(t) X(t)^k, k = 0..K. That span holds every harmonic of the rocking and its waxing and wandering,
whatever its frequency, in K + 1 columns. A breath at a rate apart from the rocking's is nearly orthogonal to
it over a window, so projecting every cell's signal off the span keeps the breath and removes the rocking's
traces.

Only the displacement along the rocking (the translation's principal axis) spans the basis. The breath moves
the body layer too, by the chest's share of it: a lift across the rocking and a turn of an off-centre chest
about the layer's centroid. Those components are mostly breath when the body rocks sideways, and projecting
off them removes it (dev clips within ±3 and wrong answers: with both 37 of 96 and 6; with the turn alone
45 and 2; along the rocking alone 48 and 1).

The columns are not band-limited (X drifts, so X' X^k has slow content): a least-squares fit would trade
in-band residue for slow leakage that then outvotes the breath. So the slow cosines below the breathing band
(as many as the window holds under ``slow_hz``) are in the span too; nothing in the band is.
"""

from __future__ import annotations

import numpy as np


def displacement_basis(times: np.ndarray, rigid: np.ndarray, bin_s: float, order: int, slow_hz: float) -> np.ndarray:
    """The velocity-domain basis (T, columns) of the body's position-borne motion over kept bins.

    ``times`` (T,) the kept bins' centres in order, ``rigid`` (T, 3) the fitted translation (x, y, px/s) and
    rotation rate there (unused: see the module's docstring). Columns: the slow cosines (a constant and those
    of frequency below ``slow_hz`` over the window), and X' (X / spread)^k for k = 0..order, X the displacement
    along the translation's principal axis, centred and scaled to unit spread so the powers stay well
    conditioned.
    """
    displacement = (np.cumsum(rigid[:, :2], axis=0) - 0.5 * rigid[:, :2]) * bin_s  # at the bins' centres
    displacement -= displacement.mean(axis=0)
    _, _, axes = np.linalg.svd(displacement, full_matrices=False)
    along = displacement @ axes[0]
    rate = rigid[:, :2] @ axes[0]
    span = float(times[-1] - times[0]) + bin_s
    u = (times - times[0] + 0.5 * bin_s) / span
    n_slow = int(2.0 * span * slow_hz)  # cos(pi m u) has frequency m / (2 span)
    columns = [np.cos(np.pi * m * u) for m in range(n_slow + 1)]
    z = along / max(float(along.std()), 1e-12)
    columns.extend(rate * z ** k for k in range(order + 1))
    return np.column_stack(columns)


def project_off_displacement(times: np.ndarray, values: np.ndarray, rigid: np.ndarray, bin_s: float, order: int,
                             slow_hz: float) -> np.ndarray:
    """Cells' signals (T, cells, 2; NaN = removed bin) with their least-squares part in the span of
    ``displacement_basis`` removed, over the kept bins (NaN bins stay NaN). ``rigid`` (T, 3) as fitted.

    All NaN when the window is too short for the basis (at least twice as many kept bins as columns).
    """
    kept = ~np.isnan(values).any(axis=(1, 2)) & ~np.isnan(rigid).any(axis=1)
    out = np.full(values.shape, np.nan, np.float32)
    if kept.sum() < 10:
        return out
    basis = displacement_basis(times[kept], rigid[kept].astype(np.float64), bin_s, order, slow_hz)
    if 2 * basis.shape[1] > kept.sum():
        return out
    basis = basis / np.maximum(np.linalg.norm(basis, axis=0), 1e-12)
    u, s, _ = np.linalg.svd(basis, full_matrices=False)
    span = u[:, s > 1e-8 * s.max()].astype(np.float32)  # orthonormal; a degenerate column adds nothing
    signals = values[kept].reshape(int(kept.sum()), -1).astype(np.float32)  # one float32 copy: memory
    signals -= span @ (span.T @ signals)
    out[kept] = signals.reshape((-1,) + values.shape[1:])
    return out
