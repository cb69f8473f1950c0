"""Multi-view triangulation of body joints: DLT with SVD, and the thesis' per-joint RANSAC (section 2.4).

Cameras arrive either in OpenCV's convention (x right, y down, z forward) or ARKit's (x right, y up, z
towards the viewer); :func:`to_opencv_pose` is the one place that converts, everything after it is OpenCV.
The DLT stacks the two cross-product rows ``u P3 - P1`` and ``v P3 - P2`` per view and takes the right
singular vector of the smallest singular value. Each row is scaled to unit length first, which makes the
algebraic residual of a view roughly its metric distance to the ray instead of growing with the focal
length, and leaves the exact (noiseless) solution unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

CameraConvention = Literal["opencv", "arkit"]
CONVENTIONS: tuple[str, ...] = ("opencv", "arkit")

#: ARKit camera axes (x right, y up, z towards the viewer) -> OpenCV camera axes (x right, y down, z forward).
_ARKIT_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])


def to_opencv_pose(camera_to_world: np.ndarray, convention: CameraConvention) -> np.ndarray:
    """A 4x4 camera-to-world pose in either convention, as the OpenCV-convention pose (the only conversion)."""
    pose = np.asarray(camera_to_world, dtype=float)
    if convention == "opencv":
        return pose.copy()
    if convention == "arkit":
        return pose @ _ARKIT_TO_OPENCV
    raise ValueError(f"unknown camera convention {convention!r}; expected one of {CONVENTIONS}")


@dataclass(frozen=True)
class Camera:
    """One calibrated view: its 3x4 projection matrix, its centre in the world frame and its focal length.

    ``focal`` (pixels, the geometric mean of fx and fy) turns a reprojection error into metres at a depth.
    """

    projection: np.ndarray
    centre: np.ndarray
    focal: float

    @classmethod
    def from_pose(
        cls, intrinsics: np.ndarray, camera_to_world: np.ndarray, *, convention: CameraConvention = "opencv"
    ) -> "Camera":
        """Build P = K [R | t] from a 3x3 K and a 4x4 camera-to-world pose, rejecting singular input."""
        k = np.asarray(intrinsics, dtype=float)
        pose = np.asarray(camera_to_world, dtype=float)
        if k.shape != (3, 3) or not np.all(np.isfinite(k)):
            raise ValueError(f"intrinsics must be a finite 3x3 matrix, got shape {k.shape}")
        if abs(np.linalg.det(k)) < 1e-9:
            raise ValueError("intrinsics matrix is singular (fx or fy is zero)")
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValueError(f"camera_to_world must be a finite 4x4 matrix, got shape {pose.shape}")
        rotation = pose[:3, :3]
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-3) or np.linalg.det(rotation) < 0.0:
            raise ValueError("camera_to_world rotation is not a proper rotation (singular, scaled or mirrored)")
        if not np.allclose(pose[3], (0.0, 0.0, 0.0, 1.0), atol=1e-9):
            raise ValueError("camera_to_world last row must be [0, 0, 0, 1]")
        pose = to_opencv_pose(pose, convention)
        rotation, centre = pose[:3, :3], pose[:3, 3]
        world_to_camera = np.hstack([rotation.T, (-rotation.T @ centre)[:, None]])
        return cls(projection=k @ world_to_camera, centre=centre.copy(), focal=float(np.sqrt(abs(k[0, 0] * k[1, 1]))))


def _dlt_homogeneous(projections: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Batched DLT: projections (..., m, 3, 4), pixels (..., m, 2) -> homogeneous points (..., 4)."""
    rows_u = points[..., 0:1] * projections[..., 2, :] - projections[..., 0, :]
    rows_v = points[..., 1:2] * projections[..., 2, :] - projections[..., 1, :]
    a = np.concatenate([rows_u, rows_v], axis=-2)
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    _, _, vt = np.linalg.svd(a)
    return vt[..., -1, :]


def triangulate_dlt(projections: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The 3D point seen at pixel ``points[i]`` through ``projections[i]`` for n >= 2 views, by DLT + SVD."""
    p = np.asarray(projections, dtype=float)
    x = np.asarray(points, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (3, 4):
        raise ValueError(f"projections must be n x 3 x 4, got {p.shape}")
    if x.shape != (p.shape[0], 2):
        raise ValueError(f"points must be n x 2 matching {p.shape[0]} projections, got {x.shape}")
    if p.shape[0] < 2:
        raise ValueError(f"triangulation needs at least two views, got {p.shape[0]}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(x))):
        raise ValueError("projections and points must be finite (no NaN or inf)")
    h = _dlt_homogeneous(p, x)
    if abs(h[3]) < 1e-12:
        raise ValueError("the views' rays are parallel: the point is at infinity")
    return h[:3] / h[3]


def reproject(projections: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (n x 2) and depths (n) of a world point in each view; depth <= 0 means behind the camera."""
    homogeneous = np.asarray(projections, dtype=float) @ np.append(np.asarray(point, dtype=float), 1.0)
    depth = homogeneous[:, 2]
    safe = np.where(np.abs(depth) < 1e-12, 1e-12, depth)
    return homogeneous[:, :2] / safe[:, None], depth


def _errors(projections: np.ndarray, pixels: np.ndarray, homogeneous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel errors and depths (batch, n) of homogeneous points (batch, 4) in n views; error inf behind."""
    proj = np.einsum("nij,bj->bni", projections, homogeneous)
    w = homogeneous[:, 3:4]
    depth = proj[..., 2] / np.where(w == 0.0, 1e-12, w)
    safe = np.where(np.abs(proj[..., 2]) < 1e-12, 1e-12, proj[..., 2])
    err = np.linalg.norm(proj[..., :2] / safe[..., None] - pixels[None], axis=-1)
    return np.where(depth > 0.0, err, np.inf), depth


def _reprojection_errors(projections: np.ndarray, pixels: np.ndarray, homogeneous: np.ndarray) -> np.ndarray:
    """Pixel errors (batch, n); inf behind a camera."""
    return _errors(projections, pixels, homogeneous)[0]


def _metric_errors(projections: np.ndarray, pixels: np.ndarray, focals: np.ndarray, homogeneous: np.ndarray) -> np.ndarray:
    """Reprojection errors as metres at the point's depth (pixel error x depth / focal), (batch, n)."""
    err, depth = _errors(projections, pixels, homogeneous)
    return err * np.abs(depth) / focals


@dataclass(frozen=True)
class JointFit:
    """One joint triangulated by RANSAC: the point (None if impossible), which views it used, and why.

    ``inliers`` and ``errors`` are indexed like the views given; ``errors`` is the final point's
    reprojection error in pixels (NaN for a view without a usable detection). ``candidates`` counts the
    views that passed the confidence filter; ``support`` marks the confident views whose ray passes within
    the consensus tolerance of the point (the inliers when no tolerance is set): how many views agree.
    """

    point: np.ndarray | None
    inliers: np.ndarray
    errors: np.ndarray
    candidates: int
    reason: str
    support: np.ndarray | None = None

    @property
    def supporting(self) -> np.ndarray:
        """Indices of the views that agree with the point."""
        return np.flatnonzero(self.inliers if self.support is None else self.support)

    @property
    def inlier_count(self) -> int:
        """How many views support the final point."""
        return int(self.inliers.sum())


@dataclass(frozen=True)
class RansacConfig:
    """The thesis' RANSAC parameters, plus two refinements the thesis does not have.

    ``trim_factor``: after the thesis' final DLT, drop any inlier whose reprojection error exceeds
    ``trim_factor`` times the median inlier error (and ``trim_floor_px``), then re-triangulate.
    ``consensus_m``: verify the result against a minimal-sample consensus. Pairs of confident views are
    triangulated, the pair whose point lies within ``consensus_m`` metres (reprojection error times depth
    over focal) of the most rays wins, and that consensus replaces the thesis' inliers when it is larger
    than the thesis' own point's consensus. Both exist because with 30 % confident wrong-limb predictions
    every 70 % sample holds some and the 75th-percentile inlier set keeps them; both set to None give the
    thesis' procedure exactly.
    """

    min_confidence: float = 0.5
    keep_fraction: float = 0.75
    sample_fraction: float = 0.7
    inlier_percentile: float = 75.0
    iterations: int = 48
    trim_factor: float | None = 3.0
    trim_floor_px: float = 1.5
    consensus_m: float | None = 0.08
    consensus_pairs: int = 96


def ransac_triangulate(
    projections: np.ndarray,
    pixels: np.ndarray,
    confidences: np.ndarray,
    *,
    focals: np.ndarray | None = None,
    config: RansacConfig = RansacConfig(),
    rng: np.random.Generator | None = None,
) -> JointFit:
    """Triangulate one joint from n views as thesis section 2.4 prescribes, then refine (see RansacConfig).

    Drop detections under ``min_confidence``; keep the top ``keep_fraction`` by confidence as candidates;
    each iteration samples ``sample_fraction`` of them, triangulates by DLT, reprojects into every candidate
    and counts as inliers those under the ``inlier_percentile`` of the errors; the iteration with the most
    inliers, then the lowest mean inlier error, wins and its inliers give the final DLT. ``focals``
    (pixels, per view) enables the consensus check; projections must then be K [R | t] so that the third
    row gives depth.
    """
    p = np.asarray(projections, dtype=float)
    x = np.asarray(pixels, dtype=float)
    c = np.asarray(confidences, dtype=float)
    n = p.shape[0]
    rng = rng if rng is not None else np.random.default_rng(0)
    inliers = np.zeros(n, dtype=bool)
    errors = np.full(n, np.nan)
    usable = np.isfinite(c) & np.all(np.isfinite(x), axis=1) & (c >= config.min_confidence)
    order = np.flatnonzero(usable)[np.argsort(-c[usable], kind="stable")]
    if order.size < 2:
        return JointFit(None, inliers, errors, int(order.size), f"{order.size} confident view(s), need 2")
    keep = max(2, int(round(config.keep_fraction * order.size)))
    best = _thesis_inliers(p, x, order[:keep], config, rng)
    point = _fit(p, x, best)
    if point is not None and config.trim_factor is not None:
        best, point = _trim(p, x, best, point, config)
    if config.consensus_m is not None and focals is not None:
        f = np.asarray(focals, dtype=float)
        own = 0 if point is None else int((_metric_errors(p[order], x[order], f[order], np.append(point, 1.0)[None])[0] < config.consensus_m).sum())
        found = _consensus(p, x, f, order, config, rng)
        if found is not None and found[0].size > own:
            best, point = found
    if point is None:
        return JointFit(None, inliers, errors, int(order.size), "rays are parallel or behind the cameras")
    inliers[best] = True
    errors[usable] = _reprojection_errors(p[usable], x[usable], np.append(point, 1.0)[None])[0]
    support = None
    if config.consensus_m is not None and focals is not None:
        support = np.zeros(n, dtype=bool)
        support[order] = _metric_errors(p[order], x[order], f[order], np.append(point, 1.0)[None])[0] < config.consensus_m
    return JointFit(point, inliers, errors, int(order.size), "", support)


def _thesis_inliers(
    p: np.ndarray, x: np.ndarray, cand: np.ndarray, config: RansacConfig, rng: np.random.Generator
) -> np.ndarray:
    """The thesis' RANSAC over the candidate views: the winning iteration's percentile inliers."""
    keep = cand.size
    if keep <= 2:
        return cand
    m = min(keep, max(2, int(round(config.sample_fraction * keep))))
    samples = np.argsort(rng.random((config.iterations, keep)), axis=1)[:, :m]
    h = _dlt_homogeneous(p[cand][samples], x[cand][samples])
    err = _reprojection_errors(p[cand], x[cand], h)
    finite_err = np.where(np.isfinite(err), err, 1e30)
    threshold = np.percentile(finite_err, config.inlier_percentile, axis=1, keepdims=True)
    is_in = (finite_err <= threshold) & np.isfinite(err)
    count = is_in.sum(axis=1)
    mean_err = np.where(is_in, finite_err, 0.0).sum(axis=1) / np.maximum(count, 1)
    mean_err = np.where(count > 0, mean_err, np.inf)
    winner = np.lexsort((mean_err, -count))[0]
    return cand[is_in[winner]] if count[winner] >= 2 else cand


def _trim(
    p: np.ndarray, x: np.ndarray, best: np.ndarray, point: np.ndarray, config: RansacConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Drop inliers far above the median error and re-triangulate, up to three times."""
    for _ in range(3):
        err = _reprojection_errors(p[best], x[best], np.append(point, 1.0)[None])[0]
        limit = max(float(config.trim_factor) * float(np.median(err)), config.trim_floor_px)
        kept = best[err <= limit]
        if kept.size == best.size or kept.size < 2:
            break
        refit = _fit(p, x, kept)
        if refit is None:
            break
        best, point = kept, refit
    return best, point


def _consensus(
    p: np.ndarray, x: np.ndarray, focals: np.ndarray, views: np.ndarray, config: RansacConfig,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Minimal-sample (two-view) consensus: the largest set of rays passing within ``consensus_m``."""
    tol = float(config.consensus_m)
    first, second = np.triu_indices(views.size, 1)
    if first.size > config.consensus_pairs:
        pick = rng.choice(first.size, config.consensus_pairs, replace=False)
        first, second = first[pick], second[pick]
    pairs = np.stack([views[first], views[second]], axis=1)
    err = _metric_errors(p[views], x[views], focals[views], _dlt_homogeneous(p[pairs], x[pairs]))
    is_in = err < tol
    count = is_in.sum(axis=1)
    mean_err = np.where(is_in, err, 0.0).sum(axis=1) / np.maximum(count, 1)
    winner = np.lexsort((mean_err, -count))[0]
    chosen, point = views[is_in[winner]], None
    for _ in range(3):
        if chosen.size < 2:
            return None
        point = _fit(p, x, chosen)
        if point is None:
            return None
        again = views[_metric_errors(p[views], x[views], focals[views], np.append(point, 1.0)[None])[0] < tol]
        if np.array_equal(again, chosen):
            break
        chosen = again
    if chosen.size < 2:
        return None
    point = _fit(p, x, chosen)
    return None if point is None else (chosen, point)


def _fit(projections: np.ndarray, pixels: np.ndarray, views: np.ndarray) -> np.ndarray | None:
    """DLT on the chosen views; None when the solution is at infinity or behind any of them."""
    h = _dlt_homogeneous(projections[views], pixels[views])
    if abs(h[3]) < 1e-12:
        return None
    point = h[:3] / h[3]
    _, depth = reproject(projections[views], point)
    return point if np.all(depth > 0.0) else None


@dataclass(frozen=True)
class SkeletonFit:
    """Every joint triangulated independently: ``points`` is J x 3 with NaN rows for joints without a point."""

    points: np.ndarray
    joints: tuple[JointFit, ...]


def triangulate_skeleton(
    cameras: list[Camera] | tuple[Camera, ...],
    keypoints: np.ndarray,
    *,
    config: RansacConfig = RansacConfig(),
    seed: int = 0,
) -> SkeletonFit:
    """RANSAC-triangulate each of the J joints in ``keypoints`` (views x J x (u, v, confidence)).

    The world is shifted to the mean camera centre before the DLT so the homogeneous system stays well
    conditioned when the site frame is far from its origin; points come back in the original frame.
    """
    kp = np.asarray(keypoints, dtype=float)
    if kp.ndim != 3 or kp.shape[0] != len(cameras) or kp.shape[2] != 3:
        raise ValueError(f"keypoints must be views x joints x 3 for {len(cameras)} views, got {kp.shape}")
    if not cameras:
        empty = JointFit(None, np.zeros(0, dtype=bool), np.zeros(0), 0, "no views")
        return SkeletonFit(np.full((kp.shape[1], 3), np.nan), (empty,) * kp.shape[1])
    origin = np.mean([cam.centre for cam in cameras], axis=0)
    shift = np.eye(4)
    shift[:3, 3] = origin
    projections = np.stack([cam.projection @ shift for cam in cameras])
    focals = np.array([cam.focal for cam in cameras])
    rng = np.random.default_rng(seed)
    fits = []
    points = np.full((kp.shape[1], 3), np.nan)
    for j in range(kp.shape[1]):
        fit = ransac_triangulate(projections, kp[:, j, :2], kp[:, j, 2], focals=focals, config=config, rng=rng)
        if fit.point is not None:
            fit = replace(fit, point=fit.point + origin)
            points[j] = fit.point
        fits.append(fit)
    return SkeletonFit(points, tuple(fits))
