"""Amputation detection from a triangulated skeleton's limb proportions (thesis section 2.4, stage 3).

A keypoint detector still predicts a missing wrist or ankle, confidently and close to its parent joint;
triangulated, that gives a short lower segment. Two checks from the thesis flag it: the lower segment shorter
than 40 % of the upper one on the same limb, or a segment shorter than 50 % of the same segment on the other
side (here the lower segment, which every amputation shortens). Both are noisy when the stump is a few
centimetres long, so the limb's reach (both segments) is also measured against the torso, which tells an
amputation above the joint (reach under 60 % of typical) from one below it (a short lower segment) from an
intact limb. Before any check may speak, the limb's three joints must each be well triangulated: enough inlier
views, spread over a wide enough angle, with a small reprojection error in metres. The thesis' own false
amputation (Fig. 2.16) came from a side seen only in a few noisy views; such a limb is ``not_testable`` here,
never an amputation, and from views on one side of the body only an amputation's elbow or knee must be
detected under its own label rather than lent from the other side's. The guard is asymmetric, since a
detector's errors shorten limbs: a limb may be confirmed intact on weaker evidence than an amputation needs,
except from one side, where the far limb is mostly other joints' detections and an intact one needs what a
stump does. A
joint with a second cluster of agreeing views (a rival) is treated as two hypotheses, and left/right labels
the detector crossed (a twisted or mirrored torso, two impossible limbs, elbows on the far side of the body)
are exchanged back before the checks. A limb whose end joint lies too far from its root, or whose lower
segment is too long, for any stump is intact whatever its other joint says; an amputation needs the views
themselves to tell the stump end from where an intact limb's end joint would be. A middle or end joint placed
further from its parent than any adult's segment reaches was won by detections on another limb, and is
triangulated again from the views that pass within reach.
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
from skills.physiology.triangulation import (
    Camera, RansacConfig, SkeletonFit, pixel_rays, ray_distances, reproject, triangulate_skeleton, triangulate_within,
    usable_detections,
)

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
LIMB_PAIRS = (("left_arm", "right_arm"), ("left_leg", "right_leg"))
SEGMENT_NAMES = {"arm": ("upper_arm", "forearm"), "leg": ("thigh", "shank")}
#: Segment lengths as shares of stature (Drillis and Contini), the torso (shoulder to hip) being 0.288.
SEGMENT_OF_STATURE = {"upper_arm": 0.186, "forearm": 0.146, "thigh": 0.245, "shank": 0.246}
TORSO_OF_STATURE = 0.288
#: Reach (upper plus lower segment) as a share of stature, and over torso length (the typical reach).
REACH_OF_STATURE = {kind: sum(SEGMENT_OF_STATURE[s] for s in segs) for kind, segs in SEGMENT_NAMES.items()}
TYPICAL_REACH = {kind: reach / TORSO_OF_STATURE for kind, reach in REACH_OF_STATURE.items()}
#: No adult segment is longer than a person this tall would have.
MAX_STATURE_M = 2.1
#: Nor shorter than a person this tall would have (the shortest adult the checks expect).
MIN_STATURE_M = 1.45
TORSO_JOINTS = ("left_shoulder", "right_shoulder", "left_hip", "right_hip")
#: Typical shoulder width over torso length (Drillis and Contini: 0.24 / 0.288 of stature).
TYPICAL_SHOULDER_WIDTH = 0.83
EXTREMITY_LIMBS = {"trauma_upper_ext": ("left_arm", "right_arm"), "trauma_lower_ext": ("left_leg", "right_leg")}
#: DTC codes for trauma_upper_ext / trauma_lower_ext (dtc_report.md).
CODE_NORMAL, CODE_AMPUTATION, CODE_NOT_TESTABLE = 0, 2, 3


@dataclass(frozen=True)
class AmputationConfig:
    """Thresholds: the thesis' two ratios, the limb's reach on the torso's scale, and the view guard.

    The scale is the torso (same-side shoulder to hip) when its joints are trusted, its two sides agree
    within ``torso_side_tolerance``, its length is an adult's within ``adult_margin`` and its shoulder
    width is typical within ``torso_width_tolerance``; else the other side when it is testable and intact
    with a reach no longer than a 2.1 m adult's (within ``adult_margin``); else only an adult's shortest
    reach (``min_adult_reach_m``).
    With a scale, ``share`` is the limb's reach (upper plus lower segment) over the scale's, and the limb
    is

    - ``amputation`` when ``share`` < ``stump_reach`` (above the joint both segments go); or when
      ``share`` < ``short_reach`` and the lower segment is under ``normal_intra`` of the upper (the thesis'
      intra-limb check, which is sure under ``intra_ratio`` less ``doubt_margin`` and marginal above), or
      under ``left_right_ratio`` of the other side's (the thesis' left-right check, on the segment every
      amputation shortens), or, on the torso's scale, ``share`` under ``stump_like_reach[0]`` with the lower
      segment under ``stump_like_reach[1]`` of the upper (a stump below the joint keeps some 70 % of the
      reach, and its end joint is often predicted past the stump's end), or, on a leg, whatever the reach, a
      shank under ``intra_ratio`` of the thigh and under ``stump_lower`` of the typical (or the other side's)
      shank (a stump keeps a third of it; the thigh reads long when the hip is triangulated inside the
      body). A stump below the joint keeps at most the upper segment and half the lower, under 80 % of the
      reach, so a short lower segment on a longer limb is a misplaced joint, not a stump; an upper arm over
      ``long_upper`` of the typical says its elbow is misplaced towards the wrist, not that the forearm is a
      stump; and a lower segment at least ``intact_lower[0]`` of the typical (or of the other side's) is
      whole, so a limb short with one is short by its upper segment alone: its root is misplaced, not its
      end a stump;
    - ``normal`` when the lower segment is at least ``intra_ratio`` of the upper and ``share`` is at least
      ``short_reach`` (and, against the other side, at most its inverse: two intact sides differ little);
    - otherwise too close to call. Without a scale, the intra-limb check alone calls an amputation (or a
      reach under ``stump_reach`` of any adult's) on a limb shorter than ``short_reach`` of a 2.1 m
      adult's reach (no stump is longer) and, on an arm, with an upper arm no longer than a 2.1 m adult's
      (as ``long_upper``), and ``normal`` needs ``normal_intra`` and an adult's reach.

    Two spans survive no amputation at full length (:func:`_span_intact`): a root-to-end chord within
    ``intact_chord`` of the typical reach, or a lower segment within ``intact_lower`` of the typical one,
    calls a limb ``normal`` that would otherwise not be testable. The torso also needs its shoulder line
    within ``max_torso_twist_deg`` of the hip line and, when a trusted nose is near and ``nose_rise``
    torso lengths above the shoulders, the nose no more than ``facing_margin_m`` behind the chest.

    A segment over ``max_segment_margin`` times a 2.1 m adult's, a lower segment over ``max_intra_ratio`` of
    the upper or a ``share`` over ``max_reach`` is a triangulation failure: not testable.

    A joint is trusted when at least ``min_views`` views, and ``min_view_fraction`` of the views with a
    person, agree on it (their rays pass within the estimator's tolerance), their viewing directions span
    ``min_spread_deg`` or more, the RMS reprojection error of its inliers is under ``max_rms_error_m``
    metres at the joint, and no rival point is backed by ``min_rival_views`` or more other views and at
    least ``max_rival_share`` of the winner's support (two clusters of agreeing views: which one is the
    joint is a guess).

    The guard is asymmetric: a limb whose joints fall short only of ``min_view_fraction``, of the rival test
    or, for one joint of the three, of ``min_views`` (with ``min_views_normal`` views still agreeing) may
    still be called ``normal``, never ``amputation`` (nor, short of ``min_views``, serve as the other side's
    scale); and an amputation from a joint seen in fewer than ``min_views_amputation`` views also needs
    ``share`` under ``short_reach`` less ``doubt_margin``. A detector's errors pull a joint towards its parent
    (short limbs), and it finds a stump's end near that joint in most views, so a few views agreeing on an
    intact length are evidence for it; a short limb from a few views is exactly the thesis' Fig. 2.16 failure.
    From one side only (:func:`one_sided_views`) the asymmetry goes: a ``normal`` limb's middle and end joints
    need ``min_views_amputation`` views, ``min_views`` under their own label (:func:`unseen_from_one_side`).
    Without a trusted torso to check the limb's root joint against, a root with a rival of ``min_views`` views
    cannot anchor an amputation. Rival points are hypotheses too: an amputation stands only when no rival
    substitution looks intact, and a normal limb only when no rival backed by ``normal_rival_share`` of the
    winner's support looks amputated; an arm's stump that two views or fewer tell from an intact arm, and
    fewer than ``min_views_amputation`` see on its own, also yields to a rival wrist of any support within
    ``intact_rival`` of an intact forearm's length from the elbow. A stump below the joint (by the
    intra-limb check, or under ``stump_reach`` on an upper segment at least ``whole_upper`` of the typical)
    rests on its end joint's place: when only one view tells that place from an intact limb's, the end
    joint needs ``min_views_amputation`` views, and ``min_views`` apart from other joints if it lies within
    the rays' tolerance of the middle joint.
    """

    intra_ratio: float = 0.40
    left_right_ratio: float = 0.50
    doubt_margin: float = 0.05
    normal_intra: float = 0.50
    stump_reach: float = 0.60
    whole_upper: float = 0.80
    short_reach: float = 0.80
    stump_like_reach: tuple[float, float] = (0.75, 0.60)
    stump_lower: float = 0.50
    min_adult_reach_m: tuple[float, float] = (0.42, 0.62)  # arm, leg: a 1.45 m adult's
    max_intra_ratio: float = 1.6
    long_upper: float = 1.25
    max_reach: float = 1.4
    max_segment_margin: float = 1.3
    torso_side_tolerance: float = 0.25
    torso_width_tolerance: float = 0.30
    adult_margin: float = 0.10
    max_torso_twist_deg: float = 60.0
    facing_margin_m: float = 0.05
    nose_rise: float = 0.1
    min_views: int = 3
    min_views_amputation: int = 4
    min_views_normal: int = 2
    min_view_fraction: float = 0.15
    min_spread_deg: float = 60.0
    max_rms_error_m: float = 0.07
    min_rival_views: int = 4
    max_rival_share: float = 0.5
    normal_rival_share: float = 1.0
    intact_chord: tuple[float, float] = (0.85, 1.1)
    intact_lower: tuple[float, float] = (0.75, 1.25)
    intact_rival: tuple[float, float] = (0.65, 1.35)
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
    exchanged: tuple[str, ...] = ()  # left/right joints exchanged back by :func:`untangle_sides`
    reseated: tuple[str, ...] = ()  # joints triangulated again within their parent's reach (:func:`reseat_out_of_reach`)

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
            "exchanged": list(self.exchanged),
            "reseated": list(self.reseated),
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

    ``lenient`` is the guard a ``normal`` verdict may use: ``min_views_normal`` views, no
    ``min_view_fraction`` and no ambiguity test (the caller checks every rival point instead).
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
    by_fraction = int(math.ceil(config.min_view_fraction * len(cameras)))
    need = config.min_views_normal if lenient else max(config.min_views, by_fraction)
    problems = []
    if used.size < need:
        problems.append(f"{used.size} of {len(cameras)} views agree, need {need}")
    if spread < config.min_spread_deg:
        problems.append(f"views span {spread:.0f} deg < {config.min_spread_deg:.0f}")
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
    """Whether the torso can scale the limbs: both sides about as long and as long as an adult's, shoulders
    about as wide as typical, the shoulder line turned less than ``max_torso_twist_deg`` from the hip line,
    and the nose (when located) on the chest's side.

    A torso with a mis-triangulated hip or shoulder would make every segment look short or long; both hips
    misplaced alike keep the sides equal, but make a torso no adult between ``MIN_STATURE_M`` and
    ``MAX_STATURE_M`` has (within ``adult_margin``). Two shoulders whose labels crossed keep the sides equal
    and the width typical, but turn the shoulder line around: no spine twists that far. Shoulders and hips
    both crossed make a mirror image of the torso, which only the face tells from the real one: the nose lies
    some 10 cm in front of the chest, so one more than ``facing_margin_m`` behind it is the mirror image (a
    nose further than 0.6 torso lengths from the shoulders, or less than ``nose_rise`` torso lengths above
    them, is itself misplaced, as on a shoulder, and tells nothing). The chest faces where the spine and the
    shoulder line say, or the spine and the hip line: in a mirror image both lines are turned, while one
    misplaced shoulder (or hip) tilts only its own line's chest, and would make the real torso look mirrored.
    """
    sides = [_length(points, f"{s}_shoulder", f"{s}_hip") for s in ("left", "right")]
    shoulder_line = points[KP["left_shoulder"]] - points[KP["right_shoulder"]]
    hip_line = points[KP["left_hip"]] - points[KP["right_hip"]]
    width, hips = float(np.linalg.norm(shoulder_line)), float(np.linalg.norm(hip_line))
    if not all(math.isfinite(v) and v > 1e-6 for v in (*sides, width, hips)):
        return False
    agree = min(sides) / max(sides) >= 1.0 - config.torso_side_tolerance
    adult = adult_torso(float(np.mean(sides)), config.adult_margin)
    shape = abs(width / np.mean(sides) / TYPICAL_SHOULDER_WIDTH - 1.0) <= config.torso_width_tolerance
    turn = float(shoulder_line @ hip_line) / (width * hips)
    shoulders = (points[KP["left_shoulder"]] + points[KP["right_shoulder"]]) / 2.0
    hip_centre = (points[KP["left_hip"]] + points[KP["right_hip"]]) / 2.0
    spine = shoulders - hip_centre
    chests = [np.cross(line, spine) for line in (shoulder_line, hip_line)]
    chests = [chest / norm for chest in chests if (norm := float(np.linalg.norm(chest))) > 1e-9]
    nose = points[KP["nose"]] - shoulders
    rise = float(nose @ spine) / max(float(np.linalg.norm(spine)), 1e-9)
    located = (np.all(np.isfinite(nose)) and bool(chests) and float(np.linalg.norm(nose)) <= 0.6 * float(np.mean(sides))
               and rise >= config.nose_rise * float(np.mean(sides)))
    facing = not located or any(float(nose @ chest) >= -config.facing_margin_m for chest in chests)
    return bool(agree and adult and shape and facing and turn >= math.cos(math.radians(config.max_torso_twist_deg)))


def _percent(value: float) -> str:
    return f"{100 * value:.0f} %"


@dataclass(frozen=True)
class _Verdict:
    """What a limb's lengths say on their own: ``amputation``, ``normal``, ``doubt`` or ``implausible``."""

    kind: str
    findings: str
    share: float = math.nan  # reach over the scale's, NaN without a scale
    marginal: bool = False  # an amputation by the short-reach rule alone, the intra-limb check silent
    upper_share: float = math.nan  # upper segment over the scale's typical one, on a reach under stump_reach


def _judge(limb: str, upper: float, lower: float, torso: float, other: tuple[float, float] | None,
           config: AmputationConfig) -> _Verdict:
    """Apply the proportion checks of :class:`AmputationConfig` to one limb's segment lengths.

    ``torso`` is NaN when the torso is not trusted; ``other`` is the other side's (upper, lower) when that
    side may serve as the scale.
    """
    kind = limb.split("_")[1]
    seg_up, seg_low = SEGMENT_NAMES[kind]
    if not (math.isfinite(upper) and math.isfinite(lower) and upper > 1e-9):
        return _Verdict("implausible", f"{seg_up} has no length")
    intra, reach = lower / upper, upper + lower
    longest = dict(zip((seg_up, seg_low), longest_segments(limb, config)))
    too_long = [f"{seg} {length:.3f} m is over {longest[seg]:.3f} m, {_percent(config.max_segment_margin)} of a "
                f"{MAX_STATURE_M:.1f} m adult's" for seg, length in ((seg_up, upper), (seg_low, lower)) if length > longest[seg]]
    scale_reach = TYPICAL_REACH[kind] * torso if math.isfinite(torso) else (math.nan if other is None else sum(other))
    shortest = config.min_adult_reach_m[0 if kind == "arm" else 1]
    # Cut above the joint, both segments are a few centimetres long and their ratio means nothing.
    stump_limit = config.stump_reach * (scale_reach if math.isfinite(scale_reach) else shortest)
    lower_share = SEGMENT_OF_STATURE[seg_low] / (SEGMENT_OF_STATURE[seg_up] + SEGMENT_OF_STATURE[seg_low])
    both_short = reach < stump_limit and lower < stump_limit * lower_share
    if intra > config.max_intra_ratio and not both_short:
        too_long.append(f"{seg_low} is {_percent(intra)} of the {seg_up} (> {_percent(config.max_intra_ratio)})")
    if too_long:
        return _Verdict("implausible", "; ".join(too_long))
    intra_text = f"{seg_low} {lower:.3f} m is {_percent(intra)} of the {seg_up} {upper:.3f} m" + (
        f" (< {_percent(config.intra_ratio)})" if intra < config.intra_ratio else "")
    # Every amputation shortens the lower segment (above the joint it is gone): an upper segment short
    # on its own is its root triangulated off the body, a shoulder on the head or a hip inside the torso.
    side_short = []
    if other is not None and lower < config.left_right_ratio * other[1]:
        side_short.append(f"{seg_low} is {_percent(lower / other[1])} of the other side's "
                          f"(< {_percent(config.left_right_ratio)})")
    clear = config.intra_ratio - config.doubt_margin
    misplaced = ""
    if math.isfinite(scale_reach):
        share = reach / scale_reach
        scale = f"reach {reach:.3f} m is {_percent(share)} of " + (
            f"the typical for a {torso:.2f} m torso" if math.isfinite(torso) else "the other side's")
        if share > config.max_reach:
            return _Verdict("implausible", f"{scale} (> {_percent(config.max_reach)})", share)
        upper_share = upper / (scale_reach * (1.0 - lower_share))
        # Every amputation shortens the lower segment: one as long as the span check calls whole
        # (``intact_lower``) leaves the reach short by the upper segment alone, its root misplaced.
        typical_lower = scale_reach * lower_share if other is None or math.isfinite(torso) else other[1]
        lower_whole = lower >= config.intact_lower[0] * typical_lower
        whose = "the typical" if math.isfinite(torso) else "the other side's"
        # A stump below the elbow leaves the upper arm whole: a much longer one has its elbow misplaced
        # towards the wrist, which also shortens the forearm. (A long thigh is mostly a hip triangulated
        # inside the body, which leaves the shank as it is.)
        stump_below = kind == "leg" or upper_share <= config.long_upper
        if lower_whole:
            misplaced = f"; the {seg_low} is {_percent(lower / typical_lower)} of {whose}: the {LIMBS[limb][0]} is misplaced"
        elif not stump_below:
            misplaced = f"; the {seg_up} is {_percent(upper_share)} of the typical: the {LIMBS[limb][1]} is misplaced"
        if share < config.stump_reach and not lower_whole:
            return _Verdict("amputation", f"{scale} (< {_percent(config.stump_reach)})", share, upper_share=upper_share)
        # On the torso's scale, a reach as short as a stump's below the joint (the upper segment and a third
        # of the lower) is one even when its end joint is predicted some way past the stump's end.
        by_ratio = intra < config.normal_intra or bool(side_short)
        stump_like = math.isfinite(torso) and share < config.stump_like_reach[0] and intra < config.stump_like_reach[1]
        if share < config.short_reach and (by_ratio or stump_like) and stump_below and not lower_whole:
            stump_text = [] if by_ratio else [
                f"reach under {_percent(config.stump_like_reach[0])}: a stump's below the {LIMBS[limb][1]}"]
            return _Verdict("amputation", "; ".join([f"{intra_text}, {scale} (< {_percent(config.short_reach)})"]
                                                    + side_short + stump_text), share, marginal=intra >= clear)
        # A long thigh leaves the shank as it is (see stump_below): a short shank is a stump whatever the reach.
        if kind == "leg" and intra < config.intra_ratio and lower < config.stump_lower * typical_lower:
            return _Verdict("amputation", f"{intra_text} and {_percent(lower / typical_lower)} of {whose} (< "
                            f"{_percent(config.stump_lower)}), {scale}: the {seg_up} is long by its root", share,
                            marginal=intra >= clear)
        longest = config.max_reach if math.isfinite(torso) else 1.0 / config.short_reach  # two sides differ little
        if intra >= config.intra_ratio and config.short_reach <= share <= longest:
            return _Verdict("normal", f"{seg_low}/{seg_up} {_percent(intra)}, {scale}", share)
    else:
        scale = f"reach {reach:.3f} m (no torso or other side to compare)"
        if reach < config.stump_reach * shortest:
            return _Verdict("amputation", f"{scale} is under {_percent(config.stump_reach)} of any adult's ({shortest:.2f} m)")
        # Without a scale, "full reach" is the reach no stump of even a 2.1 m adult attains.
        full = config.short_reach * MAX_STATURE_M * REACH_OF_STATURE[kind]
        # As ``long_upper`` with a scale: a stump below the elbow leaves an upper arm whole, and no longer
        # than the tallest adult's; a longer one has its elbow misplaced towards the wrist.
        longest_upper = MAX_STATURE_M * SEGMENT_OF_STATURE[seg_up]
        stump_below = kind == "leg" or upper <= longest_upper
        if not stump_below:
            misplaced = (f"; the {seg_up} {upper:.3f} m is longer than a {MAX_STATURE_M:.1f} m adult's "
                         f"({longest_upper:.3f} m): the {LIMBS[limb][1]} is misplaced")
        if intra < clear and reach < full and stump_below:
            return _Verdict("amputation", f"{intra_text}, {scale}")
        if intra >= config.normal_intra and reach >= shortest:
            return _Verdict("normal", f"{seg_low}/{seg_up} {_percent(intra)}, {scale}")
    return _Verdict("doubt", f"{seg_low}/{seg_up} {_percent(intra)}, {scale}: between a stump and an intact limb"
                    f"{misplaced}", share if math.isfinite(scale_reach) else math.nan)


def joint_places(skeleton: SkeletonFit, joint: str, config: AmputationConfig, share: float) -> list[np.ndarray]:
    """Where the joint may be: its point, then its rival point when that is a second cluster of at least
    ``min_views`` agreeing views and at least ``share`` of the joint's own support."""
    fit = skeleton.joints[KP[joint]]
    rival = fit.rival_point is not None and fit.rival >= config.min_views and fit.rival >= share * fit.inlier_count
    return [skeleton.points[KP[joint]]] + ([fit.rival_point] if rival else [])


def rival_lengths(limb: str, skeleton: SkeletonFit, config: AmputationConfig, share: float | None = None
                  ) -> list[tuple[float, float]]:
    """The limb's (upper, lower) lengths with each combination of its joints' rival points substituted.

    Rivals count from ``share`` (default ``max_rival_share``) of the joint's own support
    (:func:`joint_places`). The measured limb itself is not in the list; an empty list means no joint is
    ambiguous.
    """
    share = config.max_rival_share if share is None else share
    combos = itertools.product(*(joint_places(skeleton, j, config, share) for j in LIMBS[limb]))
    next(combos)  # every joint at its own point: the measured limb
    return [(float(np.linalg.norm(middle - root)), float(np.linalg.norm(end - middle))) for root, middle, end in combos]


def _joint_rays(limb: str, cameras: Sequence[Camera], keypoints: np.ndarray, config: AmputationConfig, k: int = 2
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """Camera centres and rays (n, 1, 3) of the confident detections of the limb's joint ``k`` (0 root,
    1 middle, 2 end), None without any."""
    joint = KP[LIMBS[limb][k]]
    pixels, conf = keypoints[:, joint, :2], keypoints[:, joint, 2]
    usable = usable_detections(pixels, conf, config.ransac.min_confidence)
    if not usable.any():
        return None
    return pixel_rays(np.stack([cam.projection for cam in cameras])[usable], pixels[usable][:, None])


def expected_lower(limb: str, points: np.ndarray) -> float:
    """The lower segment an intact limb with this upper segment would have (typical proportions)."""
    seg_up, seg_low = SEGMENT_NAMES[limb.split("_")[1]]
    return _length(points, *LIMBS[limb][:2]) * SEGMENT_OF_STATURE[seg_low] / SEGMENT_OF_STATURE[seg_up]


def end_rival_intact(limb: str, skeleton: SkeletonFit, config: AmputationConfig) -> bool:
    """Whether other views agree on a point for an arm's wrist where an intact arm would have it: the wrist's
    rival, however few views back it, within ``intact_rival`` of :func:`expected_lower` from the elbow.

    Arms only: a forearm is short against the rays' tolerance, and a wrist the body hides is detected near
    the elbow, so the few views that saw it whole make a weak rival rather than a cluster of their own.
    """
    fit = skeleton.joints[KP[LIMBS[limb][2]]]
    if not limb.endswith("arm") or fit.rival_point is None:
        return False
    low, high = config.intact_rival
    reach = float(np.linalg.norm(fit.rival_point - skeleton.points[KP[LIMBS[limb][1]]]))
    return low <= reach / expected_lower(limb, skeleton.points) <= high


def intact_alternative(limb: str, skeleton: SkeletonFit, cameras: Sequence[Camera], keypoints: np.ndarray,
                       config: AmputationConfig) -> tuple[int, int] | None:
    """Whether the views tell a stump from an intact limb: (views whose end-joint ray passes the stump end
    but not the best intact alternative, views that pass the alternative but not the stump end), or None
    when the lower segment a limb of this upper segment would have is too short to tell apart.

    A view that looks along the forearm (or shank) sees the wrist and the elbow on nearly one ray, so its
    detection backs a stump and a whole limb alike; only the views that back one of the two and not the
    other decide. The intact candidates are where each confident end-joint ray meets spheres around the
    middle joint of 0.8, 1 and 1.2 times the typical lower segment for this upper segment, at least a
    tolerance from the end joint. A ray through the mirror joint (the other wrist or ankle, where the
    detector's crossed labels gather) backs no candidate.
    """
    _, middle, end = (KP[j] for j in LIMBS[limb])
    points = skeleton.points
    tol = config.ransac.tolerance_m
    expected = expected_lower(limb, points)
    rays = _joint_rays(limb, cameras, keypoints, config)
    if rays is None or not (0.8 * expected >= 2.0 * tol and np.all(np.isfinite(points[[middle, end]]))):
        return None
    centres, dirs = rays
    offset = centres - points[middle]
    along = np.einsum("nd,nd->n", offset, dirs[:, 0])
    candidates = []
    for radius in expected * np.array([0.8, 1.0, 1.2]):
        disc = along**2 - (np.einsum("nd,nd->n", offset, offset) - radius**2)
        for t in (-along - np.sqrt(np.maximum(disc, 0.0)), -along + np.sqrt(np.maximum(disc, 0.0))):
            keep = (disc >= 0.0) & (t > 0.0)
            candidates.append(centres[keep] + t[keep, None] * dirs[keep, 0])
    stacked = np.concatenate(candidates)
    stacked = stacked[np.linalg.norm(stacked - points[end], axis=1) >= tol]
    here = ray_distances(points[end][None, None], centres, dirs)[0, 0] < tol
    if not len(stacked):
        return int(here.sum()), 0
    mirror = points[COCO_LIMB_MIRROR[end]]
    on_mirror = np.all(np.isfinite(mirror)) & (ray_distances(mirror[None, None], centres, dirs)[0, 0] < tol)
    on_mirror &= on_mirror.sum() >= 3  # a cluster of crossed labels, not a ray or two passing by
    there = (ray_distances(stacked[None], centres, dirs)[0] < tol) & ~on_mirror  # (candidates, views)
    only_here, only_there = (here & ~there).sum(axis=1), (there & ~here).sum(axis=1)
    best = int(np.argmax(only_there - only_here))
    return int(only_here[best]), int(only_there[best])


def views_of_its_own(limb: str, skeleton: SkeletonFit, cameras: Sequence[Camera], keypoints: np.ndarray,
                     config: AmputationConfig, k: int = 2) -> int:
    """How many views back the limb's joint ``k`` (default the end joint) with a detection of its own
    label whose ray passes no other joint's point (the limb's own joints below the root aside, and for the
    middle joint the root too: a stump ends next to the joint above it).

    A wrist lying by the hip (a prone body's arms) gathers the hip's and the elbow's mislabelled
    detections; those rays are already explained by the joints they pass, so only the others are evidence
    of the joint itself.
    """
    limb_joints = [KP[j] for j in LIMBS[limb]]
    joint = limb_joints[k]
    points = skeleton.points
    rays = _joint_rays(limb, cameras, keypoints, config, k)
    if rays is None or not np.all(np.isfinite(points[joint])):
        return 0
    centres, dirs = rays
    tol = config.ransac.tolerance_m
    beside = limb_joints[1:] if k == 2 else limb_joints  # a stump puts its end next to the joint above
    others = [j for j in range(len(points)) if j not in beside and np.all(np.isfinite(points[j]))]
    near_joint = ray_distances(points[joint][None, None], centres, dirs)[0, 0] < tol
    near_other = (ray_distances(points[others][None], centres, dirs)[0] < tol).any(axis=0)
    return int((near_joint & ~near_other).sum())


def _amputation_blocked(limb: str, verdict: _Verdict, quality: tuple[JointQuality, ...], strict: bool,
                        torso: float, rivals: list[str], intact: tuple[int, int] | None, own: tuple[int, int] | None,
                        config: AmputationConfig, *, intact_rival: bool = False, one_side: bool = False,
                        end_at_middle: bool = False) -> str:
    """Why a limb that looks amputated may not be called so (the asymmetric guard), or '' when it may.

    ``intact`` is (views that back the stump end only, views that back an intact end joint only), from
    :func:`intact_alternative`, or None when that test does not apply: no view for the stump alone, more
    views for the intact limb, or as many and at least two leave the limb not testable (one view each way
    is noise, except for a marginal verdict); so does a single view for the stump when the end joint's
    place alone decides the limb and fewer than ``min_views_amputation`` views see it, or it lies within
    the views' tolerance of the middle joint (``end_at_middle``: there its detections are the middle
    joint's as much as a stump's) and fewer than ``min_views`` views see it apart from other joints. Its
    place decides a stump below the joint: one the intra-limb check calls, or a reach under ``stump_reach``
    whose upper segment is at least ``whole_upper`` of the typical (above the joint the upper segment is
    cut short too, and the reach rests on both segments). And so do two views or fewer for the stump
    against one or more for the intact limb when other views agree on an intact place (``intact_rival``,
    :func:`end_rival_intact`) and fewer than ``min_views_amputation`` views see the end joint apart from
    other joints.
    ``own`` is :func:`views_of_its_own` for the end and the middle joint: the end joint needs two such
    views when its place alone decides (a marginal verdict), and the middle joint, whose place sets both
    segments, needs two when no trusted torso checks them. With the views on one side of the casualty only
    (``one_side``, :func:`one_sided_views`), a middle joint resting on two or more views lent from its mirror
    joint also needs ``min_views`` views of its own label: from one side the far limb's elbow or knee is
    mostly the near one's detections under the mirror label.
    """
    looks = f"it looks amputated: {verdict.findings}"
    root, middle, end = LIMBS[limb]
    if not strict:
        return "; ".join(q.reason for q in quality if not q.trusted) + f" ({looks})"
    few = [q.joint for q in quality if q.inliers < config.min_views_amputation]
    if few and not verdict.share < config.short_reach - config.doubt_margin:
        return (f"{', '.join(few)} seen in fewer than {config.min_views_amputation} views: an amputation then needs "
                f"the reach under {_percent(config.short_reach - config.doubt_margin)} too ({looks})")
    lent, own_label = quality[1].swapped, quality[1].inliers - quality[1].swapped
    if one_side and lent >= 2 and own_label < config.min_views:
        return (f"the views cover one side of the casualty only, {lent} lend the {middle} the other side's label and "
                f"{own_label} see it under its own, need {config.min_views} ({looks})")
    if not math.isfinite(torso) and quality[0].rival >= config.min_views:
        return f"{quality[0].rival} views put {root} elsewhere and no trusted torso says which is right ({looks})"
    if not math.isfinite(torso) and quality[0].swapped * 2 >= quality[0].inliers:
        return (f"{root} rests on the other side's detections in {quality[0].swapped} of its {quality[0].inliers} views "
                f"and no trusted torso vouches for it ({looks})")
    if intact is not None and intact[0] == 0:
        return f"no view tells the {end} at the stump from where an intact limb would have it ({looks})"
    # The end joint's place alone decides a stump below the joint: one by the intra-limb check, or a reach
    # under stump_reach on an upper segment left whole (above the joint the upper segment is cut short too).
    end_decides = not verdict.share < config.stump_reach or verdict.upper_share >= config.whole_upper
    one_view_tells = intact is not None and intact[0] == 1 and end_decides
    if one_view_tells and end in few:
        return (f"only one view tells the {end} at the stump from where an intact limb would have it, only "
                f"{quality[2].inliers} views see the {end}, and its place alone decides this limb ({looks})")
    if one_view_tells and end_at_middle and own is not None and own[0] < config.min_views:
        return (f"the {end} lies within the views' tolerance of the {middle}, only one view tells it at the stump "
                f"from where an intact limb would have it and only {own[0]} see it apart from other joints ({looks})")
    if (intact is not None and intact_rival and intact[0] <= 2 and intact[1] >= 1 and own is not None
            and own[0] < config.min_views_amputation):
        return (f"only {intact[0]} views tell the {end} at the stump from where an intact limb would have it, "
                f"{intact[1]} back that place, other views agree on a point there and only {own[0]} see the "
                f"{end} apart from other joints ({looks})")
    if intact is not None and (intact[0] < intact[1] or intact[0] == intact[1] >= (1 if verdict.marginal else 2)):
        return (f"ambiguous along the views: {intact[1]} views back the {end} where an intact limb would have it and "
                f"only {intact[0]} back it at the stump alone ({looks})")
    if own is not None and verdict.marginal and own[0] < 2:
        return (f"only {own[0]} view(s) see the {end} apart from other joints, and its place alone decides this "
                f"limb ({looks})")
    if own is not None and own[1] < 2 and not math.isfinite(torso):
        return f"only {own[1]} view(s) see the {middle} apart from other joints ({looks})"
    if "normal" in rivals:
        return f"ambiguous: {verdict.findings}, but another cluster of views puts a joint where the limb would be intact"
    return ""


def one_sided_views(cameras: Sequence[Camera], points: np.ndarray) -> bool:
    """Whether the cameras see the casualty from one side only: around the body's centre, in the plane the
    camera centres lie in, they leave a gap wider than a half turn (the thesis' Fig. 2.16 situation).

    Cameras nearly on a line (a short arc, whose plane their height noise would tilt at random) are taken
    in the plane through that line and the body. Fewer than three cameras, or no triangulated joint to
    stand for the body, count as one side."""
    body = points[np.all(np.isfinite(points), axis=1)]
    if len(cameras) < 3 or not len(body):
        return True
    centres = np.array([cam.centre for cam in cameras])
    centre = body.mean(axis=0)
    _, spread, axes = np.linalg.svd(centres - centres.mean(axis=0))
    first, second = axes[0], axes[1]
    if spread[1] < 0.3 * spread[0]:  # an arc under a half turn is at most this flat (0.44 for a half circle)
        towards = centres.mean(axis=0) - centre
        second = towards - (towards @ first) * first
        if np.linalg.norm(second) < 1e-9:  # the body on the cameras' line: they see it from both ends
            return False
        second = second / np.linalg.norm(second)
    offsets = centres - centre
    angles = np.sort(np.arctan2(offsets @ second, offsets @ first))
    gaps = np.diff(np.append(angles, angles[0] + 2.0 * np.pi))
    return bool(gaps.max() > np.pi)


def unseen_from_one_side(quality: tuple[JointQuality, ...], config: AmputationConfig) -> str:
    """Why a limb the views see from one side only may not be called ``normal``, or '' when it may.

    From one side the far limb's joints are mostly hidden, and what views still agree on there is the near
    limb's detections under the mirror label and the detector's guesses at hidden joints, which can draw an
    intact-looking limb over a stump. So there its middle and end joints need what an amputation needs:
    ``min_views_amputation`` views, ``min_views`` of them under their own label.
    """
    weak = [q for q in quality[1:] if q.inliers < config.min_views_amputation
            or q.inliers - q.swapped < config.min_views]
    return "; ".join(f"the views cover one side of the casualty only and {q.inliers} see the {q.joint}, "
                     f"{q.inliers - q.swapped} under its own label: a normal limb then needs "
                     f"{config.min_views_amputation}, {config.min_views} under its own" for q in weak)


def vouches(quality: JointQuality, reseated: Sequence[str], config: AmputationConfig) -> bool:
    """Whether a joint may vouch for a length on its own: trusted in ``min_views_amputation`` views, and
    where the views first put it (not triangulated again within reach)."""
    return quality.trusted and quality.inliers >= config.min_views_amputation and quality.joint not in reseated


def _span_intact(limb: str, skeleton: SkeletonFit, quality: tuple[JointQuality, ...], torso: float,
                 reseated: Sequence[str], config: AmputationConfig, *, chord: bool = True) -> str:
    """Why the limb is intact whatever one of its joints says, or '' when no span of it shows that.

    Two spans of a limb survive no amputation at full length: the chord from the root to the end joint (at
    most the reach, by the triangle inequality, while a stump keeps at most the upper segment and part of
    the lower one) and the lower segment itself (half of it at most is left below the joint, none above).
    So a chord over ``intact_chord`` of the typical reach proves the limb whole even when the middle joint
    (a hidden elbow or knee) is misplaced or seen too seldom, and a lower segment over ``intact_lower`` of
    the typical one does the same for a misplaced root (a hip inside the body). Each span needs its two
    joints trusted in ``min_views_amputation`` views and a scale: the trusted torso, else (a hip inside
    the body is the torso joint most often misplaced) the torso length a trusted pair of shoulders implies,
    else, for an arm's lower segment, the legs' (:func:`legs_scale`).
    An upper bound catches a misplaced end joint, and a rival cluster of either joint that would move the
    span out of its range leaves the question open, as does a joint of the span that had to be
    triangulated again within reach (``reseated``: the views first put it elsewhere). Without ``chord``
    only the lower segment speaks (for a scale that says nothing of the root).
    """
    if not math.isfinite(torso):
        return ""
    kind = limb.split("_")[1]
    names = LIMBS[limb]
    lower = SEGMENT_OF_STATURE[SEGMENT_NAMES[kind][1]] / TORSO_OF_STATURE
    spans = ((0, 2, TYPICAL_REACH[kind] * torso, "reach", config.intact_chord),
             (1, 2, lower * torso, SEGMENT_NAMES[kind][1], config.intact_lower))
    for a, b, typical, what, (low, high) in spans[0 if chord else 1:]:
        if not all(vouches(quality[k], reseated, config) for k in (a, b)):
            continue
        ends = (joint_places(skeleton, names[k], config, 0.0) for k in (a, b))
        shares = [float(np.linalg.norm(q - p)) / typical for p, q in itertools.product(*ends)]
        if low <= min(shares) and max(shares) <= high:
            unsure = ", ".join(n for k, n in enumerate(names) if k not in (a, b))
            return (f"{names[b]} is {_percent(shares[0])} of the typical {what} from the {names[a]}, more than any "
                    f"stump leaves, whatever the {unsure}")
    return ""


def _face_checked(skeleton: SkeletonFit, cameras: Sequence[Camera], config: AmputationConfig) -> np.ndarray:
    """The skeleton's points without the nose unless the guard trusts it: the torso's mirror test rests on it."""
    points = skeleton.points.copy()
    if not joint_quality("nose", skeleton, cameras, config).trusted:
        points[KP["nose"]] = np.nan
    return points


def legs_scale(quality: dict[str, tuple[JointQuality, ...]], lengths: dict[str, tuple[float, float]],
               alone: dict[str, _Verdict], reseated: Sequence[str], config: AmputationConfig) -> float:
    """The torso length the intact legs' reach implies, NaN when no leg is trusted in ``min_views_amputation``
    views and intact on its own, or no adult has that torso.

    With a shoulder triangulated off the body neither the torso nor the shoulder width scales an arm;
    intact legs, whose joints that shoulder does not touch, still do.
    """
    torsos = [sum(lengths[leg]) / TYPICAL_REACH["leg"] for leg in ("left_leg", "right_leg")
              if alone[leg].kind == "normal" and all(vouches(q, reseated, config) for q in quality[leg])]
    implied = float(np.mean(torsos)) if torsos else math.nan
    return implied if adult_torso(implied, config.adult_margin) else math.nan


def shoulder_scale(points: np.ndarray, config: AmputationConfig) -> float:
    """The torso length the shoulder width implies, NaN when no adult's torso is that long (within
    ``torso_width_tolerance``): a shoulder triangulated onto the head would shrink every span's typical."""
    implied = _length(points, *TORSO_JOINTS[:2]) / TYPICAL_SHOULDER_WIDTH
    return implied if adult_torso(implied, config.torso_width_tolerance) else math.nan


def adult_torso(length: float, margin: float) -> bool:
    """Whether an adult between ``MIN_STATURE_M`` and ``MAX_STATURE_M`` tall has a torso this long (metres),
    within ``margin`` either way."""
    low, high = (TORSO_OF_STATURE * stature for stature in (MIN_STATURE_M, MAX_STATURE_M))
    return (1.0 - margin) * low <= length <= (1.0 + margin) * high


def crossed(points: np.ndarray, limb: str, ratio: float = 0.7) -> bool:
    """Whether the limb's middle joint lies much nearer the other side's root than its own (under ``ratio``
    of the distance): an elbow or knee there is the detector's labels crossing, not a pose a casualty
    holds. Straight legs put a knee at 0.9 of the distance to its own hip from the other."""
    root, middle, _ = LIMBS[limb]
    return _length(points, middle, LIMBS[OTHER_SIDE[limb]][0]) < ratio * _length(points, middle, root)


def check_limbs(
    skeleton: SkeletonFit, cameras: Sequence[Camera], *, keypoints: np.ndarray | None = None,
    reseated: Sequence[str] = (), config: AmputationConfig = AmputationConfig(),
) -> dict[str, LimbAssessment]:
    """Apply the guard, then the proportion checks of :class:`AmputationConfig`, to each of the four limbs.

    The other side is a scale only when its joints pass the guard, its own proportions (against the
    torso, or an adult's reach) look intact and its reach is one an adult can have (:func:`longest_reach`):
    a mis-triangulated or amputated limb there must not make this one look long or short. A limb that
    only passes the lenient guard may be called ``normal`` and is otherwise not testable with the strict
    guard's reason. Rival points are hypotheses too: a verdict stands only when no rival substitution
    gives the opposite one. With the ``keypoints`` (views x 17 x 3) the triangulation came from, an
    amputation must also be told apart from an intact limb by the views themselves
    (:func:`intact_alternative`). From one side of the casualty only, a ``normal`` limb needs its middle and
    end joints seen as an amputation would (:func:`unseen_from_one_side`).
    """
    pts = skeleton.points
    quality = {name: tuple(joint_quality(j, skeleton, cameras, config) for j in joints) for name, joints in LIMBS.items()}
    root_ok = {name: quality[name][0].trusted for name in LIMBS}  # the roots are the torso's four joints
    torso_ok = all(root_ok.values()) and torso_plausible(_face_checked(skeleton, cameras, config), config)
    torso = torso_length(pts) if torso_ok else math.nan
    shoulders_ok = root_ok["left_arm"] and root_ok["right_arm"]
    span_scale = torso if math.isfinite(torso) or not shoulders_ok else shoulder_scale(pts, config)
    lengths = {name: (_length(pts, r, m), _length(pts, m, e)) for name, (r, m, e) in LIMBS.items()}
    one_side = one_sided_views(cameras, pts)
    strict = {name: all(q.trusted for q in qs) for name, qs in quality.items()}
    # Joints seen in fewer than min_views views: one may still leave a limb normal, two leave it untested.
    seldom = {name: sum(q.inliers < config.min_views for q in qs) for name, qs in quality.items()}
    lenient = {name: strict[name] or (seldom[name] <= 1 and all(joint_quality(j, skeleton, cameras, config,
                                                                              lenient=True).trusted for j in joints))
               for name, joints in LIMBS.items()}
    alone = {name: _judge(name, *lengths[name], torso, None, config) for name in LIMBS}
    # Without the torso or the shoulders a root is misplaced: the legs scale an arm's lower segment alone
    # (from one side of the body, the far arm's is the near one's detections under the mirror label).
    arm_scale = math.nan if math.isfinite(span_scale) or one_side else legs_scale(quality, lengths, alone, reseated, config)
    out = {}
    for name in LIMBS:
        upper, lower = lengths[name]
        other = OTHER_SIDE[name]
        reference = lengths[other] if (lenient[other] and alone[other].kind == "normal"
                                       and not seldom[other] and sum(lengths[other]) <= longest_reach(other, config)
                                       and not set(LIMBS[other]) & set(reseated)) else None
        verdict = _judge(name, upper, lower, torso, reference, config)
        rivals = [_judge(name, *alt, torso, reference, config).kind for alt in rival_lengths(name, skeleton, config)]
        strong = [_judge(name, *alt, torso, reference, config).kind
                  for alt in rival_lengths(name, skeleton, config, config.normal_rival_share)]
        untrusted = "; ".join(q.reason for q in quality[name] if not q.trusted)
        if not lenient[name]:
            status, reason = "not_testable", untrusted
        elif verdict.kind == "implausible":
            status, reason = "not_testable", f"implausible proportions: {verdict.findings}"
        elif verdict.kind == "doubt":
            status, reason = "not_testable", f"too close to call: {verdict.findings}"
        elif verdict.kind == "amputation":
            intact, own = (None, None) if keypoints is None else (
                intact_alternative(name, skeleton, cameras, keypoints, config),
                (views_of_its_own(name, skeleton, cameras, keypoints, config),
                 views_of_its_own(name, skeleton, cameras, keypoints, config, 1)))
            blocked = _amputation_blocked(name, verdict, quality[name], strict[name], torso, rivals, intact, own,
                                          config, intact_rival=end_rival_intact(name, skeleton, config),
                                          one_side=one_side, end_at_middle=lower < config.ransac.tolerance_m)
            status, reason = ("not_testable", blocked) if blocked else ("amputation", verdict.findings)
        elif verdict.kind == "normal" and ("amputation" in strong or (not strict[name] and set(rivals) - {"normal"})):
            status, reason = "not_testable", (
                f"ambiguous: {verdict.findings}, but another cluster of views puts a joint where the limb would be short")
        else:
            support = "" if strict[name] else f" (lenient guard, normal only: {untrusted})"
            status, reason = "normal", f"{verdict.findings}{support}"
        if status != "not_testable" and root_ok[name] and root_ok[other] and crossed(pts, name):
            status, reason = "not_testable", (f"the {LIMBS[name][1]} lies much nearer the {LIMBS[OTHER_SIDE[name]][0]} "
                                              f"than its own: left and right labels crossed ({reason})")
        span = _span_intact(name, skeleton, quality[name], span_scale, reseated, config) if status == "not_testable" else ""
        if status == "not_testable" and not span and name.endswith("arm"):
            span = _span_intact(name, skeleton, quality[name], arm_scale, reseated, config, chord=False)
        if span:
            status, reason = "normal", f"{span} ({reason})"
        unseen = unseen_from_one_side(quality[name], config) if status == "normal" and one_side else ""
        if unseen:
            status, reason = "not_testable", f"{unseen} ({reason})"
        lr_upper, lr_lower = ((upper / reference[0], lower / reference[1]) if reference is not None
                              and min(reference) > 1e-9 else (math.nan, math.nan))
        intra = lower / upper if upper > 1e-9 else math.nan
        out[name] = LimbAssessment(name, status, reason, upper, lower, intra, lr_upper, lr_lower, quality[name])
    return out


def untangle_sides(skeleton: SkeletonFit, cameras: Sequence[Camera], config: AmputationConfig
                   ) -> tuple[SkeletonFit, list[str]]:
    """Exchange left and right joints whose labels the detector, not the body, crossed; returns what was
    exchanged.

    First the torso: shoulders (or hips) crossed turn the shoulder line against the hip line, and both
    crossed make a mirror image that faces backwards. Of the exchanges of the shoulders, the hips or both
    that make the torso plausible (:func:`torso_plausible`), the one that leaves the fewest labels to
    exchange is taken, the shoulders first on a tie: exchanged shoulders that leave both arms crossed
    take two more pairs (elbows and wrists) to explain what exchanged hips explain alone. A torso that
    only its nose turns round may instead have the nose misplaced (off the face), which counts as one
    label: the mirror exchange of a sound torso would leave both arms crossed, and the nose is then dropped
    (NaN in the skeleton) rather than the torso exchanged. Then each pair of limbs: a left and a right
    joint (and the joints below it) are exchanged when that makes two impossible limbs possible (both
    wrists labelled the other way gives two forearms of half a metre), and both middle and end joints
    when each middle joint lies on the other side (:func:`crossed`) and the exchange puts both back. Only
    limbs that are both wrong as measured are touched.
    """
    points, joints = _face_checked(skeleton, cameras, config), list(skeleton.joints)
    nose = skeleton.points[KP["nose"]]
    exchanged: list[str] = []

    def exchange(p: np.ndarray, names: Sequence[tuple[str, str]]) -> np.ndarray:
        trial = p.copy()
        for a, b in names:
            trial[[KP[a], KP[b]]] = trial[[KP[b], KP[a]]]
        return trial

    def keep(names: Sequence[tuple[str, str]]) -> None:
        nonlocal points
        points = exchange(points, names)
        for a, b in names:
            joints[KP[a]], joints[KP[b]] = joints[KP[b]], joints[KP[a]]
        exchanged.extend(f"{a} <-> {b}" for a, b in names)

    def exchanges_needed(names: Sequence[tuple[str, str]]) -> int:
        trial = exchange(points, names)
        both_crossed = sum(crossed(trial, left) and crossed(trial, right) for left, right in LIMB_PAIRS)
        return len(names) + 2 * both_crossed  # a crossed pair of limbs takes its middle and end joints

    shoulders, hips = ("left_shoulder", "right_shoulder"), ("left_hip", "right_hip")
    if not torso_plausible(points, config):
        plausible = [names for names in ((shoulders,), (hips,), (shoulders, hips))
                     if torso_plausible(exchange(points, names), config)]
        noseless = points.copy()
        noseless[KP["nose"]] = np.nan
        if torso_plausible(noseless, config):
            plausible.append(())  # the nose alone turns the torso round: it may be the joint misplaced
        if plausible:
            best = min(plausible, key=lambda names: exchanges_needed(names) + (0 if names else 1))
            if best:
                keep(best)
            else:
                points, nose = noseless, noseless[KP["nose"]]
    torso = torso_length(points) if torso_plausible(points, config) else math.nan
    for left, right in LIMB_PAIRS:
        def kinds(p: np.ndarray) -> list[str]:
            return [_judge(limb, *(_length(p, r, m), _length(p, m, e)), torso, None, config).kind
                    for limb, (r, m, e) in ((limb, LIMBS[limb]) for limb in (left, right))]
        limbs_below = [(LIMBS[left][k], LIMBS[right][k]) for k in (1, 2)]
        if crossed(points, left) and crossed(points, right):
            trial = exchange(points, limbs_below)
            if not (crossed(trial, left) or crossed(trial, right)):
                keep(limbs_below)
        if kinds(points) != ["implausible", "implausible"]:
            continue
        for names in (limbs_below[1:], limbs_below):  # the end joints alone, then the middle and end joints
            if "implausible" not in kinds(exchange(points, names)):
                keep(names)
                break
    points[KP["nose"]] = nose
    return SkeletonFit(points, tuple(joints)), exchanged


def longest_segments(limb: str, config: AmputationConfig) -> tuple[float, float]:
    """The longest upper and lower segment any adult has: ``max_segment_margin`` times a 2.1 m adult's."""
    return tuple(config.max_segment_margin * SEGMENT_OF_STATURE[seg] * MAX_STATURE_M  # type: ignore[return-value]
                 for seg in SEGMENT_NAMES[limb.split("_")[1]])


def longest_reach(limb: str, config: AmputationConfig) -> float:
    """The longest reach (upper plus lower segment) the other side may have to serve as a scale: a typical
    2.1 m adult's, ``adult_margin`` more. A longer one has a joint misplaced and makes this limb look short."""
    return (1.0 + config.adult_margin) * MAX_STATURE_M * REACH_OF_STATURE[limb.split("_")[1]]


def reseat_out_of_reach(skeleton: SkeletonFit, cameras: Sequence[Camera], keypoints: np.ndarray,
                        config: AmputationConfig, seed: int = 0) -> tuple[SkeletonFit, list[str]]:
    """Triangulate again each middle or end joint that lies further from its parent than any adult's
    segment reaches, from the views whose rays pass within that reach (:func:`triangulate_within`);
    returns the skeleton and the joints moved.

    Such a joint was won by a cluster of detections on another limb (a wrist label on the knees, both
    wrist labels on one wrist), which outnumbered the views of the joint itself; the limb would be not
    testable as measured. A middle joint must also stay within reach of an end joint its root can reach,
    and an end joint is reseated only from a middle joint within reach of its root. A new point needs
    ``min_views_normal`` views (with fewer than ``min_views`` it can only speak for an intact limb) and must
    not sit on another limb's joint, else the joint keeps its own (and the limb stays not testable). Mirror
    detections already explained by the mirror joint's point are not lent.
    """
    points, joints = skeleton.points.copy(), list(skeleton.joints)
    if not cameras:
        return skeleton, []
    tol = config.ransac.tolerance_m
    centres, dirs = pixel_rays(np.stack([cam.projection for cam in cameras]), keypoints[:, :, :2])
    moved = []

    def reach(a: int, b: int) -> float:
        return float(np.linalg.norm(points[b] - points[a])) if np.all(np.isfinite(points[[a, b]])) else math.nan

    for limb, names in LIMBS.items():
        root, middle, end = (KP[j] for j in names)
        up, low = longest_segments(limb, config)
        for child, balls in ((middle, [(root, up)] + ([(end, low)] if reach(root, end) <= up + low else [])),
                             (end, [(middle, low)])):
            if not reach(balls[0][0], child) > balls[0][1] or (child == end and not reach(root, middle) <= up):
                continue  # within reach, or nothing sound to reach from (a missing joint stays missing)
            mirror = COCO_LIMB_MIRROR[child]
            lend = keypoints[:, mirror].copy()
            if np.all(np.isfinite(points[mirror])):
                lend[ray_distances(points[mirror][None, None], centres, dirs[:, [mirror]])[0, 0] < tol, 2] = 0.0
            fit = triangulate_within(cameras, keypoints[:, child], lend, points[[k for k, _ in balls]],
                                     [r for _, r in balls], config=config.ransac, seed=seed)
            others = points[[j for j in range(len(points)) if j not in (root, middle, end)]]
            if fit.point is None or fit.inlier_count < config.min_views_normal or np.any(
                    np.linalg.norm(others - fit.point, axis=1) < tol):
                continue  # too few views, or another joint's point (its detections under this label)
            points[child], joints[child] = fit.point, fit
            moved.append(COCO_KEYPOINTS[child])
    return SkeletonFit(points, tuple(joints)), moved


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
    skeleton, exchanged = untangle_sides(
        triangulate_skeleton(list(cameras), kp, config=config.ransac, mirror=COCO_LIMB_MIRROR, seed=seed), cameras, config)
    skeleton, reseated = reseat_out_of_reach(skeleton, cameras, kp, config, seed)
    limbs = check_limbs(skeleton, cameras, keypoints=kp, reseated=reseated, config=config)
    torso = torso_length(skeleton.points)
    segments: dict[str, dict[str, float | None]] = {}
    for name, a in limbs.items():
        side, kind = name.split("_")
        for seg, length in zip(SEGMENT_NAMES[kind], (a.upper_m, a.lower_m)):
            segments[f"{side}_{seg}"] = {"length_m": _num(length), "normalised": _num(length / torso)}
    return AmputationAssessment(limbs=limbs, skeleton=skeleton, segments=segments, torso_m=torso, views=len(cameras),
                                exchanged=tuple(exchanged), reseated=tuple(reseated))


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
