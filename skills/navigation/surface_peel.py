"""Peel an obstacle's dominant steep face off a range-image object, so a body touching it stands alone.

A person sitting against a wall is one object to the range-image clustering at every link distance: where
the body meets the wall, neighbouring returns are closer than any link a sparse sensor needs. What tells them
apart is the surface: the wall is one plane, which the body, curved at the scale of a limb, is not part of,
and the body is in front of it. Per object, a RANSAC plane steeper than ``MAX_FACE_TILT_DEG`` is fitted; its
inliers are the returns within ``NOISE_SIGMAS`` range-noise sigmas (the sigma measured on the plane's own
residuals, robustly: the sensors' noise differs tenfold). The plane is an obstacle's face, and peeled, when it
holds at least half the object's returns and spans more than any steep face of a body can: a body seen
side-on is near-planar too, but its face spans at most about 1.2 x 1.2 m (sitting, legs out; a standing body
is 0.6 m wide, one lying on its side 0.5 m high), so the face's width times height must reach
``MIN_FACE_AREA_M2``. Everything behind the face goes with it (the obstacle's thickness, its ends and top);
what stands in front of it is the rest, which the caller clusters again.
"""

from __future__ import annotations

import numpy as np

MAX_FACE_TILT_DEG = 45.0  # a face steeper than this from the ground (walls, box sides), not a lying body's top
MIN_FACE_AREA_M2 = 1.5
NOISE_SIGMAS = 3.0  # inliers within this many noise sigmas of the plane
MIN_PLANE_SHARE = 0.5  # the plane must hold this share of the object's returns (a surface, not a bush or a body)
HYPOTHESES = 32
SAMPLE = 256
SEARCH_M = 0.05  # the hypotheses are scored at this tolerance (the ground plane's), before the noise is measured
MIN_SIGMA_M = 0.005


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product (np.cross costs more in its argument handling than in the products)."""
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])


def obstacle_face(points: np.ndarray, up: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """Which of ``points`` (N x 3, sensor frame: the sensor at the origin) are on or behind their dominant
    steep plane, when that plane is an obstacle's face (see the module docstring); else None. The plane is
    fitted on at most ``SAMPLE`` of the points: a few hundred fix a plane, and an object may have thousands."""
    cand = points[:: max(1, points.shape[0] // SAMPLE)].astype(np.float64)
    tri = cand[rng.integers(0, cand.shape[0], size=(HYPOTHESES, 3))]
    normals = _cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norms = np.sqrt((normals * normals).sum(axis=1))
    steep = (norms > 1e-9) & (np.abs(normals @ up) <= np.cos(np.radians(MAX_FACE_TILT_DEG)) * norms)
    if not np.any(steep):
        return None
    normals = normals[steep] / norms[steep, None]
    offsets = -(normals * tri[steep, 0]).sum(axis=1)
    counts = (np.abs(cand @ normals.T + offsets) < SEARCH_M).sum(axis=0)
    best = int(np.argmax(counts))
    if counts[best] < MIN_PLANE_SHARE * cand.shape[0]:
        return None
    normal, offset = normals[best], offsets[best]
    near = np.abs(cand @ normal + offset) < SEARCH_M
    for _ in range(2):  # least squares on the inliers, then the tolerance from their own spread
        inl = cand[near]
        centre = inl.sum(axis=0) / inl.shape[0]
        _, vecs = np.linalg.eigh((inl - centre).T @ (inl - centre))
        normal = vecs[:, 0]
        offset = -float(normal @ centre)
        if offset < 0.0:  # the normal points to the sensor's side: residuals are positive in front of the face
            normal, offset = -normal, -offset
        res = cand @ normal + offset
        tol = NOISE_SIGMAS * max(1.4826 * float(np.median(np.abs(res[near]))), MIN_SIGMA_M)
        near = np.abs(res) < tol
    if abs(float(normal @ up)) > np.cos(np.radians(MAX_FACE_TILT_DEG)) or near.sum() < MIN_PLANE_SHARE * cand.shape[0]:
        return None
    across = np.cross(normal, up)
    across /= max(float(np.linalg.norm(across)), 1e-9)
    face = cand[near]
    if float(np.ptp(face @ across)) * float(np.ptp(face @ up)) < MIN_FACE_AREA_M2:
        return None
    return points @ normal.astype(points.dtype) + np.float32(offset) < tol


def peel_planes(xyz: np.ndarray, objects: np.ndarray, up: np.ndarray, *, min_object: int, min_rest: int) -> np.ndarray:
    """H x W mask of the returns on or behind a peeled face, over every object of ``objects`` (H x W labels, -1
    off any) with at least ``min_object`` returns whose obstacle face leaves at least ``min_rest`` in front of it.
    Only objects whose bounding box could hold a face of ``MIN_FACE_AREA_M2`` are fitted (most are bodies, bags,
    posts: the fit is the cost)."""
    flat = objects.reshape(-1)
    sel = np.flatnonzero(flat >= 0)
    peeled = np.zeros(flat.size, dtype=bool)
    if sel.size == 0:
        return peeled.reshape(objects.shape)
    lab = flat[sel]
    counts = np.bincount(lab)
    order = np.argsort(lab, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])
    nonempty = np.flatnonzero(counts > 0)
    pts = np.take(xyz.reshape(-1, 3), sel[order], axis=0)
    up32 = up.astype(pts.dtype)
    h = pts @ up32
    ground = pts - h[:, None] * up32  # the horizontal part: extents along any horizontal direction are within its box
    span = {}
    for name, v in (("x", ground[:, 0]), ("y", ground[:, 1]), ("z", ground[:, 2]), ("h", h)):
        span[name] = np.maximum.reduceat(v, starts[nonempty]) - np.minimum.reduceat(v, starts[nonempty])
    width = np.sqrt(span["x"] ** 2 + span["y"] ** 2 + span["z"] ** 2)
    big = nonempty[(counts[nonempty] >= min_object) & (width * span["h"] >= MIN_FACE_AREA_M2)]
    for k in big:
        at = slice(starts[k], starts[k + 1])
        # a generator of its own per object: an object's cut does not depend on which objects came before it
        near = obstacle_face(pts[at], up, np.random.default_rng(0))
        if near is not None and near.size - int(near.sum()) >= min_rest:
            peeled[sel[order[at]][near]] = True
    return peeled.reshape(objects.shape)
