"""The fit's labels: one rule for every training generator (bench/detection_fit.py ``piece_label``), and the
own renderer's per-pixel owner image it needs (``own_owner``: the scan again without each casualty)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from lidar_scenes import pose, world  # noqa: E402

from hardware.sim.lidar import SimLidar  # noqa: E402
from hardware.sim.world import Box, Casualty  # noqa: E402

from bench import detection_fit as fit  # noqa: E402


def test_a_piece_is_a_body_only_if_it_is_mostly_one_person_and_most_of_that_person() -> None:
    """Two people (0, 1) of 100 pixels each, clutter 2, ground -1: the whole of person 0 is a body, with 30 ground
    pixels still a body (77 % its own); half of person 0 is a fragment (left out), and so is person 0 merged with
    a larger piece of clutter when the person is the commonest owner but under 60 % of it; clutter or ground
    with a few of a person's pixels is a look-alike."""
    owner = np.concatenate([np.zeros(100, int), np.ones(100, int), np.full(100, 2), np.full(100, -1)])
    person0, clutter, ground = np.arange(100), np.arange(200, 300), np.arange(300, 400)
    assert fit.piece_label(owner, 2, person0) == 1
    assert fit.piece_label(owner, 2, np.concatenate([person0, ground[:30]])) == 1
    assert fit.piece_label(owner, 2, person0[:40]) is None
    assert fit.piece_label(owner, 2, np.concatenate([person0[:60], clutter[:50]])) is None
    assert fit.piece_label(owner, 2, np.concatenate([person0[:10], clutter])) == 0
    assert fit.piece_label(owner, 2, np.concatenate([person0[:10], ground])) == 0


def test_the_own_renderers_owner_image_is_each_casualtys_returns_and_labels_its_pieces() -> None:
    """A standing casualty at 5 m with a crate 1 m beside it, and a supine one at 8 m: every return over 5 cm above
    the ground within 0.6 m of the standing one's hip point (1.3 m of the supine one's) is that casualty's (to 1 %;
    592 and 73 returns), none on the crate is anyone's; the standing body's piece is labelled a body and the
    crate's a look-alike."""
    crate = Box(5.0, -1.0, 0.6, 0.6, 0.9, material="wood")
    people = (Casualty("s", 5.0, 0.0, heading=0.3, posture="standing"), Casualty("l", 8.0, 3.0, heading=1.0, posture="supine"))
    scene, p = world(casualties=people, obstacles=(crate,)), pose()
    frame = SimLidar(scene, seed=11).scan(p, 0.0)
    owner = fit.own_owner(scene, p, 11, 0.0, frame)
    xyz = np.asarray(frame.xyz).reshape(-1, 3) @ p[:3, :3].T + p[:3, 3]
    returned = np.asarray(frame.range_m).reshape(-1) > 0
    for k, (c, reach_m, least) in enumerate(zip(people, (0.6, 1.3), (500, 60))):
        near = returned & (np.hypot(xyz[:, 0] - c.x, xyz[:, 1] - c.y) < reach_m) & (xyz[:, 2] > 0.05)
        assert np.count_nonzero(near) > least
        assert np.mean(owner[near] == k) > 0.99
    above = np.flatnonzero(returned & (xyz[:, 2] > 0.05) & (np.hypot(xyz[:, 0] - 5.0, xyz[:, 1] + 1.0) < 0.6))
    on_crate = above[[crate.contains(float(x), float(y), margin=0.02) for x, y in xyz[above, :2]]]
    assert on_crate.size > 50 and np.all(owner[on_crate] == -1)
    pieces, _ = fit._pieces(fit._detector(), frame)
    labels = {}
    for c in pieces:
        centre = xyz[c.pixels, :2].mean(axis=0)
        for name, xy in (("standing", (5.0, 0.0)), ("crate", (5.0, -1.0))):
            if np.hypot(*(centre - xy)) < 0.3:
                labels.setdefault(name, set()).add(fit.piece_label(owner, len(people), c.pixels))
    assert labels == {"standing": {1}, "crate": {0}}
