"""What an adult body's limbs measure, and how much that varies from one adult to the next.

Segment lengths are shares of stature after Drillis and Contini (1966), as tabulated by Winter,
*Biomechanics and Motor Control of Human Movement* (4th ed., Fig. 4.1): upper arm 0.186, forearm 0.146,
thigh 0.245, shank 0.246. The torso as a skeleton measures it (a shoulder to the hip joint on the same side)
is the shoulder-to-hip height 0.288 leaning out by the shoulder's overhang (half the shoulder width 0.259
less half the hip-joint spacing, some 0.08): a chord of 0.30. Stature itself is the ANSUR II (2012) adult
spread, men and women pooled: mean 1.69 m, SD 0.09 m. How much a share varies between adults is the
decision's ``segment_cv`` (its default and its source are there).

Nothing here looks at views or thresholds; it is the anatomy the decision compares a skeleton with.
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
SEGMENT_NAMES = {"arm": ("upper_arm", "forearm"), "leg": ("thigh", "shank")}
#: Segment lengths as shares of stature (Drillis and Contini).
SEGMENT_OF_STATURE = {"upper_arm": 0.186, "forearm": 0.146, "thigh": 0.245, "shank": 0.246}
#: Same-side shoulder-to-hip-joint distance as a share of stature (see the module docstring).
TORSO_OF_STATURE = 0.30
#: Adult stature, pooled ANSUR II: mean and standard deviation (metres), and the range a torso may imply.
STATURE_M = (1.69, 0.09)
STATURE_RANGE_M = (1.30, 2.20)


def segment_shares(limb: str) -> tuple[float, float]:
    """The limb's (upper, lower) segment as shares of stature."""
    upper, lower = SEGMENT_NAMES[limb.split("_")[1]]
    return SEGMENT_OF_STATURE[upper], SEGMENT_OF_STATURE[lower]


def segment_length(points: np.ndarray, a: str, b: str) -> float:
    """The distance between two named joints (NaN when either has no point)."""
    return float(np.linalg.norm(points[KP[a]] - points[KP[b]]))


def torso_length(points: np.ndarray) -> float:
    """Mean same-side shoulder-to-hip distance (NaN if neither side has both joints)."""
    sides = [segment_length(points, f"{s}_shoulder", f"{s}_hip") for s in ("left", "right")]
    sides = [t for t in sides if math.isfinite(t)]
    return float(np.mean(sides)) if sides else math.nan
