"""The body's rigid motion, fitted where it lives: on the body layer, never on the static floor (issue 27).

A casualty who rocks or sways moves the whole torso rigidly (a translation and a small rotation) over a
static background; the breath is a non-rigid motion of the chest inside that layer. Subtracting one common
motion from every cell (the median) makes the floor cells carry minus the rocking and vote for it. Here:

1. the camera's own shake is what the stillest cells share (``reference_share`` of the cells with the least
   motion energy, which is the floor, or the body's edges on a close-up) and is removed from every cell;
2. the body layer is the cells whose remaining motion energy is a real share of the strongest cells';
3. per time bin, a rigid motion (translation + rotation about the layer's centroid) is fitted to the body
   cells alone; what it does not explain is their breathing residual. Background cells neither vote nor
   get the rigid motion subtracted.

The per-rate energies let the estimator ask whether a rate is the body's rigid, sideways motion (rocking) or
a motion inside it (breathing), and vote again on the residual.

A rigid fit alone cannot tell them apart when the breath is what moves the layer: a still chest's layer is
the chest itself (the still head, hips and legs are not in it), a Gaussian lift over its own cells is about
nine tenths a uniform translation, and it is sideways when the camera is turned. What tells them apart is
whether the motion is shared by the layer's far parts. Under any rigid motion the mean motion of the layer's
outer half (by Mahalanobis radius about its centroid) is its inner half's: a translation is the same
everywhere, a rotation about the centroid averages out over a centred ring, and one about a pivot elsewhere
is a translation plus that. A breath is concentrated in the middle or swells, and the outer half's mean
motion is a fraction of the inner half's. Dev, 16 clips a family: still and tilted chests at their rate
0.03-0.60 (the tilted ones the rigid fit took for rocking 0.43-0.54); the rocking, rolling, hips, swaying
camera and shift rates it caught 0.59-0.92.

The same model separates a breath from the rocking at nearly its rate, where no band mask can: what the rigid
fit leaves of the body's own motion (flow errors at its moving edges, the floor covered and uncovered) is in
the layer's outer half, a breath in its inner half. ``BodyMotion.concentration`` is the residual's mean power
per inner cell over per outer cell at a rate (dev, the residual's winner inside the rocking's band: a breath
1.19-4.33, the rocking's own leftover 0.04-0.77; pure flow noise about 1).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from skills.physiology.breathing_spectrum import SpectralSums, noise_floor
from skills.physiology.displacement_basis import project_off_displacement


@dataclass(frozen=True)
class BodyLayerParams:
    """``reference_share``: share of cells, the stillest, whose median motion is the camera's shake.
    ``body_energy_ratio``: a body cell's motion energy is at least this share of the 90th-percentile cell's.
    ``rigid_share`` / ``sideways_share``: a rate is the body's own motion when the rigid fit explains at least
    ``rigid_share`` of the body layer's energy at it and at least ``sideways_share`` of the rigid translation
    there is horizontal (breathing lifts the chest; rocking and sway are side to side).
    ``max_residual_rigid_share``: without the projection (``displacement_order`` < 0), a rate voted on the
    residual is breathing only when the rigid fit explains at most this share of the body layer's energy at it.
    ``displacement_order``: K of the displacement basis X' X^k, k = 0..K, the residual is projected off
    (``displacement_basis``; 2-4 give the same dev figures); negative: no projection.
    ``max_intermodulation_ratio``: a residual peak is withheld when the voters' spectrum at the rocking's rate
    minus or plus it is at least this share of its own (either can be the breath).
    ``min_shared``: a rate is the body's own motion (and its rigid fit sway) only when the mean motion of the
    layer's outer half is at least this share (amplitude) of its inner half's there: rigid motion is shared by
    the far parts of the layer, a breath is concentrated in the middle.
    ``min_concentration``: a residual rate inside the band the body's rigid motion occupies is still a breath
    when the residual's mean power per cell of the layer's inner half is at least this multiple of its outer
    half's there (``BodyMotion.concentration``): a breath is concentrated in the middle, what the rigid fit
    leaves of the body's own motion lives at its moving edges.
    """

    reference_share: float = 0.3
    body_energy_ratio: float = 0.15
    min_body_cells: int = 6
    rigid_share: float = 0.6
    sideways_share: float = 0.5
    max_residual_rigid_share: float = 0.3
    displacement_order: int = 3
    max_intermodulation_ratio: float = 0.7
    min_shared: float = 0.55
    min_concentration: float = 1.0


@dataclass(frozen=True)
class RateMotion:
    """How the body layer moves at one rate: rigid share of its energy, the horizontal share of the rigid, and
    how much of the inner half's mean motion the outer half shares (amplitude ratio)."""

    rigid_share: float
    sideways_share: float
    shared: float

    def is_body_motion(self, params: BodyLayerParams) -> bool:
        """Whether this rate is the body's rigid sideways motion, shared by its far parts, rather than breathing."""
        return (self.rigid_share >= params.rigid_share and self.sideways_share >= params.sideways_share
                and self.shared >= params.min_shared)


@dataclass(frozen=True)
class BodyMotion:
    """The separation of one window: which cells are body, the rigid and residual energies per rate."""

    body: np.ndarray  # bool per cell
    rigid_energy: np.ndarray  # (freqs,) energy the rigid fit explains over the body cells
    sideways_energy: np.ndarray  # (freqs,) its horizontal-translation part
    residual_explained: np.ndarray  # (body cells, freqs) explained variance of each body cell's residual
    residual_variance: np.ndarray  # (body cells,)
    residual: np.ndarray  # (T, body cells, 2) residual velocities, NaN where removed
    vertical_energy: np.ndarray  # (freqs,) the rigid fit's vertical-translation part (what a breath lifts)
    rigid: np.ndarray  # (T, 3) the fitted translation (px/s) and rotation rate (rad/s), NaN where removed
    inner_energy: np.ndarray  # (freqs,) energy of the mean motion of the layer's inner half (by radius)
    outer_energy: np.ndarray  # (freqs,) energy of the mean motion of its outer half
    inner: np.ndarray  # bool per body cell: the layer's inner half by Mahalanobis radius (``inner_half``)

    def shares(self) -> tuple[np.ndarray, np.ndarray]:
        """Per trial rate: the rigid fit's share of the body layer's energy, and the horizontal share of the rigid."""
        residual = self.residual_explained.sum(axis=0)
        rigid_share = self.rigid_energy / np.maximum(self.rigid_energy + residual, 1e-12)
        return rigid_share, self.sideways_energy / np.maximum(self.rigid_energy, 1e-12)

    def shared(self) -> np.ndarray:
        """Per trial rate: the amplitude of the layer's outer half's mean motion over its inner half's; about 1
        for any rigid motion, a fraction for a breath concentrated in the middle of the layer."""
        return np.sqrt(self.outer_energy / np.maximum(self.inner_energy, 1e-12))

    def concentration(self, j: int) -> float:
        """At trial rate index ``j``: the residual's mean power per cell over the layer's inner half, over its
        outer half's. Above 1 where the residual is a breath concentrated in the middle of the layer; below
        where it is what the rigid fit leaves at the moving body's edges (the floor covered and uncovered)."""
        inner = float(self.residual_explained[self.inner, j].mean()) if self.inner.any() else 0.0
        outer = float(self.residual_explained[~self.inner, j].mean()) if (~self.inner).any() else 0.0
        return inner / max(outer, 1e-12)

    def noise_relative_concentration(self, j: int) -> float:
        """``concentration`` at ``j`` over the same inner/outer ratio of the cells' noise (``noise_floor``, each
        cell's median over the rates): above 1 where the residual at the rate is more central than the layer's
        noise, below where it is more edge-borne.

        Why: flow noise is not spread evenly over the layer. A plain or dark shirt gives its middle little to
        track, so its cells' flow is noisier than the textured edges' against the floor (dev ``hardrock``: the
        noise's own inner/outer ratio 1.5-2.5 over the band), and a rocking's leftover at the moving edges then
        reads as concentrated (1.3) though it is edge-heavy for that layer (0.77)."""
        if not self.inner.any() or self.inner.all():
            return 0.0
        return self.concentration(j) / max(self.noise_concentration, 1e-12)

    @cached_property
    def noise_concentration(self) -> float:
        """The cells' noise floors (``noise_floor``) over the layer's inner half, mean over the outer half's: one
        number per window, whatever rate is asked about."""
        floor = noise_floor(self.residual_explained)
        return float(floor[self.inner].mean()) / max(float(floor[~self.inner].mean()), 1e-12)

    def body_rates(self, params: BodyLayerParams) -> np.ndarray:
        """Bool per trial rate: the rates at which the body layer's motion is its own rigid sideways motion."""
        rigid_share, sideways = self.shares()
        return (rigid_share >= params.rigid_share) & (sideways >= params.sideways_share) & \
            (self.shared() >= params.min_shared)

    def at(self, j: int) -> RateMotion:
        """The layer's motion at trial rate index ``j``."""
        rigid_share, sideways = self.shares()
        return RateMotion(float(rigid_share[j]), float(sideways[j]), float(self.shared()[j]))

    def sway_share(self, params: BodyLayerParams) -> np.ndarray:
        """Per trial rate: the share of the body layer's energy that is rigid motion other than a vertical lift,
        where the layer's far parts share it (none where its motion is concentrated in the middle).

        Sideways translation and rotation are how a body rocks or sways; a breath lifts the chest and swells it
        (vertical translation and a non-rigid residual). A rate where sway dominates is not separable breathing.
        The lift is vertical only with the camera upright: a concentrated motion is a breath's lift whatever
        its direction in the image.
        """
        residual = self.residual_explained.sum(axis=0)
        sway = np.maximum(self.rigid_energy - self.vertical_energy, 0.0)
        sway = np.where(self.shared() >= params.min_shared, sway, 0.0)
        return sway / np.maximum(self.rigid_energy + residual, 1e-12)

    def without_displacement(self, times: np.ndarray, omega: np.ndarray, bin_s: float,
                             order: int) -> "BodyMotion":
        """This separation with the residual projected off what the body's displacement explains
        (``displacement_basis``, slow cosines below the lowest trial rate): the traces a rocking body's position
        leaves in the flow, not the breath."""
        residual = project_off_displacement(times, self.residual, self.rigid, bin_s, order, slow_hz(omega))
        kept = ~np.isnan(residual).any(axis=(1, 2))
        explained, variance = residual_spectra(times[kept], residual[kept], omega)
        return replace(self, residual=residual, residual_explained=explained, residual_variance=variance)


def slow_hz(omega: np.ndarray) -> float:
    """The frequency below the trial rates ``omega`` (rad/s) under which the projection removes everything."""
    return float(omega.min()) / (2 * np.pi)


def residual_spectra(times: np.ndarray, residual: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per body cell (both components summed): explained variance per trial rate and total variance of the
    residual (T kept bins, cells, 2) at ``times``."""
    sums = SpectralSums(omega, 2 * residual.shape[1])
    sums.add(times, np.asarray(residual, np.float64).reshape(len(times), -1))
    explained, variance = sums.power()
    return explained[0::2] + explained[1::2], variance[0::2] + variance[1::2]


def separate_body_motion(times: np.ndarray, velocities: np.ndarray, cell_xy: np.ndarray, omega: np.ndarray,
                         params: BodyLayerParams) -> BodyMotion | None:
    """Split the cells' velocities (T, cells, 2; NaN = removed bin) into rigid body motion and residual.

    ``cell_xy`` (cells, 2) are the cell centres in pixels. None when too few bins or body cells remain.
    """
    kept = ~np.isnan(velocities).any(axis=(1, 2))
    if kept.sum() < 10:
        return None
    v = velocities[kept]
    t = times[kept]
    energy = np.var(v, axis=0).sum(axis=1)
    reference = energy <= np.quantile(energy, params.reference_share)
    v = v - np.median(v[:, reference], axis=1, keepdims=True)  # the camera's shake
    energy = np.var(v, axis=0).sum(axis=1)
    body = energy >= params.body_energy_ratio * np.quantile(energy, 0.9)
    if body.sum() < params.min_body_cells:
        return None
    vb = v[:, body]
    r = cell_xy[body] - cell_xy[body].mean(axis=0)
    perp = np.stack([-r[:, 1], r[:, 0]], axis=1)  # velocity of a unit rotation at each cell
    trans = vb.mean(axis=1)  # (T, 2): least squares translation (the rotation term sums to zero)
    rot = np.einsum("tcd,cd->t", vb, perp) / max(float((perp ** 2).sum()), 1e-12)
    rigid = trans[:, None, :] + rot[:, None, None] * perp[None]
    residual = vb - rigid
    inner = inner_half(r)
    params_sums = SpectralSums(omega, 7)
    params_sums.add(t, np.column_stack([trans, rot, vb[:, inner].mean(axis=1), vb[:, ~inner].mean(axis=1)]))
    explained, _ = params_sums.power()
    n_body = int(body.sum())
    rigid_energy = n_body * (explained[0] + explained[1]) + float((perp ** 2).sum()) * explained[2]
    full = np.full((len(times), n_body, 2), np.nan, np.float32)
    full[kept] = residual
    res_explained, res_var = residual_spectra(t, residual, omega)
    fitted = np.full((len(times), 3), np.nan)
    fitted[kept] = np.column_stack([trans, rot])
    return BodyMotion(body, rigid_energy, n_body * explained[0], res_explained, res_var, full, n_body * explained[1],
                      fitted, explained[3] + explained[4], explained[5] + explained[6], inner)


def inner_half(r: np.ndarray) -> np.ndarray:
    """Bool per cell: the half of the cells at offsets ``r`` (cells, 2) from their centroid nearest it in
    Mahalanobis radius (the layer's own elongation and orientation, so its far parts are its ends and sides)."""
    cov = r.T @ r / max(len(r), 1)
    radius = np.einsum("cd,de,ce->c", r, np.linalg.pinv(cov), r)
    inner = np.zeros(len(r), bool)
    inner[np.argsort(radius, kind="stable")[:len(r) // 2]] = True
    return inner
