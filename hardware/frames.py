"""Sensor frames shared by every backend, so skills never care where a frame came from."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention: x right, y down, z forward)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraFrame:
    """One image with what a multi-view algorithm needs to use it: when, through which lens, from where.

    ``image`` is H x W x 3 uint8 in BGR order (OpenCV's). ``camera_to_world`` is a 4x4 homogeneous
    transform from the camera frame (OpenCV convention) to the odometry/world frame.
    """

    stamp: float
    image: np.ndarray
    intrinsics: Intrinsics
    camera_to_world: np.ndarray
    zoom: float = 1.0
    source: str = ""


@dataclass(frozen=True)
class LidarFrame:
    """One destaggered LiDAR panorama with the 1:1 pixel-to-point correspondence kept.

    ``range_m`` is H x W float32 metres (0 = no return); ``signal``, ``near_ir``, ``reflectivity`` are
    H x W float32; ``xyz`` is H x W x 3 float32 metres in the sensor frame (x forward, y left, z up);
    row 0 is the highest beam. ``sensor_to_world`` is a 4x4 transform into the odometry/world frame.
    A channel the sensor profile lacks is an all-zero array, named in ``missing``.
    """

    stamp: float
    range_m: np.ndarray
    signal: np.ndarray
    near_ir: np.ndarray
    reflectivity: np.ndarray
    xyz: np.ndarray
    sensor_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    missing: tuple[str, ...] = ()
