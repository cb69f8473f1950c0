"""A casualty's true 3D body: COCO-17 joints and limb-sized capsules, for every posture.

Limbs are built from unit directions and anthropometric segment lengths (fractions of stature, after
Drillis and Contini), so every posture has the same true segment lengths and an amputation changes only
the limb it names. Joints an amputation removed are kept at the stump end and flagged absent: that is
where a keypoint detector tends to put them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hardware.sim.world import Casualty

COCO_KEYPOINTS: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
)
KP = {name: i for i, name in enumerate(COCO_KEYPOINTS)}

# Segment lengths as fractions of stature.
UPPER_ARM, FOREARM, THIGH, SHANK = 0.186, 0.146, 0.245, 0.246
SHOULDER_HALF_WIDTH, HIP_HALF_WIDTH = 0.12, 0.06
HIP_HEIGHT, TRUNK = 0.53, 0.288
BELOW_STUMP = 0.3   # share of the lower segment left after a below-elbow/knee amputation
ABOVE_STUMP = 0.4   # share of the upper segment left after an above-elbow/knee amputation
LYING_HALF_THICKNESS_M = 0.11

# (root joint, middle joint, end joint, upper length, lower length) per limb.
LIMB_CHAINS: dict[str, tuple[str, str, str, float, float]] = {
    "left_arm": ("left_shoulder", "left_elbow", "left_wrist", UPPER_ARM, FOREARM),
    "right_arm": ("right_shoulder", "right_elbow", "right_wrist", UPPER_ARM, FOREARM),
    "left_leg": ("left_hip", "left_knee", "left_ankle", THIGH, SHANK),
    "right_leg": ("right_hip", "right_knee", "right_ankle", THIGH, SHANK),
}


@dataclass(frozen=True)
class Skeleton:
    """True joint positions (17 x 3, site frame, metres) and which joints exist (an amputation removes some)."""

    points: np.ndarray
    present: np.ndarray

    def joint(self, name: str) -> np.ndarray:
        """One joint's position by COCO name."""
        return self.points[KP[name]]

    @property
    def hip_centre(self) -> np.ndarray:
        """Midpoint of the hips: the point the gimbal tracks and ARKit reports."""
        return (self.points[KP["left_hip"]] + self.points[KP["right_hip"]]) / 2.0

    @property
    def chest(self) -> np.ndarray:
        """A point on the sternum, two fifths of the way from the shoulders to the hips."""
        shoulders = (self.points[KP["left_shoulder"]] + self.points[KP["right_shoulder"]]) / 2.0
        return shoulders + 0.4 * (self.hip_centre - shoulders)

    @property
    def face(self) -> np.ndarray:
        """The face centre, between the eyes and the nose."""
        eyes = (self.points[KP["left_eye"]] + self.points[KP["right_eye"]]) / 2.0
        return (eyes + self.points[KP["nose"]]) / 2.0


@dataclass(frozen=True)
class Capsule:
    """A body part as a segment with a radius: what a LiDAR or a renderer sees of a limb."""

    part: str
    start: np.ndarray
    end: np.ndarray
    radius: float


def _unit(v: tuple[float, float, float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


# Limb directions in the standing body frame (x forward, y left, z up); left/right mirror on y.
_POSE_DIRECTIONS: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {
    "straight": {
        "arm": (_unit((0.0, 0.05, -1.0)), _unit((0.12, 0.02, -1.0))),
        "leg": (_unit((0.0, 0.0, -1.0)), _unit((0.0, 0.0, -1.0))),
    },
    "seated": {
        "arm": (_unit((-0.30, 0.15, -0.94)), _unit((-0.35, 0.08, -0.93))),
        "leg": (_unit((1.0, 0.03, 0.12)), _unit((1.0, 0.0, -0.16))),
    },
}


def _standing_body(height: float, pose: str) -> np.ndarray:
    """Joints in the standing body frame with the origin on the ground below the hip centre."""
    pts = np.zeros((17, 3))
    hip_z = HIP_HEIGHT * height if pose == "straight" else LYING_HALF_THICKNESS_M
    recline = 0.0 if pose == "straight" else -0.05 * height
    for side, sign in (("left", 1.0), ("right", -1.0)):
        pts[KP[f"{side}_hip"]] = (0.0, sign * HIP_HALF_WIDTH * height, hip_z)
        pts[KP[f"{side}_shoulder"]] = (recline, sign * SHOULDER_HALF_WIDTH * height, hip_z + TRUNK * height)
    neck = np.array([recline, 0.0, hip_z + TRUNK * height])
    pts[KP["nose"]] = neck + np.array([0.055, 0.0, 0.107]) * height
    for side, sign in (("left", 1.0), ("right", -1.0)):
        pts[KP[f"{side}_eye"]] = neck + np.array([0.045, sign * 0.018, 0.118]) * height
        pts[KP[f"{side}_ear"]] = neck + np.array([0.0, sign * 0.045, 0.112]) * height
    for limb, (root, mid, end, upper, lower) in LIMB_CHAINS.items():
        sign = 1.0 if limb.startswith("left") else -1.0
        d_up, d_low = _POSE_DIRECTIONS[pose]["arm" if limb.endswith("arm") else "leg"]
        mirror = np.array([1.0, sign, 1.0])
        pts[KP[mid]] = pts[KP[root]] + d_up * mirror * upper * height
        pts[KP[end]] = pts[KP[mid]] + d_low * mirror * lower * height
    return pts


def _posture_rotation(posture: str, heading: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation from the standing body frame to the site frame, and the body-frame point put at (x, y)."""
    d = np.array([np.cos(heading), np.sin(heading), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    if posture in ("standing", "seated"):
        x_axis, z_axis = d, up
    elif posture == "supine":
        x_axis, z_axis = up, d
    elif posture == "prone":
        x_axis, z_axis = -up, d
    elif posture == "side":  # lying on the right side, left side up
        z_axis, y_axis = d, up
        x_axis = np.cross(y_axis, z_axis)
    else:
        raise ValueError(f"unknown posture {posture!r}")
    y_axis = np.cross(z_axis, x_axis)
    return np.column_stack([x_axis, y_axis, z_axis]), x_axis


def skeleton(casualty: Casualty) -> Skeleton:
    """The casualty's true COCO-17 joints in the site frame, amputations applied."""
    height = casualty.height_m
    pose = "seated" if casualty.posture == "seated" else "straight"
    local = _standing_body(height, pose)
    present = np.ones(17, dtype=bool)
    for amputation in casualty.injuries.amputations:
        root, mid, end, _, _ = LIMB_CHAINS[amputation.limb]
        r, m, e = KP[root], KP[mid], KP[end]
        if amputation.level == "below":
            local[e] = local[m] + BELOW_STUMP * (local[e] - local[m])
            present[e] = False
        else:
            stump = local[r] + ABOVE_STUMP * (local[m] - local[r])
            local[m] = stump
            local[e] = stump
            present[m] = present[e] = False
    rotation, _ = _posture_rotation(casualty.posture, casualty.heading)
    hip_centre = (local[KP["left_hip"]] + local[KP["right_hip"]]) / 2.0
    lying = casualty.posture in ("supine", "prone", "side")
    world = (local - np.array([hip_centre[0], hip_centre[1], hip_centre[2] if lying else 0.0])) @ rotation.T
    if casualty.posture in ("supine", "prone"):
        world[:, 2] += LYING_HALF_THICKNESS_M
    elif casualty.posture == "side":
        world[:, 2] += SHOULDER_HALF_WIDTH * height + 0.05
    elif casualty.posture == "seated":
        world[:, 2] = np.maximum(world[:, 2], 0.02)
    world[:, 0] += casualty.x
    world[:, 1] += casualty.y
    return Skeleton(points=world, present=present)


_CAPSULE_RADII: tuple[tuple[str, str, str, float], ...] = (
    ("left_upper_arm", "left_shoulder", "left_elbow", 0.05), ("right_upper_arm", "right_shoulder", "right_elbow", 0.05),
    ("left_forearm", "left_elbow", "left_wrist", 0.04), ("right_forearm", "right_elbow", "right_wrist", 0.04),
    ("left_thigh", "left_hip", "left_knee", 0.08), ("right_thigh", "right_hip", "right_knee", 0.08),
    ("left_shank", "left_knee", "left_ankle", 0.055), ("right_shank", "right_knee", "right_ankle", 0.055),
)


def capsules(body: Skeleton) -> list[Capsule]:
    """Limb-sized shapes: head, torso, and each limb segment that still exists."""
    p = body.points
    shoulders = (p[KP["left_shoulder"]] + p[KP["right_shoulder"]]) / 2.0
    head = (p[KP["left_ear"]] + p[KP["right_ear"]]) / 2.0
    parts = [
        Capsule("head", head, head + 0.3 * (head - shoulders), 0.10),
        Capsule("torso", shoulders + 0.15 * (body.hip_centre - shoulders), body.hip_centre, 0.15),
    ]
    for part, a, b, radius in _CAPSULE_RADII:
        start, end = p[KP[a]], p[KP[b]]
        if np.linalg.norm(end - start) > 1e-6:
            parts.append(Capsule(part, start.copy(), end.copy(), radius))
    return parts
