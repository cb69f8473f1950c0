"""The near-obstacle draw (``hardware.sim.ood_lidar.near_obstacle``): every person is the stated gap from an obstacle
behind or beside them, sight-line plants stand between the sensor and the person, and the frozen dev-near set still
renders to its checksums.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hardware.sim.ood_lidar.frozen import range_checksum
from hardware.sim.ood_lidar.near_obstacle import GAP_M, NearSpec, near_layout, render_near
from hardware.sim.ood_lidar.scenes import _seg_dist

MANIFEST = Path(__file__).resolve().parents[1] / "bench" / "data" / "detection_dev_near_set.json"


def test_each_person_is_the_stated_gap_from_its_obstacle() -> None:
    """Along the line from a person's pelvis to their obstacle, the free space between the body's and the obstacle's
    supports is the truth's gap (0.05-0.5 m) to 1e-6 m, the obstacle is never in front (at most 100 degrees from
    straight away from the sensor), and it holds no other person's place; over 15 scenes, 20+ people."""
    people = 0
    for seed in range(7_000, 7_015):
        layout, _ = near_layout(NearSpec(seed, night=bool(seed % 2)))
        sensor = layout.sensor_to_world[:2, 3]
        n = len(layout.people)
        for k, p in enumerate(layout.people):
            obj = layout.clutter[k]
            assert obj.owner == n + k and all(s.owner == n + k for s in obj.shapes) and p.owner == k
            name, gap = layout.neighbours[k]
            assert name == f"{obj.family}:{obj.kind}" and GAP_M[0] <= gap <= GAP_M[1]
            d = obj.position[:2] - p.pelvis[:2]
            u = np.array([*(d / np.linalg.norm(d)), 0.0])
            free = -obj.support(-u) - p.support(u)
            assert abs(free - gap) < 1e-6, (seed, k, free, gap)
            away = p.pelvis[:2] - sensor
            cos = float(u[:2] @ away / np.linalg.norm(away))
            assert cos >= np.cos(np.radians(100.0)) - 1e-9
            people += 1
    assert people >= 20


def test_sight_line_plants_stand_between_sensor_and_person() -> None:
    """With every sight line planted, each person has a porous plant within 0.4 m of the line from the sensor to
    the pelvis, short of the person (segment parameter below 1)."""
    for seed in range(7_100, 7_105):
        layout, _ = near_layout(NearSpec(seed, night=False, sight_share=1.0))
        sensor = layout.sensor_to_world[:2, 3]
        n = len(layout.people)
        plants = layout.clutter[n:2 * n]
        assert all(c.family == "vegetation" for c in plants)
        for p, c in zip(layout.people, plants):
            dist, t = _seg_dist(c.position[:2], sensor, p.pelvis[:2])
            assert dist <= 0.4 + 1e-9 and t < 1.0, (seed, dist, t)


def test_frozen_dev_near_scenes_render_to_their_checksums() -> None:
    """The first day and the first night scene of the frozen dev-near set render to their manifest checksums, and
    person k owns the returns labelled k (at least 12 of them for a person the truth calls visible)."""
    scenes = json.loads(MANIFEST.read_text())["scenes"]
    assert len(scenes) == 100 and {e["seed"] for e in scenes} == set(range(940_000, 940_100))
    for e in (scenes[0], scenes[50]):
        scene = render_near(NearSpec(int(e["seed"]), bool(e["night"]), float(e["sight_share"])))
        assert range_checksum(scene.frame.range_m) == e["range_sha256"]
        for k, p in enumerate(scene.people):
            assert int(np.sum(scene.owner == k)) == p.pixels
            assert p.hidden or p.pixels >= 12
