"""Casualty identity from the AprilTag (tag36h11) beside the body, read with cv2.aruco on camera frames.

Each decoded tag is placed on the ground by casting the ray through its centre from the frame's camera
pose, so a tag that belongs to a neighbouring casualty is not taken for this one's.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import cv2
import numpy as np

from hardware.frames import CameraFrame

_DETECTOR = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11),
                                    cv2.aruco.DetectorParameters())


@dataclass(frozen=True)
class TagSighting:
    """One decoded tag: its id, where it lies on the ground (odom frame, or None), and when.

    ``corners`` are the tag's four image corners in pixels, so the mission can keep a crop of what it read.
    """

    tag_id: int
    stamp: float
    ground_xy: tuple[float, float] | None
    corners: tuple[tuple[float, float], ...] = ()


def read_tags(frame: CameraFrame) -> list[TagSighting]:
    """Decode every tag36h11 marker in a frame and place each on the ground plane."""
    gray = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY) if frame.image.ndim == 3 else frame.image
    corners, ids, _ = _DETECTOR.detectMarkers(gray)
    if ids is None:
        return []
    k_inv = np.linalg.inv(frame.intrinsics.matrix())
    rot, origin = frame.camera_to_world[:3, :3], frame.camera_to_world[:3, 3]
    out = []
    for tag_corners, tag_id in zip(corners, ids.ravel()):
        u, v = tag_corners.reshape(-1, 2).mean(axis=0)
        ray = rot @ (k_inv @ np.array([u, v, 1.0]))
        ground = None
        if ray[2] < -1e-6:
            t = -origin[2] / ray[2]
            ground = (float(origin[0] + t * ray[0]), float(origin[1] + t * ray[1]))
        quad = tuple((float(cu), float(cv)) for cu, cv in tag_corners.reshape(-1, 2))
        out.append(TagSighting(int(tag_id), frame.stamp, ground, quad))
    return out


@dataclass
class TagVote:
    """Accumulates sightings near one casualty until one id has been read ``confirmations`` times."""

    near_xy: tuple[float, float]
    max_distance_m: float = 2.0
    confirmations: int = 2
    counts: Counter = field(default_factory=Counter)

    def add(self, sightings: list[TagSighting]) -> None:
        """Count the sightings that lie within ``max_distance_m`` of the casualty."""
        for s in sightings:
            if s.ground_xy is None:
                continue
            if np.hypot(s.ground_xy[0] - self.near_xy[0], s.ground_xy[1] - self.near_xy[1]) <= self.max_distance_m:
                self.counts[s.tag_id] += 1

    def decided(self) -> int | None:
        """The confirmed tag id, if one id has enough reads."""
        if not self.counts:
            return None
        tag_id, n = max(self.counts.items(), key=lambda kv: (kv[1], -kv[0]))
        return tag_id if n >= self.confirmations else None
