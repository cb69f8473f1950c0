"""Ground-plane fit on a LiDAR panorama: the reference every height test in people detection uses.

RANSAC over a deterministic subsample of the points below the sensor, limited to planes within
``max_tilt_deg`` of the sensor's horizontal (so a wall never wins), then a least-squares refit on the
inliers. Heights are signed distances to the plane, positive on the sensor's side.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class GroundPlane:
    """Plane ``normal . p + offset = 0`` in the sensor frame, ``normal`` pointing up (towards the sensor)."""

    normal: np.ndarray
    offset: float
    inliers: int
    rmse_m: float
    diagnostics: dict = field(default_factory=dict)

    @property
    def sensor_height_m(self) -> float:
        """Height of the sensor origin above the plane."""
        return float(self.offset)

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed height above the plane of points (... x 3, sensor frame)."""
        return points @ self.normal + self.offset

    def to_ground_frame(self) -> np.ndarray:
        """3x3 rotation taking sensor-frame vectors to a frame whose z is the plane normal (x kept forward)."""
        z = self.normal / np.linalg.norm(self.normal)
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
        if np.linalg.norm(x) < 1e-6:
            x = np.array([0.0, 1.0, 0.0]) - z[1] * z
        x /= np.linalg.norm(x)
        return np.vstack([x, np.cross(z, x), z])


def fit_ground_plane(xyz: np.ndarray, valid: np.ndarray, *, max_tilt_deg: float = 25.0, inlier_m: float = 0.05,
                     max_distance_m: float = 30.0, sample: int = 3000, iterations: int = 64,
                     min_inliers: int = 150, seed: int = 0) -> GroundPlane | None:
    """Fit the ground under the sensor; None when too few points support any near-horizontal plane.

    ``xyz`` is H x W x 3 (sensor frame), ``valid`` the H x W mask of returns to consider.
    """
    stride = max(1, int(np.sqrt(valid.size / (8 * sample))))
    pts = xyz[::stride, ::stride][valid[::stride, ::stride]]
    if pts.shape[0] == 0:
        return None
    horizontal = np.hypot(pts[:, 0], pts[:, 1])
    below = pts[(pts[:, 2] < -0.1) & (horizontal < max_distance_m) & (horizontal > 0.3)]
    if below.shape[0] < min_inliers // stride**2:
        return None
    step = max(1, below.shape[0] // sample)
    cand = below[::step].astype(np.float64)
    rng = np.random.default_rng(seed)
    tri = cand[rng.integers(0, cand.shape[0], size=(iterations, 3))]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    keep = norms > 1e-9
    normals = normals[keep] / norms[keep, None]
    normals *= np.sign(normals[:, 2:3] + 1e-12)
    offsets = -np.einsum("ij,ij->i", normals, tri[keep, 0])
    upright = (normals[:, 2] >= np.cos(np.radians(max_tilt_deg))) & (offsets > 0.0)
    if not np.any(upright):
        return None
    normals, offsets = normals[upright], offsets[upright]
    # Products written out, not matrix calls: a threaded BLAS on a busy machine takes milliseconds for these.
    # (in place, the same sums in the same order: one candidate-by-plane buffer instead of six)
    cx, cy, cz = cand[:, 0:1], cand[:, 1:2], cand[:, 2:3]
    residual = cx * normals[:, 0]
    term = np.empty_like(residual)
    residual += np.multiply(cy, normals[:, 1], out=term)
    residual += np.multiply(cz, normals[:, 2], out=term)
    residual += offsets
    counts = (np.abs(residual, out=residual) < inlier_m).sum(axis=0)
    best = int(np.argmax(counts))
    normal, offset = normals[best], offsets[best]
    bx, by, bz = (below[:, k].astype(np.float64) for k in range(3))
    for _ in range(2):
        near = np.abs(bx * normal[0] + by * normal[1] + bz * normal[2] + offset) < inlier_m
        if int(near.sum()) < min_inliers // stride**2:
            return None
        inl = below[near][:: max(1, int(near.sum()) // sample)].astype(np.float64)  # thousands fix a plane
        centre = inl.sum(axis=0) / inl.shape[0]  # inl.mean(axis=0), without its dispatch
        d = inl - centre
        cov = np.empty((3, 3))
        for i in range(3):
            for j in range(i, 3):
                cov[i, j] = cov[j, i] = (d[:, i] * d[:, j]).sum() / d.shape[0]  # np.mean of the products
        _, vecs = np.linalg.eigh(cov)
        normal = vecs[:, 0] * np.sign(vecs[2, 0] + 1e-12)
        offset = -float(normal @ centre)
    if normal[2] < np.cos(np.radians(max_tilt_deg)) or offset <= 0.0:
        return None
    res = d @ normal
    return GroundPlane(normal=normal, offset=offset, inliers=int(near.sum()), rmse_m=float(np.sqrt(np.mean(res**2))),
                       diagnostics={"candidates": int(below.shape[0]), "tilt_deg": float(np.degrees(np.arccos(normal[2])))})
