"""Multi-view triangulation of body joints: DLT with SVD, a consensus RANSAC, and the thesis' RANSAC (section 2.4).

Cameras arrive either in OpenCV's convention (x right, y down, z forward) or ARKit's (x right, y up, z
towards the viewer); :func:`to_opencv_pose` is the one place that converts, everything after it is OpenCV.
The DLT stacks the two cross-product rows ``u P3 - P1`` and ``v P3 - P2`` per view and takes the right
singular vector of the smallest singular value. Each row is scaled to unit length first, which makes the
algebraic residual of a view roughly its metric distance to the ray instead of growing with the focal
length, and leaves the exact (noiseless) solution unchanged.

Two robust estimators pick the views a joint's final DLT uses:

- ``"consensus"`` (the default): every pair of confident views proposes the midpoint of its two rays; the
  proposal that the most views' rays pass close to (in metres at the joint, weighted by confidence) wins.
  A detector's commonest confident error is the mirror joint (the left ankle on the right leg), so a
  left/right pair is placed together (:func:`_assign_pairs`), and a view whose own detection misses the
  winner may lend its mirror detection instead, when that detection lies on this joint's ray and its own
  joint does not need it. The strongest proposal far from the winner, over views not spent on the
  joint or its mirror, is kept as the ``rival``: a second cluster of agreeing views means the joint is
  ambiguous.
- ``"thesis"``: the thesis' procedure exactly (top 75 % by confidence, 70 % samples, 75th-percentile
  inliers, final DLT on the best iteration's inliers).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
from scipy.spatial.distance import cdist

from hardware.geometry import is_proper_rotation

CameraConvention = Literal["opencv", "arkit"]
CONVENTIONS: tuple[str, ...] = ("opencv", "arkit")

#: No image is a million pixels across; a larger coordinate is garbage that would overflow the DLT.
MAX_PIXEL = 1e6
#: ARKit camera axes (x right, y up, z towards the viewer) -> OpenCV camera axes (x right, y down, z forward).
_ARKIT_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
#: Per-thread memory the consensus reuses between calls (:func:`_workspace`).
_WORKSPACE = threading.local()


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
        if np.abs(k).max() >= MAX_PIXEL:
            raise ValueError(f"intrinsics must be under {MAX_PIXEL:.0e} pixels (no camera's focal length is that long)")
        if abs(np.linalg.det(k)) < 1e-9:
            raise ValueError("intrinsics matrix is singular (fx or fy is zero)")
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValueError(f"camera_to_world must be a finite 4x4 matrix, got shape {pose.shape}")
        rotation = pose[:3, :3]
        if not is_proper_rotation(rotation):
            raise ValueError("camera_to_world rotation is not a proper rotation (singular, scaled or mirrored)")
        if not np.allclose(pose[3], (0.0, 0.0, 0.0, 1.0), atol=1e-9):
            raise ValueError("camera_to_world last row must be [0, 0, 0, 1]")
        pose = to_opencv_pose(pose, convention)
        rotation, centre = pose[:3, :3], pose[:3, 3]
        world_to_camera = np.hstack([rotation.T, (-rotation.T @ centre)[:, None]])
        with np.errstate(over="ignore", invalid="ignore"):
            projection = k @ world_to_camera
        if not np.all(np.isfinite(projection)):
            raise ValueError("the pose overflows the projection matrix (a camera centre far too far away)")
        return cls(projection=projection, centre=centre.copy(), focal=float(np.sqrt(abs(k[0, 0] * k[1, 1]))))


def _dlt_homogeneous(projections: np.ndarray, points: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Batched DLT: projections (..., m, 3, 4), pixels (..., m, 2), optional view weights (..., m) -> (..., 4)."""
    rows_u = points[..., 0:1] * projections[..., 2, :] - projections[..., 0, :]
    rows_v = points[..., 1:2] * projections[..., 2, :] - projections[..., 1, :]
    a = np.concatenate([rows_u, rows_v], axis=-2)
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    if weights is not None:
        a = a * np.concatenate([weights, weights], axis=-1)[..., None]
    _, _, vt = np.linalg.svd(a, full_matrices=False)  # U is never used: skip its (2V x 2V) cost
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


def _pixel_errors(projections: np.ndarray, pixels: np.ndarray, homogeneous: np.ndarray) -> np.ndarray:
    """Pixel errors (batch, n) of homogeneous points (batch, 4) in n views; inf behind a camera."""
    proj = np.einsum("nij,bj->bni", projections, homogeneous)
    w = homogeneous[:, 3:4]
    depth = proj[..., 2] / np.where(w == 0.0, 1e-12, w)
    safe = np.where(np.abs(proj[..., 2]) < 1e-12, 1e-12, proj[..., 2])
    err = np.linalg.norm(proj[..., :2] / safe[..., None] - pixels[None], axis=-1)
    return np.where(depth > 0.0, err, np.inf)


@dataclass(frozen=True)
class JointFit:
    """One joint triangulated robustly: the point (None if impossible), which views it used, and why.

    ``inliers`` and ``errors`` are indexed like the views given; ``errors`` is the pixel reprojection error
    of the detection each view contributed (NaN for a view that contributed none). ``swapped`` marks the
    inliers that lent their mirror joint's detection. ``candidates`` counts the views that passed the
    confidence filter. ``rival`` is how many other confident views agree on one point away from this one
    (0 when the estimator does not look for one), ``rival_point`` that point.
    """

    point: np.ndarray | None
    inliers: np.ndarray
    errors: np.ndarray
    candidates: int
    reason: str
    swapped: np.ndarray | None = None
    rival: int = 0
    rival_point: np.ndarray | None = None

    @property
    def supporting(self) -> np.ndarray:
        """Indices of the views that agree with the point."""
        return np.flatnonzero(self.inliers)

    @property
    def inlier_count(self) -> int:
        """How many views support the final point."""
        return int(self.inliers.sum())


Method = Literal["consensus", "thesis"]


@dataclass(frozen=True)
class RansacConfig:
    """Which robust estimator runs, and its parameters.

    Both drop detections under ``min_confidence`` first (thesis stage 1). ``"consensus"``: a view agrees
    with a point when its ray passes within ``tolerance_m`` metres of it; up to ``max_pairs`` view pairs
    propose points (all pairs up to 25 views); ``use_mirror`` lets a view lend its mirror joint's detection;
    ``refinements`` re-selects the inliers and re-runs the DLT. ``"thesis"`` uses ``keep_fraction``,
    ``sample_fraction``, ``inlier_percentile`` and ``iterations`` exactly as section 2.4 describes.
    """

    method: Method = "consensus"
    min_confidence: float = 0.5
    tolerance_m: float = 0.08
    max_pairs: int = 300
    min_pair_angle_deg: float = 4.0
    use_mirror: bool = True
    refinements: int = 3
    keep_fraction: float = 0.75
    sample_fraction: float = 0.7
    inlier_percentile: float = 75.0
    iterations: int = 48


def usable_detections(pixels: np.ndarray, confidences: np.ndarray, min_confidence: float) -> np.ndarray:
    """Detections with finite pixels under ``MAX_PIXEL`` and a confidence at or over the threshold."""
    return np.isfinite(confidences) & np.all(_sane(pixels), axis=-1) & (confidences >= min_confidence)


def _sane(pixels: np.ndarray) -> np.ndarray:
    """Which pixel coordinates are finite and under ``MAX_PIXEL`` (NaN compares false)."""
    return np.abs(pixels) < MAX_PIXEL


def ransac_triangulate(
    projections: np.ndarray,
    pixels: np.ndarray,
    confidences: np.ndarray,
    *,
    config: RansacConfig = RansacConfig(),
    rng: np.random.Generator | None = None,
) -> JointFit:
    """Triangulate one joint from n views (``pixels`` n x 2, ``confidences`` n) with the configured estimator."""
    p = np.asarray(projections, dtype=float)
    x = np.asarray(pixels, dtype=float)[:, None, :]
    c = np.asarray(confidences, dtype=float)[:, None]
    rng = rng if rng is not None else np.random.default_rng(0)
    if config.method == "thesis":
        return _thesis_joint(p, x[:, 0], c[:, 0], config, rng)
    return _consensus_joints(p, x, c, None, config, rng)[0]


# --------------------------------------------------------------------------------------------- thesis


def _thesis_joint(p: np.ndarray, x: np.ndarray, c: np.ndarray, config: RansacConfig, rng: np.random.Generator) -> JointFit:
    """Thesis section 2.4: confidence filter, top 75 %, 70 % samples, 75th-percentile inliers, final DLT."""
    n = p.shape[0]
    inliers = np.zeros(n, dtype=bool)
    errors = np.full(n, np.nan)
    usable = usable_detections(x, c, config.min_confidence)
    order = np.flatnonzero(usable)[np.argsort(-c[usable], kind="stable")]
    if order.size < 2:
        return JointFit(None, inliers, errors, int(order.size), f"{order.size} confident view(s), need 2")
    cand = order[: max(2, int(round(config.keep_fraction * order.size)))]
    best = cand
    if cand.size > 2:
        m = min(cand.size, max(2, int(round(config.sample_fraction * cand.size))))
        samples = np.argsort(rng.random((config.iterations, cand.size)), axis=1)[:, :m]
        err = _pixel_errors(p[cand], x[cand], _dlt_homogeneous(p[cand][samples], x[cand][samples]))
        finite = np.where(np.isfinite(err), err, 1e30)
        is_in = (finite <= np.percentile(finite, config.inlier_percentile, axis=1, keepdims=True)) & np.isfinite(err)
        count = is_in.sum(axis=1)
        mean_err = np.where(count > 0, np.where(is_in, finite, 0.0).sum(axis=1) / np.maximum(count, 1), np.inf)
        winner = np.lexsort((mean_err, -count))[0]
        if count[winner] >= 2:
            best = cand[is_in[winner]]
    h = _dlt_homogeneous(p[best], x[best])
    point = h[:3] / h[3] if abs(h[3]) > 1e-12 else None
    if point is None or np.any(reproject(p[best], point)[1] <= 0.0):
        return JointFit(None, inliers, errors, int(order.size), "rays are parallel or behind the cameras")
    inliers[best] = True
    errors[usable] = _pixel_errors(p[usable], x[usable], np.append(point, 1.0)[None])[0]
    return JointFit(point, inliers, errors, int(order.size), "")


# ------------------------------------------------------------------------------------------ consensus


def pixel_rays(p: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera centres (n, 3) and unit ray directions (n, J, 3) through pixels x (n, J, 2) for P = K [R | t]."""
    m = p[:, :, :3] * np.sign(np.linalg.det(p[:, :, :3]))[:, None, None]
    m_inv = np.linalg.inv(m)
    centres = -np.einsum("nij,nj->ni", np.linalg.inv(p[:, :, :3]), p[:, :, 3])
    sane = np.where(_sane(x), x, 0.0)  # garbage pixels get a ray nobody uses
    homog = np.concatenate([sane, np.ones(x.shape[:2] + (1,))], axis=-1)
    d = np.einsum("nij,nkj->nki", m_inv, homog)
    return centres, d / np.linalg.norm(d, axis=-1, keepdims=True)


def ray_distances(points: np.ndarray, centres: np.ndarray, dirs: np.ndarray, *, squared: bool = False,
                  workspace: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Distances (J, H, n) from points (J, H, 3) to the rays (centres (n, 3), dirs (n, J, 3)); inf behind.

    Expanded into matrix products (|w|^2 - (w.d)^2 with w = X - C) so no (J, H, n, 3) array is formed, and
    computed in place: for the consensus' every-pair proposals each fresh (J, H, n) array costs as much as
    the arithmetic (new pages fault in), so the fewer the faster, and ``workspace`` (two arrays of the
    result's shape, the first returned) reuses memory instead. ``squared`` skips the square root.
    """
    n = len(centres)
    shape = points.shape[:-1] + (n,)
    dist, along = workspace if workspace is not None else (np.empty(shape), None)
    along = np.matmul(points, dirs.transpose(1, 2, 0), out=along)  # (J, H, n)
    along -= np.einsum("nd,njd->jn", centres, dirs)[:, None, :]
    behind = np.flatnonzero(~(along > 0.0))  # few: indexing them beats a masked write over the whole array
    np.matmul(points.reshape(-1, 3), -2.0 * centres.T, out=dist.reshape(-1, n))  # |X - C|^2 from here
    dist += np.einsum("...d,...d->...", points, points)[..., None]
    dist += np.einsum("nd,nd->n", centres, centres)
    dist = np.subtract(dist, np.square(along, out=along), out=dist if dist.shape == along.shape else None)
    np.maximum(dist, 0.0, out=dist)
    if not squared:
        np.sqrt(dist, out=dist)
    dist.reshape(-1)[behind] = np.inf
    return dist


def _workspace(shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Two arrays of ``shape`` kept per thread between calls, for the consensus' largest arrays."""
    kept = getattr(_WORKSPACE, "arrays", None)
    if kept is None or kept[0].shape != shape:
        kept = (np.empty(shape), np.empty(shape))
        _WORKSPACE.arrays = kept
    return kept


def _ray_intersection(centres: np.ndarray, dirs: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted least-squares point closest to each joint's rays: (J, 3), NaN where ill-posed.

    Solves sum_v w_v (I - d_v d_v^T) X = sum_v w_v (I - d_v d_v^T) C_v per joint (weights (J, n)).
    """
    d = dirs.transpose(1, 0, 2)  # (J, n, 3)
    wd_t = (weights[..., None] * d).transpose(0, 2, 1)  # (J, 3, n)
    a = weights.sum(axis=1)[:, None, None] * np.eye(3) - wd_t @ d
    b = weights @ centres - (wd_t @ np.einsum("jnd,nd->jn", d, centres)[..., None])[..., 0]
    eig = np.linalg.eigvalsh(a)  # a is symmetric positive semi-definite: its condition is max / min eigenvalue
    ok = eig[:, 0] > 1e-8 * np.maximum(eig[:, -1], 1e-300)
    safe = np.where(ok[:, None, None], a, np.eye(3))
    return np.where(ok[:, None], np.linalg.solve(safe, b[..., None])[..., 0], np.nan)


def _pair_midpoints(
    centres: np.ndarray, dirs: np.ndarray, first: np.ndarray, second: np.ndarray, min_sin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints (J, P, 3) of the closest approach of each view pair's rays, and which are well posed."""
    d1, d2 = dirs[first].transpose(1, 0, 2), dirs[second].transpose(1, 0, 2)  # (J, P, 3)
    w0 = (centres[first] - centres[second])[None]
    b = np.einsum("jpd,jpd->jp", d1, d2)
    d, e = np.einsum("jpd,jpd->jp", d1, w0), np.einsum("jpd,jpd->jp", d2, w0)
    denom = 1.0 - b**2
    ok = denom > min_sin**2
    safe = np.where(ok, denom, 1.0)
    s, t = (b * e - d) / safe, (e - b * d) / safe
    mid = 0.5 * (centres[first][None] + s[..., None] * d1 + centres[second][None] + t[..., None] * d2)
    return mid, ok & (s > 0.0) & (t > 0.0)


def _consensus_joints(
    p: np.ndarray,
    x: np.ndarray,
    c: np.ndarray,
    mirror: np.ndarray | None,
    config: RansacConfig,
    rng: np.random.Generator,
) -> list[JointFit]:
    """The consensus estimator for all J joints at once: p (n, 3, 4), x (n, J, 2), c (n, J)."""
    n, joints = c.shape
    tol = float(config.tolerance_m)
    usable = usable_detections(x, c, config.min_confidence)
    weight = np.where(usable, c, 0.0).T  # (J, n)
    centres, dirs = pixel_rays(p, x)
    first, second = np.triu_indices(n, 1)
    if first.size > config.max_pairs:
        pick = np.sort(rng.choice(first.size, config.max_pairs, replace=False))
        first, second = first[pick], second[pick]
    if first.size == 0:
        return [_no_point(n, int(usable[:, j].sum())) for j in range(joints)]
    hyp, ok = _pair_midpoints(centres, dirs, first, second, np.sin(np.radians(config.min_pair_angle_deg)))
    ok &= usable[first].T & usable[second].T
    closeness = ray_distances(hyp, centres, dirs, squared=True, workspace=_workspace(hyp.shape[:2] + (n,)))
    near = (closeness < tol**2) & usable.T[:, None, :]
    closeness *= 1.0 / tol**2
    np.subtract(1.0, closeness, out=closeness)
    np.maximum(closeness, 0.0, out=closeness)  # an unusable view's weight is zero
    score = np.where(ok, np.matmul(closeness, weight[:, :, None])[..., 0], -1.0)
    best = np.argmax(score, axis=1)
    starts = hyp[np.arange(joints), best]
    has = score[np.arange(joints), best] > 0.0
    if mirror is not None:
        pairs = np.array([(j, int(mirror[j])) for j in np.flatnonzero(mirror > np.arange(joints))], dtype=int).reshape(-1, 2)
        for (j, m), pair in zip(pairs, _assign_pairs(hyp, score, centres, dirs, weight, pairs, tol)):
            if pair is not None:
                starts[[j, m]], has[[j, m]] = pair
    lend = mirror if (mirror is not None and config.use_mirror) else None
    refined = _refine(p, x, weight, centres, dirs, usable, starts, has, lend, tol, config.refinements)
    points, used, swapped, pixels = refined
    spent = used.copy()  # views that cannot back a rival: used here, or a detection on the mirror joint
    if mirror is not None:
        on_mirror = ray_distances(np.nan_to_num(points[mirror], nan=1e9)[:, None], centres, dirs)[:, 0] < tol
        spent |= on_mirror & (mirror != np.arange(joints))[:, None]
    rivals, rival_points = _rivals(hyp, ok, near, spent, points, mirror, tol)

    return _joint_fits(p, points, used, swapped, pixels, has, usable, rivals, rival_points)


def _joint_fits(p: np.ndarray, points: np.ndarray, used: np.ndarray, swapped: np.ndarray, pixels: np.ndarray,
                has: np.ndarray, usable: np.ndarray, rivals: np.ndarray, rival_points: np.ndarray) -> list[JointFit]:
    """One :class:`JointFit` per joint from the refined points: each inlier's pixel error, or no point when
    fewer than two views agree or one of them sees it behind the camera."""
    n, joints = usable.shape
    homogeneous = np.concatenate([np.nan_to_num(points), np.ones((joints, 1))], axis=1)
    projected = np.einsum("nik,jk->jni", p, homogeneous)  # every joint in every view at once: (J, n, 3)
    depth = projected[..., 2]
    seen = np.where(used[..., None], pixels, 0.0)  # a view that is no inlier may hold garbage pixels
    pixel_errors = np.linalg.norm(projected[..., :2] / np.where(np.abs(depth) < 1e-12, 1e-12, depth)[..., None] - seen, axis=-1)
    candidates = usable.sum(axis=0).tolist()
    fit = has & np.all(np.isfinite(points), axis=1) & (used.sum(axis=1) >= 2) & ~np.any(used & (depth <= 0.0), axis=1)
    errors = np.where(used, pixel_errors, np.nan)
    fits = []
    for j in range(joints):
        if not fit[j]:
            fits.append(_no_point(n, candidates[j]))
            continue
        rival_point = rival_points[j] if rivals[j] > 0 else None
        fits.append(JointFit(points[j], used[j].copy(), errors[j].copy(), candidates[j], "", swapped[j].copy(), int(rivals[j]),
                             rival_point))
    return fits


def _no_point(n: int, candidates: int) -> JointFit:
    """A joint no two confident views agree on."""
    reason = f"{candidates} confident view(s), need 2" if candidates < 2 else "no two confident views agree on a point in front of them"
    return JointFit(None, np.zeros(n, dtype=bool), np.full(n, np.nan), candidates, reason)


def _refine(
    p: np.ndarray, x: np.ndarray, weight: np.ndarray, centres: np.ndarray, dirs: np.ndarray, usable: np.ndarray,
    start: np.ndarray, has: np.ndarray, lend: np.ndarray | None, tol: float, rounds: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Re-select inliers within ``tol`` of each joint's point and re-fit, ending with the DLT on the inliers.

    With ``lend`` (the mirror map), a view whose own detection misses the point lends its mirror joint's
    detection when that lies on this joint's ray and the mirror joint does not use it itself. The rounds
    re-fit by the rays' least-squares intersection (cheap); the final point is the weighted DLT. Returns the
    points (J, 3, NaN without), the inlier and lent masks (J, n) and the pixels each view contributed.
    """
    joints = len(has)
    rows = np.arange(joints)
    points = np.where(has[:, None], start, np.nan)
    for _ in range(max(1, rounds)):
        probe = np.nan_to_num(points)[:, None]
        own = (ray_distances(probe, centres, dirs)[:, 0] < tol) & usable.T & has[:, None]
        swapped = np.zeros_like(own)
        if lend is not None:
            lent = (ray_distances(probe, centres, dirs[:, lend])[:, 0] < tol) & usable.T[lend] & has[:, None]
            swapped = ~own & lent & ~own[lend] & (lend != rows)[:, None]
        used = own | swapped
        w = np.where(used, np.where(swapped, weight[lend], weight) if lend is not None else weight, 0.0)
        ray_dirs = np.where(swapped.T[..., None], dirs[:, lend], dirs) if lend is not None else dirs
        new = np.where((has & (used.sum(axis=1) >= 2))[:, None], _ray_intersection(centres, ray_dirs, w), np.nan)
        step = np.nan_to_num(np.linalg.norm(new - points, axis=1))
        points = np.where(np.isfinite(new), new, points)
        if step.max(initial=0.0) < 1e-4:
            break
    own_pixels = x.transpose(1, 0, 2)
    pixels = np.where(swapped[..., None], own_pixels[lend], own_pixels) if lend is not None else own_pixels
    weighed = np.where(w[..., None] > 0.0, pixels, 0.0)  # a view without weight must not bring its garbage along
    h = _dlt_homogeneous(np.broadcast_to(p, (joints,) + p.shape), weighed, w)
    good = has & (used.sum(axis=1) >= 2) & (np.abs(h[:, 3]) > 1e-12)
    points = np.where(good[:, None], h[:, :3] / np.where(good, h[:, 3], 1.0)[:, None], np.nan)
    return points, used, swapped, pixels


def _assign_pairs(
    hyp: np.ndarray, score: np.ndarray, centres: np.ndarray, dirs: np.ndarray, weight: np.ndarray,
    pairs: np.ndarray, tol: float, top: int = 32,
) -> list[tuple[np.ndarray, np.ndarray] | None]:
    """Place each left/right pair of joints (``pairs`` (P, 2)) together: the two points, and whether each has
    support (None where the pair has no two candidates).

    A detector's commonest confident error is the mirror joint, so each label's proposals hold both
    joints' clusters. The pair is chosen jointly from the ``top`` proposals of either label, each moved to
    the middle of the rays near it: the two points at least two tolerances apart (so that no ray supports
    both) that the most views agree with (a hard count, softly tie-broken by closeness), where each
    view's two detections may go to the two points either way round (a swapped view is a mirror mistake,
    not evidence against the pair). Each point then takes the label whose own detections agree with it
    more. Picking the joints one at a time instead lets one cluster win both labels, and pushing the
    loser away by a fixed gap loses the real joint when the two lie close (the knees of a body lying
    straight). All pairs are scored at once, the candidates padded to the longest list (a pair's numpy
    calls cost more than its arithmetic).
    """
    cands = _pair_candidates(hyp, score, centres, dirs, weight, pairs, tol, top)
    out: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(pairs)
    live = [i for i, c in enumerate(cands) if len(c) >= 2]
    if not live:
        return out
    points, valid = _padded([cands[i] for i in live])
    agree = _agreement(points, valid, centres, dirs, weight, pairs[live], tol)  # (P, 2, C, n)
    total = _pair_totals(points, valid, agree, centres, dirs[:, pairs[live]], tol)
    for k, i in enumerate(live):
        a, b = np.unravel_index(int(np.argmax(total[k])), total[k].shape)
        if total[k][a, b] <= 0.0:
            continue
        ag = agree[k]
        if ag[0][b].sum() + ag[1][a].sum() > ag[0][a].sum() + ag[1][b].sum():
            a, b = b, a
        views = [(np.maximum(ag[0][a], ag[1][a]) > 0).sum(), (np.maximum(ag[0][b], ag[1][b]) > 0).sum()]
        out[i] = np.stack([points[k, a], points[k, b]]), np.array(views) >= 2
    return out


def _padded(lists: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Point lists (C_i, 3) as one (P, C, 3) array, NaN-padded, and which entries are real (P, C)."""
    c = max(len(x) for x in lists)
    points = np.full((len(lists), c, 3), np.nan)
    valid = np.zeros((len(lists), c), dtype=bool)
    for i, x in enumerate(lists):
        points[i, :len(x)], valid[i, :len(x)] = x, True
    return points, valid


def _pair_rays(points: np.ndarray, centres: np.ndarray, dirs: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Distances (P, 2, C, n) from each pair's candidates (P, C, 3) to either label's rays."""
    p, c = points.shape[:2]
    return ray_distances(np.repeat(points, 2, axis=0), centres, dirs[:, pairs.ravel()]).reshape(p, 2, c, len(centres))


def _agreement(points: np.ndarray, valid: np.ndarray, centres: np.ndarray, dirs: np.ndarray, weight: np.ndarray,
               pairs: np.ndarray, tol: float) -> np.ndarray:
    """How much each view's detection of either label backs each candidate (P, 2, C, n): its weight if its ray
    passes within ``tol``, and a tenth of it more the closer it passes."""
    near = _pair_rays(points, centres, dirs, pairs)
    agree = ((near < tol) + 0.1 * np.clip(1.0 - (near / tol) ** 2, 0.0, None)) * weight[pairs][:, :, None, :]
    return np.where(valid[:, None, :, None], agree, 0.0)


def _pair_totals(points: np.ndarray, valid: np.ndarray, agree: np.ndarray, centres: np.ndarray,
                 pair_dirs: np.ndarray, tol: float) -> np.ndarray:
    """Every candidate pair's support (P, C, C): -1 for pairs closer than two tolerances (see
    :func:`_assign_pairs`)."""
    n = len(centres)
    straight = agree[:, 0][:, :, None] + agree[:, 1][:, None]  # point a as j, point b as m, per view
    crossed = agree[:, 0][:, None] + agree[:, 1][:, :, None]
    hit = agree > 0.0
    as_straight = straight >= crossed
    views_a = np.where(as_straight, hit[:, 0][:, :, None], hit[:, 1][:, :, None])
    views_b = np.where(as_straight, hit[:, 1][:, None], hit[:, 0][:, None])
    # A view whose two labels sit on one spot (the detector put both on one joint) is one observation:
    # it may back one point, not two (two points along its ray would otherwise both take it).
    spread = np.arccos(np.clip(np.einsum("npd,npd->pn", pair_dirs[:, :, 0], pair_dirs[:, :, 1]), -1.0, 1.0))
    depth = _median_over_valid(np.linalg.norm(points[:, :, None] - centres[None, None], axis=-1), valid)  # (P, n)
    single = (spread * depth < tol)[:, None, None, :]
    best = agree.max(axis=1)  # (P, C, n): either label's support of each point
    a_wins = best[:, :, None] >= best[:, None]
    per_view = np.where(single, np.maximum(best[:, :, None], best[:, None]), np.maximum(straight, crossed))
    views_a = np.where(single, a_wins & (best[:, :, None] > 0.0), views_a).sum(axis=-1)
    views_b = np.where(single, ~a_wins & (best[:, None] > 0.0), views_b).sum(axis=-1)
    # Any two rays pass close to some point, so a point backed by two views proves little: prefer pairs
    # whose points both have three or more views, then the most support.
    total = per_view.sum(axis=-1) + n * ((views_a >= 3).astype(float) + (views_b >= 3))
    gaps = np.linalg.norm(points[:, :, None] - points[:, None], axis=-1)
    apart = (gaps >= 2.0 * tol) & valid[:, :, None] & valid[:, None]
    return np.where(apart, total, -1.0)


def _median_over_valid(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The median over axis 1 of ``values`` (P, C, n) of its ``valid`` (P, C) entries (nanmedian's cost is
    its Python loop)."""
    ordered = np.sort(np.where(valid[..., None], values, np.inf), axis=1)
    count = valid.sum(axis=1)
    rows = np.arange(len(values))
    return 0.5 * (ordered[rows, (count - 1) // 2] + ordered[rows, count // 2])


def _pair_candidates(
    hyp: np.ndarray, score: np.ndarray, centres: np.ndarray, dirs: np.ndarray, weight: np.ndarray,
    pairs: np.ndarray, tol: float, top: int,
) -> list[np.ndarray]:
    """Each pair's distinct candidate points (C_i, 3): both labels' ``top`` proposals, each moved to the
    middle of the rays of either label near it (a two-view midpoint is noisy)."""
    order = np.argsort(-score, axis=1)[:, :top]
    firsts = []
    for j, m in pairs:
        proposed = [hyp[k][order[k]] for k in (j, m) if np.any(score[k] > 0.0)]
        cands = np.concatenate(proposed) if proposed else np.zeros((0, 3))
        cands = cands[np.all(np.isfinite(cands), axis=1)]
        firsts.append(cands[_distinct(cands, np.zeros(len(cands)), 0.25 * tol)])
    live = [i for i, c in enumerate(firsts) if len(c) >= 2]
    if not live:
        return firsts
    points, valid = _padded([firsts[i] for i in live])
    n, (p, c) = len(centres), points.shape[:2]
    near = _pair_rays(points, centres, dirs, pairs[live])
    w = np.where(near < tol, weight[pairs[live]][:, :, None, :], 0.0)
    w = np.concatenate([w[:, 0], w[:, 1]], axis=-1).reshape(p * c, 2 * n)  # both labels' rays
    label_dirs = np.concatenate([dirs[:, pairs[live, 0]], dirs[:, pairs[live, 1]]])  # (2n, P, 3)
    label_dirs = np.repeat(label_dirs, c, axis=1)  # (2n, P * C, 3)
    moved = _ray_intersection(np.concatenate([centres, centres]), label_dirs, w).reshape(p, c, 3)
    keep = np.all(np.isfinite(moved), axis=-1) & ((w > 0).sum(axis=1) >= 2).reshape(p, c)
    points = np.where(keep[..., None], moved, points)
    near = _pair_rays(points, centres, dirs, pairs[live])
    support = ((near < tol) * weight[pairs[live]][:, :, None, :]).sum(axis=(1, 3))
    for k, i in enumerate(live):
        cands = points[k, valid[k]]
        firsts[i] = cands[_distinct(cands, support[k, valid[k]], 0.25 * tol)]
    return firsts


def _distinct(points: np.ndarray, support: np.ndarray, radius: float) -> np.ndarray:
    """Indices of the best-supported points no closer than ``radius`` to a better one (refined proposals
    of one cluster converge to nearly one point; scoring every pair of them would only cost time)."""
    close = cdist(points, points) < radius
    suppressed = np.zeros(len(points), dtype=bool)
    kept = []
    for i in np.argsort(-support, kind="stable").tolist():  # Python ints index a numpy array faster
        if not suppressed[i]:
            kept.append(i)
            suppressed |= close[i]
    return np.array(kept, dtype=int)


def _rivals(
    hyp: np.ndarray, ok: np.ndarray, near: np.ndarray, spent: np.ndarray, points: np.ndarray,
    mirror: np.ndarray | None, tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's strongest proposal more than two tolerances from its point, counted over the views
    not ``spent`` (J, n) on something else.

    A proposal on another joint's estimate is not a rival: those are that joint's detections put on the
    wrong limb (within two tolerances of the mirror joint, one of any other). Returns the counts (J, ) and
    the rival points (J, 3, NaN without).
    """
    joints = len(points)
    gap = cdist(hyp.reshape(-1, 3), np.nan_to_num(points, nan=1e9)).reshape(hyp.shape[:2] + (joints,))  # (J, P, J)
    reach = np.full((joints, joints), tol)
    if mirror is not None:
        reach[np.arange(joints), mirror] = 2.0 * tol
    reach[np.arange(joints), np.arange(joints)] = 2.0 * tol
    far = ok & np.all(gap > reach[:, None, :], axis=2)
    free = (~spent).astype(np.float32)[:, :, None]  # a count as a product: exact, and far faster than a bool sum
    counts = np.where(far, np.matmul(near.astype(np.float32), free)[..., 0].astype(int), 0)
    k = np.argmax(counts, axis=1)
    best = counts[np.arange(joints), k]
    return best, np.where((best > 0)[:, None], hyp[np.arange(joints), k], np.nan)


# ------------------------------------------------------------------------------------------- skeleton


@dataclass(frozen=True)
class SkeletonFit:
    """Every joint triangulated: ``points`` is J x 3 with NaN rows for joints without a point."""

    points: np.ndarray
    joints: tuple[JointFit, ...]


def _centred(cameras: Sequence[Camera]) -> tuple[np.ndarray, np.ndarray]:
    """The mean camera centre and the projections (n, 3, 4) of a world shifted to it, which keeps the DLT
    well conditioned when the site frame is far from its origin."""
    origin = np.mean([cam.centre for cam in cameras], axis=0)
    shift = np.eye(4)
    shift[:3, 3] = origin
    return origin, np.stack([cam.projection @ shift for cam in cameras])


def _checked(cameras: Sequence[Camera], keypoints: np.ndarray, mirror: Sequence[int] | None
             ) -> tuple[np.ndarray, np.ndarray | None]:
    """The keypoints as a float array and the mirror map as indices, or a ValueError saying what is wrong."""
    kp = np.asarray(keypoints, dtype=float)
    if kp.ndim != 3 or kp.shape[0] != len(cameras) or kp.shape[2] != 3:
        raise ValueError(f"keypoints must be views x joints x 3 for {len(cameras)} views, got {kp.shape}")
    joints = kp.shape[1]
    mirror_idx = None if mirror is None else np.asarray(mirror, dtype=int)
    if mirror_idx is not None and (mirror_idx.shape != (joints,) or np.any(mirror_idx[mirror_idx] != np.arange(joints))):
        raise ValueError(f"mirror must map each of the {joints} joints to its counterpart and back")
    return kp, mirror_idx


def triangulate_skeleton(
    cameras: Sequence[Camera],
    keypoints: np.ndarray,
    *,
    config: RansacConfig = RansacConfig(),
    mirror: Sequence[int] | None = None,
    seed: int = 0,
) -> SkeletonFit:
    """Robustly triangulate each of the J joints in ``keypoints`` (views x J x (u, v, confidence)).

    ``mirror[j]`` is joint j's left/right counterpart (j itself for a midline joint, or for a pair that
    can lie within two tolerances of each other); the consensus estimator uses it to take back detections
    put on the wrong side and to keep the two apart. The world is shifted to the mean
    camera centre before the DLT so the system stays well conditioned when the site frame is far from its
    origin; points come back in the original frame.
    """
    kp, mirror_idx = _checked(cameras, keypoints, mirror)
    joints = kp.shape[1]
    if not cameras:
        empty = JointFit(None, np.zeros(0, dtype=bool), np.zeros(0), 0, "0 confident view(s), need 2")
        return SkeletonFit(np.full((joints, 3), np.nan), (empty,) * joints)
    origin, projections = _centred(cameras)
    rng = np.random.default_rng(seed)
    if config.method == "thesis":
        fits = [_thesis_joint(projections, kp[:, j, :2], kp[:, j, 2], config, rng) for j in range(joints)]
    else:
        fits = _consensus_joints(projections, kp[:, :, :2], kp[:, :, 2], mirror_idx, config, rng)
    moved = []
    for fit in fits:
        if fit.point is not None:
            rival = None if fit.rival_point is None else fit.rival_point + origin
            fit = JointFit(fit.point + origin, fit.inliers, fit.errors, fit.candidates, fit.reason, fit.swapped, fit.rival, rival)
        moved.append(fit)
    points = np.array([np.full(3, np.nan) if f.point is None else f.point for f in moved])
    return SkeletonFit(points, tuple(moved))
