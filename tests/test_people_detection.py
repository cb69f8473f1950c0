"""Classical people detection on simulated panoramas: every posture found and placed, boxes and walls rejected.

Ground truth is the casualty's hip centre (its scenario position); the error is measured horizontally.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.frames import LidarFrame
from hardware.sim.body import skeleton
from hardware.sim.lidar import SimLidar
from hardware.sim.world import POSTURES, Box, Casualty
from skills.navigation.people_detection import ClassicalPeopleDetector, PeopleDetector
from lidar_scenes import pose, world

DETECTOR = ClassicalPeopleDetector()


def _scan(casualties=(), obstacles=(), night=False, sensor=None, stamp=0.0, seed=4):
    return SimLidar(world(tuple(casualties), tuple(obstacles), night), seed=seed).scan(pose() if sensor is None else sensor, stamp)


@pytest.mark.parametrize("night", [False, True], ids=["day", "night"])
@pytest.mark.parametrize("posture", POSTURES)
@pytest.mark.parametrize("distance", [2.0, 6.0, 10.0, 15.0])
def test_each_posture_detected_and_localised(posture: str, distance: float, night: bool) -> None:
    bearing = 0.4 + distance * 0.3
    c = Casualty("p", distance * math.cos(bearing), distance * math.sin(bearing), heading=1.1 + distance, posture=posture)
    found = DETECTOR.detect(_scan([c], night=night, stamp=distance))
    assert found.reason is None
    hip = skeleton(c).hip_centre
    assert len(found) == 1, [p.diagnostics for p in found]
    person = found.people[0]
    assert math.hypot(person.position_world[0] - hip[0], person.position_world[1] - hip[1]) < 0.3
    expected = "lying" if posture in ("supine", "prone", "side") else posture
    assert person.posture == expected


@pytest.mark.parametrize("box", [
    Box(4.0, 1.0, 1.0, 1.0, 1.0), Box(7.0, -2.0, 0.6, 0.6, 0.6, material="wood"), Box(11.0, 3.0, 0.8, 0.5, 0.9, yaw=0.5),
    Box(5.0, -3.0, 3.0, 0.3, 0.6, yaw=0.3, material="brick"), Box(9.0, 2.0, 2.0, 0.25, 1.0, yaw=1.2),
    Box(13.0, -1.0, 1.2, 0.4, 0.45, yaw=0.8, material="metal"), Box(6.0, 4.0, 0.4, 0.4, 1.8),
], ids=["crate", "small-crate", "cabinet", "low-wall", "wall-segment", "kerb", "post"])
def test_box_or_low_wall_is_not_a_person(box: Box) -> None:
    for k, yaw in enumerate((0.0, 2.0)):
        found = DETECTOR.detect(_scan(obstacles=[box], sensor=pose(yaw=yaw), stamp=k))
        assert found.reason is None and len(found) == 0, [p.diagnostics for p in found]


def test_person_next_to_obstacles_found_obstacles_not() -> None:
    c = Casualty("p", 6.0, 2.0, heading=0.3, posture="seated")
    boxes = [Box(6.0, -1.0, 1.0, 1.0, 1.0), Box(3.0, -5.0, 3.0, 0.3, 0.7, yaw=0.5)]
    found = DETECTOR.detect(_scan([c], boxes))
    assert len(found) == 1
    assert math.hypot(found.people[0].position_world[0] - 6.0, found.people[0].position_world[1] - 2.0) < 0.3


def test_mask_bbox_and_points_agree_and_world_pose_applied() -> None:
    c = Casualty("p", 3.0, 8.0, heading=0.0, posture="standing")
    sensor = pose(x=1.0, y=2.0, yaw=1.0)
    frame = _scan([c], sensor=sensor)
    person = DETECTOR.detect(frame).people[0]
    u0, v0, u1, v1 = person.bbox
    rows, cols = np.nonzero(person.mask)
    assert person.points == rows.size and rows.min() >= v0 and rows.max() < v1
    assert np.all(((cols - u0) % 1024) < (u1 - u0))
    world_from_sensor = sensor[:3, :3] @ np.array(person.position) + sensor[:3, 3]
    np.testing.assert_allclose(world_from_sensor, person.position_world, atol=1e-6)
    pts = frame.xyz[person.mask] @ sensor[:3, :3].T + sensor[:3, 3]
    assert np.all(np.hypot(pts[:, 0] - 3.0, pts[:, 1] - 8.0) < 0.8)  # the mask is the person, not the ground


def test_person_across_the_panorama_seam() -> None:
    c = Casualty("p", -6.0, 0.05, heading=1.5, posture="supine")  # straight behind: columns 0 and 1023
    person = DETECTOR.detect(_scan([c])).people[0]
    assert person.bbox[2] > 1024 and abs(person.position_world[0] + 6.0) < 0.3


def test_frame_of_zeros_gives_empty_result_with_reason() -> None:
    z = np.zeros((128, 1024), dtype=np.float32)
    frame = LidarFrame(stamp=1.0, range_m=z, signal=z, near_ir=z, reflectivity=z, xyz=np.zeros((128, 1024, 3), np.float32))
    result = DETECTOR.detect(frame)
    assert len(result) == 0 and "no returns" in result.reason
    bad = LidarFrame(stamp=1.0, range_m=z, signal=z, near_ir=z, reflectivity=z[:10], xyz=np.zeros((128, 1024, 3), np.float32))
    assert "reflectivity" in DETECTOR.detect(bad).reason


def test_no_ground_gives_reason() -> None:
    frame = _scan(sensor=pose(z=-0.5))  # below the ground plane: no returns from below
    result = DETECTOR.detect(frame)
    assert len(result) == 0 and result.reason is not None


def test_detector_satisfies_protocol() -> None:
    assert isinstance(DETECTOR, PeopleDetector)
