"""Amputation detection from a triangulated skeleton (thesis section 2.4, stage 3).

A keypoint detector still predicts a missing wrist or ankle, confidently and close to its parent joint;
triangulated, that gives a short segment. The views are triangulated robustly
(:mod:`~skills.physiology.triangulation`), each joint gets a covariance from its own views
(:mod:`~skills.physiology.joint_uncertainty`), and each limb one decision: the likelihood of its segment
lengths if intact against if a stump (:mod:`~skills.physiology.limb_decision`), ``not_testable`` where the
evidence does not decide. This module holds the pipeline, its result and the window skill.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, Sequence

import numpy as np

from hardware.frames import CameraFrame
from skills.outcome import SkillOutcome
from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.body_proportions import KP, LIMBS, OTHER_SIDE, SEGMENT_NAMES, torso_length
from skills.physiology.joint_uncertainty import JointUncertainty, joint_uncertainties, json_number
from skills.physiology.keypoints import COCO_KEYPOINTS, COCO_LIMB_MIRROR, KeypointDetector, central_person
from skills.physiology.limb_decision import LimbDecision, decide_limbs
from skills.physiology.triangulation import Camera, JointFit, SkeletonFit, triangulate_skeleton
from skills.physiology.view_registration import misregistered, reregistered

LimbStatus = Literal["normal", "amputation", "not_testable"]
EXTREMITY_LIMBS = {"trauma_upper_ext": ("left_arm", "right_arm"), "trauma_lower_ext": ("left_leg", "right_leg")}
#: DTC codes for trauma_upper_ext / trauma_lower_ext (dtc_report.md).
CODE_NORMAL, CODE_AMPUTATION, CODE_NOT_TESTABLE = 0, 2, 3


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
    joints: tuple[JointUncertainty, ...]
    llr: float = math.nan  # log-likelihood ratio, stump over intact (nats)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "status": self.status, "reason": self.reason, "upper_m": json_number(self.upper_m),
            "lower_m": json_number(self.lower_m), "intra_ratio": json_number(self.intra_ratio),
            "left_right_upper_ratio": json_number(self.left_right_upper_ratio),
            "left_right_lower_ratio": json_number(self.left_right_lower_ratio),
            "llr": json_number(self.llr), "joints": [q.to_dict() for q in self.joints],
        }


@dataclass(frozen=True)
class ExtremityCall:
    """A DTC extremity field: ``code`` 0 normal or 2 amputation, None when not testable (``reason``)."""

    field: str
    code: int | None
    reason: str


@dataclass(frozen=True)
class AmputationAssessment:
    """All four limbs, the skeleton they came from, the segment lengths (raw and torso-normalised) and the
    stature the decision scaled them by."""

    limbs: dict[str, LimbAssessment]
    skeleton: SkeletonFit
    segments: dict[str, dict[str, float | None]]
    torso_m: float
    views: int
    stature_m: float = math.nan
    reregistered: tuple[int, ...] = ()  # views whose camera pose was fitted to the skeleton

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
            "torso_m": json_number(self.torso_m),
            "views": self.views,
            "stature_m": json_number(self.stature_m),
            "details": {name: a.to_dict() for name, a in self.limbs.items()},
            "fields": {f: self.extremity(f).code for f in EXTREMITY_LIMBS},
        }


def _ratio(a: float, b: float) -> float:
    """a / b, NaN when either is missing or b is zero."""
    return a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else math.nan


def _assessment(decision: LimbDecision, others: dict[str, LimbDecision], joints: Sequence[JointUncertainty]
                ) -> LimbAssessment:
    """A limb's decision with its ratios (intra-limb, left/right) and its joints' uncertainty."""
    other = others[OTHER_SIDE[decision.limb]]
    return LimbAssessment(
        limb=decision.limb, status=decision.status, reason=decision.reason,  # type: ignore[arg-type]
        upper_m=decision.upper_m, lower_m=decision.lower_m,
        intra_ratio=_ratio(decision.lower_m, decision.upper_m),
        left_right_upper_ratio=_ratio(decision.upper_m, other.upper_m),
        left_right_lower_ratio=_ratio(decision.lower_m, other.lower_m),
        joints=tuple(joints[KP[j]] for j in LIMBS[decision.limb]), llr=decision.llr)


#: A second cluster of views is an alternative point only when it holds at least this share of the views the
#: joint rests on, and never fewer than ``RIVAL_MIN_VIEWS``: at 24 views or fewer that is the floor itself, but in
#: a long capture (the mission's window gives 100 and more) a handful of confused views always agree somewhere.
#: Any two rays pass close to some point, so two confused views agreeing is chance, not a second place; the
#: joint's own point may rest on two views (it is the best-supported one, and its covariance says how loose).
RIVAL_SHARE = 1.0 / 8.0
RIVAL_MIN_VIEWS = 3


def _rival_floor(fit: JointFit) -> float:
    """How many views a rival cluster needs before it can make the joint ambiguous."""
    return max(float(RIVAL_MIN_VIEWS), RIVAL_SHARE * float(np.count_nonzero(fit.inliers)))


def assess_amputations(
    cameras: Sequence[Camera],
    keypoints: np.ndarray,
    *,
    config: AmputationConfig = AmputationConfig(),
    seed: int = 0,
) -> AmputationAssessment:
    """The whole pipeline on calibrated views: robust triangulation, each joint's covariance, one decision
    per limb.

    ``keypoints`` is views x 17 x (u, v, confidence); a view without a detection is all-zero confidence.
    """
    kp = np.asarray(keypoints, dtype=float)
    if kp.ndim != 3 or kp.shape[1:] != (len(COCO_KEYPOINTS), 3) or kp.shape[0] != len(cameras):
        raise ValueError(f"keypoints must be {len(cameras)} views x 17 x 3, got {kp.shape}")
    skeleton = triangulate_skeleton(cameras, kp, config=config.ransac, mirror=COCO_LIMB_MIRROR, seed=seed)
    cameras, skeleton, moved = _with_views_reregistered(cameras, kp, skeleton, config, seed)
    joints = joint_uncertainties(COCO_KEYPOINTS, skeleton, cameras, pixel_floor_px=config.pixel_floor_px,
                                 joint_floor_m=config.joint_floor_m)
    rivals = {j: fit.rival_point for j, fit in enumerate(skeleton.joints)
              if fit.rival_point is not None and fit.rival >= _rival_floor(fit)}
    decisions, scale = decide_limbs(skeleton.points, joints, config, rivals)
    limbs = {name: _assessment(d, decisions, joints) for name, d in decisions.items()}
    torso = torso_length(skeleton.points)
    segments: dict[str, dict[str, float | None]] = {}
    for name, a in limbs.items():
        side, kind = name.split("_")
        for seg, length in zip(SEGMENT_NAMES[kind], (a.upper_m, a.lower_m)):
            segments[f"{side}_{seg}"] = {"length_m": json_number(length), "normalised": json_number(_ratio(length, torso))}
    return AmputationAssessment(limbs=limbs, skeleton=skeleton, segments=segments, torso_m=torso,
                                views=len(cameras), stature_m=scale.mean, reregistered=moved)


def _with_views_reregistered(cameras: Sequence[Camera], keypoints: np.ndarray, skeleton: SkeletonFit,
                             config: AmputationConfig, seed: int) -> tuple[Sequence[Camera], SkeletonFit, tuple[int, ...]]:
    """The cameras and skeleton after fitting the misregistered views' poses (:mod:`~skills.physiology.
    view_registration`), and which views were moved; unchanged when none is, or when no moved view then
    agrees with most of the joints it detects."""
    ransac = config.ransac
    if ransac.method != "consensus":
        return cameras, skeleton, ()
    views = misregistered(skeleton, keypoints, ransac.min_confidence)
    if not views:
        return cameras, skeleton, ()
    moved = reregistered(cameras, keypoints, skeleton, views, ransac.min_confidence, ransac.tolerance_m)
    again = triangulate_skeleton(moved, keypoints, config=ransac, mirror=COCO_LIMB_MIRROR, seed=seed)
    still = set(misregistered(again, keypoints, ransac.min_confidence))
    kept = tuple(v for v in views if v not in still)
    if not kept:
        return cameras, skeleton, ()
    if len(kept) < len(views):  # the views that did not fit go back to the poses they came with
        moved = [moved[v] if v in kept else cam for v, cam in enumerate(cameras)]
        again = triangulate_skeleton(moved, keypoints, config=ransac, mirror=COCO_LIMB_MIRROR, seed=seed)
    return moved, again, kept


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
