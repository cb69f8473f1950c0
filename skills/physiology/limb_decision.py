"""One decision per limb: the likelihood of its triangulated segments if intact against if a stump.

A limb's measured segments (upper U, lower D; and the other side's, when measured) are compared with what
an adult of the body's scale would have. The scale is stature: a prior from the adult population
(:data:`~skills.physiology.body_proportions.STATURE_M`) narrowed by the torso when its joints are measured.
Under "intact" the true segments are the stature times the Drillis and Contini shares, each varying between
adults by ``segment_cv`` and between one body's two sides by ``side_cv``. Under "stump" the limb keeps a
share ``l`` of a segment, ``l`` uniform from just below the joint to ``max_kept``: below the joint the lower
segment is ``l`` of its length, above it the upper one is and the lower one shrinks to the distance between
the detector's predictions of the two missing joints (``stump_sd_m``), which it puts at the stump's end
(thesis Fig. 2.11). The measurement adds each joint's covariance from its own views
(:mod:`~skills.physiology.joint_uncertainty`), propagated to the segment lengths. Every hypothesis is then a
Gaussian in the measured lengths, and the two limbs of a pair are taken together, the other side's status
marginalised out (half intact, half a stump), since both sides of one body share their true lengths.

The log-likelihood ratio (stump over intact, in nats) decides: over ``llr_amputation`` an amputation, under
minus ``llr_normal`` normal, otherwise ``not_testable``, and so too a limb whose joints lack
``min_views`` views, or whose lengths fit no hypothesis at all (a triangulation failure, not a stump).

``method="thesis"`` applies the thesis' literal ratios instead (section 2.4: a lower segment under 40 % of
the upper, or under 50 % of the other side's), for comparison.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.stats import chi2

from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.body_proportions import (
    KP, LIMBS, OTHER_SIDE, STATURE_M, STATURE_RANGE_M, TORSO_OF_STATURE, segment_shares,
)
from skills.physiology.joint_uncertainty import JointUncertainty

#: The thesis' literal checks (section 2.4), for ``method="thesis"``.
THESIS_INTRA, THESIS_LEFT_RIGHT = 0.40, 0.50
#: Stump levels the marginal likelihood sums over, and how often the lengths of the best hypothesis may fit
#: worse than they do before the limb is taken as mis-triangulated (a chi-square tail probability).
LEVELS = 12
MISFIT_P = 1e-4

LimbPair = tuple[str, str]
PAIRS: tuple[LimbPair, ...] = (("left_arm", "right_arm"), ("left_leg", "right_leg"))


@dataclass(frozen=True)
class Scale:
    """Stature (metres) as the body shows it: mean, variance, and what it rests on."""

    mean: float
    var: float
    source: str
    doubt: str | None = None


@dataclass(frozen=True)
class Segments:
    """One limb's measured (upper, lower) lengths in metres and their 2x2 measurement covariance."""

    lengths: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True)
class LimbDecision:
    """One limb's verdict, why, and the numbers behind it (``llr`` in nats, NaN when not computed)."""

    limb: str
    status: str
    reason: str
    llr: float
    upper_m: float
    lower_m: float


def _length(points: np.ndarray, joints: Sequence[JointUncertainty], a: int, b: int) -> tuple[float, np.ndarray, float]:
    """Distance between joints ``a`` and ``b``, its unit direction, and its variance from both covariances."""
    offset = points[b] - points[a]
    length = float(np.linalg.norm(offset))
    direction = offset / max(length, 1e-9)
    var = float(direction @ (joints[a].covariance + joints[b].covariance) @ direction)
    return length, direction, var


def measure(limb: str, points: np.ndarray, joints: Sequence[JointUncertainty]) -> Segments:
    """The limb's two segment lengths and their covariance (the middle joint is shared, hence correlated)."""
    root, middle, end = (KP[j] for j in LIMBS[limb])
    upper, u_dir, u_var = _length(points, joints, root, middle)
    lower, d_dir, d_var = _length(points, joints, middle, end)
    shared = -float(u_dir @ joints[middle].covariance @ d_dir)
    return Segments(np.array([upper, lower]), np.array([[u_var, shared], [shared, d_var]]))


def body_scale(points: np.ndarray, joints: Sequence[JointUncertainty], config: AmputationConfig) -> Scale:
    """Stature from the population prior, narrowed by each torso side whose joints have ``min_views`` views.

    A torso side measured well enough but implying a stature no adult has is evidence too: when every
    measured side does, the points are not one adult body (joints triangulated from views that agree by
    chance, not on one person), and ``doubt`` says so instead of letting the population prior scale them.
    """
    mean, sd = STATURE_M
    precision, weighted = 1.0 / sd**2, mean / sd**2
    used, implausible = [], []
    for side in ("left", "right"):
        a, b = KP[f"{side}_shoulder"], KP[f"{side}_hip"]
        if min(joints[a].inliers, joints[b].inliers) < config.min_views or not np.all(np.isfinite(points[[a, b]])):
            continue
        length, _, var = _length(points, joints, a, b)
        stature = length / TORSO_OF_STATURE
        if not STATURE_RANGE_M[0] <= stature <= STATURE_RANGE_M[1]:
            implausible.append(f"the {side} torso side ({length:.2f} m) implies a stature of {stature:.2f} m")
            continue
        s_var = (stature * config.segment_cv) ** 2 + var / TORSO_OF_STATURE**2
        precision, weighted = precision + 1.0 / s_var, weighted + stature / s_var
        used.append(side)
    source = f"torso ({', '.join(used)})" if used else "adult population (no torso measured)"
    doubt = None
    if implausible and not used:
        doubt = (f"not one adult body: {' and '.join(implausible)}, outside "
                 f"{STATURE_RANGE_M[0]:.2f}-{STATURE_RANGE_M[1]:.2f} m")
    return Scale(weighted / precision, 1.0 / precision, source, doubt)


def _logsumexp(values: np.ndarray) -> float:
    """log(sum(exp(values))) without overflow (scipy's costs more than this whole decision)."""
    top = float(values.max())
    return top + math.log(float(np.exp(values - top).sum()))


@functools.cache
def _misfit_bound(dof: int) -> float:
    """The Mahalanobis distance a fit exceeds with probability ``MISFIT_P``."""
    return float(chi2.ppf(1.0 - MISFIT_P, dof))


@functools.lru_cache(maxsize=8)
def _hypotheses(config: AmputationConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per hypothesis: length multipliers (H, 2), stump variance (H, 2) in m^2, log prior weight (H), and
    whether it is a stump (H). Row 0 is intact; then below the joint, then above it, at each level."""
    levels = np.linspace(0.02, config.max_kept, LEVELS)
    ones, zeros = np.ones(LEVELS), np.zeros(LEVELS)
    mult = np.vstack([[1.0, 1.0], np.column_stack([ones, levels]), np.column_stack([levels, zeros])])
    stump = config.stump_sd_m**2
    # Below the joint, where the detector puts the missing end joint is part of the level's spread; above
    # it, the two missing joints lie some ``stump_sd_m`` apart around the stump's end.
    var = np.vstack([[0.0, 0.0], np.column_stack([zeros, zeros]), np.column_stack([ones * stump, ones * stump])])
    # Intact and stump weigh half each; above, the lower "segment" is a distance: folded, twice the density.
    logw = np.concatenate([[math.log(0.5)], np.full(2 * LEVELS, math.log(0.25 / LEVELS))])
    logw[1 + LEVELS:] += math.log(2.0)
    return mult, var, logw, np.arange(1 + 2 * LEVELS) > 0


def _gaussian_terms(cov: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mahalanobis distance and log-determinant of every combination's Gaussian (C, d, d) at once, by a
    Cholesky factorisation written out over the d <= 4 columns: LAPACK's batched solve and slogdet pay a
    call per 4x4 matrix, which cost more than the rest of the decision."""
    d = cov.shape[-1]
    low = np.zeros_like(cov)
    z = np.zeros_like(residual)
    for j in range(d):
        diag = np.sqrt(cov[:, j, j] - np.einsum("ck,ck->c", low[:, j, :j], low[:, j, :j]))
        low[:, j, j] = diag
        low[:, j + 1:, j] = (cov[:, j + 1:, j] - np.einsum("cik,ck->ci", low[:, j + 1:, :j], low[:, j, :j])) / diag[:, None]
        z[:, j] = (residual[:, j] - np.einsum("ck,ck->c", low[:, j, :j], z[:, :j])) / diag
    return np.einsum("ci,ci->c", z, z), 2.0 * np.log(np.einsum("cii->ci", low)).sum(axis=1)


@functools.lru_cache(maxsize=16)
def _combinations(config: AmputationConfig, shares: tuple[float, float], k: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What every combination of the ``k`` limbs' hypotheses (C of them) expects, whatever the body: each
    measured length's share of stature (C, 2k), the products of the shares of the same true segment
    (C, 2k, 2k; zero across segments), the stumps' own variance (C, 2k) and the log prior (C)."""
    mult, stump_var, logw, _ = _hypotheses(config)
    grids = np.meshgrid(*([np.arange(len(mult))] * k), indexing="ij")
    combos = np.stack([g.ravel() for g in grids], axis=1)  # (C, k)
    flat = (mult[combos] * np.array(shares)).reshape(len(combos), 2 * k)
    pick = np.tile(np.eye(2), (1, k))  # which true segment each measured component is
    same_segment = (flat[:, :, None] * flat[:, None, :]) * (pick.T @ pick)
    return flat, same_segment, stump_var[combos].reshape(len(combos), 2 * k), logw[combos].sum(axis=1)


def _pair_loglik(limbs: Sequence[str], segments: Sequence[Segments], scale: Scale, config: AmputationConfig
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Log-likelihood of the measured limbs (one or both of a pair) under every combination of hypotheses,
    weighted by its prior: an array with one axis per limb, and each combination's Mahalanobis distance."""
    k, h = len(limbs), len(_hypotheses(config)[0])
    flat, same_segment, stump_var, prior = _combinations(config, segment_shares(limbs[0]), k)
    mean = scale.mean * flat
    # True lengths: stature times the shares, each share varying between adults (shared by both sides) and
    # between the two sides of one body.
    adult = (scale.mean * config.segment_cv) ** 2 * same_segment
    cov = scale.var * flat[:, :, None] * flat[:, None, :] + adult
    side = (scale.mean * config.side_cv * flat) ** 2 + stump_var
    cov = cov + side[:, :, None] * np.eye(2 * k)
    measured = np.zeros((2 * k, 2 * k))
    for i, seg in enumerate(segments):
        measured[2 * i:2 * i + 2, 2 * i:2 * i + 2] = seg.covariance
    cov = cov + measured
    residual = np.concatenate([s.lengths for s in segments])[None] - mean
    maha, logdet = _gaussian_terms(cov, residual)
    loglik = -0.5 * (maha + logdet + 2 * k * math.log(2 * math.pi)) + prior
    return loglik.reshape((h,) * k), maha.reshape((h,) * k)


def _untestable(limb: str, joints: Sequence[JointUncertainty], config: AmputationConfig) -> str:
    """Why the limb cannot be tested: a joint without a point or with fewer than ``min_views`` views ('' if none)."""
    problems = []
    for name in LIMBS[limb]:
        q = joints[KP[name]]
        if not np.all(np.isfinite(q.covariance)):
            problems.append(f"{name}: {q.reason or 'no point'}")
        elif q.inliers < config.min_views:
            problems.append(f"{name}: {q.inliers} views agree, need {config.min_views}")
    return "; ".join(problems)


def _verdict(llr: float, misfit: bool, config: AmputationConfig) -> tuple[str, str]:
    """Status and reason from a limb's log-likelihood ratio."""
    if misfit:
        return "not_testable", "its lengths fit neither an intact limb nor a stump (a triangulation failure)"
    if llr > config.llr_amputation:
        return "amputation", f"a stump explains the lengths e^{llr:.1f} times better than an intact limb"
    if llr < -config.llr_normal:
        return "normal", f"an intact limb explains the lengths e^{-llr:.1f} times better than a stump"
    return "not_testable", (f"the evidence does not decide (log-likelihood ratio {llr:+.1f}, need over "
                            f"{config.llr_amputation:.0f} or under -{config.llr_normal:.0f})")


def decide_pair(pair: LimbPair, points: np.ndarray, joints: Sequence[JointUncertainty], scale: Scale,
                config: AmputationConfig) -> dict[str, LimbDecision]:
    """Both limbs of a pair by the likelihood test (see the module docstring)."""
    blocked = {limb: _untestable(limb, joints, config) for limb in pair}
    testable = [limb for limb in pair if not blocked[limb]]
    segments = {limb: measure(limb, points, joints) for limb in pair}
    out = {}
    if testable:
        loglik, maha = _pair_loglik(testable, [segments[l] for l in testable], scale, config)
        stump = _hypotheses(config)[3]
        misfit = float(maha.ravel()[np.argmax(loglik)]) > _misfit_bound(2 * len(testable))
        for axis, limb in enumerate(testable):
            moved = np.moveaxis(loglik, axis, 0)
            llr = _logsumexp(moved[stump]) - _logsumexp(moved[~stump])
            status, reason = _verdict(llr, misfit, config)
            up, low = segments[limb].lengths
            out[limb] = LimbDecision(limb, status, f"{reason}; stature from the {scale.source}", llr, up, low)
    for limb in pair:
        if blocked[limb]:
            up, low = segments[limb].lengths
            out[limb] = LimbDecision(limb, "not_testable", blocked[limb], math.nan, up, low)
    return out


def decide_thesis(limb: str, points: np.ndarray, joints: Sequence[JointUncertainty]) -> LimbDecision:
    """The thesis' literal checks: lower under 40 % of upper, or under 50 % of the other side's lower."""
    missing = [name for name in LIMBS[limb] if not np.all(np.isfinite(points[KP[name]]))]
    up, low = measure(limb, points, joints).lengths if not missing else (math.nan, math.nan)
    if missing:
        return LimbDecision(limb, "not_testable", f"no point for {', '.join(missing)}", math.nan, up, low)
    other = LIMBS[OTHER_SIDE[limb]]
    other_low = float(np.linalg.norm(points[KP[other[2]]] - points[KP[other[1]]]))
    findings = []
    if low < THESIS_INTRA * up:
        findings.append(f"lower segment {low / up:.0%} of the upper (< {THESIS_INTRA:.0%})")
    if math.isfinite(other_low) and low < THESIS_LEFT_RIGHT * other_low:
        findings.append(f"lower segment {low / other_low:.0%} of the other side's (< {THESIS_LEFT_RIGHT:.0%})")
    if findings:
        return LimbDecision(limb, "amputation", "; ".join(findings), math.nan, up, low)
    return LimbDecision(limb, "normal", "both thesis ratios hold", math.nan, up, low)


def _alternatives(limb: str, points: np.ndarray, rivals: dict[int, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    """The skeleton with each rival point of the limb's joints put in its joint's place, and which it was."""
    out = []
    for name in LIMBS[limb]:
        if KP[name] in rivals:
            moved = points.copy()
            moved[KP[name]] = rivals[KP[name]]
            out.append((name, moved))
    return out


def decide_limbs(points: np.ndarray, joints: Sequence[JointUncertainty], config: AmputationConfig,
                 rivals: dict[int, np.ndarray] | None = None) -> tuple[dict[str, LimbDecision], Scale]:
    """Every limb's decision by ``config.method``, and the body's scale.

    ``rivals`` maps a joint to a second point that enough other views agree on (the caller decides): where the
    joint is, is then a guess between two places, and a limb called normal at one and amputated at the
    other is ``not_testable``.
    """
    scale = body_scale(points, joints, config)
    if config.method == "thesis":
        return {limb: decide_thesis(limb, points, joints) for limb in LIMBS}, scale
    if scale.doubt is not None:
        return {limb: LimbDecision(limb, "not_testable", scale.doubt, math.nan, *measure(limb, points, joints).lengths)
                for limb in LIMBS}, scale
    decisions: dict[str, LimbDecision] = {}
    for pair in PAIRS:
        found = decide_pair(pair, points, joints, scale, config)
        for limb in pair:
            if found[limb].status == "not_testable":  # no alternative makes an undecided limb ambiguous
                continue
            for joint, moved in _alternatives(limb, points, rivals or {}):
                other = decide_pair(pair, moved, joints, scale, config)[limb]
                if {other.status, found[limb].status} == {"normal", "amputation"}:
                    d = found[limb]
                    found[limb] = LimbDecision(limb, "not_testable", (
                        f"the {joint} is ambiguous: {joints[KP[joint]].rival} views agree on another point, where "
                        f"the limb would be {other.status.replace('_', ' ')} (here {d.status}: {d.reason})"),
                        d.llr, d.upper_m, d.lower_m)
                    break
        decisions.update(found)
    return {limb: decisions[limb] for limb in LIMBS}, scale
