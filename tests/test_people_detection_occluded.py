"""A body whose legs are hidden behind a nearer box is judged (its bottom is unseen), not dropped as floating.

The sensor (0.7 m up) sees a standing person 8 m away over a 1.1 m box 2 m in front of them: the person's lowest
return is about 1.2 m above the ground, far above the 0.3 m bottom gate, and the beams just below it hit the box.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.frames import LidarFrame
from hardware.sim.lidar import SimLidar
from hardware.sim.world import Box, Casualty
from skills.navigation import people_detection
from skills.navigation.people_detection import ClassicalPeopleDetector
from lidar_scenes import pose, world

PERSON = Casualty("p", 8.0, 0.0, heading=1.2, posture="standing")
BOX = Box(6.0, 0.0, 0.4, 1.2, 1.1, material="wood")


def _scan() -> LidarFrame:
    return SimLidar(world((PERSON,), (BOX,)), seed=3).scan(pose(), 0.0)


def _found(detector: ClassicalPeopleDetector) -> list[tuple[float, float]]:
    return [p.position_world[:2] for p in detector.detect(_scan()).people]


def test_legs_behind_a_nearer_box_are_judged_not_dropped(monkeypatch: pytest.MonkeyPatch) -> None:
    scan = _scan()
    seg = ClassicalPeopleDetector().segment(scan)
    person = seg.height[(np.hypot(seg.xyz[..., 0] - 8.0, seg.xyz[..., 1]) < 0.5) & (seg.range_m > 0)]
    assert person.size >= 30 and person.min() > 1.0  # measured: 49 returns, lowest 1.25 m up
    found = _found(ClassicalPeopleDetector())
    assert len(found) == 1 and math.hypot(found[0][0] - 8.0, found[0][1]) < 0.3, found
    # without the occlusion test the same piece floats and is never judged
    monkeypatch.setattr(people_detection, "occluded_below", lambda lab, lowest, seen, nearer, size: np.zeros(size, dtype=bool))
    assert _found(ClassicalPeopleDetector()) == []
