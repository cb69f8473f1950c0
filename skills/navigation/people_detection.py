"""People detection on LiDAR panoramas: the detector interface, its result types and the classical default.

Any detector maps one :class:`~hardware.frames.LidarFrame` to :class:`Detections`. Boxes live on the
panorama; positions come from the 1:1 pixel-to-point correspondence (thesis section 3.3), so a box or a
segmentation mask on the image is already a set of 3D points.

The classical detector needs no model. It fits the ground plane, keeps the points above it, clusters them
on the range image and tests each cluster's shape against three body envelopes (lying, seated, standing),
then rejects box-like objects: a box or a wall has a flat top (every part of it reaches the same height),
a person does not (head above shoulders, torso above legs, thighs below the back of a seated body).

Position: the median of the person's points in the horizontal plane, pushed half a torso depth away
from the sensor (a LiDAR sees only the near surface), at the median height of those points. The
reference it is tested against is the casualty's hip centre horizontally (the point a scenario places and
a report locates); heights are reported but judged loosely, since the hip of a lying body is hidden.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Literal, Protocol, Sequence, runtime_checkable

import numpy as np

from hardware.frames import LidarFrame
from skills.navigation.ground_plane import GroundPlane, fit_ground_plane
from skills.navigation.range_clusters import cluster_range_image

PostureHint = Literal["lying", "seated", "standing", "unknown"]


@dataclass(frozen=True)
class PersonDetection:
    """One person in one panorama.

    ``bbox`` is (u0, v0, u1, v1) in pixels, half-open (``u1``, ``v1`` exclusive); a box crossing the
    panorama seam has ``u1 > W`` (columns taken modulo W). ``mask`` is the H x W segmentation of the
    person's pixels, ``position`` the body centre in the sensor frame (metres), ``position_world`` the same
    in the world/odometry frame via the frame's ``sensor_to_world``.
    """

    bbox: tuple[int, int, int, int]
    position: tuple[float, float, float]
    position_world: tuple[float, float, float]
    points: int
    mask: np.ndarray
    score: float
    posture: PostureHint = "unknown"
    stamp: float = 0.0
    diagnostics: dict = field(default_factory=dict)

    @property
    def range_m(self) -> float:
        """Horizontal distance from the sensor to the person."""
        return float(np.hypot(self.position[0], self.position[1]))

    def to_json(self) -> dict:
        """The JSON form the CLI prints (position in the sensor frame)."""
        return {
            "bbox": [int(v) for v in self.bbox],
            "position": [round(float(v), 3) for v in self.position],
            "position_world": [round(float(v), 3) for v in self.position_world],
            "points": int(self.points),
            "score": round(float(self.score), 3),
            "posture": self.posture,
        }


@dataclass(frozen=True)
class Detections:
    """What a detector found in one frame; ``reason`` says why the list is empty when the frame is unusable."""

    people: tuple[PersonDetection, ...]
    stamp: float
    reason: str | None = None
    diagnostics: dict = field(default_factory=dict)

    def __iter__(self) -> Iterator[PersonDetection]:
        return iter(self.people)

    def __len__(self) -> int:
        return len(self.people)


@runtime_checkable
class PeopleDetector(Protocol):
    """Anything that finds people in a LiDAR panorama."""

    def detect(self, frame: LidarFrame) -> Detections:
        """People in ``frame``; never raises on a bad frame, returns an empty result with the reason."""
        ...


# ---- shared helpers (also used by the ONNX detector) -------------------------------------------------
def frame_problem(frame: LidarFrame) -> str | None:
    """Why ``frame`` cannot be searched for people, or None if it can."""
    r = np.asarray(frame.range_m)
    if r.ndim != 2 or min(r.shape) < 2:
        return f"range image must be H x W, got shape {r.shape}"
    if np.asarray(frame.xyz).shape != (*r.shape, 3):
        return f"xyz has shape {np.asarray(frame.xyz).shape}, expected {(*r.shape, 3)}"
    for name in ("signal", "near_ir", "reflectivity"):
        if np.asarray(getattr(frame, name)).shape != r.shape:
            return f"{name} has shape {np.asarray(getattr(frame, name)).shape}, expected {r.shape}"
    if not np.all(np.isfinite(r)):
        return "range image contains NaN or infinite values"
    if not np.any(r > 0):
        return "frame has no returns (range is all zeros)"
    return None


def bbox_of(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Half-open pixel box of a mask, taking the shorter way around the panorama seam."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    w = mask.shape[1]
    gaps = np.diff(np.concatenate([cols, [cols[0] + w]]))
    widest = int(np.argmax(gaps))
    u0 = int(cols[(widest + 1) % cols.size])
    u1 = int(cols[widest]) + 1
    if u1 <= u0:
        u1 += w
    return u0, int(rows[0]), u1, int(rows[-1]) + 1


def localise(points: np.ndarray, plane: GroundPlane | None, *, surface_depth_m: float = 0.1) -> np.ndarray:
    """Body centre from a person's visible points (sensor frame): median, pushed away by the hidden depth."""
    centre = np.median(points, axis=0)
    if plane is None:
        flat = np.array([centre[0], centre[1], 0.0])
        return centre + surface_depth_m * flat / max(float(np.linalg.norm(flat)), 1e-6)
    n = plane.normal
    away = centre - (centre @ n) * n
    away /= max(float(np.linalg.norm(away)), 1e-6)
    return centre + surface_depth_m * away


def to_world(frame: LidarFrame, p: np.ndarray) -> np.ndarray:
    """A sensor-frame point in the frame's world/odometry frame."""
    pose = np.asarray(frame.sensor_to_world, dtype=float)
    return pose[:3, :3] @ p + pose[:3, 3]


def posture_from_height(top_m: float) -> PostureHint:
    """Posture hint from how high the body reaches above the ground."""
    if top_m < 0.55:
        return "lying"
    if top_m < 1.3:
        return "seated"
    return "standing"


# ---- classical detector ------------------------------------------------------------------------------
@dataclass(frozen=True)
class BodyEnvelope:
    """Size limits of a body in one posture: top height and horizontal extents (long and short axis)."""

    posture: PostureHint
    top_m: tuple[float, float]
    long_m: tuple[float, float]
    short_max_m: float


DEFAULT_ENVELOPES: tuple[BodyEnvelope, ...] = (
    BodyEnvelope("lying", (0.12, 0.72), (0.45, 2.3), 1.0),
    BodyEnvelope("seated", (0.5, 1.3), (0.25, 1.45), 1.1),
    BodyEnvelope("standing", (1.3, 2.2), (0.15, 1.1), 0.95),
)


@dataclass(frozen=True)
class ClusterShape:
    """Measured shape of one cluster in the ground frame."""

    points: int
    range_m: float
    top_m: float
    bottom_m: float
    long_m: float
    short_m: float
    flat_top: float
    top_relief_m: float


class ClassicalPeopleDetector:
    """Ground plane, range-image clusters and a body-shape test: needs no model, runs in milliseconds."""

    def __init__(self, *, min_range_m: float = 0.8, max_range_m: float = 20.0, ground_clearance_m: float = 0.07,
                 max_object_height_m: float = 3.0, min_points: int = 6, link_m: float = 0.3, link_per_m: float = 0.02,
                 max_bottom_m: float = 0.3, max_flat_top: float = 0.72, min_score: float = 0.3,
                 envelopes: Sequence[BodyEnvelope] = DEFAULT_ENVELOPES, vertical_fov_deg: float = 45.0,
                 surface_depth_m: float = 0.1, min_top_relief_m: float = -0.015) -> None:
        self.min_range_m, self.max_range_m = min_range_m, max_range_m
        self.ground_clearance_m, self.max_object_height_m = ground_clearance_m, max_object_height_m
        self.min_points, self.link_m, self.link_per_m = min_points, link_m, link_per_m
        self.max_bottom_m, self.max_flat_top, self.min_score = max_bottom_m, max_flat_top, min_score
        self.envelopes = tuple(envelopes)
        self.vertical_fov_rad = np.radians(vertical_fov_deg)
        self.surface_depth_m = surface_depth_m
        self.min_top_relief_m = min_top_relief_m

    def detect(self, frame: LidarFrame) -> Detections:
        """People in one panorama (see the module docstring for the method)."""
        problem = frame_problem(frame)
        if problem is not None:
            return Detections(people=(), stamp=frame.stamp, reason=problem)
        xyz = np.asarray(frame.xyz, dtype=np.float32)
        r = np.asarray(frame.range_m, dtype=np.float32)
        valid = (r > self.min_range_m) & (r < max(self.max_range_m * 1.5, 30.0))
        plane = fit_ground_plane(xyz, valid)
        if plane is None:
            return Detections(people=(), stamp=frame.stamp, reason="no ground plane found (too few returns below the sensor)")
        height = (xyz @ plane.normal.astype(np.float32)) + np.float32(plane.offset)
        candidate = valid & (r < self.max_range_m + 2.0) & (height > self.ground_clearance_m) & (height < self.max_object_height_m)
        labels = cluster_range_image(xyz, r, candidate, link_m=self.link_m, link_per_m=self.link_per_m)
        labels = self._attach_floating(labels, xyz, height, plane)
        people, rejected = self._classify(frame, xyz, r, height, labels, plane)
        diagnostics = {"ground": {"sensor_height_m": round(plane.sensor_height_m, 3), "tilt_deg": round(plane.diagnostics["tilt_deg"], 2),
                                  "rmse_m": round(plane.rmse_m, 4)},
                       "clusters": int(labels.max() + 1), "rejected": rejected}
        return Detections(people=tuple(people), stamp=frame.stamp, reason=None, diagnostics=diagnostics)

    # ---- internals ------------------------------------------------------------------------------------
    def _attach_floating(self, labels: np.ndarray, xyz: np.ndarray, height: np.ndarray, plane: GroundPlane) -> np.ndarray:
        """Join a cluster hanging in the air (a head cut from the shoulders by a beam passing behind the
        neck) to the grounded cluster right below it."""
        flat = labels.reshape(-1)
        sel = np.flatnonzero(flat >= 0)
        if sel.size == 0:
            return labels
        lab = flat[sel]
        n = np.bincount(lab).astype(float)
        g = xyz.reshape(-1, 3)[sel] @ plane.to_ground_frame()[:2].T.astype(np.float32)
        cx, cy = np.bincount(lab, g[:, 0]) / np.maximum(n, 1), np.bincount(lab, g[:, 1]) / np.maximum(n, 1)
        hs = height.reshape(-1)[sel]
        bottom = np.full(n.size, np.inf)
        top = np.full(n.size, -np.inf)
        np.minimum.at(bottom, lab, hs)
        np.maximum.at(top, lab, hs)
        floating = np.flatnonzero((n >= 3) & (bottom > self.max_bottom_m) & (bottom < 2.2))
        grounded = np.flatnonzero((n >= self.min_points) & (bottom <= self.max_bottom_m))
        if floating.size == 0 or grounded.size == 0:
            return labels
        remap = np.arange(n.size)
        for f in floating:
            d = np.hypot(cx[grounded] - cx[f], cy[grounded] - cy[f])
            ok = (d < 0.45) & (top[grounded] > bottom[f] - 0.4) & (top[grounded] < bottom[f] + 0.1)
            if np.any(ok):
                remap[f] = grounded[ok][np.argmin(d[ok])]
        out = labels.copy()
        out.reshape(-1)[sel] = remap[lab]
        return out

    def _classify(self, frame: LidarFrame, xyz: np.ndarray, r: np.ndarray, height: np.ndarray, labels: np.ndarray,
                  plane: GroundPlane) -> tuple[list[PersonDetection], dict[str, int]]:
        flat_labels = labels.reshape(-1)
        sel = np.flatnonzero(flat_labels >= 0)
        rejected: dict[str, int] = {}
        if sel.size == 0:
            return [], rejected
        lab = flat_labels[sel]
        counts = np.bincount(lab)
        top = np.full(counts.size, -np.inf)
        np.maximum.at(top, lab, height.reshape(-1)[sel])
        lo, hi = min(e.top_m[0] for e in self.envelopes), max(e.top_m[1] for e in self.envelopes)
        plausible = (counts >= self.min_points) & (top >= lo) & (top <= hi)
        rejected["too_small"] = int(np.sum(counts < self.min_points))
        rejected["height"] = int(np.sum((counts >= self.min_points) & ~plausible))
        order = np.argsort(lab, kind="stable")
        bounds = np.concatenate([[0], np.cumsum(counts)])
        rot = plane.to_ground_frame().astype(np.float32)
        pixel_step = self.vertical_fov_rad / max(r.shape[0] - 1, 1)
        people: list[PersonDetection] = []
        for k in np.flatnonzero(plausible):
            pix = sel[order[bounds[k]:bounds[k + 1]]]
            pts = xyz.reshape(-1, 3)[pix]
            g = pts @ rot.T
            shape = self._shape(g[:, :2], height.reshape(-1)[pix], pix, r, pixel_step)
            if shape.range_m > self.max_range_m:
                rejected["range"] = rejected.get("range", 0) + 1
                continue
            verdict, envelope = self._judge(shape, plane.sensor_height_m)
            if envelope is None:
                rejected[verdict] = rejected.get(verdict, 0) + 1
                continue
            score = self._score(shape, envelope)
            if score < self.min_score:
                rejected["score"] = rejected.get("score", 0) + 1
                continue
            mask = np.zeros(r.size, dtype=bool)
            mask[pix] = True
            mask = mask.reshape(r.shape)
            centre = localise(pts.astype(np.float64), plane, surface_depth_m=self.surface_depth_m)
            people.append(PersonDetection(
                bbox=bbox_of(mask), position=tuple(float(v) for v in centre),
                position_world=tuple(float(v) for v in to_world(frame, centre)), points=int(pix.size), mask=mask,
                score=score, posture=envelope.posture, stamp=frame.stamp,
                diagnostics={k2: round(float(v), 3) for k2, v in vars(shape).items()}))
        return people, rejected

    @staticmethod
    def _top_relief(h: np.ndarray, rho: np.ndarray, rows: np.ndarray, cols: np.ndarray, range_img: np.ndarray,
                    pixel_step: float) -> float:
        """How far the top heights of two columns provably differ, beyond the beam spacing.

        In each column the topmost point bounds the object's height there from below and the next beam up,
        which missed the object, bounds it from above. A flat-topped box fits one height between all these
        bounds (relief <= 0); a body does not (head above shoulders, torso above legs).
        """
        order = np.lexsort((rows, cols))
        c_sorted = cols[order]
        first = np.concatenate([[True], c_sorted[1:] != c_sorted[:-1]])
        top = order[first]
        lo = h[top]
        v_top, u_top = rows[top], cols[top]
        above = np.where(v_top > 0, range_img[np.maximum(v_top - 1, 0), u_top], 0.0)
        pt_range = range_img[v_top, u_top]
        open_above = (v_top > 0) & ((above == 0) | (above > pt_range - 0.3))
        hi = lo + rho[top] * pixel_step
        if lo.size < 2 or not np.any(open_above):
            return 0.0
        return float(np.percentile(lo, 90) - np.percentile(hi[open_above], 10))

    def _shape(self, ground_xy: np.ndarray, h: np.ndarray, pix: np.ndarray, range_img: np.ndarray,
               pixel_step: float) -> ClusterShape:
        """Extents on the principal horizontal axes, top and bottom heights and the flat-top share."""
        rows, cols = np.divmod(pix, range_img.shape[1])
        centre = ground_xy.mean(axis=0)
        d = ground_xy - centre
        cov = d.T @ d / max(len(d) - 1, 1)
        _, vecs = np.linalg.eigh(cov)
        a, b = d @ vecs[:, 1], d @ vecs[:, 0]
        rho = np.hypot(ground_xy[:, 0], ground_xy[:, 1])
        rng_m = float(np.median(rho))
        top = float(h.max())
        cell = max(0.1, 1.5 * rng_m * pixel_step)
        keys = np.floor(ground_xy / cell).astype(np.int64)
        key = (keys[:, 0] - keys[:, 0].min()) * 100_003 + (keys[:, 1] - keys[:, 1].min())
        uniq, inv = np.unique(key, return_inverse=True)
        cell_top = np.full(uniq.size, -np.inf)
        np.maximum.at(cell_top, inv, h)
        tol = 0.04 + 0.7 * rng_m * pixel_step * min(1.0, max(0.0, top - 0.4) / 0.4)
        flat = float(np.mean(cell_top >= top - tol))
        return ClusterShape(points=int(h.size), range_m=rng_m, top_m=top, bottom_m=float(h.min()),
                            long_m=float(np.ptp(a)), short_m=float(np.ptp(b)), flat_top=flat,
                            top_relief_m=self._top_relief(h, rho, rows, cols, range_img, pixel_step))

    def _judge(self, s: ClusterShape, sensor_height_m: float) -> tuple[str, BodyEnvelope | None]:
        """The body envelope the shape fits, or the reason it fits none."""
        if s.bottom_m > self.max_bottom_m:
            return "not_on_ground", None
        fits = [e for e in self.envelopes if e.top_m[0] <= s.top_m < e.top_m[1]]
        if not fits:
            return "height", None
        sized = [e for e in fits if e.long_m[0] <= s.long_m <= e.long_m[1] and s.short_m <= e.short_max_m]
        if not sized:
            return "extent", None
        e = sized[0]
        if s.flat_top > self.max_flat_top:
            return "flat_top", None
        if s.top_relief_m < self.min_top_relief_m:
            return "box_faces", None
        return "person", e

    def _score(self, s: ClusterShape, e: BodyEnvelope) -> float:
        """Confidence in [0, 1]: how un-box-like the top is, times how well the size and point count fit."""
        shape = 1.0 - s.flat_top / max(self.max_flat_top, 1e-6) * 0.5
        lo, hi = e.long_m
        size = min(1.0, (s.long_m - lo) / 0.15 + 0.5, (hi - s.long_m) / 0.15 + 0.5)
        support = min(1.0, s.points / 30.0)
        return float(np.clip(shape * size * (0.5 + 0.5 * support), 0.0, 1.0))
