"""Renders what a camera sees of the simulated world: textured ground, boxes, bodies, AprilTags.

The tags are real tag36h11 markers warped onto the ground plane by the camera's homography, so reading a
tag in the mission runs ``cv2.aruco`` on rendered pixels, with perspective, blur and noise.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from hardware.frames import Intrinsics
from hardware.sim.body import capsules, skeleton
from hardware.sim.world import Casualty, World

TAG_PIXELS = 240
GROUND_SUBSAMPLE = 4
_SKY = np.array([205, 190, 170], dtype=np.float32)
_CLOTHES = (60, 70, 140)


@lru_cache(maxsize=1024)
def tag_image(tag_id: int) -> np.ndarray:
    """A 36h11 tag with a one-cell white quiet zone, as printed on the placard beside a casualty."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    cell = TAG_PIXELS // 10
    marker = cv2.aruco.generateImageMarker(dictionary, tag_id, cell * 8)
    return cv2.copyMakeBorder(marker, cell, cell, cell, cell, cv2.BORDER_CONSTANT, value=255)


@lru_cache(maxsize=8)
def _rays(fx: float, fy: float, cx: float, cy: float, width: int, height: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(width, dtype=np.float32) + 0.5, np.arange(height, dtype=np.float32) + 0.5)
    return np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1)


def _project(points: np.ndarray, world_to_cam: np.ndarray, k: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    cam = points @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    z = cam[:, 2]
    safe = np.where(z > 1e-3, z, 1e-3)
    uv = np.stack([k.fx * cam[:, 0] / safe + k.cx, k.fy * cam[:, 1] / safe + k.cy], axis=1)
    return uv, z


def _ground(camera_to_world: np.ndarray, k: Intrinsics) -> np.ndarray:
    """Sky and tiled ground, shaded at a quarter of the resolution and scaled up: it is only background."""
    s = GROUND_SUBSAMPLE
    w, h = max(1, k.width // s), max(1, k.height // s)
    rays = _rays(k.fx / s, k.fy / s, k.cx / s, k.cy / s, w, h) @ camera_to_world[:3, :3].T.astype(np.float32)
    c = camera_to_world[:3, 3]
    dz = rays[..., 2]
    hit = dz < -1e-6
    t = np.where(hit, -c[2] / np.where(hit, dz, -1.0), 0.0)
    gx, gy = c[0] + t * rays[..., 0], c[1] + t * rays[..., 1]
    tiles = ((np.floor(gx * 2.0) + np.floor(gy * 2.0)) % 2.0) * 14.0
    grain = (np.sin(gx * 17.0) * np.cos(gy * 13.0)) * 10.0
    shade = (118.0 + tiles + grain)[..., None] * np.array([0.95, 1.0, 1.02], dtype=np.float32)
    fade = np.clip(t / 40.0, 0.0, 1.0)[..., None]
    ground = shade * (1 - fade) + _SKY * 0.8 * fade
    small = np.where(hit[..., None], ground, _SKY).astype(np.float32)
    return cv2.resize(small, (k.width, k.height), interpolation=cv2.INTER_LINEAR)


def _draw_tag(img: np.ndarray, casualty: Casualty, world_to_cam: np.ndarray, k: Intrinsics, occluded: bool) -> None:
    if casualty.tag_id is None:
        return
    tx, ty = casualty.tag_position()
    h = casualty.tag_size_m * 10.0 / 8.0 / 2.0  # the quiet zone makes the placard larger than the tag
    c, s = np.cos(casualty.heading), np.sin(casualty.heading)
    local = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
    corners = np.array([[tx + c * x - s * y, ty + s * x + c * y, 0.003] for x, y in local])
    uv, z = _project(corners, world_to_cam, k)
    if np.any(z < 0.2):
        return
    if uv[:, 0].max() < 0 or uv[:, 1].max() < 0 or uv[:, 0].min() > k.width or uv[:, 1].min() > k.height:
        return
    # Warp only into the tag's bounding box: a full-frame warp per tag costs more than the rest of the scene.
    x0, y0 = int(max(0, np.floor(uv[:, 0].min()))), int(max(0, np.floor(uv[:, 1].min())))
    x1, y1 = int(min(k.width, np.ceil(uv[:, 0].max()) + 1)), int(min(k.height, np.ceil(uv[:, 1].max()) + 1))
    if x1 <= x0 or y1 <= y0:
        return
    src = np.array([[0, 0], [TAG_PIXELS, 0], [TAG_PIXELS, TAG_PIXELS], [0, TAG_PIXELS]], dtype=np.float32)
    hmat = cv2.getPerspectiveTransform(src, (uv - [x0, y0]).astype(np.float32))
    tag = tag_image(casualty.tag_id)
    size = (x1 - x0, y1 - y0)
    warped = cv2.warpPerspective(tag, hmat, size, flags=cv2.INTER_AREA, borderValue=0)
    mask = cv2.warpPerspective(np.full_like(tag, 255), hmat, size, flags=cv2.INTER_LINEAR, borderValue=0)
    alpha = (mask.astype(np.float32) / 255.0)[..., None]
    roi = img[y0:y1, x0:x1]
    roi[:] = roi * (1 - alpha) + warped[..., None].astype(np.float32) * alpha
    if occluded:  # debris lies across the tag's middle
        debris = (uv[0] * 0.55 + uv[2] * 0.45, uv[1] * 0.45 + uv[3] * 0.55)
        cv2.line(img, tuple(int(v) for v in debris[0]), tuple(int(v) for v in debris[1]), (40, 60, 80),
                 thickness=max(3, int(np.linalg.norm(uv[0] - uv[1]) * 0.45)))


@lru_cache(maxsize=64)
def _world_capsules(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every casualty's capsules as arrays (starts, ends, radii), built once per world."""
    caps = [cap for c in world.casualties for cap in capsules(skeleton(c))]
    if not caps:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return (np.array([c.start for c in caps]), np.array([c.end for c in caps]), np.array([c.radius for c in caps]))


def _draw_bodies(img: np.ndarray, world: World, world_to_cam: np.ndarray, k: Intrinsics) -> None:
    starts, ends, radii = _world_capsules(world)
    if not len(radii):
        return
    uv_a, z_a = _project(starts, world_to_cam, k)
    uv_b, z_b = _project(ends, world_to_cam, k)
    depth = (z_a + z_b) / 2.0
    visible = (z_a > 0.2) & (z_b > 0.2) & (np.abs(uv_a).max(axis=1) < 20000) & (np.abs(uv_b).max(axis=1) < 20000)
    for n in np.argsort(-depth):
        if visible[n]:
            thickness = max(1, int(2 * radii[n] * k.fx / depth[n]))
            cv2.line(img, (int(uv_a[n, 0]), int(uv_a[n, 1])), (int(uv_b[n, 0]), int(uv_b[n, 1])), _CLOTHES,
                     thickness=thickness, lineType=cv2.LINE_AA)


def _draw_boxes(img: np.ndarray, world: World, world_to_cam: np.ndarray, k: Intrinsics) -> None:
    faces = []
    for box in world.obstacles:
        base = box.corners()
        pts = np.array([(x, y, 0.0) for x, y in base] + [(x, y, box.height) for x, y in base])
        uv, z = _project(pts, world_to_cam, k)
        quads = [(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7), (4, 5, 6, 7)]
        for n, quad in enumerate(quads):
            if np.all(z[list(quad)] > 0.2):
                shade = 90 + 25 * (n % 3)
                faces.append((float(z[list(quad)].mean()), uv[list(quad)], (shade, shade + 5, shade + 10)))
    for _, poly, colour in sorted(faces, key=lambda f: -f[0]):
        if np.abs(poly).max() < 20000:
            cv2.fillConvexPoly(img, poly.astype(np.int32), colour, lineType=cv2.LINE_AA)


def render_scene(world: World, camera_to_world: np.ndarray, k: Intrinsics, *, rng: np.random.Generator,
                 occluded_tags: frozenset[str] = frozenset(), noise_sigma: float = 2.0) -> np.ndarray:
    """A BGR image of the world seen from ``camera_to_world`` (OpenCV optical frame) through ``k``."""
    world_to_cam = np.linalg.inv(camera_to_world)
    img = _ground(camera_to_world, k)
    if world.night:
        img *= 0.25
    for casualty in world.casualties:
        _draw_tag(img, casualty, world_to_cam, k, casualty.name in occluded_tags)
    _draw_boxes(img, world, world_to_cam, k)
    _draw_bodies(img, world, world_to_cam, k)
    img += _noise(noise_sigma, k.width, k.height)[rng.integers(0, NOISE_TILE), :k.height, :k.width]
    return np.clip(img, 0, 255).astype(np.uint8)


NOISE_TILE = 8


@lru_cache(maxsize=4)
def _noise(sigma: float, width: int, height: int) -> np.ndarray:
    """A few fixed frames of sensor noise to draw from: fresh Gaussian noise per frame costs more than the scene."""
    return np.random.default_rng(12345).normal(0.0, sigma, (NOISE_TILE, height, width, 3)).astype(np.float32)
