"""Scenes of people in contact with obstacles of every kind: the near-obstacle draw for people detection.

``scenes.sample_scene`` gives a person a neighbour within 0.5 m in about half the scenes, drawn from six
families, placed beside or behind them at random; the frozen out-of-family sets miss mostly people curled,
lying alongside or sitting against something. Here every person is 0.05-0.5 m from an obstacle drawn from all
the generators' kinds (barrels, boxes, walls, posts, bags, debris, bushes, furniture, fences, containers and
porous plants), placed by contact: standing or sitting with the back to it, lying or curled with the body's
long side along it. ``sight_share`` of the people also get a porous plant on their sight line, 0.3-2.5 m in
front of them. The sensor, ground, slope, mounds and far look-alikes are ``variety``'s for the same seed;
the base scene's own people and any object near the new people or their sight lines are dropped.
A scene is a pure function of (seed, night, sight_share).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hardware.sim.ood_lidar.beams import BeamModel
from hardware.sim.ood_lidar.clutter import Clutter, make_clutter, wall
from hardware.sim.ood_lidar.foliage import make_foliage
from hardware.sim.ood_lidar.people import POSTURES, Person, make_person
from hardware.sim.ood_lidar.scenes import Layout, OodScene, _ground_z, _reach, _seg_dist, render_layout
from hardware.sim.ood_lidar.variety import VariedSpec, _fence, _placed, make_extra, varied_layout

NEAR_KINDS: tuple[str, ...] = ("barrel", "box", "wall", "post", "bag", "debris", "vegetation", "furniture", "fence",
                               "container", "porous")
GAP_M = (0.05, 0.5)


@dataclass(frozen=True)
class NearSpec:
    """One near-obstacle scene: its seed, lighting and the share of people with a plant on their sight line."""

    seed: int
    night: bool
    sight_share: float = 0.4


def _obstacle(rng: np.random.Generator, kind: str, owner: int, face_yaw: float) -> Clutter:
    """An obstacle of ``kind`` about the origin; walls, fences and hedges turned so a face looks along
    ``face_yaw`` (toward the person), everything else at a random yaw."""
    along = face_yaw + np.pi / 2
    if kind == "wall":
        name, shapes = wall(rng, owner, yaw=along)
        half = shapes[0].half
        shapes = [replace(shapes[0], centre=np.array([0.0, 0.0, half[2]]))]
        return _placed("wall", name, shapes, np.zeros(2), owner, 0.0)
    if kind == "porous":
        name, shapes = make_foliage(rng, owner, along)
        return _placed("vegetation", name, shapes, np.zeros(2), owner, 0.0)
    if kind in ("vegetation", "furniture", "fence", "container"):
        if kind == "fence":
            name, shapes = _fence(rng, owner, along)
            return _placed("fence", name, shapes, np.zeros(2), owner, 0.0)
        return make_extra(rng, kind, np.zeros(2), owner, 0.0)
    return make_clutter(rng, kind, np.zeros(2), owner, 0.0)


def _moved_to(obj: Clutter, xy: np.ndarray, ground_z: float) -> Clutter:
    """``obj`` (resting on z = 0 about the origin's column) moved to rest at ``xy`` on ground height ``ground_z``."""
    delta = np.array([xy[0] - obj.position[0], xy[1] - obj.position[1], ground_z])
    return replace(obj, shapes=tuple(replace(s, centre=s.centre + delta) for s in obj.shapes), position=obj.position + delta)


def _owned(obj: Clutter, owner: int) -> Clutter:
    """``obj`` with its id (and its shapes') set to ``owner``: person k owns the returns labelled k."""
    return replace(obj, shapes=tuple(replace(s, owner=owner) for s in obj.shapes), owner=owner)


def near_layout(spec: NearSpec) -> tuple[Layout, BeamModel]:
    """The layout and sensor of one near-obstacle scene (see the module docstring)."""
    base, model = varied_layout(VariedSpec(seed=spec.seed, night=spec.night))
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0x4EA7]))
    ground = base.ground
    sensor_xy = base.sensor_to_world[:2, 3]
    owner = 1000  # obstacles' ids while drawing; renumbered after the people (0, 1, ...) at the end
    people: list[Person] = []
    near: list[Clutter] = []
    neighbours: dict[int, tuple[str, float]] = {}
    for _ in range(int(rng.integers(1, 4))):
        for _try in range(30):
            d, az = rng.uniform(2.5, 14.0), rng.uniform(-np.pi, np.pi)
            xy = sensor_xy + np.array([d * np.cos(az), d * np.sin(az)])
            if any(np.linalg.norm(xy - p.pelvis[:2]) < 4.0 for p in people):
                continue
            posture = str(rng.choice(POSTURES))
            a = az + np.radians(rng.uniform(-100.0, 100.0))  # toward the obstacle: behind or beside, never in front
            u = np.array([np.cos(a), np.sin(a), 0.0])
            if posture in ("standing", "sitting"):
                heading = a + np.pi + np.radians(rng.uniform(-30.0, 30.0))  # back to the obstacle
            else:
                heading = a + np.pi / 2 * rng.choice([-1.0, 1.0]) + np.radians(rng.uniform(-20.0, 20.0))  # long side along it
            person = make_person(rng, posture, xy, float(heading), len(people), _ground_z(ground, *xy))
            kind = str(rng.choice(NEAR_KINDS))
            obj = _obstacle(rng, kind, owner, float(a + np.pi))
            gap = float(rng.uniform(*GAP_M))
            reach_person = person.support(u) - float(person.pelvis @ u)
            reach_obj = obj.support(-u) - float(obj.position @ -u)
            oxy = person.pelvis[:2] + u[:2] * (reach_person + gap + reach_obj)
            obj = _moved_to(obj, oxy, _ground_z(ground, *oxy))
            if np.linalg.norm(oxy - sensor_xy) < _reach(obj, obj.position) + 1.0:
                continue
            if any(np.linalg.norm(oxy - q.pelvis[:2]) < _reach(obj, obj.position) + 1.5 for q in people):
                continue
            neighbours[len(people)] = (f"{obj.family}:{obj.kind}", gap)
            people.append(person)
            near.append(obj)
            owner += 1
            break
    sight: list[Clutter] = []
    for p in people:
        if rng.uniform() >= spec.sight_share:
            continue
        to_sensor = sensor_xy - p.pelvis[:2]
        dist = float(np.linalg.norm(to_sensor))
        s = float(rng.uniform(0.3, min(2.5, dist - 1.2)))
        xy = p.pelvis[:2] + to_sensor / dist * (_reach(p, p.pelvis) + s)
        xy = xy + np.array([-to_sensor[1], to_sensor[0]]) / dist * rng.uniform(-0.4, 0.4)
        name, shapes = make_foliage(rng, owner, float(rng.uniform(-np.pi, np.pi)))
        sight.append(_placed("vegetation", name, shapes, xy, owner, _ground_z(ground, *xy)))
        owner += 1
    reach_p = [_reach(p, p.pelvis) for p in people]

    def clear(c: Clutter) -> bool:
        r_obj = _reach(c, c.position)
        for k, p in enumerate(people):
            dist, t = _seg_dist(c.position[:2], sensor_xy, p.pelvis[:2])
            if (dist < r_obj + reach_p[k] * 0.5 + 0.3 and t < 0.999) or np.linalg.norm(c.position[:2] - p.pelvis[:2]) < r_obj + reach_p[k] + 1.5:
                return False
        return True

    far = [c for c in base.clutter if clear(c)]
    pebbles = tuple(m for m in base.pebbles
                    if all(np.linalg.norm(m.centre[:2] - p.pelvis[:2]) > float(np.max(m.radii[:2])) + reach_p[k] + 0.3
                           for k, p in enumerate(people)))
    clutter = tuple(_owned(c, len(people) + j) for j, c in enumerate(near + sight + far))
    layout = replace(base, people=tuple(people), clutter=clutter, pebbles=pebbles, neighbours=neighbours)
    return layout, model


def render_near(spec: NearSpec) -> OodScene:
    """Ray-cast one near-obstacle scene: frame and truth, as ``render_scene`` gives them."""
    layout, model = near_layout(spec)
    return render_layout(layout, model)
