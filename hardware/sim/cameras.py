"""Simulated cameras and ARKit: they render or measure what their true pose sees, and report odom poses.

A camera picks what to draw from where it points: zoomed in on a casualty's face or chest it films the
close-up renderer registered for that view (skin pulsing with the heart rate, a chest moving with the
breath); otherwise it renders the scene. Frames carry the pose the robot believes (odometry), as a real
camera's would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hardware.clock import Clock
from hardware.frames import CameraFrame, Intrinsics
from hardware.interfaces import ArkitReading
from hardware.lifecycle import DeviceLifecycle
from hardware.sim.body import skeleton
from hardware.sim.lazy_frame import LazyCameraFrame
from hardware.sim.scene import render_scene
from hardware.sim.world import World

PoseSource = Callable[[], tuple[np.ndarray, np.ndarray]]
"""Returns (true camera_to_world, believed camera_to_odom), both 4x4 in the OpenCV optical convention."""

CloseUp = Callable[[float], np.ndarray]
"""A close-up renderer: seconds since the camera started filming this close-up -> BGR image."""


@dataclass(frozen=True)
class CameraModel:
    """Lens and sensor of a simulated camera at zoom 1."""

    width: int = 640
    height: int = 360
    horizontal_fov_deg: float = 70.0
    fps: float = 15.0
    max_zoom: float = 4.0

    def intrinsics(self, zoom: float) -> Intrinsics:
        """Pinhole intrinsics at ``zoom``."""
        fx = self.width / 2.0 / math.tan(math.radians(self.horizontal_fov_deg) / 2.0) * zoom
        return Intrinsics(fx, fx, self.width / 2.0, self.height / 2.0, self.width, self.height)


# Which close-up a zoomed camera films when that body point sits near the optical axis.
CLOSE_UP_VIEWS: tuple[tuple[str, float, float], ...] = (("face", 2.5, 5.0), ("chest", 2.0, 6.0))
"""(view, minimum zoom, maximum distance in metres)."""


@dataclass(frozen=True, eq=False)
class SceneRender:
    """What one scene frame shows, rendered when called: a value, so a frame can travel unrendered to a skill
    process (which renders it only if it reads it) and give the same bytes there."""

    world: World
    true_pose: np.ndarray
    intrinsics: Intrinsics
    seed: int
    index: int
    occluded_tags: frozenset[str]

    def __call__(self) -> np.ndarray:
        return render_scene(self.world, self.true_pose, self.intrinsics, rng=np.random.default_rng((self.seed, self.index)),
                            occluded_tags=self.occluded_tags)


@dataclass(frozen=True, eq=False)
class CloseUpRender:
    """One close-up frame, rendered when called: ``renderer`` at ``t`` seconds into the filming (a value that
    travels to a skill process, as :class:`SceneRender` does)."""

    renderer: CloseUp
    t: float

    def __call__(self) -> np.ndarray:
        return self.renderer(self.t)


class SimCamera:
    """Frames at a fixed rate, each rendered at its own timestamp; ``read_new`` returns those not yet read."""

    def __init__(self, *, name: str, world: World, clock: Clock, model: CameraModel, pose: PoseSource,
                 seed: int, occluded_tags: frozenset[str] = frozenset()) -> None:
        self.name = name
        self.lifecycle = DeviceLifecycle(name)
        self.world = world
        self.clock = clock
        self.model = model
        self.fps = model.fps
        self.pose = pose
        self.seed = seed
        self.zoom = 1.0
        self.occluded_tags = occluded_tags
        self.close_ups: dict[tuple[str, str], CloseUp] = {}
        # Close-ups render when read, like scene frames, where their reader is a skill process (it renders them
        # there, off the simulation's GIL); otherwise at once, on the simulation's thread, which keeps a polling
        # mission's skill thread from spending its time rendering.
        self.lazy_close_ups = False
        self._close_up_sizes: dict[tuple[str, str], tuple[int, int]] = {}
        self.dropout_until = -math.inf
        self._cursors: dict[str, int] = {}
        self._filming: tuple[tuple[str, str] | None, float] = (None, 0.0)  # close-up in view, since when
        self._rendered: dict[int, CameraFrame] = {}
        self._casualty_points = [(c.name, skeleton(c)) for c in world.casualties]

    def set_zoom(self, zoom: float) -> None:
        """Optical zoom, clipped to the lens' range."""
        self.zoom = float(min(max(zoom, 1.0), self.model.max_zoom))

    def _view(self, true_pose: np.ndarray) -> tuple[str, str] | None:
        """The close-up (casualty, view) this camera is pointed at, if any."""
        axis, origin = true_pose[:3, 2], true_pose[:3, 3]
        half_fov = math.radians(self.model.horizontal_fov_deg) / 2.0 / self.zoom
        for view, min_zoom, max_dist in CLOSE_UP_VIEWS:
            if self.zoom < min_zoom:
                continue
            for name, body in self._casualty_points:
                point = body.face if view == "face" else body.chest
                ray = point - origin
                dist = float(np.linalg.norm(ray))
                if dist < max_dist and math.acos(float(np.clip(axis @ ray / dist, -1, 1))) < 0.5 * half_fov:
                    if (name, view) in self.close_ups:
                        return name, view
        return None

    def _render(self, stamp: float, index: int) -> CameraFrame:
        true_pose, odom_pose = self.pose()
        k = self.model.intrinsics(self.zoom)
        view = self._view(true_pose)
        if view != self._filming[0]:
            self._filming = (view, stamp)
        if view is not None:
            render = CloseUpRender(self.close_ups[view], stamp - self._filming[1])
            image = None
            if not self.lazy_close_ups or view not in self._close_up_sizes:  # the first one tells the size
                image = render()
                self._close_up_sizes[view] = (image.shape[1], image.shape[0])
            w, h = self._close_up_sizes[view]
            scale = w / self.model.width
            k = Intrinsics(k.fx * scale, k.fy * scale, w / 2.0, h / 2.0, w, h)
            source = f"{self.name}:{view[1]}:{view[0]}"
            if image is not None:
                return CameraFrame(stamp=stamp, image=image, intrinsics=k, camera_to_world=odom_pose, zoom=self.zoom,
                                   source=source)
            return LazyCameraFrame(stamp=stamp, intrinsics=k, camera_to_world=odom_pose, zoom=self.zoom, source=source,
                                   render=render, render_ahead=True)
        # A scene frame is rendered when first read: the multi-view window keeps frames for their poses and a
        # window's settling time drops its frames, so most are never looked at. The render depends only on
        # what is fixed here (pose, lens, seed, index), so its bytes do not depend on when it runs.
        return LazyCameraFrame(stamp=stamp, intrinsics=k, camera_to_world=odom_pose, zoom=self.zoom,
                               source=f"{self.name}:scene",
                               render=SceneRender(self.world, true_pose, k, self.seed, index, self.occluded_tags))

    def read_new(self, max_frames: int = 64, consumer: str = "") -> list[CameraFrame]:
        """Every frame exposed since ``consumer`` last read (the newest ``max_frames`` of them), oldest first.

        Each consumer has its own cursor, so a capture window and a tag reader can share one camera; a frame
        two consumers read is rendered once.
        """
        now = self.clock.now()
        last = int(math.floor(now * self.model.fps + 1e-9))
        start = self._cursors.get(consumer, 0)
        self._cursors[consumer] = last + 1
        if now < self.dropout_until:
            return []
        frames = []
        for i in range(max(start, last - max_frames + 1), last + 1):
            if i not in self._rendered:
                self._rendered[i] = self._render(i / self.model.fps, i)
            frames.append(self._rendered[i])
        oldest = min(self._cursors.values())
        for i in [i for i in self._rendered if i < oldest or i < last - 2 * self.model.fps]:
            del self._rendered[i]
        return frames

    def capture(self) -> CameraFrame | None:
        """The newest frame, or None during a dropout."""
        frames = self.read_new(max_frames=1, consumer="capture")
        return frames[-1] if frames else None


_MARGIN_M = 1e-3  # the pre-filter's slack: rounding in a 4x4 inverse is some 1e-13 m at site scale


class SimArkit:
    """ARKit body tracking on the gimbal's iPhone: the casualty nearest the optical axis, with noise."""

    def __init__(self, *, world: World, clock: Clock, camera: SimCamera, seed: int,
                 noise_m: float = 0.01, max_range_m: float = 8.0) -> None:
        self.name = "arkit"
        self.lifecycle = DeviceLifecycle("arkit")
        self.world = world
        self.clock = clock
        self.camera = camera
        self.seed = seed
        self.noise_m = noise_m
        self.max_range_m = max_range_m
        self._bodies = [{"hip": b.hip_centre, "chest": b.chest, "face": b.face}
                        for b in (skeleton(c) for c in world.casualties)]
        self._hips = np.array([b["hip"] for b in self._bodies]).reshape(-1, 3)

    def read(self) -> ArkitReading:
        """Joints of the body whose hip is nearest the optical axis, in the camera's OpenCV frame."""
        true_pose, odom_pose = self.camera.pose()
        now = self.clock.now()
        half_fov = math.radians(self.camera.model.horizontal_fov_deg) / 2.0  # ARKit tracks on the wide lens
        best, best_angle = None, math.inf
        candidates = self._candidates(true_pose)
        if candidates:
            world_to_cam = np.linalg.inv(true_pose)
            rot, shift = world_to_cam[:3, :3], world_to_cam[:3, 3]
            for body in candidates:
                p = rot @ body["hip"] + shift
                x, y, z = p.tolist()
                # sqrt(p . p) is how np.linalg.norm measures a vector: the same bits, without its checks
                if z <= 0 or math.sqrt(float(p.dot(p))) > self.max_range_m:
                    continue
                angle = math.atan2(math.hypot(x, y), z)
                if angle < half_fov and angle < best_angle:
                    best, best_angle = body, angle
        joints: dict[str, np.ndarray] = {}
        if best is not None:
            rng = np.random.default_rng((self.seed, int(round(now * 1000))))
            noise = rng.normal(0.0, self.noise_m, (len(best), 3))  # one draw: the same numbers as one per joint
            for (name, point), n in zip(best.items(), noise):
                joints[name] = rot @ point + shift + n
        return ArkitReading(stamp=now, joints_in_camera=joints, camera_to_world=odom_pose)

    def _candidates(self, true_pose: np.ndarray) -> list[dict[str, np.ndarray]]:
        """The bodies whose hip may be in front of the camera and in range, in their original order.

        A cheap test in the site frame on every body, with a margin far above rounding: the exact test in the
        camera frame then runs only on these, so the choice is the same as testing every body exactly.
        """
        rel = self._hips - true_pose[:3, 3]
        ahead = rel @ true_pose[:3, 2]
        near = np.einsum("ij,ij->i", rel, rel) <= (self.max_range_m + _MARGIN_M) ** 2
        return [self._bodies[i] for i in np.flatnonzero(near & (ahead > -_MARGIN_M))]
