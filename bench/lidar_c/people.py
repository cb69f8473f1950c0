"""People as chains of ellipsoid segments: postures, statures 1.5-1.95 m, builds, clothing and gear.

A body is built in its own frame (x forward, y left, z up, pelvis at the origin) from joint positions
that a posture sets by a handful of angles; lying postures are a standing or curled body turned onto its
back, front or side. Segments are ellipsoids from joint to joint (radius by segment, times build and
clothing bulk); torso, abdomen and pelvis are separate ellipsoids, wider than deep. Gear: backpacks
(a box on the back), helmets (a hard shell over the head), hi-vis strips (a retroreflective band).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.lidar_c.shapes import Primitive, frame_from_axis, rot_x, rot_y, rot_z

POSTURES = ("standing", "sitting_ground", "sitting_against", "kneeling", "supine", "prone", "side", "curled")
LYING = ("supine", "prone", "side", "curled")


@dataclass(frozen=True)
class Outfit:
    """What a person wears, as NIR reflectances (skin included)."""

    skin: float
    top: float
    top_material: str
    bottom: float
    shoes: float
    bulk: float  # clothing thickness multiplier on segment radii
    backpack: bool
    helmet: bool
    hivis: bool


def random_outfit(rng: np.random.Generator) -> Outfit:
    dark_top = rng.random() < 0.4
    return Outfit(skin=float(rng.uniform(0.3, 0.6)), top=float(rng.uniform(0.04, 0.12) if dark_top else rng.uniform(0.35, 0.8)),
                  top_material="dark_synthetic" if dark_top else "cotton",
                  bottom=float(rng.uniform(0.05, 0.12) if rng.random() < 0.4 else rng.uniform(0.25, 0.55)),
                  shoes=float(rng.uniform(0.04, 0.15)), bulk=float(rng.uniform(1.0, 1.3)), backpack=bool(rng.random() < 0.25),
                  helmet=bool(rng.random() < 0.2), hivis=bool(rng.random() < 0.25))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _sag(angle: float, lateral: float = 0.0) -> np.ndarray:
    """A limb direction in the sagittal plane: 0 = straight down, +90 deg = forward; plus a lateral lean."""
    return _unit([np.sin(angle), lateral, -np.cos(angle)])


def _joint_angles(posture: str, rng: np.random.Generator) -> dict:
    """Torso direction and limb directions (body frame, before a lying body is turned over)."""
    u = rng.uniform
    d = np.radians
    if posture in ("standing", "supine", "prone", "side"):
        lean = d(u(-5, 10)) if posture == "standing" else d(u(-5, 5))
        hip_l, hip_r = d(u(-15, 15)), d(u(-15, 15))
        knee = d(u(0, 15)) if posture != "side" else d(u(20, 60))
        knee_r = d(u(0, 15)) if posture != "side" else knee
        if posture == "side":
            hip_l, hip_r = d(u(20, 60)), d(u(0, 40))
        elif posture == "supine":  # forward is up: legs flat or a knee raised, never pushed into the ground
            hip_l, hip_r = d(u(0, 20)), d(u(0, 8))
            knee, knee_r = hip_l * u(0, 1), hip_r * u(0, 1)
        elif posture == "prone":  # forward is down: legs flat, a lower leg may be raised behind
            hip_l, hip_r = d(u(-12, 0)), d(u(-12, 0))
            knee, knee_r = d(u(0, 40)), d(u(0, 10))
        if posture == "standing":
            arms = [(d(u(-20, 40)), d(u(0, 70)), u(-0.3, 0.0)) for _ in range(2)]
        elif posture == "prone":  # forward is down: arms lie along the body or bend back (up), never into the ground
            arms = [(d(u(-15, 5)), d(u(-10, 5)), u(-0.3, 0.0)) for _ in range(2)]
        elif posture == "supine":
            arms = [(d(u(-5, 20)), d(u(0, 40)), u(-0.3, 0.0)) for _ in range(2)]
        else:
            arms = [(d(u(20, 80)), d(u(0, 60)), u(-0.2, 0.1)) for _ in range(2)]
        if posture == "supine" and rng.random() < 0.35:
            arms[0] = (d(u(150, 175)), d(u(0, 20)), 0.0)  # an arm above the head
        elif posture == "prone" and rng.random() < 0.35:
            arms[0] = (d(u(185, 210)), d(u(-20, 0)), 0.0)
        return {"torso": _unit([np.sin(lean), 0, np.cos(lean)]),
                "thigh": [_sag(hip_l, 0.05), _sag(hip_r, -0.05)],
                "shin": [_sag(hip_l - knee), _sag(hip_r - knee_r)],
                "arms": arms}
    if posture in ("sitting_ground", "sitting_against"):
        back = d(u(5, 25)) if posture == "sitting_ground" else d(u(15, 35))
        knee_up = [d(u(0, 45)), d(u(0, 45))]
        return {"torso": _unit([-np.sin(back), 0, np.cos(back)]),
                "thigh": [_unit([np.cos(k), s * u(0.05, 0.3), np.sin(k)]) for k, s in zip(knee_up, (1, -1))],
                "shin": None, "knee_up": knee_up,
                "arms": [(d(u(-30, 60)), d(u(0, 90)), u(-0.4, 0.0)) for _ in range(2)]}
    if posture == "kneeling":
        fwd = d(u(0, 35))
        one_knee = rng.random() < 0.4
        return {"torso": _unit([np.sin(fwd), 0, np.cos(fwd)]),
                "thigh": [_sag(d(u(80, 95)) if one_knee else d(u(-10, 20)), 0.05), _sag(d(u(-10, 20)), -0.05)],
                "shin": [_sag(0.0) if one_knee else _unit([-1, 0, -0.08]), _unit([-1, 0, -0.08])],
                "arms": [(d(u(-10, 60)), d(u(0, 80)), u(-0.3, 0.0)) for _ in range(2)]}
    if posture == "curled":
        fwd = d(u(15, 40))
        hip = [d(u(95, 130)), d(u(95, 130))]
        knee = [d(u(100, 140)), d(u(100, 140))]
        return {"torso": _unit([np.sin(fwd), 0, np.cos(fwd)]),
                "thigh": [_sag(hip[0], 0.05), _sag(hip[1], -0.05)],
                "shin": [_sag(h - k) for h, k in zip(hip, knee)],
                "arms": [(d(u(40, 100)), d(u(40, 110)), u(-0.2, 0.2)) for _ in range(2)]}
    raise ValueError(f"unknown posture {posture!r}; choose from {POSTURES}")


def _segment(a: np.ndarray, b: np.ndarray, radius: float, refl: float, owner: int, material: str) -> Primitive:
    """An ellipsoid from joint a to joint b, overlapping each joint by its radius."""
    axis = b - a
    half = float(np.linalg.norm(axis)) / 2 + radius * 0.6
    return Primitive("ellipsoid", (a + b) / 2, frame_from_axis(axis), np.array([radius, radius, half]), refl, owner, material)


def body_primitives(posture: str, stature: float, build: float, outfit: Outfit, owner: int,
                    rng: np.random.Generator) -> tuple[list[Primitive], np.ndarray]:
    """The body's solids in its own frame (resting on z = 0) and its pelvis centre (hip-joint midpoint)."""
    s, g, k = stature, build, outfit.bulk
    ang = _joint_angles(posture, rng)
    up = ang["torso"]
    left = np.array([0.0, 1.0, 0.0])
    fwd = _unit(np.cross(left, up))
    pelvis = np.zeros(3)
    neck = pelvis + 0.30 * s * up
    head_dir = _unit(up + fwd * (rng.uniform(-0.3, 0.0) if posture == "prone" else rng.uniform(-0.2, 0.4)))
    head = neck + 0.085 * s * head_dir
    parts: list[Primitive] = []
    top, bottom = outfit.top, outfit.bottom
    stripe = None
    for frac, half, width, depth, refl in ((0.22, 0.085, 0.105, 0.064, top), (0.10, 0.075, 0.095, 0.06, top),
                                           (0.0, 0.06, 0.105, 0.065, bottom)):
        rot = np.column_stack([fwd, left, up])
        if outfit.hivis and refl == top and frac == 0.10:
            stripe = (-0.02, 0.035, float(rng.uniform(4.0, 15.0)))
        parts.append(Primitive("ellipsoid", pelvis + frac * s * up, rot, np.array([depth * s * g * k, width * s * g * k, half * s]),
                               refl, owner, outfit.top_material if refl == top else "cloth", stripe=stripe))
        stripe = None
    parts.append(_segment(neck - 0.02 * s * up, neck + 0.04 * s * head_dir, 0.03 * s * g, outfit.skin, owner, "skin"))
    head_rot = np.column_stack([_unit(np.cross(left, head_dir)), left, head_dir])
    parts.append(Primitive("ellipsoid", head, head_rot, np.array([0.055, 0.045, 0.066]) * s, outfit.skin, owner, "skin"))
    if outfit.helmet:
        parts.append(Primitive("ellipsoid", head + 0.012 * s * head_dir, head_rot, np.array([0.066, 0.056, 0.06]) * s,
                               float(rng.uniform(0.1, 0.7)), owner, "plastic", specular=2.0))
    if outfit.backpack:
        parts.append(Primitive("box", pelvis + 0.2 * s * up - fwd * (0.075 * s * g * k + 0.09), np.column_stack([fwd, left, up]),
                               np.array([0.09, 0.16, 0.21]), float(rng.uniform(0.05, 0.5)), owner, "synthetic"))
    # legs
    thighs = ang["thigh"]
    for i, side in enumerate((1, -1)):
        hip = pelvis + side * 0.085 * s * left
        knee = hip + 0.245 * s * thighs[i]
        if ang["shin"] is None:  # sitting: the shin reaches from the knee down to the ground in front
            drop = max(0.0, knee[2] - (-0.09 * s + 0.035 * s))
            sin_e = float(np.clip(drop / (0.25 * s), -0.2, 1.0))
            shin_dir = _unit([np.sqrt(1 - sin_e ** 2), side * 0.05, -sin_e])
        else:
            shin_dir = ang["shin"][i]
        ankle = knee + 0.25 * s * shin_dir
        parts.append(_segment(hip, knee, 0.048 * s * g * k * 0.85, bottom, owner, "cloth"))
        parts.append(_segment(knee, ankle, 0.032 * s * g * k * 0.9, bottom, owner, "cloth"))
        if posture == "kneeling" and ang["shin"] is not None and shin_dir[2] > -0.5:
            foot_dir = _unit(-fwd - 0.2 * up)  # the shin lies on the ground: toes point back
        elif posture == "prone":
            foot_dir = _unit(-up + 0.15 * fwd)  # toes along the ground, not into it
        else:
            foot_dir = _unit(fwd + 0.1 * side * left)
        foot = ankle + 0.055 * s * foot_dir - 0.02 * s * up
        parts.append(Primitive("ellipsoid", foot, frame_from_axis(foot_dir, up), np.array([0.03 * s, 0.025 * s, 0.075 * s]),
                               outfit.shoes, owner, "rubber"))
    # arms: (forward swing, elbow bend, lateral lean)
    for i, side in enumerate((1, -1)):
        swing, elbow, lat = ang["arms"][i]
        shoulder = pelvis + 0.27 * s * up + side * 0.13 * s * g * left
        d_up = _unit(-np.cos(swing) * up + np.sin(swing) * fwd + side * (0.08 - lat * 0.5) * left)
        elbow_p = shoulder + 0.186 * s * d_up
        d_fore = _unit(-np.cos(swing + elbow) * up + np.sin(swing + elbow) * fwd + side * 0.05 * left)
        wrist = elbow_p + 0.146 * s * d_fore
        parts.append(_segment(shoulder, elbow_p, 0.03 * s * g * k, top, owner, outfit.top_material))
        parts.append(_segment(elbow_p, wrist, 0.024 * s * g * k, top, owner, outfit.top_material))
        hand = wrist + 0.045 * s * d_fore
        parts.append(Primitive("ellipsoid", hand, frame_from_axis(d_fore), np.array([0.014 * s, 0.03 * s, 0.05 * s]),
                               outfit.skin, owner, "skin"))
    turn = np.eye(3)
    if posture == "supine":
        turn = rot_y(-np.pi / 2)
    elif posture == "prone":
        turn = rot_y(np.pi / 2)
    elif posture in ("side", "curled"):
        turn = rot_x(np.pi / 2 * (1 if rng.random() < 0.5 else -1))
    parts = [p.moved(turn, np.zeros(3)) for p in parts]
    pelvis = turn @ pelvis
    lift = -min(p.lowest_z() for p in parts)
    parts = [p.moved(np.eye(3), np.array([0.0, 0.0, lift])) for p in parts]
    return parts, pelvis + np.array([0.0, 0.0, lift])


def place(parts: list[Primitive], pelvis: np.ndarray, x: float, y: float, heading: float, ground_z: float,
          tilt: np.ndarray | None = None) -> tuple[list[Primitive], np.ndarray]:
    """Turn the body to ``heading`` and stand it at (x, y) on the ground (``tilt``: lie along a slope)."""
    rot = rot_z(heading) if tilt is None else tilt @ rot_z(heading)
    off = np.array([x, y, ground_z]) - rot @ np.array([pelvis[0], pelvis[1], 0.0])
    return [p.moved(rot, off) for p in parts], rot @ pelvis + off


def footprint(parts: list[Primitive]) -> tuple[np.ndarray, float]:
    """Centre and radius of a circle holding the body's footprint (to keep objects apart)."""
    c = np.array([p.centre[:2] for p in parts])
    mid = (c.min(0) + c.max(0)) / 2
    rad = max(float(np.linalg.norm(p.centre[:2] - mid)) + p.footprint_radius() for p in parts)
    return mid, rad
