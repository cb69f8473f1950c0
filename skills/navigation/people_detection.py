"""People detection on LiDAR panoramas: the detector interface, its result types and the classical default.

Any detector maps one :class:`~hardware.frames.LidarFrame` to :class:`Detections`. Boxes live on the
panorama; positions come from the 1:1 pixel-to-point correspondence (thesis section 3.3), so a box or a
segmentation mask on the image is already a set of 3D points.

The classical detector needs no trained network. It fits the ground plane, keeps the points above it and
clusters them on the range image twice: loosely into objects and tightly into parts, so a person within
half a metre of a barrel is one object of two parts. A body touching a wall is one piece at any link distance
a sparse sensor needs; with ``peel`` the wall's face is peeled off (``surface_peel``: a steep plane larger
than any body's face) and what stands in front of it becomes a part of its own. Each object, and each sizeable part of an object
made of several, is sized against three body envelopes (lying, seated, standing); what fits is judged by
its shape and material (``body_shape``: silhouette gaps and outline, departure from planes and cylinders,
self-occlusion, head over shoulders, top relief, reflectivity of the parts and its spread), scored by boosted
trees (``body_classifier``, fitted by ``bench/detection_fit.py`` and shipped as ``body_trees.json``). The
envelopes only bound what is worth scoring, loosely (a body lying on its side propped on an arm reaches as
high as a standing one); the shape decides. Per object the whole is kept if it is the likelier body, else
the parts that are bodies.

Nothing is tied to one sensor's density: the beam spacing is measured on the frame itself, row by row (a
gradient beam table is denser near the horizon), and sets the link distances of the clustering (at least
``LINK_GAPS`` beam gaps), how far above the ground a body's lowest return may be (one beam gap more than on
the reference OS1-128; any height when the return is on the lowest beam, whose field of view ends above the
ground there), and every spacing the shape features are measured against (``body_shape``: sizes in
metres, area rather than a count of returns).

Position: the median of the person's points in the horizontal plane, pushed half a torso depth away
from the sensor (a LiDAR sees only the near surface), at the median height of those points. The
reference it is tested against is the casualty's hip centre horizontally (the point a scenario places and
a report locates); heights are reported but judged loosely, since the hip of a lying body is hidden.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Iterator, Literal, Protocol, Sequence, runtime_checkable

import numpy as np

from hardware.frames import LidarFrame
from skills.navigation.ground_plane import GroundPlane, fit_ground_plane
from skills.navigation.body_classifier import DEFAULT_TREES, BoostedTrees
from skills.navigation.body_shape import FEATURES, ShapeFeatures, shape_features
from skills.navigation.range_clusters import cluster_range_image_levels
from skills.navigation.scan_reference import ScanReference, scan_reference
from skills.navigation.surface_peel import peel_planes
from skills.navigation.small_stats import mean_rows, median, median_rows, percentile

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
    centre = median_rows(points)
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


def row_steps(xyz: np.ndarray, range_m: np.ndarray, *, fallback: float) -> np.ndarray:
    """Elevation step (radians) at each beam, measured on the frame's own points: a gradient beam table is
    denser near the horizon than at its edges, so a piece's beam spacing is the one at its own rows. Rows
    with too few returns take their neighbours' step; all rows take ``fallback`` when too few have returns."""
    h = range_m.shape[0]
    cols = slice(None, None, 32)
    p = xyz[:, cols]
    hit = range_m[:, cols] > 0
    el = np.arctan2(p[..., 2], np.hypot(p[..., 0], p[..., 1]))
    rows = np.flatnonzero(hit.sum(axis=1) >= 4)
    if rows.size < 8:
        return np.full(h, fallback)
    # per-row median of the elevations with returns (np.nanmedian, without its masked-array overhead)
    n = hit[rows].sum(axis=1)
    srt = np.sort(np.where(hit[rows], el[rows], np.inf), axis=1)
    at = np.arange(rows.size)
    med = 0.5 * (srt[at, (n - 1) // 2] + srt[at, n // 2])
    steps = np.abs(np.diff(med)) / np.diff(rows)
    mid = 0.5 * (rows[1:] + rows[:-1])
    # a median over five neighbouring steps: one beam's angle error does not make its row special
    smooth = np.sort(np.lib.stride_tricks.sliding_window_view(np.pad(steps, 2, mode="edge"), 5), axis=1)[:, 2]
    return np.interp(np.arange(h), mid, smooth)


def posture_from_height(top_m: float) -> PostureHint:
    """Posture hint from how high the body reaches above the ground."""
    if top_m < 0.55:
        return "lying"
    if top_m < 1.3:
        return "seated"
    return "standing"


def _distinct(keys: np.ndarray) -> int:
    """How many distinct values a non-empty integer array holds."""
    v = np.sort(keys)
    return 1 + int(np.count_nonzero(v[1:] != v[:-1]))


# ---- classical detector ------------------------------------------------------------------------------
@dataclass(frozen=True)
class BodyEnvelope:
    """Size limits of a body in one posture: top height and horizontal extents (long and short axis)."""

    posture: PostureHint
    top_m: tuple[float, float]
    long_m: tuple[float, float]
    short_max_m: float


DEFAULT_ENVELOPES: tuple[BodyEnvelope, ...] = (
    BodyEnvelope("lying", (0.12, 0.75), (0.45, 2.5), 2.1),
    BodyEnvelope("seated", (0.5, 1.35), (0.25, 2.3), 1.7),
    BodyEnvelope("standing", (1.3, 2.5), (0.15, 2.3), 1.6),
)
REFERENCE_STEP_RAD = 0.0062  # beam and column spacing of the sensor the link distances were set on (OS1-128, 45 deg, 1024)
# Neighbouring returns link across at least this many gaps between beams (or columns) at their range: a
# sensor whose beams are spread wider than the link distance allows would see a standing body in slices.
LINK_GAPS = 1.5
MIN_PART_POINTS = 30  # a part this large is judged on its own even beside a much larger object (a wall)


@lru_cache(maxsize=4)
def _trees(path: str) -> BoostedTrees:
    return BoostedTrees.load(Path(path))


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


@dataclass(frozen=True)
class Candidate:
    """One object (``whole``) or one part of an object, as judged: verdict ``person`` or why not."""

    pixels: np.ndarray
    object_id: int
    whole: bool
    shape: ClusterShape
    envelope: BodyEnvelope | None
    verdict: str
    features: ShapeFeatures | None
    log_odds: float


@dataclass(frozen=True)
class Segmentation:
    """A frame cut into pieces: objects (loose links) and their parts (tight links, or what stands in front of
    an obstacle's face) as H x W labels (-1 off any piece), with the ground plane, each pixel's height above
    it and each beam's elevation step."""

    xyz: np.ndarray
    range_m: np.ndarray
    height: np.ndarray
    plane: GroundPlane
    steps: np.ndarray
    objects: np.ndarray
    parts: np.ndarray
    peeled_from: int  # part labels from this one on are pieces peeled off an obstacle's face (surface_peel)
    reference: ScanReference  # the scan's own ground texture and range noise (scan_reference)


class ClassicalPeopleDetector:
    """Ground plane, range-image clusters and a body-shape test: needs no model, runs in milliseconds."""

    def __init__(self, *, min_range_m: float = 0.8, max_range_m: float = 20.0, ground_clearance_m: float = 0.07,
                 max_object_height_m: float = 3.0, min_points: int = 6, link_m: float = 0.3, link_per_m: float = 0.02,
                 max_bottom_m: float = 0.3, envelopes: Sequence[BodyEnvelope] = DEFAULT_ENVELOPES,
                 vertical_fov_deg: float = 45.0, surface_depth_m: float = 0.1, part_link_m: float = 0.1,
                 part_link_per_m: float = 0.012, classifier: BoostedTrees | None = None,
                 min_log_odds: float = 0.25, min_log_odds_unmeasured: float = -0.25, confident_log_odds: float = 2.0,
                 peel: bool = True) -> None:
        self.min_range_m, self.max_range_m = min_range_m, max_range_m
        self.ground_clearance_m, self.max_object_height_m = ground_clearance_m, max_object_height_m
        self.min_points, self.link_m, self.link_per_m = min_points, link_m, link_per_m
        self.max_bottom_m = max_bottom_m
        self.envelopes = tuple(envelopes)
        self.vertical_fov_rad = np.radians(vertical_fov_deg)
        self.surface_depth_m = surface_depth_m
        self.part_link_m, self.part_link_per_m = part_link_m, part_link_per_m
        self.classifier = _trees(str(DEFAULT_TREES)) if classifier is None else classifier
        if tuple(self.classifier.features) != FEATURES:
            raise ValueError(f"body classifier scores features {tuple(self.classifier.features)} but body_shape measures "
                             f"{FEATURES}: refit it (python bench/detection_fit.py --write)")
        # The threshold (0.25) is where bench/detection_fit.py's cross-validation over its training pieces (by
        # scene; never the frozen sets nor the dev set) is near its fewest missed bodies plus kept look-alikes:
        # its optimum moved to 0.00 with the 240 own-renderer scenes, but the cost is flat there and 0.00 drops
        # the dev set's precision from 0.867 to 0.828 (recall 0.831 to 0.841), so it stays at 0.25. A piece
        # whose silhouette could not be seen (far, or cut by the field of view) may be given another one: -0.25, the
        # same cross-validation's optimum over such pieces for the trees on scan-relative features (detect9), which
        # no longer lift them by the renderer's absolute reflectivity.
        self.min_log_odds, self.min_log_odds_unmeasured = min_log_odds, min_log_odds_unmeasured
        # above this the whole object is kept without judging its parts: in cross-validation 0.5 % of look-alike
        # pieces score as high (bench/detection_fit.py prints it)
        self.confident_log_odds = confident_log_odds
        # Peel obstacles' faces off before judging (surface_peel): people with their back to a wall
        # (bench/detection_against_wall.py) 27/77 -> 64/77 found, no false alarm; on the dev set it changes one
        # false alarm (precision 0.862 -> 0.867, recall and near-obstacle found the same, the trees as fitted on
        # unpeeled pieces). It costs ~10 % of the detector's CPU (bench/detection_speed.py).
        self.peel = peel

    def detect(self, frame: LidarFrame) -> Detections:
        """People in one panorama (see the module docstring for the method)."""
        found = self.candidates(frame)
        if isinstance(found, str):
            return Detections(people=(), stamp=frame.stamp, reason=found)
        candidates, plane, clusters = found
        xyz = np.asarray(frame.xyz, dtype=np.float32)
        r = np.asarray(frame.range_m)
        people: list[PersonDetection] = []
        rejected: dict[str, int] = {}
        for c in self.select(candidates):
            if c.verdict != "person":
                rejected[c.verdict] = rejected.get(c.verdict, 0) + 1
                continue
            mask = np.zeros(r.size, dtype=bool)
            mask[c.pixels] = True
            mask = mask.reshape(r.shape)
            centre = localise(xyz.reshape(-1, 3)[c.pixels].astype(np.float64), plane, surface_depth_m=self.surface_depth_m)
            diagnostics = {k: round(float(v), 3) for k, v in vars(c.shape).items()}
            diagnostics.update({f"f_{k}": round(float(getattr(c.features, k)), 3) for k in FEATURES})
            diagnostics["unmeasured"] = sorted(c.features.unmeasured)
            diagnostics["log_odds"] = round(c.log_odds, 3)
            people.append(PersonDetection(
                bbox=bbox_of(mask), position=tuple(float(v) for v in centre),
                position_world=tuple(float(v) for v in to_world(frame, centre)), points=int(c.pixels.size), mask=mask,
                score=float(1.0 / (1.0 + np.exp(-c.log_odds))), posture=c.envelope.posture, stamp=frame.stamp,
                diagnostics=diagnostics))
        diagnostics = {"ground": {"sensor_height_m": round(plane.sensor_height_m, 3), "tilt_deg": round(plane.diagnostics["tilt_deg"], 2),
                                  "rmse_m": round(plane.rmse_m, 4)},
                       "clusters": clusters, "rejected": rejected}
        return Detections(people=tuple(people), stamp=frame.stamp, reason=None, diagnostics=diagnostics)

    def candidates(self, frame: LidarFrame) -> tuple[list[Candidate], GroundPlane, int] | str:
        """Every object and object part judged in ``frame`` (with its verdict), the ground plane and the
        object count; or the reason the frame cannot be searched."""
        seg = self.segment(frame)
        if isinstance(seg, str):
            return seg
        judged = self._judge_clusters(frame, seg.xyz, seg.range_m, seg.height, seg.objects, seg.parts, seg.plane, seg.steps,
                                      seg.reference, seg.peeled_from)
        return judged, seg.plane, int(seg.objects.max() + 1)

    def segment(self, frame: LidarFrame) -> Segmentation | str:
        """The ground plane and the pieces (objects and their parts) of ``frame``, before any is judged; or the
        reason the frame cannot be searched. Benches read it to tell a segmentation miss from a scoring one."""
        problem = frame_problem(frame)
        if problem is not None:
            return problem
        xyz = np.asarray(frame.xyz, dtype=np.float32)
        r = np.asarray(frame.range_m, dtype=np.float32)
        valid = (r > self.min_range_m) & (r < max(self.max_range_m * 1.5, 30.0))
        plane = fit_ground_plane(xyz, valid, sample=1000)  # a thousand points fix a plane to millimetres
        if plane is None:
            return "no ground plane found (too few returns below the sensor)"
        height = (xyz @ plane.normal.astype(np.float32)) + np.float32(plane.offset)
        candidate = valid & (r < self.max_range_m + 2.0) & (height > self.ground_clearance_m) & (height < self.max_object_height_m)
        steps = row_steps(xyz, r, fallback=self.vertical_fov_rad / max(r.shape[0] - 1, 1))
        column_step = 2.0 * np.pi / r.shape[1]
        links = ((self.link_m, self.link_per_m), (self.part_link_m, self.part_link_per_m))
        scales = {"row_scale": np.maximum(1.0, LINK_GAPS * steps / self.link_per_m),
                  "column_scale": max(1.0, LINK_GAPS * column_step / self.link_per_m)}
        objects, parts = cluster_range_image_levels(xyz, r, candidate, links, **scales)
        objects = self._attach_floating(objects, xyz, height, plane)
        parts, peeled_from = self._peel(xyz, r, objects, parts, plane, links, scales)
        reference = scan_reference(r, np.asarray(frame.reflectivity), height, valid & (r < self.max_range_m))
        return Segmentation(xyz, r, height, plane, steps, objects, parts, peeled_from, reference)

    def _peel(self, xyz: np.ndarray, r: np.ndarray, objects: np.ndarray, parts: np.ndarray, plane: GroundPlane,
              links: tuple[tuple[float, float], ...], scales: dict) -> tuple[np.ndarray, int]:
        """Parts with each obstacle's face peeled off (``surface_peel``), and the first label of a peeled piece.

        The face and what is behind it keep their parts; what stands in front of the face is clustered again at
        the loose link, so a body against a wall becomes one part of its object. Objects stay whole: a body
        alone that happens to show a flat flank is still judged as a whole too."""
        first = int(parts.max()) + 1
        if not self.peel:
            return parts, first
        on_face = peel_planes(xyz, objects, plane.normal.astype(np.float32), min_object=MIN_PART_POINTS, min_rest=self.min_points)
        if not on_face.any():
            return parts, first
        touched = np.zeros(int(objects.max()) + 2, dtype=bool)
        touched[objects[on_face]] = True
        rest = touched[objects] & ~on_face & (objects >= 0)
        pieces = cluster_range_image_levels(xyz, r, rest, links[:1], **scales)[0]
        return np.where(rest, pieces + first, parts), first

    @staticmethod
    def select(candidates: Sequence[Candidate]) -> list[Candidate]:
        """Per object, the whole object if it is the likelier body, else those of its parts that are bodies
        (a person within half a metre of a barrel is one object but two parts)."""
        out: list[Candidate] = []
        by_object: dict[int, list[Candidate]] = {}
        for c in candidates:
            by_object.setdefault(c.object_id, []).append(c)
        for group in by_object.values():
            whole = [c for c in group if c.whole]
            parts = [c for c in group if not c.whole and c.verdict == "person"]
            if whole and (whole[0].verdict == "person" or not parts) and \
                    (not parts or whole[0].log_odds >= max(p.log_odds for p in parts)):
                out.append(whole[0])
            else:
                out.extend(parts if parts else group[:1])
        return out

    def _attach_floating(self, labels: np.ndarray, xyz: np.ndarray, height: np.ndarray, plane: GroundPlane) -> np.ndarray:
        """Join a cluster hanging in the air (a head cut from the shoulders by a beam passing behind the
        neck) to the grounded cluster right below it."""
        flat = labels.reshape(-1)
        sel = np.flatnonzero(flat >= 0)
        if sel.size == 0:
            return labels
        lab = flat[sel]
        n = np.bincount(lab).astype(float)
        g = np.take(xyz.reshape(-1, 3), sel, axis=0) @ plane.to_ground_frame()[:2].T.astype(np.float32)
        cx, cy = np.bincount(lab, g[:, 0]) / np.maximum(n, 1), np.bincount(lab, g[:, 1]) / np.maximum(n, 1)
        hs = height.reshape(-1)[sel]
        bottom = np.full(n.size, np.inf, dtype=hs.dtype)  # same dtype as the values: ufunc.at's fast path
        top = np.full(n.size, -np.inf, dtype=hs.dtype)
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

    def _judge_clusters(self, frame: LidarFrame, xyz: np.ndarray, r: np.ndarray, height: np.ndarray, objects: np.ndarray,
                        parts: np.ndarray, plane: GroundPlane, steps: np.ndarray, reference: ScanReference,
                        peeled_from: int) -> list[Candidate]:
        """Every plausible object, and each sizeable part of an object made of several, with its verdict.

        Height, footprint and point count are gated for all objects and parts at once (one pass of
        per-label reductions), so only pieces that could be a body get their shape measured."""
        sel = np.flatnonzero(objects.reshape(-1) >= 0)
        if sel.size == 0:
            return []
        rot = plane.to_ground_frame().astype(np.float32)
        h = height.reshape(-1)[sel]
        g = np.take(xyz.reshape(-1, 3), sel, axis=0) @ rot[:2].T
        slack = self._bottom_slack(r.reshape(-1)[sel] * np.maximum(steps - REFERENCE_STEP_RAD, 0.0).astype(np.float32)[sel // r.shape[1]])
        slack[sel // r.shape[1] == r.shape[0] - 1] = np.inf  # on the lowest beam: the ground below it is unseen
        lo, hi = min(e.top_m[0] for e in self.envelopes), max(e.top_m[1] for e in self.envelopes)
        reach = max(float(np.hypot(e.long_m[1], e.short_max_m)) for e in self.envelopes)

        def gate(lab: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            order = np.argsort(lab, kind="stable")
            counts = np.bincount(lab)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            nonempty = counts > 0
            ext = np.full((6, counts.size), -np.inf)
            for row, v in enumerate((h, -(h - slack), g[:, 0], -g[:, 0], g[:, 1], -g[:, 1])):
                ext[row, nonempty] = np.maximum.reduceat(v[order], starts[nonempty])
            diag = np.hypot(ext[2] + ext[3], ext[4] + ext[5])
            sized = (counts >= self.min_points) & (ext[0] >= lo) & (-ext[1] <= self.max_bottom_m) & (diag <= reach * 1.1)
            return counts, sized, sized & (ext[0] <= hi), order

        obj_lab = objects.reshape(-1)[sel]
        part_lab = parts.reshape(-1)[sel]
        obj_counts, obj_near, obj_ok, obj_order = gate(obj_lab)
        part_counts, _, part_ok, _ = gate(part_lab)
        bounds = np.concatenate([[0], np.cumsum(obj_counts)])
        has_ok_part = np.zeros(obj_counts.size, dtype=bool)
        has_ok_part[obj_lab[part_ok[part_lab]]] = True
        keys = np.flatnonzero(obj_ok | has_ok_part)
        members = {int(k): obj_order[bounds[k]:bounds[k + 1]] for k in keys}
        # Wholes first, scored in one batch (the trees cost about as much for one piece as for twenty); an
        # object whose whole is a confident body has its parts skipped, the others' parts are a second batch.
        wholes = self._score([self._measure_piece(frame, int(k), True, sel[members[int(k)]], xyz, r, height, rot, steps, plane, reference)
                              for k in keys if obj_ok[k]])
        by_object: dict[int, list[Candidate]] = {c.object_id: [c] for c in wholes}
        pending: list[Candidate] = []
        for k in keys:
            k = int(k)
            if obj_ok[k] and by_object[k][0].log_odds >= self.confident_log_odds:
                continue  # a clear body as a whole: its parts cannot be likelier bodies
            pix = sel[members[k]]
            part_of = part_lab[members[k]]
            ids, n = np.unique(part_of, return_counts=True)
            # a piece peeled off an obstacle's face is judged at any size a body is (it stood clear of the face)
            peeled = ids >= peeled_from
            big = ids[(n >= self.min_points) & ((n >= 0.1 * pix.size) | (n >= MIN_PART_POINTS) | peeled)]
            if big.size >= 2 or not obj_ok[k]:
                pending += [self._measure_piece(frame, k, False, pix[part_of == b], xyz, r, height, rot, steps, plane, reference)
                            for b in big if part_ok[b]]
        for c in self._score(pending):
            by_object.setdefault(c.object_id, []).append(c)
        return [c for k in keys for c in by_object.get(int(k), [])]

    def _score(self, pieces: list[Candidate]) -> list[Candidate]:
        """The pieces that fit a body envelope scored by the classifier in one batch, with their verdicts."""
        todo = [i for i, c in enumerate(pieces) if c.features is not None]
        if not todo:
            return pieces
        log_odds = self.classifier.log_odds(np.stack([pieces[i].features.vector() for i in todo]))
        out = list(pieces)
        for i, lo in zip(todo, log_odds):
            c = pieces[i]
            threshold = self.min_log_odds_unmeasured if c.features.unmeasured else self.min_log_odds
            upright = c.envelope.posture != "lying"
            verdict = "person" if lo >= threshold else f"not_a_body_{'upright' if upright else 'lying'}"
            out[i] = replace(c, verdict=verdict, log_odds=float(lo))
        return out

    def _measure_piece(self, frame: LidarFrame, object_id: int, whole: bool, pix: np.ndarray, xyz: np.ndarray, r: np.ndarray,
                       height: np.ndarray, rot: np.ndarray, steps: np.ndarray, plane: GroundPlane,
                       reference: ScanReference) -> Candidate:
        """One object or part: its shape, the body envelope it fits and its features; ``_score`` gives its
        log-odds of being a body and the verdict (a piece that fits no envelope has its verdict here)."""
        w = r.shape[1]
        pixel_step = median(steps[pix[:: max(1, pix.size // 64)] // w])  # the beam spacing at its rows
        g = np.take(xyz.reshape(-1, 3), pix, axis=0) @ rot.T  # np.take: an N x 3 gather without fancy indexing's cost
        h = height.reshape(-1)[pix]
        rows, cols = np.divmod(pix, w)
        k = max(1, pix.size // 400)  # a close body has thousands of returns; its extents need far fewer
        shape = self._shape(g[::k, :2], h[::k], rows[::k], cols[::k], r, pixel_step, int(pix.size))
        # A piece on the lowest beam is cut by the bottom of the field of view (a narrow-field sensor passes over
        # the legs of a body close to it): how far above the ground it ends is not seen, so it is not asked.
        cut_below = int(rows.max()) == r.shape[0] - 1
        slack_m = np.inf if cut_below else float(self._bottom_slack(np.float32(shape.range_m * max(pixel_step - REFERENCE_STEP_RAD, 0.0))))
        verdict, envelope = self._judge(shape, slack_m)
        if shape.range_m > self.max_range_m:
            verdict, envelope = "range", None
        if envelope is None:
            return Candidate(pix, object_id, whole, shape, None, verdict, None, -np.inf)
        if int(cols.max()) - int(cols.min()) > w // 2:  # across the seam: unwrap
            cols = (cols + w // 2) % w
        upright = envelope.posture != "lying"
        f = shape_features(np.column_stack([g[:, :2], h]), rows, cols, np.asarray(frame.reflectivity).reshape(-1)[pix],
                           shape.range_m, upright, 2.0 * np.pi / w, r.reshape(-1)[pix], row_step_rad=pixel_step,
                           flat_top=shape.flat_top, top_relief=shape.top_relief_m, reference=reference)
        return Candidate(pix, object_id, whole, shape, envelope, "sized", f, float("nan"))

    @staticmethod
    def _top_relief(h: np.ndarray, rho: np.ndarray, rows: np.ndarray, cols: np.ndarray, range_img: np.ndarray,
                    pixel_step: float) -> float:
        """How far the top heights of two columns provably differ, beyond the beam spacing.

        In each column the topmost point bounds the object's height there from below and the next beam up,
        which missed the object, bounds it from above. A flat-topped box fits one height between all these
        bounds (relief <= 0); a body does not (head above shoulders, torso above legs).
        """
        order = np.argsort(cols * (int(rows.max()) + 1) + rows)  # by column, then row (pixels are distinct)
        c_sorted = cols[order]
        first = np.empty(order.size, dtype=bool)
        first[0] = True
        np.not_equal(c_sorted[1:], c_sorted[:-1], out=first[1:])
        top = order[first]
        lo = h[top]
        v_top, u_top = rows[top], cols[top]
        above = np.where(v_top > 0, range_img[np.maximum(v_top - 1, 0), u_top], 0.0)
        pt_range = range_img[v_top, u_top]
        open_above = (v_top > 0) & ((above == 0) | (above > pt_range - 0.3))
        hi = lo + rho[top] * pixel_step
        if lo.size < 2 or not open_above.any():
            return 0.0
        return percentile(lo, 90.0) - percentile(hi[open_above], 10.0)

    def _shape(self, ground_xy: np.ndarray, h: np.ndarray, rows: np.ndarray, cols: np.ndarray, range_img: np.ndarray,
               pixel_step: float, points: int) -> ClusterShape:
        """Extents on the principal horizontal axes, top and bottom heights and the flat-top share, measured on
        (a subsample of) the ``points`` returns of a piece at pixels ``rows``, ``cols``."""
        d = ground_xy - mean_rows(ground_xy)
        cov = d.T @ d / max(len(d) - 1, 1)
        _, vecs = np.linalg.eigh(cov)
        a, b = d @ vecs[:, 1], d @ vecs[:, 0]
        rho = np.hypot(ground_xy[:, 0], ground_xy[:, 1])
        rng_m = median(rho)
        top = float(h.max())
        cell = max(0.1, 1.5 * rng_m * pixel_step)
        keys = np.floor(ground_xy / cell).astype(np.int64)
        key = (keys[:, 0] - keys[:, 0].min()) * 100_003 + (keys[:, 1] - keys[:, 1].min())
        tol = 0.04 + 0.7 * rng_m * pixel_step * min(1.0, max(0.0, top - 0.4) / 0.4)
        # the share of ground cells whose highest return is within tol of the top: distinct cells among the
        # returns that high, over distinct cells
        flat = _distinct(key[h >= top - tol]) / _distinct(key)
        return ClusterShape(points=points, range_m=rng_m, top_m=top, bottom_m=float(h.min()),
                            long_m=float(a.max() - a.min()), short_m=float(b.max() - b.min()), flat_top=flat,
                            top_relief_m=self._top_relief(h, rho, rows, cols, range_img, pixel_step))

    @staticmethod
    def _bottom_slack(beam_gap_m: np.ndarray) -> np.ndarray:
        """How far above the ground a body's lowest return may be, beyond ``max_bottom_m``: the gap between
        beams there beyond the reference sensor's (the beam below may have passed just under the body), up
        to 0.8 m. A 32-beam sensor over 90 degrees has its beams 0.6 m apart at 12 m: a standing body's lowest
        return can be at the knee."""
        return np.minimum(beam_gap_m, np.float32(0.8))

    def _judge(self, s: ClusterShape, bottom_slack_m: float = 0.0) -> tuple[str, BodyEnvelope | None]:
        """The body envelope the size fits, or the reason it fits none."""
        if s.bottom_m > self.max_bottom_m + bottom_slack_m:
            return "not_on_ground", None
        fits = [e for e in self.envelopes if e.top_m[0] <= s.top_m < e.top_m[1]]
        if not fits:
            return "height", None
        sized = [e for e in fits if e.long_m[0] <= s.long_m <= e.long_m[1] and s.short_m <= e.short_max_m]
        if not sized:
            return "extent", None
        return "sized", sized[0]

