"""Casualty tracking: one filtered track per person across scans, close casualties kept apart."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from hardware.sim.lidar import SimLidar
from hardware.sim.world import Casualty
from skills.navigation.people_detection import ClassicalPeopleDetector, PersonDetection
from skills.navigation.tracking import CasualtyTracker
from lidar_scenes import pose, world


def _det(x: float, y: float, stamp: float = 0.0) -> PersonDetection:
    return PersonDetection(bbox=(0, 0, 1, 1), position=(x, y, 0.2), position_world=(x, y, 0.2), points=50,
                           mask=np.zeros((1, 1), bool), score=0.9, posture="lying", stamp=stamp)


def test_two_casualties_1p5_m_apart_give_two_tracks_from_simulated_scans() -> None:
    people = (Casualty("a", 8.0, 0.0, heading=0.2, posture="supine"), Casualty("b", 8.0, 1.5, heading=2.0, posture="seated"))
    lidar, detector, tracker = SimLidar(world(people), seed=3), ClassicalPeopleDetector(), CasualtyTracker()
    for k, x in enumerate(np.linspace(0.0, 4.0, 5)):  # the robot walks towards them
        tracker.update(detector.detect(lidar.scan(pose(x=x, y=-1.0, yaw=0.1 * k), stamp=2.0 * k)), stamp=2.0 * k)
    tracks = tracker.confirmed()
    assert len(tracks) == 2
    for c in people:
        best = min(math.hypot(t.position[0] - c.x, t.position[1] - c.y) for t in tracks)
        assert best < 0.3
    assert {t.posture for t in tracks} == {"lying", "seated"}


def test_filter_averages_noise_and_confirms() -> None:
    rng = np.random.default_rng(0)
    tracker = CasualtyTracker(confirm_hits=3)
    errors = []
    for k in range(20):
        x, y = 5.0 + rng.normal(0, 0.1), 2.0 + rng.normal(0, 0.1)
        errors.append(math.hypot(x - 5.0, y - 2.0))
        tracks = tracker.update([_det(x, y)], stamp=float(k))
        assert tracks[0].confirmed == (k >= 2)
    assert len(tracker.tracks) == 1
    final = tracker.tracks[0]
    assert math.hypot(final.position[0] - 5.0, final.position[1] - 2.0) < 0.5 * float(np.mean(errors))
    assert final.hits == 20 and final.sigma_m < 0.05


def test_one_off_false_positive_dropped_confirmed_track_kept_out_of_view() -> None:
    tracker = CasualtyTracker(tentative_timeout_s=5.0)
    tracker.update([_det(1.0, 1.0), _det(9.0, 9.0)], stamp=0.0)
    tracker.update([_det(1.02, 1.0)], stamp=1.0)
    tracker.update([], stamp=20.0)  # robot looks elsewhere for a long time
    assert [t.position[:2] for t in tracker.tracks] == [tracker.confirmed()[0].position[:2]]
    assert abs(tracker.tracks[0].position[0] - 1.01) < 0.02


def test_fragment_of_a_tracked_person_does_not_start_a_track() -> None:
    tracker = CasualtyTracker()
    tracker.update([_det(3.0, 0.0)], stamp=0.0)
    tracker.update([_det(3.0, 0.05), _det(3.0, 0.5)], stamp=1.0)  # the person split into two clusters
    assert len(tracker.tracks) == 1


@settings(max_examples=30, deadline=None)
@given(sep=st.floats(1.5, 4.0), angle=st.floats(0, math.pi), seed=st.integers(0, 1000))
def test_separated_people_never_merge(sep: float, angle: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = np.array([2.0, 3.0])
    b = a + sep * np.array([math.cos(angle), math.sin(angle)])
    tracker = CasualtyTracker()
    for k in range(8):
        dets = [_det(*(p + rng.normal(0, 0.08, 2))) for p in (a, b) if rng.random() < 0.8]
        tracker.update(dets, stamp=float(k))
    centres = [np.array(t.position[:2]) for t in tracker.tracks]
    assert len(centres) <= 2
    for p in (a, b):
        if any(np.linalg.norm(c - p) < 0.4 for c in centres):
            continue
        raise AssertionError(f"no track near {p}: {centres}")
