"""The faster simulator renders the same bytes as the plain one it replaced (frozen in tests/support/sim_reference),
and the faster heart-rate skin masks and patch sums give the plain ones' values (tests/support/heart_rate_reference).

Each renderer is run through its new and its reference code path on the same inputs, a few poses and times
each, covering every branch (a still, a rocking and a shifted body; zoom, odd sizes, no JPEG; frame jitter
and exposure), and the outputs must be equal to the last bit.
"""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from backends.sim import load_scenario
from hardware.clock import SimClock
from hardware.frames import CameraFrame
from hardware.sim.cameras import CameraModel, SimArkit, SimCamera
from hardware.sim.chest_view import ChestView, ChestViewConfig
from hardware.sim.face_view import FaceView, FaceViewConfig
from hardware.sim.body import skeleton
from hardware.sim.keypoint_model import SimKeypointModel, _project
from hardware.sim.lazy_frame import LazyCameraFrame
from hardware.sim.lidar import SimLidar
from hardware.sim.scene import render_scene
from skills.physiology import heart_rate
from tests.support import heart_rate_reference as ref_heart_rate
from tests.support.sim_reference import cameras as ref_cameras
from tests.support.sim_reference import chest_view as ref_chest
from tests.support.sim_reference import face_view as ref_face
from tests.support.sim_reference import keypoint_model as ref_keypoints
from tests.support.sim_reference import lidar as ref_lidar
from tests.support.sim_reference import scene as ref_scene

SITE_12 = Path(__file__).resolve().parents[1] / "scenarios" / "site_12.yaml"
TIMES = (0.0, 0.7, 5.9, 6.4, 9.33)  # rocking and shifting bodies move from 5 s

CHEST_CONFIGS = [
    {"seed": 3},
    {"seed": 5, "pattern": "irregular", "body_motion": "rocking"},
    {"seed": 7, "pattern": "apnoea", "body_motion": "shift", "zoom": 1.3},
    {"seed": 9, "jpeg_quality": None, "noise": 0.0, "width": 97, "height": 61, "camera_shake": 2.0},
]
FACE_CONFIGS = [
    {"seed": 3},
    {"seed": 5, "heart_rate_bpm": 130.0, "skin_tone": 0.9, "head_motion_px": 3.0},
    {"seed": 7, "frame_jitter_px": 1.5, "exposure_jitter": 0.2, "source_scale": 0.4},
    {"seed": 9, "jpeg_quality": None, "sensor_noise": 0.0, "width": 97, "height": 61},
]


@pytest.mark.parametrize("kwargs", CHEST_CONFIGS)
def test_chest_view_frames_equal_the_reference(kwargs: dict) -> None:
    new, ref = ChestView(ChestViewConfig(**kwargs)), ref_chest.ChestView(ref_chest.ChestViewConfig(**kwargs))
    for t in TIMES:
        np.testing.assert_array_equal(new.frame(t), ref.frame(t), err_msg=f"{kwargs} t={t}")


@pytest.mark.parametrize("kwargs", FACE_CONFIGS)
def test_face_view_frames_equal_the_reference(kwargs: dict) -> None:
    new, ref = FaceView(FaceViewConfig(**kwargs)), ref_face.FaceView(ref_face.FaceViewConfig(**kwargs))
    for t in TIMES:
        np.testing.assert_array_equal(new.frame(t), ref.frame(t), err_msg=f"{kwargs} t={t}")


def test_face_and_chest_views_render_a_whole_window_equal_to_the_reference() -> None:
    """Every frame of a second at 15 fps, as a window films them (shake, breath and pulse in many phases)."""
    chest = ChestView(ChestViewConfig(seed=11, body_motion="rocking", motion_start_s=0.2))
    ref_c = ref_chest.ChestView(ref_chest.ChestViewConfig(seed=11, body_motion="rocking", motion_start_s=0.2))
    face = FaceView(FaceViewConfig(seed=11, heart_rate_bpm=150.0))
    ref_f = ref_face.FaceView(ref_face.FaceViewConfig(seed=11, heart_rate_bpm=150.0))
    for i in range(15):
        np.testing.assert_array_equal(chest.frame(i / 15), ref_c.frame(i / 15), err_msg=f"chest frame {i}")
        np.testing.assert_array_equal(face.frame(i / 15), ref_f.frame(i / 15), err_msg=f"face frame {i}")


@pytest.mark.parametrize("kwargs", FACE_CONFIGS[:3])
def test_heart_rate_skin_masks_and_patch_sums_equal_the_reference(kwargs: dict) -> None:
    """Masks by OpenCV range checks and patch sums reduced one axis at a time: the same booleans and sums as the
    plain formulas, on faces light and dark, still and moving, with exposure hunting (gains far from 1)."""
    view = FaceView(FaceViewConfig(**kwargs))
    frames = heart_rate._working_frames([view.frame(i / 15) for i in range(24)], None, 96)
    for k, gain in enumerate((1.0, 0.55, 1.3, 2.4)):
        np.testing.assert_array_equal(heart_rate.skin_mask(frames[k], gain), ref_heart_rate.skin_mask(frames[k], gain))
    # Blocks of one colour (they survive the opening): random, and skin-coloured with the brightest channel at
    # the clipping limits (bright ones at gain 1, dark ones at a gain that makes their chroma skin)
    rng = np.random.default_rng(kwargs["seed"])
    for limits, gain in (((247, 248, 249, 250, 251), 1.0), ((3, 4, 5, 6), 32.0)):
        red = rng.choice(np.array(limits), (4, 16, 16)).astype(float)
        skin = np.stack([red * rng.uniform(0.5, 0.7, red.shape), red * rng.uniform(0.65, 0.85, red.shape), red], -1)
        skin = np.where(rng.random(red.shape + (1,)) < 0.5, skin[..., [1, 0, 2]], skin)  # the brightest first, too
        random = rng.integers(0, 256, skin.shape)
        blocks = np.where(rng.random(red.shape + (1,)) < 0.7, np.rint(skin), random).astype(np.uint8)
        for image in blocks.repeat(6, axis=1).repeat(6, axis=2):
            np.testing.assert_array_equal(heart_rate.skin_mask(image, gain), ref_heart_rate.skin_mask(image, gain))
    for patch_px in (8, 5):
        got = heart_rate.patch_traces(frames, patch_px=patch_px, min_skin_fraction=0.6)
        want = ref_heart_rate.patch_traces(frames, patch_px=patch_px, min_skin_fraction=0.6)
        assert len(want.rgb) >= 4 and got.skin_fraction == want.skin_fraction
        np.testing.assert_array_equal(got.rgb, want.rgb)
        np.testing.assert_array_equal(got.centres, want.centres)


def _camera_poses(world, n: int, seed: int) -> list[np.ndarray]:
    """Camera poses near the casualties, looking at or past them, level or pitched down (OpenCV optical frame)."""
    rng = np.random.default_rng(seed)
    poses = []
    for i in range(n):
        target = world.casualties[i % len(world.casualties)]
        bearing = rng.uniform(-math.pi, math.pi)
        dist = rng.uniform(1.5, 9.0)
        eye = np.array([target.x + dist * math.cos(bearing), target.y + dist * math.sin(bearing), rng.uniform(0.6, 1.2)])
        look = np.array([target.x, target.y, 0.0]) + rng.normal(0.0, 1.5, 3) * [1, 1, 0] - eye
        z = look / np.linalg.norm(look)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        pose[:3, 3] = eye
        poses.append(pose)
    return poses


def test_scene_renders_equal_the_reference() -> None:
    scenario = load_scenario(str(SITE_12))
    world = scenario.world
    model = CameraModel()
    for n, pose in enumerate(_camera_poses(world, 6, seed=1)):
        k = model.intrinsics(1.0 + 0.5 * (n % 3))
        occluded = frozenset({world.casualties[n].name}) if n % 2 else frozenset()
        new = render_scene(world, pose, k, rng=np.random.default_rng((4, n)), occluded_tags=occluded)
        ref = ref_scene.render_scene(world, pose, k, rng=np.random.default_rng((4, n)), occluded_tags=occluded)
        np.testing.assert_array_equal(new, ref, err_msg=f"pose {n}")


def test_arkit_readings_equal_the_reference() -> None:
    scenario = load_scenario(str(SITE_12))
    world, clock = scenario.world, SimClock()
    poses = _camera_poses(world, 40, seed=2)
    state = {"pose": poses[0]}
    camera = SimCamera(name="gimbal_camera", world=world, clock=clock, model=CameraModel(),
                       pose=lambda: (state["pose"], state["pose"]), seed=1)
    new = SimArkit(world=world, clock=clock, camera=camera, seed=3)
    ref = ref_cameras.SimArkit(world=world, clock=clock, camera=camera, seed=3)
    tracked = 0
    for pose in poses:
        state["pose"] = pose
        clock.advance(0.05)
        a, b = new.read(), ref.read()
        assert a.stamp == b.stamp and sorted(a.joints_in_camera) == sorted(b.joints_in_camera)
        for name in b.joints_in_camera:
            np.testing.assert_array_equal(a.joints_in_camera[name], b.joints_in_camera[name])
        tracked += bool(b.joints_in_camera)
    assert 10 <= tracked < len(poses)  # both branches ran: a body in view, and none


def test_scene_frames_render_only_when_read_and_give_the_same_bytes() -> None:
    scenario = load_scenario(str(SITE_12))
    world, clock = scenario.world, SimClock()
    pose = _camera_poses(world, 1, seed=3)[0]
    camera = SimCamera(name="hand_camera", world=world, clock=clock, model=CameraModel(), pose=lambda: (pose, pose),
                       seed=11)
    clock.advance(1.0)
    frames = camera.read_new(consumer="a")
    assert len(frames) == 16 and all(isinstance(f, LazyCameraFrame) and not f.rendered for f in frames)
    frame = frames[7]
    expected = render_scene(world, pose, frame.intrinsics, rng=np.random.default_rng((11, 7)))
    np.testing.assert_array_equal(frame.image, expected)
    assert frame.rendered and sum(f.rendered for f in frames) == 1
    assert frame.image is frame.image  # rendered once, then kept
    plain = pickle.loads(pickle.dumps(frames[3]))
    assert type(plain) is CameraFrame and plain.stamp == frames[3].stamp
    np.testing.assert_array_equal(plain.image, frames[3].image)


def test_keypoint_model_detections_equal_the_reference() -> None:
    scenario = load_scenario(str(SITE_12))
    casualties = scenario.world.casualties
    new, ref = SimKeypointModel(casualties, seed=12), ref_keypoints.SimKeypointModel(casualties, seed=12)
    k = CameraModel().intrinsics(1.5)
    people = hidden = 0
    for i, pose in enumerate(_camera_poses(scenario.world, 60, seed=5)):
        frame = CameraFrame(stamp=0.5 * i, image=np.zeros((1, 1, 3), np.uint8), intrinsics=k, camera_to_world=pose)
        got, want = new.detect(frame), ref.detect(frame)
        assert len(got) == len(want)
        for a, b in zip(got, want):
            assert a.box == b.box and a.score == b.score
            np.testing.assert_array_equal(a.keypoints, b.keypoints)
        people += len(want)
        hidden += sum(int((p.keypoints[:, 2] < 0.8 * 0.75).sum()) for p in want)
    assert people >= 60 and hidden > 0  # bodies seen, some joints self-occluded


def test_keypoint_model_keeps_the_draws_of_bodies_out_of_the_picture() -> None:
    """A body in front of the camera but outside the picture still takes its draws before a later body's
    (the fast path only skips bodies after the last one in the picture): frames with such a body come out
    as the reference's, and there are some among these poses."""
    scenario = load_scenario(str(SITE_12))
    casualties = scenario.world.casualties
    new, ref = SimKeypointModel(casualties, seed=3), ref_keypoints.SimKeypointModel(casualties, seed=3)
    k = CameraModel().intrinsics(1.0)
    mixed = 0
    for i, pose in enumerate(_camera_poses(scenario.world, 48, seed=11)):
        frame = CameraFrame(stamp=1.25 + 0.3 * i, image=np.zeros((1, 1, 3), np.uint8), intrinsics=k,
                            camera_to_world=pose)
        got, want = new.detect(frame), ref.detect(frame)
        assert [(p.box, p.score) for p in got] == [(p.box, p.score) for p in want], f"pose {i}"
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a.keypoints, b.keypoints, err_msg=f"pose {i}")
        rotation, centre = pose[:3, :3], pose[:3, 3]
        views = [_project(frame, c.height_m, skeleton(c), rotation, centre, 40.0) for c in casualties]
        shown = [j for j, v in enumerate(views) if v is not None and v.enough_in_image]
        mixed += bool(shown) and any(v is not None and not v.enough_in_image for v in views[:shown[-1]])
    assert mixed >= 5


def _lidar_poses(world, n: int, seed: int) -> list[np.ndarray]:
    """Sensor poses over the site: level or tilted, beside casualties and behind walls, one below the ground."""
    rng = np.random.default_rng(seed)
    poses = []
    for i in range(n):
        near = world.casualties[i % len(world.casualties)]
        yaw, tilt = rng.uniform(-math.pi, math.pi), rng.normal(0.0, 0.15) if i % 2 else 0.0
        cy, sy, ct, st = math.cos(yaw), math.sin(yaw), math.cos(tilt), math.sin(tilt)
        pose = np.eye(4)
        pose[:3, :3] = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
            [[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
        pose[:3, 3] = (near.x + rng.uniform(-6, 6), near.y + rng.uniform(-6, 6), -0.2 if i == 3 else 0.7)
        poses.append(pose)
    return poses


def test_lidar_scans_equal_the_reference_and_hidden_bodies_are_skipped() -> None:
    world = load_scenario(str(SITE_12)).world
    new, ref = SimLidar(world, seed=4), ref_lidar.SimLidar(world, seed=4)
    hidden = []
    real_hidden = new._hidden

    def counting(*args):
        hidden.append(real_hidden(*args))
        return hidden[-1]

    new._hidden = counting
    for n, pose in enumerate(_lidar_poses(world, 5, seed=2)):
        a, b = new.scan(pose, 0.1 * n), ref.scan(pose, 0.1 * n)
        for name in ("range_m", "signal", "near_ir", "reflectivity", "xyz", "sensor_to_world"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"pose {n} {name}")
    assert 0 < sum(hidden) < len(hidden)  # both branches ran: bodies skipped behind walls, and bodies cast
