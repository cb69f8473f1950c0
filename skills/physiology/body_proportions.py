"""What an adult body's limbs measure: the COCO joints of each limb, segment lengths as shares of stature
(Drillis and Contini), and the distances between a skeleton's joints that the amputation checks read.

Nothing here looks at views or thresholds; it is the anatomy the checks compare a skeleton with.
"""

from __future__ import annotations

import math

import numpy as np

from skills.physiology.keypoints import COCO_KEYPOINTS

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


def segment_length(points: np.ndarray, a: str, b: str) -> float:
    """The distance between two named joints (NaN when either has no point)."""
    return float(np.linalg.norm(points[KP[a]] - points[KP[b]]))


def torso_length(points: np.ndarray) -> float:
    """Mean same-side shoulder-to-hip distance: the scale segment lengths are normalised by (NaN if none)."""
    sides = [segment_length(points, f"{s}_shoulder", f"{s}_hip") for s in ("left", "right")]
    sides = [t for t in sides if math.isfinite(t)]
    return float(np.mean(sides)) if sides else math.nan


def adult_torso(length: float, margin: float) -> bool:
    """Whether an adult between ``MIN_STATURE_M`` and ``MAX_STATURE_M`` tall has a torso this long (metres),
    within ``margin`` either way."""
    low, high = (TORSO_OF_STATURE * stature for stature in (MIN_STATURE_M, MAX_STATURE_M))
    return (1.0 - margin) * low <= length <= (1.0 + margin) * high


def expected_lower(limb: str, points: np.ndarray) -> float:
    """The lower segment an intact limb with this upper segment would have (typical proportions)."""
    seg_up, seg_low = SEGMENT_NAMES[limb.split("_")[1]]
    return segment_length(points, *LIMBS[limb][:2]) * SEGMENT_OF_STATURE[seg_low] / SEGMENT_OF_STATURE[seg_up]


def crossed(points: np.ndarray, limb: str, ratio: float = 0.7) -> bool:
    """Whether the limb's middle joint lies much nearer the other side's root than its own (under ``ratio``
    of the distance): an elbow or knee there is the detector's labels crossing, not a pose a casualty
    holds. Straight legs put a knee at 0.9 of the distance to its own hip from the other."""
    root, middle, _ = LIMBS[limb]
    return segment_length(points, middle, LIMBS[OTHER_SIDE[limb]][0]) < ratio * segment_length(points, middle, root)
