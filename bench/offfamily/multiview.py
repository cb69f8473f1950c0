"""Out-of-family multi-view keypoint captures for the amputation pipeline, written apart from ``hardware/sim``.

Nothing here imports the simulator's body or keypoint model, nor the skill's anatomy: the body, the pose,
the cameras and the detector's errors are modelled afresh, and only ever used to *measure*.

Body. Stature from a two-sex mixture (men 1.757 m SD 0.069, women 1.628 m SD 0.064: ANSUR II 2012 means and
SDs, rounded). Segment lengths as shares of stature after Drillis and Contini (1966, as tabulated by Winter,
*Biomechanics and Motor Control of Human Movement*, 4th ed., Fig. 4.1): upper arm 0.186, forearm 0.146,
thigh 0.245, shank 0.246, shoulder width 0.259, hip width 0.191, hip height 0.530, and the torso (shoulder
height 0.818 less hip height) 0.288. Each share
is drawn per body with a coefficient of variation of ``SEGMENT_CV`` (4 %; adult survey data put the spread of
segment-to-stature ratios at 3-5 %, an assumed round figure stated here), the two sides differing by a further
``SIDE_CV`` (1 %, bilateral asymmetry). The hip joint centres sit at ``HIP_JOINT_SHARE`` of the hip width apart.

Pose. Standing, sitting on the ground, lying supine, prone or on the side, with joint angles drawn per limb
(shoulder flexion and abduction, elbow and knee flexion, hip flexion and abduction).

Amputations. None (40 %), one limb (35 %) or two (25 %); above or below the elbow or knee; the stump keeps a
share of its segment drawn uniformly from ``STUMP_KEPT`` (from just below the joint to most of the segment).
A detector still predicts the missing joints, confidently, at the stump's end (thesis Fig. 2.11).

Cameras. 3 to 24 views on a full circle or an arc of 60-270 deg, radius 1.5-4 m, height 0.3-2.0 m, four
intrinsics families (640x480 to 1920x1440), aimed near the body with jitter, and a small ARKit-like pose drift.

Keypoint errors, each with its own per-case rate: Gaussian pixel noise (a floor plus a share of the body's
size in pixels); left/right confusions (a whole view's labels mirrored, or one joint put on its mirror); a
joint snapped to a nearby edge (the limb's silhouette, 4-10 cm off the joint across the limb); a whole view
misregistered (its camera pose 2-8 deg and 5-30 cm off); missing joints (zero confidence); joints the torso
hides (low confidence, or now and then a confident guess pulled towards the parent joint, as real detectors do).

Every case is a pure function of its :class:`CaseSpec`, and :func:`sample_spec` draws a spec from a seed.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

JOINTS: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
)
J = {name: i for i, name in enumerate(JOINTS)}
LIMB_JOINTS = {"left_arm": ("left_shoulder", "left_elbow", "left_wrist"),
               "right_arm": ("right_shoulder", "right_elbow", "right_wrist"),
               "left_leg": ("left_hip", "left_knee", "left_ankle"),
               "right_leg": ("right_hip", "right_knee", "right_ankle")}
LIMB_NAMES = tuple(LIMB_JOINTS)
MIRROR = tuple(J[n.replace("left_", "right_")] if n.startswith("left_") else
               J[n.replace("right_", "left_")] if n.startswith("right_") else i for i, n in enumerate(JOINTS))
POSTURES = ("standing", "sitting", "supine", "prone", "side")

#: Drillis and Contini segment and height shares of stature (Winter, Fig. 4.1).
SHARES = {"upper_arm": 0.186, "forearm": 0.146, "thigh": 0.245, "shank": 0.246, "shoulder_width": 0.259,
          "hip_width": 0.191, "torso": 0.288, "hip_height": 0.530, "head": 0.130}
SEGMENT_CV = 0.04
SIDE_CV = 0.01
HIP_JOINT_SHARE = 0.52
STUMP_KEPT = (0.05, 0.75)
INTRINSICS = ((640, 480, 480.0, 580.0), (1024, 768, 700.0, 900.0), (1280, 720, 900.0, 1100.0),
              (1920, 1440, 1350.0, 1650.0))  # width, height, focal range (pixels)


@dataclass(frozen=True)
class CaseSpec:
    """Every choice that decides one case (JSON-able: it is what a frozen manifest stores)."""

    seed: int
    stature_m: float
    shares: dict[str, float]  # per side for limb segments: "left_thigh", ...
    posture: str
    heading_rad: float
    angles_deg: dict[str, float]  # per limb: "<limb>_flex", "<limb>_abduct", "<limb>_bend"
    amputations: list[list[Any]]  # [limb, "above" | "below", share kept]
    views: int
    full_circle: bool
    arc_deg: float
    arc_start_rad: float
    radius_m: float
    height_m: float
    image: list[float]  # width, height, fx, fy
    noise_floor_px: float
    noise_share: float
    mirror_view_rate: float
    mirror_joint_rate: float
    snap_rate: float
    missing_rate: float
    confident_hidden_rate: float
    misregistered: list[int]  # views whose pose is off
    drift_deg: float
    drift_m: float

    def to_json(self) -> dict[str, Any]:
        """The spec as stored (floats rounded so the JSON text is stable)."""
        return _rounded(asdict(self))


def _rounded(value: Any) -> Any:
    if isinstance(value, float):
        return round(value, 9)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


def sample_spec(seed: int) -> CaseSpec:
    """Draw one case from ``seed`` (the module docstring gives the distributions)."""
    rng = np.random.default_rng([7_331, seed])
    male = rng.random() < 0.5
    stature = float(np.clip(rng.normal(1.757, 0.069) if male else rng.normal(1.628, 0.064), 1.45, 2.05))
    shares: dict[str, float] = {}
    for name in ("shoulder_width", "hip_width", "torso", "hip_height", "head"):
        shares[name] = float(SHARES[name] * (1.0 + SEGMENT_CV * rng.standard_normal()))
    for seg in ("upper_arm", "forearm", "thigh", "shank"):
        common = SHARES[seg] * (1.0 + SEGMENT_CV * rng.standard_normal())
        for side in ("left", "right"):
            shares[f"{side}_{seg}"] = float(common * (1.0 + SIDE_CV * rng.standard_normal()))
    posture = str(rng.choice(POSTURES))
    angles: dict[str, float] = {}
    for limb in LIMB_NAMES:
        arm = limb.endswith("arm")
        if posture == "standing":
            flex, abduct, bend = (rng.uniform(-15, 40), rng.uniform(0, 35), rng.uniform(0, 90)) if arm else (
                rng.uniform(-5, 15), rng.uniform(0, 12), rng.uniform(0, 15))
        elif posture == "sitting":
            flex, abduct, bend = (rng.uniform(-30, 60), rng.uniform(0, 40), rng.uniform(0, 110)) if arm else (
                rng.uniform(90, 130), rng.uniform(0, 35), rng.uniform(0, 110))
        elif arm:
            flex, abduct, bend = rng.uniform(-10, 30), rng.uniform(0, 90), rng.uniform(0, 120)
        else:
            flex = {"supine": rng.uniform(0, 60), "prone": rng.uniform(-10, 10), "side": rng.uniform(0, 70)}[posture]
            abduct, bend = rng.uniform(0, 30), rng.uniform(0, 90)
        angles.update({f"{limb}_flex": float(flex), f"{limb}_abduct": float(abduct), f"{limb}_bend": float(bend),
                       f"{limb}_twist": float(rng.uniform(-60, 60))})
    count = int(rng.choice([0, 1, 2], p=[0.4, 0.35, 0.25]))
    limbs = [str(v) for v in rng.choice(LIMB_NAMES, size=count, replace=False)]
    amputations = [[limb, str(rng.choice(["above", "below"])), float(rng.uniform(*STUMP_KEPT))] for limb in limbs]
    views = int(rng.integers(3, 25))
    full = bool(rng.random() < 0.6)
    arc = 360.0 if full else float(rng.uniform(60, 270))
    width, height, f_lo, f_hi = INTRINSICS[int(rng.integers(len(INTRINSICS)))]
    focal = float(rng.uniform(f_lo, f_hi))
    misregistered = (sorted(int(v) for v in rng.choice(views, size=min(views, int(rng.integers(1, 3))), replace=False))
                     if rng.random() < 0.35 else [])
    return CaseSpec(
        seed=seed, stature_m=stature, shares=shares, posture=posture, heading_rad=float(rng.uniform(0, 2 * np.pi)),
        angles_deg=angles, amputations=amputations, views=views, full_circle=full, arc_deg=arc,
        arc_start_rad=float(rng.uniform(0, 2 * np.pi)), radius_m=float(rng.uniform(1.5, 4.0)),
        height_m=float(rng.uniform(0.3, 2.0)), image=[float(width), float(height), focal, focal * float(rng.uniform(0.98, 1.02))],
        noise_floor_px=float(rng.uniform(0.5, 3.0)), noise_share=float(rng.uniform(0.003, 0.015)),
        mirror_view_rate=float(rng.choice([0.0, rng.uniform(0.0, 0.12)])),
        mirror_joint_rate=float(rng.choice([0.0, rng.uniform(0.0, 0.08)])),
        snap_rate=float(rng.choice([0.0, rng.uniform(0.0, 0.15)])),
        missing_rate=float(rng.choice([0.0, rng.uniform(0.0, 0.15)])),
        confident_hidden_rate=float(rng.uniform(0.0, 0.3)),
        misregistered=misregistered, drift_deg=float(rng.uniform(0.0, 0.5)), drift_m=float(rng.uniform(0.0, 0.02)),
    )


# ------------------------------------------------------------------------------------------------- body


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _bend(direction: np.ndarray, towards: np.ndarray, degrees: float) -> np.ndarray:
    """``direction`` turned by ``degrees`` towards ``towards`` (in their common plane)."""
    perp = towards - (towards @ direction) * direction
    if np.linalg.norm(perp) < 1e-9:
        perp = np.array([0.0, 0.0, 1.0]) - direction[2] * direction
    perp = _unit(perp)
    a = np.radians(degrees)
    return np.cos(a) * direction + np.sin(a) * perp


@dataclass(frozen=True)
class Body:
    """True joints (17 x 3, world metres), the intact segment lengths, and where the stumps end."""

    points: np.ndarray  # what a detector predicts at: amputated joints at their stump's end
    amputated: dict[str, bool]
    torso_radius_m: float


def body_of(spec: CaseSpec) -> Body:
    """Forward kinematics in the body frame (x forward, y left, z up), then the posture's placement."""
    s, h = spec.shares, spec.stature_m
    p = np.zeros((17, 3))
    sitting = spec.posture == "sitting"
    hip_z = 0.10 if sitting else s["hip_height"] * h
    torso = s["torso"] * h
    for side, sign in (("left", 1.0), ("right", -1.0)):
        p[J[f"{side}_hip"]] = (0.0, sign * 0.5 * HIP_JOINT_SHARE * s["hip_width"] * h, hip_z)
        p[J[f"{side}_shoulder"]] = (-0.02 * h, sign * 0.5 * s["shoulder_width"] * h, hip_z + torso)
    neck = np.array([-0.02 * h, 0.0, hip_z + torso])
    head = s["head"] * h
    p[J["nose"]] = neck + np.array([0.09, 0.0, 0.55]) * head
    for side, sign in (("left", 1.0), ("right", -1.0)):
        p[J[f"{side}_eye"]] = neck + np.array([0.07, sign * 0.14, 0.68]) * head
        p[J[f"{side}_ear"]] = neck + np.array([-0.02, sign * 0.34, 0.62]) * head
    forward, down = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    amputated = {limb: False for limb in LIMB_NAMES}
    for limb, (root, middle, end) in LIMB_JOINTS.items():
        side = limb.split("_")[0]
        sign = 1.0 if side == "left" else -1.0
        arm = limb.endswith("arm")
        up_seg, low_seg = ("upper_arm", "forearm") if arm else ("thigh", "shank")
        a = spec.angles_deg
        upper_dir = _bend(down, forward, a[f"{limb}_flex"])
        upper_dir = _bend(upper_dir, np.array([0.0, sign, 0.0]), a[f"{limb}_abduct"])
        lower_dir = _bend(upper_dir, _twisted(_bend_towards(spec.posture, arm), upper_dir, a[f"{limb}_twist"]),
                          a[f"{limb}_bend"])
        upper, lower = s[f"{side}_{up_seg}"] * h, s[f"{side}_{low_seg}"] * h
        p[J[middle]] = p[J[root]] + upper * upper_dir
        p[J[end]] = p[J[middle]] + lower * lower_dir
        for name, level, kept in spec.amputations:
            if name != limb:
                continue
            amputated[limb] = True
            if level == "below":
                p[J[end]] = p[J[middle]] + kept * lower * lower_dir
            else:
                p[J[middle]] = p[J[end]] = p[J[root]] + kept * upper * upper_dir
    rotation = _posture_rotation(spec.posture, spec.heading_rad)
    centre = 0.5 * (p[J["left_hip"]] + p[J["right_hip"]])
    world = (p - centre) @ rotation.T
    lying = spec.posture in ("supine", "prone", "side")
    world[:, 2] += centre[2] if not lying else 0.0
    lowest = float(world[:, 2].min())
    world[:, 2] += (0.06 - lowest) if lying else max(0.0, 0.03 - lowest)  # on the ground, never in it
    return Body(points=world, amputated=amputated, torso_radius_m=0.085 * h)


def _bend_towards(posture: str, arm: bool) -> np.ndarray:
    """The body-frame direction an elbow or knee bends its limb towards: away from the ground when lying,
    forward for arms and backward (legs) or down (sitting) otherwise."""
    lying = {"supine": (1.0, 0.0, 0.0), "prone": (-1.0, 0.0, 0.0), "side": (0.0, 1.0, 0.0)}
    if posture in lying:
        return np.array(lying[posture])
    if arm:
        return np.array([1.0, 0.0, 0.0])
    return np.array([0.0, 0.0, -1.0]) if posture == "sitting" else np.array([-1.0, 0.0, 0.0])


def _twisted(towards: np.ndarray, axis: np.ndarray, degrees: float) -> np.ndarray:
    """``towards`` turned about ``axis`` (a unit vector) by ``degrees`` (Rodrigues)."""
    a = np.radians(degrees)
    return (towards * np.cos(a) + np.cross(axis, towards) * np.sin(a)
            + axis * (axis @ towards) * (1.0 - np.cos(a)))


def _posture_rotation(posture: str, heading: float) -> np.ndarray:
    """Body frame -> world: upright postures turn about z; lying ones put the head along the heading."""
    d = np.array([np.cos(heading), np.sin(heading), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    if posture in ("standing", "sitting"):
        x, z = d, up
        y = np.cross(z, x)
    elif posture in ("supine", "prone"):
        z, x = d, (up if posture == "supine" else -up)
        y = np.cross(z, x)
    else:  # lying on the right side: the body's left points up
        z, y = d, up
        x = np.cross(y, z)
    return np.column_stack([x, y, z])


# ---------------------------------------------------------------------------------------------- cameras


def _look_at(eye: np.ndarray, target: np.ndarray, roll: float) -> np.ndarray:
    """Camera-to-world pose, OpenCV axes (x right, y down, z forward), world z up."""
    z = _unit(target - eye)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x = _unit(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    x, y = c * x + s * y, -s * x + c * y
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, z])
    pose[:3, 3] = eye
    return pose


def _small_rotation(rng: np.random.Generator, degrees: float) -> np.ndarray:
    """A rotation by ``degrees`` about a random axis."""
    axis = _unit(rng.normal(size=3))
    a = np.radians(degrees)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


@dataclass(frozen=True)
class Capture:
    """What the pipeline gets (intrinsics, the poses it is told, keypoints) and what the truth needs."""

    intrinsics: np.ndarray  # 3 x 3
    true_poses: np.ndarray  # views x 4 x 4
    told_poses: np.ndarray  # views x 4 x 4, drift and misregistration applied
    keypoints: np.ndarray  # views x 17 x (u, v, confidence)
    visible: np.ndarray  # views x 17: in the image and not hidden by the torso

    def digest(self) -> str:
        """SHA-256 of what the pipeline is given (rounded), so a frozen set's drift is caught."""
        sha = hashlib.sha256()
        for array in (self.intrinsics, self.told_poses, self.keypoints):
            sha.update(np.ascontiguousarray(np.round(array, 5)).tobytes())
        return sha.hexdigest()


def _hidden_by_torso(points: np.ndarray, eye: np.ndarray, body: Body) -> np.ndarray:
    """Joints whose line of sight passes through the torso (a capsule from the shoulders' to the hips' middle)."""
    a = 0.5 * (body.points[J["left_shoulder"]] + body.points[J["right_shoulder"]])
    b = 0.5 * (body.points[J["left_hip"]] + body.points[J["right_hip"]])
    t = np.linspace(0.05, 0.85, 24)
    samples = eye + t[None, :, None] * (points[:, None, :] - eye)  # (17, T, 3)
    axis = b - a
    u = np.clip(((samples - a) @ axis) / (axis @ axis), 0.0, 1.0)
    dist = np.linalg.norm(samples - (a + u[..., None] * axis), axis=-1)
    joint_u = np.clip(((points - a) @ axis) / (axis @ axis), 0.0, 1.0)
    own = np.linalg.norm(points - (a + joint_u[:, None] * axis), axis=-1)
    return np.any((dist < body.torso_radius_m) & (dist < own[:, None] - 0.02), axis=1)


_PARENT = {J[c]: J[p] for limb in LIMB_JOINTS.values() for p, c in zip(limb[:-1], limb[1:])}


def render(spec: CaseSpec) -> Capture:
    """The case's cameras and the keypoints a detector with the spec's errors gives in each view."""
    rng = np.random.default_rng([9_173, spec.seed])
    body = body_of(spec)
    width, height, fx, fy = spec.image
    k = np.array([[fx, 0.0, width / 2 + rng.normal(0, 4)], [0.0, fy, height / 2 + rng.normal(0, 4)], [0, 0, 1.0]])
    centre = body.points.mean(axis=0)
    arc = np.radians(spec.arc_deg)
    steps = np.arange(spec.views) * (arc / spec.views if spec.full_circle else arc / max(spec.views - 1, 1))
    angles = spec.arc_start_rad + steps + rng.normal(0, 0.04, spec.views)
    true_poses, told_poses, keypoints, visible = [], [], [], []
    for v, angle in enumerate(angles):
        r = spec.radius_m * (1.0 + rng.normal(0, 0.05))
        eye = np.array([centre[0] + r * np.cos(angle), centre[1] + r * np.sin(angle),
                        max(0.2, spec.height_m + rng.normal(0, 0.05))])
        pose = _look_at(eye, centre + rng.normal(0, 0.1, 3), float(rng.normal(0, 0.03)))
        told = pose.copy()
        told[:3, :3] = _small_rotation(rng, abs(rng.normal(0, spec.drift_deg))) @ pose[:3, :3]
        told[:3, 3] += rng.normal(0, spec.drift_m, 3)
        if v in spec.misregistered:
            told[:3, :3] = _small_rotation(rng, rng.uniform(2.0, 8.0)) @ told[:3, :3]
            told[:3, 3] += _unit(rng.normal(size=3)) * rng.uniform(0.05, 0.30)
        kp, seen = _detect(spec, body, pose, k, rng)
        true_poses.append(pose)
        told_poses.append(told)
        keypoints.append(kp)
        visible.append(seen)
    return Capture(k, np.array(true_poses), np.array(told_poses), np.array(keypoints), np.array(visible))


def _project(points: np.ndarray, pose: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cam = (points - pose[:3, 3]) @ pose[:3, :3]
    depth = cam[:, 2]
    safe = np.where(depth > 1e-3, depth, 1e-3)
    return np.column_stack([k[0, 0] * cam[:, 0] / safe + k[0, 2], k[1, 1] * cam[:, 1] / safe + k[1, 2]]), depth


def _detect(spec: CaseSpec, body: Body, pose: np.ndarray, k: np.ndarray, rng: np.random.Generator
            ) -> tuple[np.ndarray, np.ndarray]:
    """One view's keypoints (17 x 3) and which joints it truly shows."""
    width, height = spec.image[0], spec.image[1]
    points = body.points.copy()
    snapped = rng.random(17) < spec.snap_rate
    for j in np.flatnonzero(snapped).tolist():
        along = points[j] - points[_PARENT.get(j, J["left_hip"] if j > 10 else J["left_shoulder"])]
        across = _unit(np.cross(along if np.linalg.norm(along) > 1e-6 else np.array([0, 0, 1.0]), rng.normal(size=3)))
        points[j] = points[j] + across * rng.uniform(0.04, 0.10)
    uv, depth = _project(points, pose, k)
    true_uv, _ = _project(body.points, pose, k)
    scale_px = float(np.ptp(true_uv[:, 1]) + np.ptp(true_uv[:, 0])) / 2.0
    sigma = spec.noise_floor_px + spec.noise_share * scale_px
    uv = uv + rng.normal(0, sigma, uv.shape)
    conf = np.clip(rng.normal(0.85, 0.07, 17), 0.5, 0.99)
    hidden = _hidden_by_torso(body.points, pose[:3, 3], body)
    for j in np.flatnonzero(hidden).tolist():
        if j in _PARENT and rng.random() < spec.confident_hidden_rate:
            parent = _PARENT[j]
            uv[j] = true_uv[parent] + rng.uniform(0.3, 1.0) * (true_uv[j] - true_uv[parent]) + rng.normal(0, 2 * sigma, 2)
            conf[j] = rng.uniform(0.5, 0.8)
        else:
            conf[j] = rng.uniform(0.05, 0.45)
    if rng.random() < spec.mirror_view_rate:  # the whole person read the wrong way round
        uv, conf = uv[list(MIRROR)], conf[list(MIRROR)]
    for j in np.flatnonzero(rng.random(17) < spec.mirror_joint_rate).tolist():
        if MIRROR[j] != j:
            uv[j] = true_uv[MIRROR[j]] + rng.normal(0, sigma, 2)
            conf[j] = rng.uniform(0.6, 0.95)
    conf[rng.random(17) < spec.missing_rate] = 0.0
    inside = (depth > 0.1) & (true_uv[:, 0] >= 0) & (true_uv[:, 0] < width) & (true_uv[:, 1] >= 0) & (true_uv[:, 1] < height)
    conf = np.where(inside, conf, 0.0)
    uv = np.where(inside[:, None], uv, 0.0)
    return np.column_stack([uv, conf]), inside & ~hidden


def truth_of(spec: CaseSpec) -> dict[str, str]:
    """Each limb's true status."""
    cut = {limb for limb, _, _ in spec.amputations}
    return {limb: "amputation" if limb in cut else "normal" for limb in LIMB_NAMES}


def seen_views(capture: Capture) -> dict[str, int]:
    """Per limb, the fewest views in which any of its joints is in the image and not hidden by the torso."""
    counts = capture.visible.sum(axis=0)
    return {limb: int(min(counts[J[j]] for j in joints)) for limb, joints in LIMB_JOINTS.items()}
