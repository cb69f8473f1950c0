"""What the views say about a limb's joints: how well each is triangulated (the guard's inputs,
:func:`joint_quality`), where else a joint may be (its rival cluster), and whether the rays themselves
tell a stump's end from where an intact limb's end joint would be.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.body_proportions import KP, LIMBS, expected_lower
from skills.physiology.keypoints import COCO_LIMB_MIRROR
from skills.physiology.triangulation import Camera, SkeletonFit, pixel_rays, ray_distances, reproject, usable_detections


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
            "spread_deg": json_number(self.spread_deg), "rms_error_px": json_number(self.rms_error_px),
            "rms_error_m": json_number(self.rms_error_m), "trusted": self.trusted, "reason": self.reason,
        }


def json_number(value: float) -> float | None:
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


def vouches(quality: JointQuality, reseated: Sequence[str], config: AmputationConfig) -> bool:
    """Whether a joint may vouch for a length on its own: trusted in ``min_views_amputation`` views, and
    where the views first put it (not triangulated again within reach)."""
    return quality.trusted and quality.inliers >= config.min_views_amputation and quality.joint not in reseated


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


#: The widest gap between cameras around the body that still counts as views all round. An arc under a half
#: turn leaves a gap over one, but measured in the cameras' plane, which their heights tilt, a body lying
#: below them can see a 160 deg arc of three views as leaving just under a half turn; a ring of four views or
#: more leaves about a quarter. Three eighths of a turn keeps both sides of the test well clear of it.
ONE_SIDED_GAP_RAD = 0.75 * math.pi


def _body_centre(points: np.ndarray) -> np.ndarray | None:
    """The mean of the triangulated joints, where the cameras' side of the body is measured from (None if none is)."""
    body = points[np.all(np.isfinite(points), axis=1)]
    return body.mean(axis=0) if len(body) else None


def one_sided_views(cameras: Sequence[Camera], points: np.ndarray) -> bool:
    """Whether the cameras see the casualty from one side only: around the body's centre, in the plane the
    camera centres lie in, they leave a gap wider than ``ONE_SIDED_GAP_RAD`` (the thesis' Fig. 2.16 situation).

    Cameras nearly on a line (a short arc, whose plane their height noise would tilt at random) are taken
    in the plane through that line and the body. Fewer than three cameras, or no triangulated joint to
    stand for the body, count as one side."""
    centre = _body_centre(points)
    if len(cameras) < 3 or centre is None:
        return True
    centres = np.array([cam.centre for cam in cameras])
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
    return bool(gaps.max() > ONE_SIDED_GAP_RAD)


#: How squarely the cameras must stand beside the body for one side of it to be the far side: the cosine of
#: the angle between the body's left-right axis and the direction to the cameras' centroid.
FAR_SIDE_COSINE = 0.5


def far_side(cameras: Sequence[Camera], points: np.ndarray) -> str | None:
    """Which side of the body (``"left"`` or ``"right"``) faces away from the cameras, or None when they do
    not stand clearly beside it (in front, behind, above) or the shoulders and hips are not triangulated.

    Meant for views from one side only (:func:`one_sided_views`): there the far limbs lie behind the body."""
    lateral = (points[KP["left_shoulder"]] - points[KP["right_shoulder"]]
               + points[KP["left_hip"]] - points[KP["right_hip"]])
    if not np.all(np.isfinite(lateral)) or not len(cameras):
        return None
    towards = np.mean([cam.centre for cam in cameras], axis=0) - _body_centre(points)
    norms = float(np.linalg.norm(lateral) * np.linalg.norm(towards))
    if norms < 1e-12:
        return None
    cosine = float(lateral @ towards) / norms
    if abs(cosine) < FAR_SIDE_COSINE:
        return None
    return "right" if cosine > 0 else "left"
