"""The simulated OS1-128: geometry, channels, determinism and the saved-frame format."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from hardware.ouster import load_npz
from hardware.sim.lidar import MATERIAL_REFLECTIVITY, LidarModel, SimLidar, save_npz
from hardware.sim.world import Box, Casualty
from lidar_scenes import pose, world


def test_frame_layout_and_pixel_point_correspondence() -> None:
    frame = SimLidar(world(), seed=1).scan(pose(z=0.8), stamp=2.0)
    assert frame.range_m.shape == (128, 1024) and frame.xyz.shape == (128, 1024, 3)
    for ch in (frame.range_m, frame.signal, frame.near_ir, frame.reflectivity, frame.xyz):
        assert ch.dtype == np.float32
    hit = frame.range_m > 0
    # every point is its pixel's ray times its range (1:1 correspondence)
    np.testing.assert_allclose(np.linalg.norm(frame.xyz[hit], axis=1), frame.range_m[hit], atol=1e-4)
    assert np.all(frame.xyz[~hit] == 0) and np.all(frame.reflectivity[~hit] == 0)
    # upper half looks at the sky (no returns), the lower half at the ground
    assert hit[:60].mean() < 0.01 and hit[70:].mean() > 0.9


def test_ground_range_matches_beam_geometry() -> None:
    model = LidarModel()
    frame = SimLidar(world(), seed=3).scan(pose(z=1.0), stamp=0.0)
    el = model.elevations()
    for row in (90, 110, 127):
        expected = 1.0 / math.sin(-el[row])
        got = frame.range_m[row][frame.range_m[row] > 0]
        assert abs(float(np.median(got)) - expected) < 0.01 + 0.002 * expected
    # forward is the centre column, +y (left) is column W/4
    assert frame.xyz[120, 512, 0] > 0 and abs(frame.xyz[120, 512, 1]) < 0.05
    assert frame.xyz[120, 256, 1] > 0 and abs(frame.xyz[120, 256, 0]) < 0.05


def test_box_face_range_and_material_reflectivity() -> None:
    boxes = (Box(x=5.0, y=0.0, size_x=1.0, size_y=2.0, height=1.5, material="wood"),
             Box(x=0.0, y=6.0, size_x=2.0, size_y=1.0, height=1.5, material="concrete"))
    frame = SimLidar(world(obstacles=boxes), seed=0).scan(pose(z=0.7), stamp=0.0)
    face = frame.range_m[64, 512]  # level beam straight ahead hits the wood face at x = 4.5
    assert abs(face - 4.5) < 0.05
    assert abs(np.median(frame.reflectivity[55:70, 505:520]) - MATERIAL_REFLECTIVITY["wood"]) < 3
    assert abs(np.median(frame.reflectivity[55:70, 250:262]) - MATERIAL_REFLECTIVITY["concrete"]) < 3


def test_near_ir_dark_at_night_reflectivity_unchanged() -> None:
    people = (Casualty("a", 4.0, 0.0, posture="standing"),)
    day = SimLidar(world(people), seed=5).scan(pose(), stamp=1.0)
    night = SimLidar(world(people, night=True), seed=5).scan(pose(), stamp=1.0)
    assert night.near_ir.mean() < 0.05 * day.near_ir.mean()
    np.testing.assert_array_equal(day.reflectivity, night.reflectivity)
    np.testing.assert_array_equal(day.range_m, night.range_m)


def test_deterministic_in_seed_and_stamp() -> None:
    w = world((Casualty("a", 6.0, 1.0, posture="supine"),))
    a, b = SimLidar(w, seed=9).scan(pose(), 3.5), SimLidar(w, seed=9).scan(pose(), 3.5)
    assert a.range_m.tobytes() == b.range_m.tobytes() and a.near_ir.tobytes() == b.near_ir.tobytes()
    c = SimLidar(w, seed=9).scan(pose(), 3.6)
    assert not np.array_equal(a.range_m, c.range_m)
    hit = (a.range_m > 0) & (c.range_m > 0)
    noise = np.std(a.range_m[hit] - c.range_m[hit]) / math.sqrt(2)
    assert 0.005 < noise < 0.03  # about 1 cm range noise
    assert 0.002 < 1 - (a.range_m[100:] > 0).mean() < 0.05  # ~1 % dropouts on the near ground


def test_saved_frame_round_trip(tmp_path) -> None:
    frame = SimLidar(world((Casualty("a", 5.0, 0.0),)), seed=2).scan(pose(yaw=0.3), 7.0)
    back = load_npz(save_npz(frame, tmp_path / "f.npz"))
    for name in ("range_m", "signal", "near_ir", "reflectivity", "xyz", "sensor_to_world"):
        np.testing.assert_array_equal(getattr(back, name), getattr(frame, name))
    assert back.stamp == 7.0


@settings(max_examples=12, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), bx=st.floats(3.0, 12.0), by=st.floats(-6.0, 6.0), box_yaw=st.floats(0, math.pi),
       z=st.floats(0.4, 1.2))
def test_points_hitting_a_box_lie_on_its_surface(yaw: float, bx: float, by: float, box_yaw: float, z: float) -> None:
    """Without range noise the geometry is exact: every return above the ground lies on the box (within
    1 cm). With noise a grazing ray past a corner puts its point outside by as much as the noise, which is
    no fixed margin (hypothesis found one 6.1 cm out)."""
    box = Box(x=bx, y=by, size_x=1.2, size_y=0.8, height=1.0, yaw=box_yaw)
    p = pose(z=z, yaw=yaw)
    exact = LidarModel(range_noise_m=0.0, range_noise_per_m=0.0)
    frame = SimLidar(world(obstacles=(box,)), seed=0, model=exact).scan(p, 0.0)
    hit = frame.range_m > 0
    pts = frame.xyz[hit] @ p[:3, :3].T + p[:3, 3]
    above = pts[pts[:, 2] > 0.1]
    assert above.shape[0] > 20
    assert all(box.contains(float(q[0]), float(q[1]), margin=0.01) and q[2] < 1.01 for q in above)
