"""Re-registering a view whose camera pose is off, from the skeleton the other views agree on.

A phone's tracking jumps or an arm's encoder slips, and one view's pose is off by degrees and decimetres:
none of its rays pass near the joints the other views agree on, so every joint loses that view, and in a
capture of three or four views every joint drops under ``min_views`` and the whole body is not testable.
Such a view is wrong as a whole, not joint by joint: it misses (is no inlier of) most of the joints it
detects confidently. Its pose is then fitted to those joints (six parameters against a dozen or more
detections, a robust Gauss-Newton from the pose it was given), and the skeleton triangulated again.
The fitted pose is kept only if the view then agrees with most of the joints it detects: a view of
another person, or one whose detections are garbage, stays as it was.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.linalg import rq

from skills.physiology.triangulation import Camera, SkeletonFit, usable_detections

#: A view is misregistered when it is an inlier of under half the joints it detects confidently (of those
#: with a point), and it is fitted only when it detects at least ``MIN_JOINTS`` of them: six parameters
#: need a good margin of two-coordinate detections to be fitted robustly.
MIN_JOINTS = 8
ITERATIONS = 12


def misregistered(skeleton: SkeletonFit, keypoints: np.ndarray, min_confidence: float) -> list[int]:
    """Views that miss most of the joints they detect confidently (see the module docstring)."""
    has = np.all(np.isfinite(skeleton.points), axis=1)
    confident = usable_detections(keypoints[..., :2], keypoints[..., 2], min_confidence) & has[None]
    inlier = np.array([fit.inliers for fit in skeleton.joints]).T & confident  # (n, J)
    detected = confident.sum(axis=1)
    return [int(v) for v in np.flatnonzero((detected >= MIN_JOINTS) & (2 * inlier.sum(axis=1) < detected))]


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotation(omega: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: the rotation by ``|omega|`` radians about ``omega``."""
    angle = float(np.linalg.norm(omega))
    if angle < 1e-12:
        return np.eye(3)
    k = _skew(omega / angle)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def refit_pose(camera: Camera, pixels: np.ndarray, points: np.ndarray, tolerance_m: float) -> Camera:
    """The camera moved (rotated about its centre and shifted) to project ``points`` (m, 3) onto ``pixels``
    (m, 2): Gauss-Newton on the metric misses at the joints, Cauchy-weighted at a scale that starts at the
    median miss and shrinks to ``tolerance_m``, so that wrong detections do not pull the pose."""
    k, rot = rq(camera.projection[:, :3])
    signs = np.diag(np.sign(np.diag(k)))
    k, rot = k @ signs, signs @ rot
    t = np.linalg.solve(k, camera.projection[:, 3])
    rays = np.linalg.solve(k, np.column_stack([pixels, np.ones(len(pixels))]).T).T  # normalised image points
    for _ in range(ITERATIONS):
        xc = points @ rot.T + t  # camera-frame points (m, 3)
        z = xc[:, 2:3]
        miss = (rays[:, :2] - xc[:, :2] / z) * z  # metres across the ray at the joint's depth
        scale = max(tolerance_m, float(np.median(np.linalg.norm(miss, axis=1))))
        w = 1.0 / (1.0 + (np.linalg.norm(miss, axis=1) / scale) ** 2)
        # d(xc)/d(omega, tau) = [-[xc]x, I]; the miss (ray * z - xc_xy) changes by -(d xc_xy - ray d xc_z).
        d = np.zeros((len(points), 3, 6))
        d[:, :, 3:] = np.eye(3)
        d[:, 0, 1], d[:, 0, 2], d[:, 1, 2] = xc[:, 2], -xc[:, 1], xc[:, 0]  # -[xc]x, filled by its entries
        d[:, 1, 0], d[:, 2, 0], d[:, 2, 1] = -xc[:, 2], xc[:, 1], -xc[:, 0]
        jac = -(d[:, :2] - rays[:, :2, None] * d[:, 2:3])
        a = np.einsum("m,mki,mkl->il", w, jac, jac)
        b = -np.einsum("m,mki,mk->i", w, jac, miss)
        step = np.linalg.solve(a + 1e-9 * np.eye(6), b)
        delta = _rotation(step[:3])
        rot, t = delta @ rot, delta @ t + step[3:]
        if np.linalg.norm(step) < 1e-7:
            break
    projection = k @ np.column_stack([rot, t])
    return Camera(projection=projection, centre=-rot.T @ t, focal=camera.focal)


def reregistered(cameras: Sequence[Camera], keypoints: np.ndarray, skeleton: SkeletonFit, views: Sequence[int],
                 min_confidence: float, tolerance_m: float) -> list[Camera]:
    """The cameras with each of ``views`` fitted to the skeleton's joints it detects confidently."""
    out = list(cameras)
    has = np.all(np.isfinite(skeleton.points), axis=1)
    for v in views:
        use = usable_detections(keypoints[v, :, :2], keypoints[v, :, 2], min_confidence) & has
        out[v] = refit_pose(cameras[v], keypoints[v, use, :2], skeleton.points[use], tolerance_m)
    return out
