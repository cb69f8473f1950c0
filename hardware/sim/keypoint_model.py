"""A simulated 2D keypoint detector that fails the way the thesis says real ones do (section 2.4).

It projects each casualty's true COCO-17 skeleton through the frame's camera and then behaves like an
off-the-shelf pose model trained on intact people:

- a joint an amputation removed is still predicted, near the stump end (close to its parent joint), with
  high confidence: the model takes the missing segment for a bent or foreshortened limb (Fig. 2.11);
- a self-occluded joint (the ray to it passes through the torso, head or another limb) gets a low
  confidence and a large error biased towards its parent joint, so a limb seen only from the wrong side
  looks short (the thesis' own false amputation, Fig. 2.16);
- now and then a joint is predicted confidently on the wrong limb (the left ankle on the right leg);
- quality falls with distance (fewer pixels on the body) and with grazing views of the body's broad side;
- joints outside the image or behind the camera get zero confidence.

It satisfies ``skills.physiology.keypoints.KeypointDetector`` structurally, without importing skills.
Output is a pure function of (casualties, seed, frame.stamp, frame pose and intrinsics).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from hardware.frames import CameraFrame
from hardware.sim.body import KP, Skeleton, capsules, skeleton
from hardware.sim.world import Casualty

#: Joint -> the joint a detector collapses it towards when it cannot see it (its parent on the limb).
PARENT = {
    "left_elbow": "left_shoulder", "right_elbow": "right_shoulder",
    "left_wrist": "left_elbow", "right_wrist": "right_elbow",
    "left_knee": "left_hip", "right_knee": "right_hip",
    "left_ankle": "left_knee", "right_ankle": "right_knee",
}
#: Joint -> its left/right mirror, the limb a detector most often confuses it with.
_MIRROR = {KP[f"{a}_{j}"]: KP[f"{b}_{j}"] for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
           for a, b in (("left", "right"), ("right", "left"))}
_BODY_JOINTS = np.arange(KP["left_shoulder"], 17)
_PARENT_INDEX = tuple((KP[name], KP[parent]) for name, parent in PARENT.items())
_OCCLUSION_MARGIN_M = 0.04
_FACE_RADIUS_M = 0.03
_RAY_SAMPLES = 40
_PAIR_MARGIN_M = 0.01  # slack of the joint-capsule pre-filter; rounding is some 1e-15 m


@dataclass(frozen=True)
class SimPersonKeypoints:
    """One detected person: box (x1, y1, x2, y2) and keypoints 17 x (u, v, confidence), image pixels."""

    box: tuple[float, float, float, float]
    score: float
    keypoints: np.ndarray


def _segment_distances(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Distances (..., K) from points (..., 3) to K segments."""
    axis = ends - starts
    length2 = np.maximum(np.einsum("kd,kd->k", axis, axis), 1e-12)
    rel = points[..., None, :] - starts
    t = np.clip(np.einsum("...kd,kd->...k", rel, axis) / length2, 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * axis, axis=-1)


class _Occluders:
    """What of one body hides its own joints, computed once per body: the camera is all that changes per frame."""

    def __init__(self, body: Skeleton) -> None:
        parts = capsules(body)
        self.points = body.points
        self.starts = np.array([c.start for c in parts])
        self.ends = np.array([c.end for c in parts])
        self.radii = np.array([c.radius for c in parts])
        endpoint = (np.linalg.norm(body.points[:, None] - self.starts, axis=-1) < 1e-3) | (
            np.linalg.norm(body.points[:, None] - self.ends, axis=-1) < 1e-3)
        self.own_radius = np.where(endpoint, self.radii, _FACE_RADIUS_M).max(axis=1)
        self.axis = self.ends - self.starts
        self.length2 = np.maximum(np.einsum("kd,kd->k", self.axis, self.axis), 1e-12)
        self.centres = (self.starts + self.ends) / 2.0
        self.reach = np.sqrt(self.length2) / 2.0 + self.radii  # bounding-sphere radius of each capsule
        self.front = _front_normal(body)

    def hidden(self, camera_centre: np.ndarray) -> np.ndarray:
        """``self_occluded`` for this body: the exact test, run only on joint-capsule pairs that can meet.

        A capsule can hide a joint only if the ray to the joint passes within the capsule's bounding sphere;
        pairs farther than that (with a margin far above rounding) are skipped, which changes no answer.
        """
        towards = camera_centre - self.points
        towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-9)
        joints = self.points + self.own_radius[:, None] * towards
        t = np.linspace(0.0, 1.0, _RAY_SAMPLES)[1:-1]
        samples = camera_centre + t[None, :, None] * (joints[:, None, :] - camera_centre)
        far_from_joint = np.linalg.norm(samples - joints[:, None, :], axis=-1) > _OCCLUSION_MARGIN_M
        joint_dist = _segment_distances(joints, self.starts, self.ends)
        effective = np.where(joint_dist >= self.radii, self.radii, np.maximum(joint_dist - _OCCLUSION_MARGIN_M, 0.0))
        # distance from each capsule's centre to each camera-joint segment (17 x K)
        ray = joints - camera_centre
        ray_len2 = np.maximum(np.einsum("jd,jd->j", ray, ray), 1e-12)
        rel_c = self.centres[None, :, :] - camera_centre
        along = np.clip(np.einsum("jkd,jd->jk", rel_c, ray) / ray_len2[:, None], 0.0, 1.0)
        gap = np.linalg.norm(rel_c - along[..., None] * ray[:, None, :], axis=-1)
        jj, kk = np.nonzero(gap < self.reach[None, :] + _PAIR_MARGIN_M)
        hidden = np.zeros(len(self.points), dtype=bool)
        if jj.size:
            rel = samples[jj] - self.starts[kk][:, None, :]
            s = np.clip(np.einsum("pnd,pd->pn", rel, self.axis[kk]) / self.length2[kk][:, None], 0.0, 1.0)
            dist = np.linalg.norm(rel - s[..., None] * self.axis[kk][:, None, :], axis=-1)
            pair_hit = np.any((dist < effective[jj, kk][:, None]) & far_from_joint[jj], axis=1)
            hidden[jj[pair_hit]] = True
        return hidden


class _OccluderStack:
    """Every body's occluders padded to one capsule count, so one frame tests all the bodies it needs at once.

    The same arithmetic as :meth:`_Occluders.hidden`, element for element, with a leading body axis: a
    frame pays the numpy calls once instead of once per body. A padding capsule can hide nothing (its
    bounding sphere has no reach, so the pre-filter never pairs it).
    """

    def __init__(self, bodies: Sequence[_Occluders]) -> None:
        k = max((len(b.radii) for b in bodies), default=0)

        def padded(name: str, fill: float) -> np.ndarray:
            out = []
            for b in bodies:
                value = getattr(b, name)
                extra = np.full((k - len(value),) + value.shape[1:], fill)
                out.append(np.concatenate([value, extra]))
            return np.array(out)

        self.points = np.array([b.points for b in bodies])
        self.own_radius = np.array([b.own_radius for b in bodies])
        self.starts, self.ends = padded("starts", 0.0), padded("ends", 0.0)
        self.radii, self.axis = padded("radii", 0.0), padded("axis", 0.0)
        self.length2, self.centres = padded("length2", 1.0), padded("centres", 0.0)
        self.reach = padded("reach", -np.inf)

    def hidden(self, which: Sequence[int], camera_centre: np.ndarray) -> np.ndarray:
        """``self_occluded`` (bodies x 17) for the bodies numbered ``which``, seen from ``camera_centre``."""
        idx = np.asarray(which, dtype=int)
        points, starts, ends, radii = self.points[idx], self.starts[idx], self.ends[idx], self.radii[idx]
        axis, length2, centres, reach = self.axis[idx], self.length2[idx], self.centres[idx], self.reach[idx]
        towards = camera_centre - points
        towards /= np.maximum(np.linalg.norm(towards, axis=2, keepdims=True), 1e-9)
        joints = points + self.own_radius[idx][..., None] * towards
        t = np.linspace(0.0, 1.0, _RAY_SAMPLES)[1:-1]
        samples = camera_centre + t[None, None, :, None] * (joints[:, :, None, :] - camera_centre)
        far_from_joint = np.linalg.norm(samples - joints[:, :, None, :], axis=-1) > _OCCLUSION_MARGIN_M
        seg_axis = ends - starts
        seg_len2 = np.maximum(np.einsum("bkd,bkd->bk", seg_axis, seg_axis), 1e-12)
        rel = joints[..., None, :] - starts[:, None]
        along_seg = np.clip(np.einsum("bjkd,bkd->bjk", rel, seg_axis) / seg_len2[:, None], 0.0, 1.0)
        joint_dist = np.linalg.norm(rel - along_seg[..., None] * seg_axis[:, None], axis=-1)
        radii_j = radii[:, None, :]
        effective = np.where(joint_dist >= radii_j, radii_j, np.maximum(joint_dist - _OCCLUSION_MARGIN_M, 0.0))
        ray = joints - camera_centre
        ray_len2 = np.maximum(np.einsum("bjd,bjd->bj", ray, ray), 1e-12)
        rel_c = centres[:, None, :, :] - camera_centre
        along = np.clip(np.einsum("bjkd,bjd->bjk", rel_c, ray) / ray_len2[..., None], 0.0, 1.0)
        gap = np.linalg.norm(rel_c - along[..., None] * ray[:, :, None, :], axis=-1)
        bb, jj, kk = np.nonzero(gap < reach[:, None, :] + _PAIR_MARGIN_M)
        hidden = np.zeros(points.shape[:2], dtype=bool)
        if bb.size:
            rel = samples[bb, jj] - starts[bb, kk][:, None, :]
            pair_axis = axis[bb, kk]
            s = np.clip(np.einsum("pnd,pd->pn", rel, pair_axis) / length2[bb, kk][:, None], 0.0, 1.0)
            dist = np.linalg.norm(rel - s[..., None] * pair_axis[:, None, :], axis=-1)
            pair_hit = np.any((dist < effective[bb, jj, kk][:, None]) & far_from_joint[bb, jj], axis=1)
            hidden[bb[pair_hit], jj[pair_hit]] = True
        return hidden


def self_occluded(body: Skeleton, camera_centre: np.ndarray) -> np.ndarray:
    """Which of the 17 joints the body itself hides from a camera at ``camera_centre`` (site frame).

    A detector sees a joint through the surface around it, so the test point is the joint moved towards
    the camera by the radius of its own limb (a few centimetres for the face). The joint is hidden when the
    ray to that point passes through a body capsule more than a few centimetres before reaching it; a
    point inside a capsule (a hip inside the torso) is hidden by it only when the ray passes closer to the
    capsule's axis than the point itself, i.e. from the far side.
    """
    return _Occluders(body).hidden(camera_centre)


def _front_normal(body: Skeleton) -> np.ndarray:
    """The body's broad-side normal (chest direction), from its shoulders and hips."""
    p = body.points
    lateral = p[KP["left_shoulder"]] - p[KP["right_shoulder"]] + p[KP["left_hip"]] - p[KP["right_hip"]]
    shoulders = (p[KP["left_shoulder"]] + p[KP["right_shoulder"]]) / 2.0
    normal = np.cross(lateral, shoulders - body.hip_centre)
    return normal / max(float(np.linalg.norm(normal)), 1e-9)


def _stamp_seed(stamp: float) -> int:
    """The stamp's exact bits as a non-negative integer, so equal stamps give equal draws."""
    return int(np.array(float(stamp), dtype=np.float64).view(np.uint64))


class SimKeypointModel:
    """Simulated pose model over the casualties' true skeletons.

    ``noise_frac`` is the pixel noise as a share of the body's height in pixels for a square-on view (up to
    1.8 times that edge-on), plus ``pixel_floor`` pixels; ``occluded_noise_frac`` the same for hidden
    joints; ``outlier_rate`` the chance per joint and view of a confident prediction on the wrong limb
    (half the time its left/right mirror, else another body joint); ``min_person_px`` the smallest body
    height in pixels the model still detects.
    """

    def __init__(
        self,
        casualties: Sequence[Casualty],
        *,
        seed: int = 0,
        noise_frac: float = 0.01,
        pixel_floor: float = 1.0,
        occluded_noise_frac: float = 0.06,
        outlier_rate: float = 0.05,
        min_person_px: float = 40.0,
    ) -> None:
        self._truth = [(c.height_m, skeleton(c)) for c in casualties]
        self._occluders = [_Occluders(body) for _, body in self._truth]
        self._stack = _OccluderStack(self._occluders)
        self._seed = int(seed)
        self._noise_frac = float(noise_frac)
        self._pixel_floor = float(pixel_floor)
        self._occluded_noise_frac = float(occluded_noise_frac)
        self._outlier_rate = float(outlier_rate)
        self._min_person_px = float(min_person_px)

    def detect(self, frame: CameraFrame) -> list[SimPersonKeypoints]:
        """Detect every casualty the frame sees, each with 17 keypoints in image pixels.

        The frame's draws come from one generator, body after body, so a body out of the picture still
        consumes its share; but draws after the last body in the picture change no output, so those bodies
        (most of a site, behind the camera or beside the view) are only projected, never occlusion-tested.
        """
        pose = np.asarray(frame.camera_to_world, dtype=float)
        rotation, centre = pose[:3, :3], pose[:3, 3]
        views = [_project(frame, height_m, body, rotation, centre, self._min_person_px)
                 for height_m, body in self._truth]
        last = max((i for i, v in enumerate(views) if v is not None and v.enough_in_image), default=-1)
        if last < 0:
            return []
        drawn = [i for i in range(last + 1) if views[i] is not None]
        hidden = self._stack.hidden(drawn, centre)
        rng = np.random.default_rng([self._seed, _stamp_seed(frame.stamp)])
        people = []
        for i, body_hidden in zip(drawn, hidden):
            person = self._draw(frame, views[i], self._truth[i][1], self._occluders[i].front, body_hidden, centre, rng)
            if person is not None:
                people.append(person)
        return people

    def _draw(self, frame: CameraFrame, view: "_Projection", body: Skeleton, body_front: np.ndarray,
              hidden: np.ndarray, centre: np.ndarray, rng: np.random.Generator) -> SimPersonKeypoints | None:
        """The body's detection from its projection: the draws, in the order they have always been made."""
        scale_px, true_uv, front, in_image = view.scale_px, view.true_uv, view.front, view.in_image
        intr = frame.intrinsics
        view_dir = centre - body.hip_centre
        facing = abs(float(np.dot(view_dir / max(np.linalg.norm(view_dir), 1e-9), body_front)))
        grazing = 1.0 - facing
        small = max(0.0, 1.0 - scale_px / 150.0)
        sigma = self._noise_frac * scale_px * (1.0 + 0.8 * grazing) + self._pixel_floor

        uv = true_uv + rng.normal(0.0, sigma, size=(17, 2))
        conf = np.clip(0.92 - 0.2 * grazing - 0.3 * small + rng.normal(0.0, 0.04, size=17), 0.3, 0.99)

        for j, p in _PARENT_INDEX:
            if hidden[j]:
                pull = rng.uniform(0.2, 1.0)
                uv[j] = true_uv[p] + pull * (true_uv[j] - true_uv[p])
        occ_sigma = self._occluded_noise_frac * scale_px
        uv[hidden] += rng.normal(0.0, occ_sigma, size=(int(hidden.sum()), 2))
        conf[hidden] = 0.8 * rng.beta(2.0, 4.0, size=int(hidden.sum()))

        wrong = np.flatnonzero(rng.random(17) < self._outlier_rate)
        for j in wrong.tolist():
            mirror = _MIRROR.get(j)
            other = mirror if mirror is not None and rng.random() < 0.5 else int(rng.choice(_BODY_JOINTS))
            uv[j] = true_uv[other] + rng.normal(0.0, sigma, size=2)
            conf[j] = rng.uniform(0.6, 0.97)

        if not view.enough_in_image:
            return None
        conf = np.where(in_image, conf, 0.0)
        uv = np.where(front[:, None], uv, 0.0)
        seen = true_uv[in_image]
        margin = 0.08 * scale_px
        x1, y1 = np.maximum(seen.min(axis=0) - margin, 0.0)
        x2, y2 = np.minimum(seen.max(axis=0) + margin, (intr.width - 1.0, intr.height - 1.0))
        keypoints = np.column_stack([uv, conf])
        score = float(np.mean(conf[in_image]))
        return SimPersonKeypoints(box=(float(x1), float(y1), float(x2), float(y2)), score=score, keypoints=keypoints)


@dataclass(frozen=True)
class _Projection:
    """A body through a frame's lens, before any draw: where its joints land and whether it shows."""

    scale_px: float
    true_uv: np.ndarray  # (17, 2) pixels (meaningless where not ``front``)
    front: np.ndarray  # (17,) in front of the camera
    in_image: np.ndarray  # (17,) in front and inside the image

    @property
    def enough_in_image(self) -> bool:
        """Whether the model reports the body (five joints in the picture), whatever its draws."""
        return int(self.in_image.sum()) >= 5


def _project(frame: CameraFrame, height_m: float, body: Skeleton, rotation: np.ndarray, centre: np.ndarray,
             min_person_px: float) -> _Projection | None:
    """The body's projection, or None when the model cannot see it at all (behind, or too few pixels)."""
    cam = (body.points - centre) @ rotation
    depth = cam[:, 2]
    hip_depth = float(np.mean(depth[[KP["left_hip"], KP["right_hip"]]]))
    intr = frame.intrinsics
    if hip_depth <= 0.1:
        return None
    scale_px = intr.fx * height_m / hip_depth
    if scale_px < min_person_px:
        return None
    front = depth > 0.05
    safe = np.where(front, depth, 1.0)
    true_uv = np.stack([intr.fx * cam[:, 0] / safe + intr.cx, intr.fy * cam[:, 1] / safe + intr.cy], axis=1)
    in_image = front & (true_uv[:, 0] >= 0) & (true_uv[:, 0] < intr.width)
    in_image &= (true_uv[:, 1] >= 0) & (true_uv[:, 1] < intr.height)
    return _Projection(scale_px=scale_px, true_uv=true_uv, front=front, in_image=in_image)
