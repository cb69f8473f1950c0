"""A body against a wall is cut free of it by peeling the wall's face (``surface_peel``); a body alone is not.

The scene is the out-of-family generator's (``hardware.sim.ood_lidar``), so the returns are labelled by owner:
person 0, wall 1. The sitting body's back is 2 cm from the wall, straight in front of the sensor: at every link
distance the clustering joins the two (checked here with the peel off), and the detector found nobody there.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hardware.sim.ood_lidar.clutter import Clutter, wall
from hardware.sim.ood_lidar.people import make_person
from hardware.sim.ood_lidar.scenes import layout_of, render_layout
from skills.navigation.people_detection import ClassicalPeopleDetector
from skills.navigation.surface_peel import obstacle_face


def _against_wall(posture: str, gap: float = 0.02, seed: int = 3, dist: float = 6.0):
    """A body ``dist`` ahead of the sensor, facing it, its back ``gap`` from a 3 m wall."""
    person = make_person(np.random.default_rng(seed), posture, np.array([dist, 0.0]), heading=math.pi, owner=0)
    u = np.array([1.0, 0.0, 0.0])
    back = person.support(u) - float(person.pelvis @ u)
    kind, shapes = wall(np.random.default_rng(seed + 1), 1, yaw=math.pi / 2, length=3.0)
    shift = np.array([dist + back + gap + shapes[0].half[1], 0.0, shapes[0].half[2]])
    w = Clutter(shapes=tuple(replace(s, centre=s.centre + shift) for s in shapes), family="wall", kind=kind, position=shift, owner=1)
    return person, render_layout(layout_of((person,), (w,), seed=seed))


def _best_piece(labels: np.ndarray, body: np.ndarray, wall_px: np.ndarray) -> tuple[float, float]:
    """(share of the body's returns, share of the wall's) of the piece holding most of the body."""
    ids, n = np.unique(labels[body & (labels >= 0)], return_counts=True)
    best = ids[np.argmax(n)]
    return float(n.max() / body.sum()), float(np.sum(wall_px & (labels == best)) / wall_px.sum())


@pytest.fixture(scope="module")
def sitting():
    return _against_wall("sitting")


def test_people_detection_cuts_a_body_sitting_against_a_wall_free_of_it(sitting) -> None:
    person, scene = sitting
    body, wall_px = scene.owner == 0, scene.owner == 1
    assert body.sum() > 300 and wall_px.sum() > 5000  # 389 and 6346 returns at 6 m on the 128 x 1024 sensor
    detector = ClassicalPeopleDetector(peel=True)
    seg = detector.segment(scene.frame)
    held, foreign = _best_piece(seg.parts, body, wall_px)
    assert held >= 0.8 and foreign < 0.1, (held, foreign)  # measured 0.97 and 0.001
    found = list(detector.detect(scene.frame))
    assert len(found) == 1
    assert math.hypot(found[0].position_world[0] - person.pelvis[0], found[0].position_world[1] - person.pelvis[1]) < 0.3


def test_people_detection_without_the_peel_joins_the_body_to_the_wall(sitting) -> None:
    _, scene = sitting
    body, wall_px = scene.owner == 0, scene.owner == 1
    detector = ClassicalPeopleDetector(peel=False)
    seg = detector.segment(scene.frame)
    for labels in (seg.objects, seg.parts):
        held, foreign = _best_piece(labels, body, wall_px)
        assert held > 0.8 and foreign > 0.9, (held, foreign)  # one piece: body and wall (0.88 and 0.97)
    assert len(detector.detect(scene.frame)) == 0


def test_people_detection_face_is_the_noisy_plane_and_what_is_behind_it_not_a_body_in_front() -> None:
    gen = np.random.default_rng(1)
    up = np.array([0.0, 0.0, 1.0])
    # a wall 3 m wide and 1.5 m high, 5 m ahead, 1 cm range noise; a body-sized blob 0.25 m in front of it,
    # and the wall's top edge 0.2 m behind its face
    yz = gen.uniform([-1.5, -0.5], [1.5, 1.0], (2000, 2))
    face = np.column_stack([5.0 + gen.normal(0.0, 0.01, 2000), yz])
    blob = np.column_stack([4.75 - gen.uniform(0.0, 0.3, 300), gen.uniform(-0.25, 0.25, 300), gen.uniform(-0.5, 0.4, 300)])
    top = np.column_stack([5.0 + gen.uniform(0.05, 0.2, 100), gen.uniform(-1.5, 1.5, 100), np.full(100, 1.0)])
    mask = obstacle_face(np.vstack([face, blob, top]).astype(np.float32), up, np.random.default_rng(0))
    assert mask is not None
    assert mask[:2000].mean() > 0.97 and mask[2300:].all() and not mask[2000:2300].any()


def test_people_detection_face_refuses_a_body_alone() -> None:
    """A standing body's front (a half cylinder, 0.2 m radius, 1.8 m tall) is no obstacle's face: too small,
    and curved; a flat side-on flank of 1.2 x 1.0 m is still smaller than any face peeled."""
    gen = np.random.default_rng(2)
    up = np.array([0.0, 0.0, 1.0])
    a, z = gen.uniform(-np.pi / 2, np.pi / 2, 600), gen.uniform(-0.6, 1.2, 600)
    front = np.column_stack([5.0 - 0.2 * np.cos(a), 0.2 * np.sin(a), z])
    flank = np.column_stack([5.0 + gen.normal(0.0, 0.01, 600), gen.uniform(-0.6, 0.6, 600), gen.uniform(-0.6, 0.4, 600)])
    for body in (front, flank):
        assert obstacle_face(body.astype(np.float32), up, np.random.default_rng(0)) is None
