"""Amputation detection from a triangulated skeleton's limb proportions (thesis section 2.4, stage 3).

A keypoint detector still predicts a missing wrist or ankle, confidently and close to its parent joint;
triangulated, that gives a short lower segment. Two checks from the thesis flag it: the lower segment
shorter than 40 % of the upper one on the same limb, or a segment shorter than 50 % of the same segment on
the other side. Before either check may speak, the limb's three joints must each be well triangulated:
enough inlier views, spread over a wide enough angle, with a small reprojection error in metres. The
thesis' own false amputation (Fig. 2.16) came from a side seen only in a few noisy views; such a limb is
``not_testable`` here, never an amputation. The guard is asymmetric, since a detector's errors shorten
limbs: fewer agreeing views may confirm an intact limb than may call an amputation. A joint with a second
cluster of agreeing views (a rival) is treated as two hypotheses: a verdict stands only if it holds for
both.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np

from hardware.frames import CameraFrame
from skills.outcome import SkillOutcome
from skills.physiology.keypoints import COCO_KEYPOINTS, COCO_LIMB_MIRROR, KeypointDetector, central_person
from skills.physiology.triangulation import Camera, RansacConfig, SkeletonFit, reproject, triangulate_skeleton

LimbStatus = Literal["normal", "amputation", "not_testable"]
KP = {name: i for i, name in enumerate(COCO_KEYPOINTS)}
#: Limb -> (root, middle, end) joints; the upper segment is root-middle, the lower middle-end.
LIMBS: dict[str, tuple[str, str, str]] = {
    "left_arm": ("left_shoulder", "left_elbow", "left_wrist"),
    "right_arm": ("right_shoulder", "right_elbow", "right_wrist"),
    "left_leg": ("left_hip", "left_knee", "left_ankle"),
    "right_leg": ("right_hip", "right_knee", "right_ankle"),
}
OTHER_SIDE = {"left_arm": "right_arm", "right_arm": "left_arm", "left_leg": "right_leg", "right_leg": "left_leg"}
SEGMENT_NAMES = {"arm": ("upper_arm", "forearm"), "leg": ("thigh", "shank")}
#: Typical segment length over torso length (same-side shoulder to hip), after Drillis and Contini.
TYPICAL_PROPORTION = {"upper_arm": 0.63, "forearm": 0.50, "thigh": 0.83, "shank": 0.84}
TORSO_JOINTS = ("left_shoulder", "right_shoulder", "left_hip", "right_hip")
#: Typical shoulder width over torso length (Drillis and Contini: 0.24 / 0.288 of stature).
TYPICAL_SHOULDER_WIDTH = 0.83
EXTREMITY_LIMBS = {"trauma_upper_ext": ("left_arm", "right_arm"), "trauma_lower_ext": ("left_leg", "right_leg")}
#: DTC codes for trauma_upper_ext / trauma_lower_ext (dtc_report.md).
CODE_NORMAL, CODE_AMPUTATION, CODE_NOT_TESTABLE = 0, 2, 3


@dataclass(frozen=True)
class AmputationConfig:
    """Thresholds: the thesis' two ratios, and the view guard that keeps poor views from calling amputations.

    ``torso_ratio`` adds a third check the thesis' "normalised lengths" suggest: a segment shorter than that
    share of its typical length for the measured torso. The left-right and torso checks are priors on
    proportions, so a single short segment by either does not call an amputation alone: a limb whose own
    segments are in proportion is called amputated when both say it is short, or, without a trusted torso to
    ask, when both of its segments are under the left-right threshold (an amputation above the joint shortens
    both); a lower segment just under the intra-limb threshold needs the torso check to agree.

    ``max_intra_ratio`` and ``max_torso_share`` bound what an intact limb can look like; beyond them the
    triangulation, not the body, is wrong. A ratio within ``doubt_margin`` under a threshold is too close
    to call. The torso scales the limbs only when its two sides agree within ``torso_side_tolerance`` and
    its shoulder width is typical within twice that.

    A joint is trusted when at least ``min_views`` views, and ``min_view_fraction`` of the views with a
    person, agree on it (their rays pass within the estimator's tolerance), their viewing directions span
    ``min_spread_deg`` or more, the RMS reprojection error of its inliers is under ``max_rms_error_m``
    metres at the joint, and no rival point is backed by ``min_rival_views`` or more other views and more
    than ``max_rival_share`` of the winner's support (two clusters of agreeing views: which one is the
    joint is a guess).

    The guard is asymmetric: a limb whose joints have only ``min_views_normal`` agreeing views spanning
    ``min_spread_deg_normal`` (and a small error) may still be called ``normal`` when all its checks pass and
    every rival point would also give an intact limb, but never ``amputation``. A detector's errors pull a
    joint towards its parent (short limbs), so a few views agreeing on an intact length are evidence for it;
    a short limb from a few views is exactly the thesis' Fig. 2.16 failure. Symmetrically, an amputation is
    not called when a strong rival cluster would put the limb's joints in intact proportion.
    """

    intra_ratio: float = 0.40
    left_right_ratio: float = 0.50
    torso_ratio: float = 0.50
    max_intra_ratio: float = 1.6
    max_torso_share: float = 1.4
    doubt_margin: float = 0.05
    torso_side_tolerance: float = 0.15
    min_views: int = 4
    min_views_normal: int = 3
    min_spread_deg_normal: float = 60.0
    min_view_fraction: float = 0.25
    min_spread_deg: float = 30.0
    max_rms_error_m: float = 0.06
    min_rival_views: int = 4
    max_rival_share: float = 0.5
    ransac: RansacConfig = field(default_factory=RansacConfig)


@dataclass(frozen=True)
class JointQuality:
    """How well one joint is triangulated, and whether the guard trusts it (``reason`` says why not)."""

    joint: str
    inliers: int
    swapped: int
    rival: int
    candidates: int
    spread_deg: float
    rms_error_px: float
    rms_error_m: float
    trusted: bool
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "joint": self.joint, "inliers": self.inliers, "swapped": self.swapped, "rival": self.rival,
            "candidates": self.candidates,
            "spread_deg": _num(self.spread_deg), "rms_error_px": _num(self.rms_error_px),
            "rms_error_m": _num(self.rms_error_m), "trusted": self.trusted, "reason": self.reason,
        }


@dataclass(frozen=True)
class LimbAssessment:
    """One limb's verdict with its reason and the numbers behind it (lengths in metres, ratios unitless)."""

    limb: str
    status: LimbStatus
    reason: str
    upper_m: float
    lower_m: float
    intra_ratio: float
    left_right_upper_ratio: float
    left_right_lower_ratio: float
    joints: tuple[JointQuality, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "status": self.status, "reason": self.reason, "upper_m": _num(self.upper_m),
            "lower_m": _num(self.lower_m), "intra_ratio": _num(self.intra_ratio),
            "left_right_upper_ratio": _num(self.left_right_upper_ratio),
            "left_right_lower_ratio": _num(self.left_right_lower_ratio),
            "joints": [q.to_dict() for q in self.joints],
        }


@dataclass(frozen=True)
class ExtremityCall:
    """A DTC extremity field: ``code`` 0 normal or 2 amputation, None when not testable (``reason``)."""

    field: str
    code: int | None
    reason: str


@dataclass(frozen=True)
class AmputationAssessment:
    """All four limbs, the skeleton they came from, and the segment lengths (raw and torso-normalised)."""

    limbs: dict[str, LimbAssessment]
    skeleton: SkeletonFit
    segments: dict[str, dict[str, float | None]]
    torso_m: float
    views: int

    def extremity(self, field_name: str) -> ExtremityCall:
        """Combine two limbs into one DTC field.

        Amputation if either limb is a trusted amputation (one is enough to report it); normal only when
        both are testable and normal; otherwise not testable, naming the limbs that were not.
        """
        limbs = [self.limbs[name] for name in EXTREMITY_LIMBS[field_name]]
        amputated = [a.limb for a in limbs if a.status == "amputation"]
        if amputated:
            return ExtremityCall(field_name, CODE_AMPUTATION, f"amputation: {', '.join(amputated)}")
        untestable = [a for a in limbs if a.status == "not_testable"]
        if not untestable:
            return ExtremityCall(field_name, CODE_NORMAL, "both limbs normal")
        return ExtremityCall(field_name, None, "; ".join(f"{a.limb} not testable: {a.reason}" for a in untestable))

    def to_dict(self) -> dict[str, Any]:
        """The CLI's and the report notes' JSON: limb verdicts, skeleton (null joints), segments, details."""
        return {
            "limbs": {name: a.status for name, a in self.limbs.items()},
            "skeleton": [None if not np.all(np.isfinite(p)) else [float(v) for v in p] for p in self.skeleton.points],
            "segments": self.segments,
            "torso_m": _num(self.torso_m),
            "views": self.views,
            "details": {name: a.to_dict() for name, a in self.limbs.items()},
            "fields": {f: self.extremity(f).code for f in EXTREMITY_LIMBS},
        }


def _num(value: float) -> float | None:
    """A float for JSON, None for NaN."""
    return None if value is None or not math.isfinite(value) else round(float(value), 6)


def _angular_spread_deg(point: np.ndarray, centres: np.ndarray) -> float:
    """Largest angle between two viewing rays of the point: how independent its views are."""
    if centres.shape[0] < 2:
        return 0.0
    rays = centres - point
    rays = rays / np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-12)
    cosines = np.clip(rays @ rays.T, -1.0, 1.0)
    return float(np.degrees(np.arccos(cosines.min())))


def joint_quality(
    name: str, skeleton: SkeletonFit, cameras: Sequence[Camera], config: AmputationConfig, *, lenient: bool = False
) -> JointQuality:
    """Measure one joint's triangulation and decide whether the guard trusts it.

    ``lenient`` is the guard a ``normal`` verdict may use: ``min_views_normal`` views spanning
    ``min_spread_deg_normal``, and no ambiguity test (the caller checks every rival point instead).
    """
    fit = skeleton.joints[KP[name]]
    if fit.point is None:
        return JointQuality(name, 0, 0, 0, fit.candidates, 0.0, math.nan, math.nan, False, f"{name}: {fit.reason}")
    used = fit.supporting
    swapped = 0 if fit.swapped is None else int(fit.swapped.sum())
    spread = _angular_spread_deg(fit.point, np.array([cameras[i].centre for i in used]).reshape(-1, 3))
    depths = np.array([reproject(cameras[i].projection[None], fit.point)[1][0] for i in used])
    focal = np.array([cameras[i].focal for i in used])
    err_px = fit.errors[used]
    rms_px = float(np.sqrt(np.mean(err_px**2)))
    rms_m = float(np.sqrt(np.mean((err_px * depths / focal) ** 2)))
    floor, min_spread = (config.min_views, config.min_spread_deg)
    if lenient:
        floor, min_spread = config.min_views_normal, config.min_spread_deg_normal
    need = max(floor, int(math.ceil(config.min_view_fraction * len(cameras))))
    problems = []
    if used.size < need:
        problems.append(f"{used.size} of {len(cameras)} views agree, need {need}")
    if spread < min_spread:
        problems.append(f"views span {spread:.0f} deg < {min_spread:.0f}")
    if rms_m > config.max_rms_error_m:
        problems.append(f"reprojection error {100 * rms_m:.1f} cm > {100 * config.max_rms_error_m:.1f}")
    if not lenient and fit.rival >= config.min_rival_views and fit.rival > config.max_rival_share * used.size:
        problems.append(f"{fit.rival} other views agree on a point elsewhere (ambiguous)")
    reason = f"{name}: {', '.join(problems)}" if problems else ""
    return JointQuality(name, int(used.size), swapped, fit.rival, fit.candidates, spread, rms_px, rms_m, not problems, reason)


def _length(points: np.ndarray, a: str, b: str) -> float:
    return float(np.linalg.norm(points[KP[a]] - points[KP[b]]))


def torso_length(points: np.ndarray) -> float:
    """Mean same-side shoulder-to-hip distance: the scale segment lengths are normalised by (NaN if none)."""
    sides = [_length(points, f"{s}_shoulder", f"{s}_hip") for s in ("left", "right")]
    sides = [t for t in sides if math.isfinite(t)]
    return float(np.mean(sides)) if sides else math.nan


def torso_plausible(points: np.ndarray, config: AmputationConfig) -> bool:
    """Whether the torso can scale the limbs: both sides about as long, shoulders about as wide as typical.

    A torso with a mis-triangulated hip or shoulder would make every segment look short or long.
    """
    sides = [_length(points, f"{s}_shoulder", f"{s}_hip") for s in ("left", "right")]
    width = _length(points, "left_shoulder", "right_shoulder")
    if not all(math.isfinite(v) and v > 1e-6 for v in (*sides, width)):
        return False
    agree = min(sides) / max(sides) >= 1.0 - config.torso_side_tolerance
    shape = abs(width / np.mean(sides) / TYPICAL_SHOULDER_WIDTH - 1.0) <= config.torso_side_tolerance * 2.0
    return bool(agree and shape)


def _shares(limb: str, upper: float, lower: float, torso: float) -> tuple[float, float]:
    """Each segment's length over its typical length for this torso (NaN without a trusted torso)."""
    seg_up, seg_low = SEGMENT_NAMES[limb.split("_")[1]]
    if not (math.isfinite(torso) and torso > 0):
        return math.nan, math.nan
    return upper / (TYPICAL_PROPORTION[seg_up] * torso), lower / (TYPICAL_PROPORTION[seg_low] * torso)


def _implausible(intra: float, shares: tuple[float, float], config: AmputationConfig) -> str:
    """Why a limb's proportions are anatomically impossible (too long, never too short), or ''."""
    if math.isfinite(intra) and intra > config.max_intra_ratio:
        return f"lower segment {100 * intra:.0f} % of the upper (> {100 * config.max_intra_ratio:.0f} %)"
    long = [s for s in shares if math.isfinite(s) and s > config.max_torso_share]
    if long:
        return f"a segment is {100 * max(long):.0f} % of its typical length (> {100 * config.max_torso_share:.0f} %)"
    return ""


def rival_lengths(limb: str, skeleton: SkeletonFit, config: AmputationConfig) -> list[tuple[float, float]]:
    """The limb's (upper, lower) lengths with each combination of its joints' rival points substituted.

    A rival is a second cluster of at least ``min_views_normal`` agreeing views, and more than
    ``max_rival_share`` of the joint's own support: the joint may be there instead. The measured limb
    itself is not in the list; an empty list means no joint is ambiguous.
    """
    idx = [KP[j] for j in LIMBS[limb]]
    options = [[(False, skeleton.points[i])] + (
        [(True, f.rival_point)] if f.rival_point is not None and f.rival >= config.min_views_normal
        and f.rival > config.max_rival_share * f.inlier_count else [])
        for i, f in ((i, skeleton.joints[i]) for i in idx)]
    out = []
    for combo in itertools.product(*options):
        if any(is_rival for is_rival, _ in combo):
            root, middle, end = (point for _, point in combo)
            out.append((float(np.linalg.norm(middle - root)), float(np.linalg.norm(end - middle))))
    return out


def _looks_intact(upper: float, lower: float, other: tuple[float, float] | None, config: AmputationConfig) -> bool:
    """Whether segment lengths pass the intra-limb check (and the left-right one against ``other``)."""
    if not (upper > 1e-9 and config.intra_ratio <= lower / upper <= config.max_intra_ratio):
        return False
    ratio = config.left_right_ratio
    return other is None or (upper >= ratio * other[0] and lower >= ratio * other[1])


def check_limbs(
    skeleton: SkeletonFit, cameras: Sequence[Camera], *, config: AmputationConfig = AmputationConfig()
) -> dict[str, LimbAssessment]:
    """Apply the guard, then the intra-limb, left-right and torso checks, to each of the four limbs.

    The left-right check compares against the other side only when that side is testable and plausible
    (no segment impossibly long): a wrongly triangulated long forearm there must not make this one look
    amputated. A testable limb with impossible proportions is not testable rather than normal. A limb that
    only passes the lenient guard (``min_views_normal``) keeps a ``normal`` verdict and is otherwise not
    testable with the strict guard's reason. Rival points are hypotheses too: ``normal`` needs every rival
    substitution to stay intact, ``amputation`` needs none of them to look intact.
    """
    pts = skeleton.points
    quality = {name: tuple(joint_quality(j, skeleton, cameras, config) for j in joints) for name, joints in LIMBS.items()}
    torso_ok = all(joint_quality(j, skeleton, cameras, config).trusted for j in TORSO_JOINTS)
    torso = torso_length(pts) if torso_ok and torso_plausible(pts, config) else math.nan
    lengths = {name: (_length(pts, r, m), _length(pts, m, e)) for name, (r, m, e) in LIMBS.items()}
    intra = {name: lo / up if up > 1e-9 else math.nan for name, (up, lo) in lengths.items()}
    shares = {name: _shares(name, *lengths[name], torso) for name in LIMBS}
    testable = {name: all(q.trusted for q in qs) for name, qs in quality.items()}
    lenient = {
        name: all(joint_quality(j, skeleton, cameras, config, lenient=True).trusted for j in joints)
        and all(_looks_intact(*alt, None, config) for alt in rival_lengths(name, skeleton, config))
        for name, joints in LIMBS.items()}
    implausible = {name: _implausible(intra[name], shares[name], config) for name in LIMBS}
    out = {}
    for name in LIMBS:
        upper, lower = lengths[name]
        other = OTHER_SIDE[name]
        seg_up, seg_low = SEGMENT_NAMES[name.split("_")[1]]
        lr_upper = lr_lower = math.nan
        reference = testable[other] and not implausible[other]
        if reference:
            o_upper, o_lower = lengths[other]
            lr_upper = upper / o_upper if o_upper > 1e-9 else math.nan
            lr_lower = lower / o_lower if o_lower > 1e-9 else math.nan
        short = config.intra_ratio - config.doubt_margin, config.left_right_ratio - config.doubt_margin
        intra_short = [] if intra[name] >= config.intra_ratio else [
            f"{seg_low} {lower:.3f} m is {100 * intra[name]:.0f} % of the {seg_up} {upper:.3f} m (< {100 * config.intra_ratio:.0f} %)"]
        side_ratios = [r for r in (lr_upper, lr_lower) if math.isfinite(r)]
        side_short = [
            f"{seg} is {100 * ratio:.0f} % of the {other.replace('_', ' ')}'s (< {100 * config.left_right_ratio:.0f} %)"
            for seg, ratio in ((seg_up, lr_upper), (seg_low, lr_lower))
            if math.isfinite(ratio) and ratio < config.left_right_ratio]
        torso_short = [
            f"{seg} {length:.3f} m is {100 * share:.0f} % of its typical length for a {torso:.2f} m torso (< {100 * config.torso_ratio:.0f} %)"
            for seg, length, share in ((seg_up, upper, shares[name][0]), (seg_low, lower, shares[name][1]))
            if math.isfinite(share) and share < config.torso_ratio]
        findings = intra_short + side_short + torso_short
        intact_rival = [alt for alt in rival_lengths(name, skeleton, config)
                        if _looks_intact(*alt, lengths[other] if reference else None, config)]
        lower_short_for_torso = math.isfinite(shares[name][1]) and shares[name][1] < config.torso_ratio
        decisive = (
            intra[name] < short[0]  # clearly short on its own
            or (bool(intra_short) and lower_short_for_torso)  # short for its upper segment and for the torso
            or (not math.isfinite(torso) and len(side_ratios) == 2 and all(r < short[1] for r in side_ratios))
            or (bool(torso_short) and any(r < short[1] for r in side_ratios)))
        if not (testable[name] or (lenient[name] and not findings and not implausible[name])):
            status, reason = "not_testable", "; ".join(q.reason for q in quality[name] if not q.trusted)
        elif decisive and intact_rival:
            status, reason = "not_testable", (
                f"ambiguous: {'; '.join(findings)}, but another cluster of views puts a joint where the limb "
                f"would be intact ({intact_rival[0][0]:.3f} m and {intact_rival[0][1]:.3f} m)")
        elif decisive:
            status, reason = "amputation", "; ".join(findings)
        elif findings:
            status, reason = "not_testable", (
                f"too close to call or uncorroborated: {'; '.join(findings)} (an amputation needs the "
                f"{seg_low} under {100 * short[0]:.0f} % of the {seg_up} (or under {100 * config.intra_ratio:.0f} % "
                f"and short for the torso), or a side under {100 * short[1]:.0f} % of the other with a short segment "
                "for the torso (both segments, when there is no trusted torso))")
        elif implausible[name]:
            status, reason = "not_testable", f"implausible proportions: {implausible[name]}"
        else:
            checked = "intra-limb and left-right" if reference else "intra-limb (no usable other side)"
            support = "" if testable[name] else (
                f" (from as few as {config.min_views_normal} agreeing views: normal only)")
            status, reason = "normal", f"{seg_low}/{seg_up} {100 * intra[name]:.0f} %, {checked} checks passed{support}"
        out[name] = LimbAssessment(name, status, reason, upper, lower, intra[name], lr_upper, lr_lower, quality[name])
    return out


def assess_amputations(
    cameras: Sequence[Camera],
    keypoints: np.ndarray,
    *,
    config: AmputationConfig = AmputationConfig(),
    seed: int = 0,
) -> AmputationAssessment:
    """The whole pipeline on calibrated views: RANSAC triangulation, segment lengths, limb checks.

    ``keypoints`` is views x 17 x (u, v, confidence); a view without a detection is all-zero confidence.
    """
    kp = np.asarray(keypoints, dtype=float)
    if kp.ndim != 3 or kp.shape[1:] != (len(COCO_KEYPOINTS), 3) or kp.shape[0] != len(cameras):
        raise ValueError(f"keypoints must be {len(cameras)} views x 17 x 3, got {kp.shape}")
    skeleton = triangulate_skeleton(list(cameras), kp, config=config.ransac, mirror=COCO_LIMB_MIRROR, seed=seed)
    limbs = check_limbs(skeleton, cameras, config=config)
    torso = torso_length(skeleton.points)
    segments: dict[str, dict[str, float | None]] = {}
    for name, a in limbs.items():
        side, kind = name.split("_")
        for seg, length in zip(SEGMENT_NAMES[kind], (a.upper_m, a.lower_m)):
            segments[f"{side}_{seg}"] = {"length_m": _num(length), "normalised": _num(length / torso)}
    return AmputationAssessment(limbs=limbs, skeleton=skeleton, segments=segments, torso_m=torso, views=len(cameras))


def frames_to_views(
    detector: KeypointDetector, frames: Sequence[CameraFrame]
) -> tuple[list[Camera], np.ndarray, int]:
    """Run the detector on each frame, keep the person nearest the image centre, pair it with its camera.

    Returns the cameras, their keypoints (views x 17 x 3) and how many frames had nobody in them.
    """
    cameras, keypoints, empty = [], [], 0
    for frame in frames:
        intr = frame.intrinsics
        person = central_person(detector.detect(frame), (intr.width, intr.height))
        kp = None if person is None else np.asarray(person.keypoints, dtype=float)
        if kp is None or kp.shape != (len(COCO_KEYPOINTS), 3):
            empty += 1
            continue
        cameras.append(Camera.from_pose(intr.matrix(), frame.camera_to_world, convention="opencv"))
        keypoints.append(kp)
    stacked = np.array(keypoints) if keypoints else np.zeros((0, len(COCO_KEYPOINTS), 3))
    return cameras, stacked, empty


class AmputationSkill:
    """The multi-view window's skill: frames with poses in, ``trauma_upper_ext`` / ``trauma_lower_ext`` out.

    A field that is not testable is left out with its reason (a missing field costs nothing in scoring,
    a wrong one costs a point); pass ``not_testable_code=3`` to report DTC's "not testable" code instead.
    ``confidence`` is the share of the four limbs that were testable.
    """

    window = "multiview"

    def __init__(
        self,
        detector: KeypointDetector,
        *,
        config: AmputationConfig = AmputationConfig(),
        seed: int = 0,
        not_testable_code: int | None = None,
    ) -> None:
        self.detector = detector
        self.config = config
        self.seed = seed
        self.not_testable_code = not_testable_code

    def analyse(self, frames: Sequence[CameraFrame]) -> SkillOutcome:
        """Detect, triangulate and check limbs over the window's frames."""
        try:
            cameras, keypoints, empty = frames_to_views(self.detector, frames)
        except ValueError as exc:
            reason = f"bad camera in the window: {exc}"
            return SkillOutcome(reasons={f: reason for f in EXTREMITY_LIMBS}, diagnostics={"error": reason})
        result = assess_amputations(cameras, keypoints, config=self.config, seed=self.seed)
        fields: dict[str, float | int] = {}
        reasons: dict[str, str] = {}
        for name in EXTREMITY_LIMBS:
            call = result.extremity(name)
            if call.code is not None:
                fields[name] = call.code
            else:
                reasons[name] = f"not testable ({len(cameras)} views with a person, {empty} without): {call.reason}"
                if self.not_testable_code is not None:
                    fields[name] = self.not_testable_code
        testable = sum(a.status != "not_testable" for a in result.limbs.values())
        diagnostics = result.to_dict()
        diagnostics["frames_without_person"] = empty
        return SkillOutcome(fields=fields, confidence=testable / 4.0, reasons=reasons, diagnostics=diagnostics)
