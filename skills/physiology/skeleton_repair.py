"""Repairs to a triangulated skeleton before the limb checks.

Left and right labels the detector crossed are exchanged back (:func:`untangle_sides`), and a middle or
end joint placed further from its parent than any adult's segment reaches is triangulated again from the
views within reach (:func:`reseat_out_of_reach`).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.body_proportions import KP, LIMB_PAIRS, LIMBS, crossed, segment_length, torso_length
from skills.physiology.keypoints import COCO_KEYPOINTS, COCO_LIMB_MIRROR
from skills.physiology.limb_evidence import joint_quality
from skills.physiology.limb_proportions import judge_lengths, longest_segments, torso_plausible
from skills.physiology.triangulation import Camera, SkeletonFit, pixel_rays, ray_distances, triangulate_within


def face_checked(skeleton: SkeletonFit, cameras: Sequence[Camera], config: AmputationConfig) -> np.ndarray:
    """The skeleton's points without the nose unless the guard trusts it: the torso's mirror test rests on it."""
    points = skeleton.points.copy()
    if not joint_quality("nose", skeleton, cameras, config).trusted:
        points[KP["nose"]] = np.nan
    return points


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
    points, joints = face_checked(skeleton, cameras, config), list(skeleton.joints)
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
        exchanges: tuple[tuple[tuple[str, str], ...], ...] = ((shoulders,), (hips,), (shoulders, hips))
        plausible = [names for names in exchanges if torso_plausible(exchange(points, names), config)]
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
            return [judge_lengths(limb, *(segment_length(p, r, m), segment_length(p, m, e)), torso, None, config).kind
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
