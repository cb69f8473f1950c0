"""Planar and spatial poses: the small amount of geometry every layer shares."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(a: float) -> float:
    """An angle in (-pi, pi]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


@dataclass(frozen=True)
class SE2:
    """A planar pose (x, y, yaw) or a relative move in the body frame of the pose it applies to."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def compose(self, other: "SE2") -> "SE2":
        """This pose followed by ``other`` expressed in this pose's frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return SE2(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y,
                   wrap_angle(self.yaw + other.yaw))

    def inverse(self) -> "SE2":
        """The pose that undoes this one."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return SE2(-c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.yaw))

    def relative_to(self, base: "SE2") -> "SE2":
        """This pose in ``base``'s frame: ``base.compose(result) == self``."""
        return base.inverse().compose(self)

    def to_local(self, x: float, y: float) -> tuple[float, float]:
        """A world point in this pose's body frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return c * dx + s * dy, -s * dx + c * dy

    def to_world(self, x: float, y: float) -> tuple[float, float]:
        """A body-frame point in the world."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * x - s * y, self.y + s * x + c * y

    def matrix(self, z: float = 0.0) -> np.ndarray:
        """A 4x4 homogeneous transform, body to world, lifted to height ``z``."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)  # built in one call: the simulator asks twice a tick
        return np.array([[c, -s, 0.0, self.x], [s, c, 0.0, self.y], [0.0, 0.0, 1.0, z], [0.0, 0.0, 0.0, 1.0]],
                        dtype=float)


def is_proper_rotation(matrix: np.ndarray, atol: float = 1e-3) -> bool:
    """Whether a 3x3 matrix is a rotation within ``atol``: orthonormal with determinant +1 (not scaled,
    singular or mirrored). Entries are bounded first, so garbage is refused before its products overflow."""
    m = np.asarray(matrix, dtype=float)
    return bool(m.shape == (3, 3) and np.all(np.isfinite(m)) and np.abs(m).max() <= 1.0 + atol
                and np.allclose(m.T @ m, np.eye(3), atol=atol) and np.linalg.det(m) > 0.0)


def rot_z(a: float) -> np.ndarray:
    """Rotation about z by ``a`` radians."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    """Rotation about y by ``a`` radians."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# The OpenCV optical frame (x right, y down, z forward) in a body frame that looks along +x (x forward, y left, z up).
BODY_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def look_rotation(forward: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """Rotation of an optical frame (OpenCV) whose z axis points along ``forward``, rolled by ``roll``.

    With no roll the image's x axis stays horizontal; looking straight up or down, it points along -y.
    """
    f = np.asarray(forward, dtype=float)
    f = f / np.linalg.norm(f)
    right = np.cross(f, np.array([0.0, 0.0, 1.0]))
    if np.linalg.norm(right) < 1e-9:
        right = np.array([0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    c, s = math.cos(roll), math.sin(roll)
    return np.column_stack([c * right + s * down, -s * right + c * down, f])


def look_at(eye: np.ndarray, target: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """4x4 camera-to-world pose (OpenCV optical frame) at ``eye`` looking at ``target``, world z up."""
    pose = np.eye(4)
    pose[:3, :3] = look_rotation(np.asarray(target, dtype=float) - np.asarray(eye, dtype=float), roll)
    pose[:3, 3] = eye
    return pose
