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
triangulated again from the views that pass within reach. Last, an amputation must survive losing a view
its end joint rests on: when the limb looks intact without any one of most of them, or from one side of the
casualty no run without one of them calls it amputated again, it is not testable (:func:`rests_on_these_views`).

This module holds the verdicts and the pipeline. The anatomy they compare with is
:mod:`~skills.physiology.body_proportions`, the thresholds :mod:`~skills.physiology.amputation_config`, what
a limb's lengths say on their own :mod:`~skills.physiology.limb_proportions`, what the views say about its
joints :mod:`~skills.physiology.limb_evidence`, and the skeleton's repairs before the checks
:mod:`~skills.physiology.skeleton_repair`.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Literal, Sequence

import numpy as np

from hardware.frames import CameraFrame
from skills.outcome import SkillOutcome
from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.body_proportions import (
    LIMBS, OTHER_SIDE, SEGMENT_NAMES, SEGMENT_OF_STATURE, TORSO_OF_STATURE, TYPICAL_REACH, adult_torso, crossed,
    segment_length, torso_length,
)
from skills.physiology.keypoints import COCO_KEYPOINTS, COCO_LIMB_MIRROR, KeypointDetector, central_person
from skills.physiology.limb_evidence import (
    JointQuality, end_rival_intact, far_side, intact_alternative, joint_places, joint_quality, json_number,
    one_sided_views, rival_lengths, views_of_its_own, vouches,
)
from skills.physiology.limb_proportions import (
    LengthVerdict, judge_lengths, longest_reach, percent, shoulder_scale, torso_plausible,
)
from skills.physiology.skeleton_repair import face_checked, reseat_out_of_reach, untangle_sides
from skills.physiology.triangulation import Camera, SkeletonFit, triangulate_skeleton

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
    joints: tuple[JointQuality, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "status": self.status, "reason": self.reason, "upper_m": json_number(self.upper_m),
            "lower_m": json_number(self.lower_m), "intra_ratio": json_number(self.intra_ratio),
            "left_right_upper_ratio": json_number(self.left_right_upper_ratio),
            "left_right_lower_ratio": json_number(self.left_right_lower_ratio),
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
            "torso_m": json_number(self.torso_m),
            "views": self.views,
            "exchanged": list(self.exchanged),
            "reseated": list(self.reseated),
            "details": {name: a.to_dict() for name, a in self.limbs.items()},
            "fields": {f: self.extremity(f).code for f in EXTREMITY_LIMBS},
        }


def _amputation_blocked(limb: str, verdict: LengthVerdict, quality: tuple[JointQuality, ...], strict: bool,
                        torso: float, intact: tuple[int, int] | None, own: tuple[int, int] | None,
                        config: AmputationConfig, *, intact_rival: bool = False, one_side: bool = False,
                        end_at_middle: bool = False, far: bool = False) -> str:
    """Why a limb that looks amputated may not be called so (the asymmetric guard), or '' when it may.

    ``intact`` is (views that back the stump end only, views that back an intact end joint only), from
    :func:`intact_alternative`, or None when that test does not apply: no view for the stump alone, more
    views for the intact limb, or as many and at least two leave the limb not testable (one view each way
    is noise, except for a marginal verdict); so does a single view for the stump when the end joint's
    place alone decides the limb, it lies within the views' tolerance of the middle joint (``end_at_middle``:
    there its detections are the middle joint's as much as a stump's) and fewer than ``min_views`` views see
    it apart from other joints. Its place decides a stump below the joint: one the intra-limb check calls,
    or a reach under ``stump_reach`` whose upper segment is at least ``whole_upper`` of the typical (above
    the joint the upper segment is cut short too, and the reach rests on both segments). And so do two
    views or fewer for the stump against one or more for the intact limb when other views agree on an
    intact place (``intact_rival``, :func:`end_rival_intact`) and fewer than ``min_views_amputation`` views
    see the end joint apart from other joints.
    ``own`` is :func:`views_of_its_own` for the end and the middle joint: the end joint needs two such
    views when its place alone decides (a marginal verdict), and the middle joint, whose place sets both
    segments, needs two when no trusted torso checks them. With the views on one side of the casualty only
    (``one_side``, :func:`one_sided_views`), a middle joint resting on two or more views lent from its mirror
    joint also needs ``min_views`` views of its own label: from one side the far limb's elbow or knee is
    mostly the near one's detections under the mirror label; and on a limb on the far side of the body
    (``far``, :func:`far_side`) an end joint whose place alone decides needs ``min_views_far_end`` views:
    there it is mostly seen through the body, and a detector's guesses at a hidden joint fall towards its
    parent, where a stump would end.
    """
    looks = f"it looks amputated: {verdict.findings}"
    root, middle, end = LIMBS[limb]
    if not strict:
        return "; ".join(q.reason for q in quality if not q.trusted) + f" ({looks})"
    few = [q.joint for q in quality if q.inliers < config.min_views_amputation]
    if few and not verdict.share < config.short_reach - config.doubt_margin:
        return (f"{', '.join(few)} seen in fewer than {config.min_views_amputation} views: an amputation then needs "
                f"the reach under {percent(config.short_reach - config.doubt_margin)} too ({looks})")
    lent, own_label = quality[1].swapped, quality[1].inliers - quality[1].swapped
    if one_side and lent >= 2 and own_label < config.min_views:
        return (f"the views cover one side of the casualty only, {lent} lend the {middle} the other side's label and "
                f"{own_label} see it under its own, need {config.min_views} ({looks})")
    if not math.isfinite(torso) and quality[0].swapped * 2 >= quality[0].inliers:
        return (f"{root} rests on the other side's detections in {quality[0].swapped} of its {quality[0].inliers} views "
                f"and no trusted torso vouches for it ({looks})")
    if intact is not None and intact[0] == 0:
        return f"no view tells the {end} at the stump from where an intact limb would have it ({looks})"
    # The end joint's place alone decides a stump below the joint: one by the intra-limb check, or a reach
    # under stump_reach on an upper segment left whole (above the joint the upper segment is cut short too).
    end_decides = not verdict.share < config.stump_reach or verdict.upper_share >= config.whole_upper
    if far and end_decides and quality[2].inliers < config.min_views_far_end:
        return (f"the views see the casualty from one side only, the {limb} is on the far side, and the {end}, whose "
                f"place alone decides this limb, is seen in {quality[2].inliers} views, need {config.min_views_far_end} "
                f"({looks})")
    one_view_tells = intact is not None and intact[0] == 1 and end_decides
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
    return ""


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
            return (f"{names[b]} is {percent(shares[0])} of the typical {what} from the {names[a]}, more than any "
                    f"stump leaves, whatever the {unsure}")
    return ""


def legs_scale(quality: dict[str, tuple[JointQuality, ...]], lengths: dict[str, tuple[float, float]],
               alone: dict[str, LengthVerdict], reseated: Sequence[str], config: AmputationConfig) -> float:
    """The torso length the intact legs' reach implies, NaN when no leg is trusted in ``min_views_amputation``
    views and intact on its own, or no adult has that torso.

    With a shoulder triangulated off the body neither the torso nor the shoulder width scales an arm;
    intact legs, whose joints that shoulder does not touch, still do.
    """
    torsos = [sum(lengths[leg]) / TYPICAL_REACH["leg"] for leg in ("left_leg", "right_leg")
              if alone[leg].kind == "normal" and all(vouches(q, reseated, config) for q in quality[leg])]
    implied = float(np.mean(torsos)) if torsos else math.nan
    return implied if adult_torso(implied, config.adult_margin) else math.nan


def check_limbs(
    skeleton: SkeletonFit, cameras: Sequence[Camera], *, keypoints: np.ndarray | None = None,
    reseated: Sequence[str] = (), config: AmputationConfig = AmputationConfig(),
) -> dict[str, LimbAssessment]:
    """Apply the guard, then the proportion checks of :class:`AmputationConfig`, to each of the four limbs.

    The other side is a scale only when its joints pass the guard, its own proportions (against the
    torso, or an adult's reach) look intact and its reach is one an adult can have (:func:`longest_reach`):
    a mis-triangulated or amputated limb there must not make this one look long or short. A limb that
    only passes the lenient guard may be called ``normal`` and is otherwise not testable with the strict
    guard's reason. Rival points are hypotheses too: a ``normal`` verdict stands only when no rival
    substitution looks amputated. With the ``keypoints`` (views x 17 x 3) the triangulation came from, an
    amputation must also be told apart from an intact limb by the views themselves
    (:func:`intact_alternative`). From one side of the casualty only, a ``normal`` limb needs its middle and
    end joints seen as an amputation would (:func:`unseen_from_one_side`).
    """
    pts = skeleton.points
    quality = {name: tuple(joint_quality(j, skeleton, cameras, config) for j in joints) for name, joints in LIMBS.items()}
    root_ok = {name: quality[name][0].trusted for name in LIMBS}  # the roots are the torso's four joints
    torso_ok = all(root_ok.values()) and torso_plausible(face_checked(skeleton, cameras, config), config)
    torso = torso_length(pts) if torso_ok else math.nan
    shoulders_ok = root_ok["left_arm"] and root_ok["right_arm"]
    span_scale = torso if math.isfinite(torso) or not shoulders_ok else shoulder_scale(pts, config)
    lengths = {name: (segment_length(pts, r, m), segment_length(pts, m, e)) for name, (r, m, e) in LIMBS.items()}
    one_side = one_sided_views(cameras, pts)
    away = far_side(cameras, pts) if one_side else None
    strict = {name: all(q.trusted for q in qs) for name, qs in quality.items()}
    # Joints seen in fewer than min_views views: one may still leave a limb normal, two leave it untested.
    seldom = {name: sum(q.inliers < config.min_views for q in qs) for name, qs in quality.items()}
    lenient = {name: strict[name] or (seldom[name] <= 1 and all(joint_quality(j, skeleton, cameras, config,
                                                                              lenient=True).trusted for j in joints))
               for name, joints in LIMBS.items()}
    alone = {name: judge_lengths(name, *lengths[name], torso, None, config) for name in LIMBS}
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
        verdict = judge_lengths(name, upper, lower, torso, reference, config)
        rivals = [judge_lengths(name, *alt, torso, reference, config).kind for alt in rival_lengths(name, skeleton, config)]
        strong = [judge_lengths(name, *alt, torso, reference, config).kind
                  for alt in rival_lengths(name, skeleton, config, config.normal_rival_share)]
        untrusted = "; ".join(q.reason for q in quality[name] if not q.trusted)
        status: LimbStatus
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
            blocked = _amputation_blocked(name, verdict, quality[name], strict[name], torso, intact, own,
                                          config, intact_rival=end_rival_intact(name, skeleton, config),
                                          one_side=one_side, end_at_middle=lower < config.ransac.tolerance_m,
                                          far=away is not None and name.startswith(away))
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


def _triangulate_and_check(
    cameras: Sequence[Camera], keypoints: np.ndarray, config: AmputationConfig, seed: int,
) -> tuple[SkeletonFit, list[str], list[str], dict[str, LimbAssessment]]:
    """Triangulation, the skeleton's repairs and the limb checks, on one set of views."""
    skeleton, exchanged = untangle_sides(
        triangulate_skeleton(list(cameras), keypoints, config=config.ransac, mirror=COCO_LIMB_MIRROR, seed=seed),
        cameras, config)
    skeleton, reseated = reseat_out_of_reach(skeleton, cameras, keypoints, config, seed)
    limbs = check_limbs(skeleton, cameras, keypoints=keypoints, reseated=reseated, config=config)
    return skeleton, exchanged, reseated, limbs


def rests_on_these_views(limb: str, skeleton: SkeletonFit, verdicts_without: Callable[[int], dict[str, LimbAssessment]],
                         config: AmputationConfig, *, one_side: bool = False) -> str:
    """Why a limb called amputated is held back: it looks intact without any one of most of the views its
    end joint rests on (``intact_without_one`` of them or more), or, from one side of the casualty only
    (``one_side``), fewer than ``one_side_survivors`` of the runs without one of them still call it an
    amputation. Or '' when it is not held back.

    The end joint's consensus can win by a view over the true wrist or ankle, which a few detections near
    it, a detection on the elbow and a view along the forearm can pull to the stump's place. Then every one
    of those views is needed for the stump: leave out any of them and the end joint moves to where an
    intact limb has it. A stump's end is where most views put it; leaving out one of them leaves it there.
    ``verdicts_without(view)`` is the whole pipeline run again without that view. Holding back when a
    single such view is enough cost 1.3 % of the true amputations seen all round (seeds 863-882); three in
    four of them cost none. From one side of the casualty (the thesis' Fig. 2.16 situation), a stump that no
    run without one of its end joint's views calls again rests on every one of them: on seeds 863-942 that
    held back both one-sided false amputations and 2 % of the one-sided stumps (not testable is right there).
    All round the same test would cost some 0.3 % of the cases, mostly stumps whose end joint three views
    see, where any run without one of them leaves the joint untrusted.
    """
    end = LIMBS[limb][2]
    views = skeleton.joints[COCO_KEYPOINTS.index(end)].supporting
    needed = math.ceil(config.intact_without_one * len(views))
    survivors_needed = config.one_side_survivors if one_side else 0
    if needed < 1:  # no views to leave out
        return ""
    intact: list[str] = []
    survivors = 0
    for count, view in enumerate(views.tolist(), start=1):
        without = verdicts_without(view)[limb]
        if without.status == "normal":
            intact.append(without.reason)
        survivors += without.status == "amputation"
        if len(intact) + len(views) - count < needed and survivors >= survivors_needed:
            return ""
    if len(intact) >= needed:
        return (f"the limb looks intact without any one of {len(intact)} of the {len(views)} views the {end} rests on "
                f"(e.g. {intact[0]})")
    return (f"the views cover one side of the casualty only, and {survivors} of the {len(views)} runs without one "
            f"of the views the {end} rests on call the limb amputated again, need {survivors_needed}")


def assess_amputations(
    cameras: Sequence[Camera],
    keypoints: np.ndarray,
    *,
    config: AmputationConfig = AmputationConfig(),
    seed: int = 0,
) -> AmputationAssessment:
    """The whole pipeline on calibrated views: RANSAC triangulation, segment lengths, limb checks, and an
    amputation held back when it rests on those exact views (:func:`rests_on_these_views`).

    ``keypoints`` is views x 17 x (u, v, confidence); a view without a detection is all-zero confidence.
    """
    kp = np.asarray(keypoints, dtype=float)
    if kp.ndim != 3 or kp.shape[1:] != (len(COCO_KEYPOINTS), 3) or kp.shape[0] != len(cameras):
        raise ValueError(f"keypoints must be {len(cameras)} views x 17 x 3, got {kp.shape}")
    skeleton, exchanged, reseated, limbs = _triangulate_and_check(cameras, kp, config, seed)

    @functools.cache
    def verdicts_without(view: int) -> dict[str, LimbAssessment]:
        keep = np.arange(len(cameras)) != view
        return _triangulate_and_check([c for c, k in zip(cameras, keep) if k], kp[keep], config, seed)[3]

    one_side = one_sided_views(cameras, skeleton.points)
    for name, a in limbs.items():
        fragile = (rests_on_these_views(name, skeleton, verdicts_without, config, one_side=one_side)
                   if a.status == "amputation" else "")
        if fragile:
            limbs[name] = replace(a, status="not_testable", reason=f"{fragile}; with all of them: {a.reason}")
    torso = torso_length(skeleton.points)
    segments: dict[str, dict[str, float | None]] = {}
    for name, a in limbs.items():
        side, kind = name.split("_")
        for seg, length in zip(SEGMENT_NAMES[kind], (a.upper_m, a.lower_m)):
            segments[f"{side}_{seg}"] = {"length_m": json_number(length), "normalised": json_number(length / torso)}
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
