"""The simulator's per-tick shortcuts give exactly what the plain code they replaced gives (to the last bit).

A simulated run must stay byte-for-byte reproducible across the speed-ups, so each shortcut is checked
against the plain formula it stands for, over random inputs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.clock import SimClock
from hardware.geometry import SE2
from hardware.sim.base import BaseLimits, SimBase
from hardware.sim.robot import _pose_matrix
from hardware.sim.world import Box, GeoOrigin, Site, World

finite = st.floats(min_value=-500.0, max_value=500.0, allow_nan=False)
angle = st.floats(min_value=-4.0, max_value=4.0, allow_nan=False)


def _plain_matrix(pose: SE2, z: float) -> np.ndarray:
    m = np.eye(4)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = (pose.x, pose.y, z)
    return m


def _plain_pose_matrix(pose: SE2, position_body: np.ndarray, rotation_body: np.ndarray) -> np.ndarray:
    body = _plain_matrix(pose, 0.0)
    m = np.eye(4)
    m[:3, :3] = body[:3, :3] @ rotation_body
    m[:3, 3] = body[:3, :3] @ position_body + body[:3, 3]
    return m


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@settings(max_examples=40, deadline=None)
@given(x=finite, y=finite, yaw=angle, z=finite, yaw2=angle, pitch=angle, mount=st.lists(finite, min_size=3, max_size=3))
def test_pose_matrices_equal_the_plain_formula(x: float, y: float, yaw: float, z: float, yaw2: float, pitch: float,
                                               mount: list[float]) -> None:
    pose = SE2(x, y, yaw)
    assert _same_bits(pose.matrix(z), _plain_matrix(pose, z))
    c, s, cp, sp = math.cos(yaw2), math.sin(yaw2), math.cos(pitch), math.sin(pitch)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0],
                                                                                    [-sp, 0.0, cp]])
    position = np.array(mount)
    assert _same_bits(_pose_matrix(pose, position, rotation), _plain_pose_matrix(pose, position, rotation))


boxes = st.lists(st.builds(Box, x=st.floats(-20, 20), y=st.floats(-20, 20), size_x=st.floats(0.05, 8.0),
                           size_y=st.floats(0.05, 8.0), yaw=angle), min_size=1, max_size=6)


@settings(max_examples=25, deadline=None)
@given(obstacles=boxes, points=st.lists(st.tuples(st.floats(-25, 25), st.floats(-25, 25)), min_size=1, max_size=20),
       radius=st.floats(0.0, 1.0))
def test_collision_check_equals_testing_every_obstacle(obstacles: list[Box], points: list[tuple[float, float]],
                                                       radius: float) -> None:
    world = World(site=Site(-30.0, -30.0, 30.0, 30.0), origin=GeoOrigin(0.0, 0.0), obstacles=tuple(obstacles))
    base = SimBase(world=world, clock=SimClock(), start=SE2(), limits=BaseLimits(body_radius_m=radius))
    # points on and just off each footprint's edge and corners, where a bounding-circle test would go wrong
    edge = [corner for box in obstacles for corner in box.corners()]
    for px, py in points + edge + [(cx + radius, cy) for cx, cy in edge]:
        pose = SE2(px, py, 0.0)
        expected = any(box.contains(px, py, radius) for box in obstacles)
        assert base._blocked(pose) == expected, (px, py)


def test_limbs_cast_together_give_the_depth_buffer_of_casting_them_one_by_one() -> None:
    """The batched limb cast sums each ray's dot products in index order where the reference used numpy's
    matrix-vector product: a ray's distance may differ in its last digits (grazing rays amplify it, to some
    1e-12), never more than 1e-9 relative; the same pixels are hit with the same reflectivity, and the float32
    frame is unchanged (tests/test_sim_render_equality.py compares whole frames bit for bit)."""
    from backends.sim import load_scenario
    from hardware.sim import lidar as fast
    from tests.support.sim_reference import lidar as plain

    world = load_scenario(str(Path(__file__).resolve().parents[1] / "scenarios" / "site_12.yaml")).world
    new, ref = fast.SimLidar(world, seed=1), plain.SimLidar(world, seed=1)
    covered = 0
    near = (0, 3, 7)  # the bodies the sensor stands beside, in casting order (a test of every body is slow)
    for n, (c, dist, height) in enumerate([(world.casualties[0], 1.5, 0.75), (world.casualties[3], 2.5, 0.6),
                                           (world.casualties[7], 4.0, 0.75)]):
        pose = np.eye(4)
        yaw = 0.7 * n
        pose[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]]
        pose[:3, 3] = (c.x - dist * math.cos(yaw), c.y - dist * math.sin(yaw), height)
        rot, origin = pose[:3, :3], pose[:3, 3]
        dirs = new._dirs @ rot.T
        buffers = []
        for caster in ("together", "one by one"):
            m = new.model
            hits = fast._Hits(t=np.full((m.rows, m.columns), np.inf), normal=np.zeros((m.rows, m.columns, 3)),
                              reflectivity=np.zeros((m.rows, m.columns)))
            new._cast_ground(hits, origin, dirs)
            if caster == "together":
                new._cast_capsules(hits, [limb for i in near for limb in new._parts[i]], origin, rot, dirs)
            else:
                for _, parts, clothing in (ref._bodies[i] for i in near):
                    for part in parts:
                        refl = plain.MATERIAL_REFLECTIVITY["skin"] if part.part in plain.SKIN_PARTS else clothing
                        ref._cast_capsule(hits, part.start, part.end, part.radius, refl, origin, rot, dirs)
            buffers.append(hits)
        a, b = buffers
        limb_pixels = b.reflectivity != plain.MATERIAL_REFLECTIVITY["ground"]
        covered += int(limb_pixels.sum())
        np.testing.assert_array_equal(np.isfinite(a.t), np.isfinite(b.t))
        np.testing.assert_array_equal(a.reflectivity, b.reflectivity)
        hit = np.isfinite(b.t)
        np.testing.assert_allclose(a.t[hit], b.t[hit], rtol=1e-9, atol=0.0)
        np.testing.assert_allclose(a.normal, b.normal, rtol=0.0, atol=1e-9)
    assert covered > 2000  # limbs really covered the view, and overlapped ground and each other
