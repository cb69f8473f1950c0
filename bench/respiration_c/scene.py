"""The 3-D scene: a parametric body (or an empty blanket) as height fields over its own ground plane, and
procedural albedo maps for clothing, skin and the ground.

Body frame: x along the body towards the head (hips at x = 0), y to the body's left, z up from the ground.
A height field is enough for a casualty lying on the ground seen from above at an angle; each part (upper
body: torso, head, arms; lower body: legs) keeps its own field so the torso can pivot at the hips.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

RES = 0.003  # m per height-field / texture cell
X0, X1 = -1.15, 0.95  # body-frame extent along the body (m)
Y0, Y1 = -0.55, 0.55
GROUND_HALF = 2.4  # the ground texture covers +-GROUND_HALF m around the body
GROUND_RES = 0.004


@dataclass
class BodyField:
    """Height fields (m) and albedo of one clip's subject, on the body-frame grid."""

    upper: np.ndarray
    lower: np.ndarray
    chest: np.ndarray  # breathing displacement of the height for unit chest motion (along the normals)
    belly: np.ndarray
    albedo: np.ndarray  # H x W x 3, linear RGB 0..1
    hmax: float


def grid() -> tuple[np.ndarray, np.ndarray]:
    """Body-frame x and y of every grid cell (rows follow y, columns follow x)."""
    xs = np.arange(X0, X1, RES, dtype=np.float32)
    ys = np.arange(Y0, Y1, RES, dtype=np.float32)
    return np.meshgrid(xs, ys)


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma_cells: float) -> np.ndarray:
    """Zero-mean, unit-deviation noise low-passed at ``sigma_cells``."""
    small = max(1.0, sigma_cells / 4)
    h, w = max(4, int(shape[0] / small)), max(4, int(shape[1] / small))
    n = rng.standard_normal((h, w)).astype(np.float32)
    n = cv2.GaussianBlur(n, (0, 0), sigma_cells / small)
    n = cv2.resize(n, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)
    return (n - n.mean()) / (n.std() + 1e-9)


def _capsule(x: np.ndarray, y: np.ndarray, a: tuple[float, float], b: tuple[float, float], r0: float, r1: float,
             flat: float) -> np.ndarray:
    """Height of a lying limb (elliptic cross-section, radius tapering r0 -> r1 from a to b)."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    u = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0, 1)
    d = np.hypot(x - ax - u * dx, y - ay - u * dy)
    r = r0 + (r1 - r0) * u
    return 2 * flat * r * np.sqrt(np.clip(1 - (d / r) ** 2, 0, None))


def _ellipsoid(x: np.ndarray, y: np.ndarray, cx: float, cy: float, rx: float, ry: float, hz: float) -> np.ndarray:
    return hz * np.sqrt(np.clip(1 - ((x - cx) / rx) ** 2 - ((y - cy) / ry) ** 2, 0, None))


def _fabric(rng: np.random.Generator, kind: str, colours: list[list[float]], scale_m: float, angle: float,
            shape: tuple[int, int], x: np.ndarray, y: np.ndarray, res: float) -> np.ndarray:
    """An albedo map of one fabric kind (plaid, stripes, camo, plain) in linear RGB."""
    c = np.asarray(colours, dtype=np.float32)
    ca, sa = np.cos(angle), np.sin(angle)
    u = (x * ca + y * sa) / scale_m
    v = (-x * sa + y * ca) / scale_m
    if kind == "stripes":
        t = (np.sin(2 * np.pi * u) > 0.2).astype(np.float32)
        out = c[0] * (1 - t)[..., None] + c[1] * t[..., None]
    elif kind == "plaid":
        bu = (np.mod(u, 1.0) < 0.35).astype(np.float32)
        bv = (np.mod(v, 1.0) < 0.35).astype(np.float32)
        thin = ((np.mod(u * 3, 1.0) < 0.08) | (np.mod(v * 3, 1.0) < 0.08)).astype(np.float32)
        out = c[0] * np.ones_like(u)[..., None]
        out = out * (1 - 0.5 * bu[..., None]) + c[1] * 0.5 * bu[..., None]
        out = out * (1 - 0.5 * bv[..., None]) + c[1] * 0.5 * bv[..., None]
        out = out * (1 - 0.7 * thin[..., None]) + c[2] * 0.7 * thin[..., None]
    elif kind == "camo":
        out = np.broadcast_to(c[0], (*shape, 3)).copy()
        for k in range(1, 4):
            n = _smooth_noise(rng, shape, scale_m / res * 0.5)
            out[n > 0.55] = c[k]
    else:  # plain
        out = np.broadcast_to(c[0], (*shape, 3)).copy()
    grain = _smooth_noise(rng, shape, 0.7)[..., None]
    weave = 1 + 0.04 * grain + 0.05 * _smooth_noise(rng, shape, scale_m / res)[..., None]
    return np.clip(out * weave, 0.01, 1.0).astype(np.float32)


def build_body(body: dict[str, Any], clothing: dict[str, Any], seed: int) -> BodyField:
    """Height fields and albedo of a body (``body["kind"]`` "person") or an empty blanket ("blanket")."""
    rng = np.random.default_rng([seed, 11])
    x, y = grid()
    shape = x.shape
    if body["kind"] == "blanket":
        h = 0.012 + 0.018 * np.clip(0.5 + 0.5 * _smooth_noise(rng, shape, 0.06 / RES), 0, None)
        h = np.maximum(h + 0.006 * _smooth_noise(rng, shape, 0.02 / RES), 0.006)  # no holes to the ground
        inside = (np.abs(x + 0.1) < body["half_length"]) & (np.abs(y) < body["half_width"])
        soft = cv2.GaussianBlur(inside.astype(np.float32), (0, 0), 0.01 / RES)
        h = (h * soft).astype(np.float32)
        alb = _fabric(rng, clothing["shirt"], clothing["shirt_colours"], clothing["scale_m"], clothing["angle"],
                      shape, x, y, RES)
        zero = np.zeros_like(h)
        return BodyField(h, zero, zero, zero, alb, float(h.max()) + 0.01)
    s = body["scale"]
    # torso: a super-elliptic cross-section whose half-width and thickness vary along the body
    xt = x / s
    width = s * (0.155 + 0.03 * np.exp(-((xt - 0.33) / 0.14) ** 2) - 0.01 * np.exp(-((xt - 0.15) / 0.07) ** 2))
    thick = body["thickness"] * (0.82 + 0.18 * np.exp(-((xt - 0.34) / 0.15) ** 2)) + body["belly"] * np.exp(
        -((xt - 0.13) / 0.09) ** 2)
    ends = np.clip((xt + 0.04) / 0.08, 0, 1) * np.clip((0.56 - xt) / 0.08, 0, 1)
    ends = ends * ends * (3 - 2 * ends)
    r = np.clip(np.abs(y) / width, 0, 1)
    torso = thick * ends * (1 - r ** 2.6) ** 0.55
    head = _ellipsoid(x, y, 0.69 * s, body["head_turn"], 0.105 * s, 0.085 * s, 0.19 * s)
    neck = _capsule(x, y, (0.54 * s, 0), (0.63 * s, 0), 0.055 * s, 0.05 * s, 0.8)
    arms = np.zeros_like(x)
    hands = np.zeros_like(x)
    for side, angle in ((1, body["arm_left_deg"]), (-1, body["arm_right_deg"])):
        sx, sy = 0.47 * s, side * 0.185 * s
        a = np.deg2rad(angle)
        ex, ey = sx - 0.58 * s * np.cos(a), sy + side * 0.58 * s * np.sin(a)
        arms = np.maximum(arms, _capsule(x, y, (sx, sy), (ex, ey), 0.05 * s, 0.035 * s, 0.75))
        hx, hy = ex - 0.07 * s * np.cos(a), ey + side * 0.07 * s * np.sin(a)
        hands = np.maximum(hands, _ellipsoid(x, y, hx, hy, 0.07 * s, 0.045 * s, 0.035 * s))
    legs = np.zeros_like(x)
    feet = np.zeros_like(x)
    for side in (1, -1):
        hip = (0.0, side * 0.09 * s)
        ankle = (-0.88 * s, side * (0.09 * s + body["leg_spread"]))
        legs = np.maximum(legs, _capsule(x, y, hip, ankle, 0.085 * s, 0.05 * s, 0.8))
        feet = np.maximum(feet, _ellipsoid(x, y, ankle[0] - 0.06 * s, ankle[1], 0.08 * s, 0.05 * s, 0.13 * s))
    wrinkle = body["folds_m"] * _smooth_noise(rng, shape, body["fold_scale_m"] / RES)
    cloth_up = np.maximum(torso, arms)
    upper = np.maximum.reduce([cloth_up + wrinkle * (cloth_up > 0.01) * np.clip(cloth_up / 0.03, 0, 1),
                               head, neck, hands])
    lower = np.maximum(legs + wrinkle * np.clip(legs / 0.03, 0, 1), feet)
    upper = np.clip(upper, 0, None).astype(np.float32)
    lower = np.clip(lower, 0, None).astype(np.float32)
    # breathing: the torso surface moves along its normal; at a fixed (x, y) that raises the height by
    # displacement * sqrt(1 + |grad h|^2) (first order), capped where the torso's side is near vertical
    gy, gx = np.gradient(torso, RES)
    stretch = np.minimum(np.sqrt(1 + gx ** 2 + gy ** 2), 3.0)
    on_torso = (torso >= np.maximum.reduce([arms, head, neck, hands]) - 1e-4) & (torso > 0.004)
    lateral = (1 - r ** 2) ** 0.3
    chest_w = np.exp(-((xt - body["chest_x"]) / 0.11) ** 2) * lateral * ends
    belly_w = np.exp(-((xt - body["belly_x"]) / 0.085) ** 2) * lateral * ends
    chest = (chest_w * stretch * on_torso).astype(np.float32)
    belly = (belly_w * stretch * on_torso).astype(np.float32)
    chest = cv2.GaussianBlur(chest, (0, 0), 2.0)
    belly = cv2.GaussianBlur(belly, (0, 0), 2.0)
    # albedo: shirt on torso and arms, trousers on legs, skin on head, neck and hands, hair on the crown
    shirt = _fabric(rng, clothing["shirt"], clothing["shirt_colours"], clothing["scale_m"], clothing["angle"],
                    shape, x, y, RES)
    trousers = _fabric(rng, clothing["trousers"], clothing["trouser_colours"], clothing["scale_m"] * 1.3,
                       clothing["angle"] + 0.7, shape, x, y, RES)
    skin = np.asarray(body["skin"], np.float32) * (1 + 0.05 * _smooth_noise(rng, shape, 3.0))[..., None]
    alb = shirt.copy()
    leg_part = lower > upper
    alb[leg_part] = trousers[leg_part]
    skin_part = (np.maximum.reduce([head, neck, hands]) >= np.maximum(cloth_up, legs)) & (
        np.maximum.reduce([head, neck, hands]) > 0)
    alb[skin_part] = skin[skin_part]
    hair = (head > 0) & (x > 0.72 * s)
    alb[hair] = np.asarray(body["hair"], np.float32)
    hmax = float(max(upper.max() + 0.04, lower.max())) + 0.01
    return BodyField(upper, lower, chest, belly, np.clip(alb, 0.01, 1).astype(np.float32), hmax)


def build_ground(ground: dict[str, Any], seed: int) -> np.ndarray:
    """Albedo (linear RGB) of the ground around the body: gravel, grass, concrete or rubble."""
    rng = np.random.default_rng([seed, 13])
    n = int(2 * GROUND_HALF / GROUND_RES)
    shape = (n, n)
    base = np.asarray(ground["colour"], np.float32)
    kind = ground["kind"]
    if kind == "gravel":
        stones = _smooth_noise(rng, shape, 0.006 / GROUND_RES)
        tone = 1 + 0.35 * np.tanh(2 * stones) + 0.12 * _smooth_noise(rng, shape, 0.05 / GROUND_RES)
        speck = 0.1 * _smooth_noise(rng, shape, 0.8)
        alb = base * (tone + speck)[..., None]
    elif kind == "grass":
        blades = rng.standard_normal(shape).astype(np.float32)
        blades = cv2.GaussianBlur(blades, (0, 0), sigmaX=0.6, sigmaY=2.5)
        blades /= blades.std() + 1e-9
        patches = _smooth_noise(rng, shape, 0.15 / GROUND_RES)
        alb = base * (1 + 0.3 * blades + 0.2 * patches)[..., None]
        dry = np.clip(patches - 0.8, 0, 1)[..., None]
        alb = alb * (1 - dry) + np.asarray([0.35, 0.3, 0.15], np.float32) * dry
    elif kind == "concrete":
        stain = _smooth_noise(rng, shape, 0.25 / GROUND_RES)
        grain = _smooth_noise(rng, shape, 0.7)
        alb = base * (1 + 0.12 * stain + 0.06 * grain)[..., None]
        for _ in range(int(rng.integers(2, 6))):
            pts = np.cumsum(rng.normal(0, 40, (12, 2)), axis=0) + rng.uniform(0, n, 2)
            cv2.polylines(alb, [pts.astype(np.int32)], False, tuple(float(v) * 0.45 for v in base), 2)
    else:  # rubble: chunks of brick and concrete with dark gaps
        chunks = _smooth_noise(rng, shape, 0.04 / GROUND_RES)
        which = _smooth_noise(rng, shape, 0.07 / GROUND_RES) > 0.3
        brick = np.asarray([0.42, 0.18, 0.1], np.float32)
        alb = np.where(which[..., None], brick, base) * (1 + 0.25 * chunks)[..., None]
        gaps = np.abs(_smooth_noise(rng, shape, 0.03 / GROUND_RES)) < 0.08
        alb[gaps] *= 0.35
        alb *= (1 + 0.08 * _smooth_noise(rng, shape, 0.8))[..., None]
    return np.clip(alb, 0.01, 1).astype(np.float32)
