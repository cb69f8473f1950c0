"""ARKit's world in odometry: the phone's poses are anchored where its session began, the mission's are in odom.

ARKit's world is gravity-aligned (its y axis is the project's z, up), so it differs from the odometry frame by a
heading and a translation only. That transform is either configured (``fixed``) or estimated once, from the
first frame ARKit tracks normally, against where the robot says the camera is at that moment (``expected``:
the base's odometry, the gimbal's joints and the phone's mount). Every later pose goes through the same
transform, so ARKit's own tracking, smooth but anchored to nothing the robot knows, lands in odometry.
A new ARKit session (the phone's clock going backwards) starts a new world: the estimate is made again.
"""

from __future__ import annotations

import math
import threading
from typing import Callable

import numpy as np

from hardware.geometry import BODY_FROM_OPTICAL, SE2, rot_y, rot_z
from hardware.interfaces import GimbalAngles

ExpectedPose = Callable[[], "np.ndarray | None"]
"""Where the robot believes the phone's camera is now (camera-to-odom, 4x4, OpenCV axes), or None if unknown."""


def level(transform: np.ndarray) -> np.ndarray:
    """The gravity-aligned part of a rigid transform: the same translation, its rotation reduced to a heading."""
    m = np.asarray(transform, dtype=float)
    yaw = math.atan2(m[1, 0] - m[0, 1], m[0, 0] + m[1, 1])  # best rotation about z in the least-squares sense
    out = np.eye(4)
    out[:3, :3] = rot_z(yaw)
    out[:3, 3] = m[:3, 3]
    return out


def level_pose(camera_to_world: np.ndarray) -> np.ndarray:
    """A level frame at a camera: its position, x along the heading of its optical axis, z up (ARKit's origin)."""
    pose = np.asarray(camera_to_world, dtype=float)
    forward = pose[:3, 2] if math.hypot(pose[0, 2], pose[1, 2]) > 1e-6 else -pose[:3, 1]  # straight down: use up
    out = np.eye(4)
    out[:3, :3] = rot_z(math.atan2(forward[1], forward[0]))
    out[:3, 3] = pose[:3, 3]
    return out


def transform_from_config(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    """ARKit's world origin placed in odometry: position (m) and heading of its x axis (degrees, anticlockwise)."""
    out = np.eye(4)
    out[:3, :3] = rot_z(math.radians(yaw_deg))
    out[:3, 3] = (x, y, z)
    return out


def pan_tilt_camera_pose(odom: SE2, angles: GimbalAngles, mount_body: np.ndarray) -> np.ndarray:
    """Camera-to-odom of a camera on a pan-tilt gimbal at ``mount_body`` (body frame) of a base at ``odom``."""
    body = odom.matrix()
    rotation = rot_z(angles.yaw) @ rot_y(angles.pitch) @ BODY_FROM_OPTICAL
    out = np.eye(4)
    out[:3, :3] = body[:3, :3] @ rotation
    out[:3, 3] = body[:3, :3] @ np.asarray(mount_body, dtype=float) + body[:3, 3]
    return out


class WorldAlignment:
    """Maps camera poses from ARKit's world (project axes, z up) into odometry.

    With neither ``fixed`` nor ``expected`` it is the identity: ARKit's world is taken for odometry, as a phone
    whose session was started at the odometry origin would have it.
    """

    def __init__(self, *, fixed: np.ndarray | None = None, expected: ExpectedPose | None = None) -> None:
        if fixed is not None:
            fixed = np.asarray(fixed, dtype=float)
            if fixed.shape != (4, 4) or not np.all(np.isfinite(fixed)):
                raise ValueError(f"ARKit world alignment: expected a finite 4x4 transform, got shape {fixed.shape}")
            fixed = level(fixed)
        self.fixed = fixed
        self.expected = expected
        self._odom_from_world: np.ndarray | None = fixed
        self.aligned_at: float | None = None  # the phone timestamp of the frame the estimate came from
        self._lock = threading.Lock()

    @property
    def odom_from_world(self) -> np.ndarray | None:
        """The transform in use (None until the first normally tracked frame, when estimated)."""
        with self._lock:
            return None if self._odom_from_world is None else self._odom_from_world.copy()

    def reset(self) -> None:
        """A new ARKit session: forget the estimate (a configured transform stays)."""
        with self._lock:
            self._odom_from_world, self.aligned_at = self.fixed, None

    def to_odom(self, camera_to_world: np.ndarray, *, tracking: str = "normal", stamp: float = 0.0) -> np.ndarray:
        """One frame's camera pose in odometry; the first normally tracked frame fixes the estimate.

        Before the estimate exists a frame gets the robot's own belief (``expected``), or its ARKit pose if the
        robot has none.
        """
        pose = np.asarray(camera_to_world, dtype=float)
        with self._lock:
            transform = self._odom_from_world
        if transform is None and self.expected is not None:
            believed = self.expected()
            if believed is None:
                return pose
            if tracking != "normal":
                return np.asarray(believed, dtype=float)
            transform = level(believed @ np.linalg.inv(pose))
            transform[:3, 3] = believed[:3, 3] - transform[:3, :3] @ pose[:3, 3]  # the camera lands where believed
            with self._lock:
                self._odom_from_world, self.aligned_at = transform, stamp
        if transform is None:
            return pose
        return transform @ pose
