"""People detection on the out-of-family generator: known answers with look-alikes, and the generator itself.

Scenes come from ``hardware.sim.ood_lidar`` (its own ray caster, beams, bodies and clutter), not from the
renderer the detector was first developed on. Truth is the pelvis centre; errors are horizontal.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.sim.ood_lidar.clutter import make_clutter
from hardware.sim.ood_lidar.frozen import FrozenSetDrift, freeze, range_checksum, read_manifest, write_manifest
from hardware.sim.ood_lidar.people import make_person
from hardware.sim.ood_lidar.primitives import Box, Capsule, Cylinder, Ellipsoid, frame_from_axis
from hardware.sim.ood_lidar.scenes import SceneSpec, layout_of, render_layout, render_scene, sample_scene
from skills.navigation.people_detection import ClassicalPeopleDetector

from bench import detection_fit as fit

DETECTOR = ClassicalPeopleDetector()


def _beside(person, obstacle, gap: float, angle: float):
    """Move ``obstacle`` so its surface is ``gap`` from the person's along direction ``angle``."""
    from hardware.sim.ood_lidar.scenes import _moved
    u = np.array([math.cos(angle), math.sin(angle), 0.0])
    reach_p = person.support(u) - float(person.pelvis @ u)
    reach_o = obstacle.support(-u) - float(obstacle.position @ -u)
    from hardware.sim.ood_lidar.primitives import Plane
    flat = Plane(centre=np.zeros(3), rotation=np.eye(3), material="soil", owner=-1)
    return _moved(obstacle, person.pelvis[:2] + u[:2] * (reach_p + gap + reach_o), flat)


def _horizontal(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


@pytest.mark.parametrize("posture,seed,night,gap,side", [
    ("sitting", 3, False, 0.3, math.pi / 2), ("standing", 11, True, 0.3, math.pi / 2), ("lying", 5, False, 0.25, math.pi / 2),
    ("lying", 5, False, 0.1, math.pi / 2), ("standing", 11, False, 0.3, 0.6)],
    ids=["sitting-beside", "standing-beside-night", "lying-beside", "lying-0.1m-one-object", "standing-behind"])
def test_person_near_a_barrel_is_found_and_the_barrel_is_not(posture: str, seed: int, night: bool, gap: float, side: float) -> None:
    """A person ``gap`` from a barrel (beside, or behind and to one side, as seen from the sensor): one
    detection within 0.3 m of the pelvis, none nearer the barrel than the person. At 0.1 m the two are one
    object and only its parts tell them apart."""
    rng = np.random.default_rng(seed)
    person = make_person(rng, posture, np.array([6.0, 1.0]), heading=0.7, owner=0)
    barrel = make_clutter(np.random.default_rng(seed + 100), "barrel", np.zeros(2), owner=1)
    barrel = _beside(person, barrel, gap, math.atan2(1.0, 6.0) + side)
    scene = render_layout(layout_of((person,), (barrel,), night=night, seed=seed))
    found = list(DETECTOR.detect(scene.frame))
    assert len(found) == 1, [(d.position_world, d.posture) for d in found]
    assert _horizontal(found[0].position_world, person.pelvis) < 0.3
    assert _horizontal(found[0].position_world, person.pelvis) < _horizontal(found[0].position_world, barrel.position)


@pytest.mark.parametrize("family,seed", [("barrel", 1), ("bag", 2), ("post", 3), ("box", 4)])
def test_look_alike_alone_is_not_a_person(family: str, seed: int) -> None:
    """Person-sized things on their own, 5 m away, day: no detection."""
    things = tuple(make_clutter(np.random.default_rng(seed * 10 + k), family, np.array([5.0 * math.cos(a), 5.0 * math.sin(a)]), owner=k)
                   for k, a in enumerate((0.3, 2.1, 4.0)))
    scene = render_layout(layout_of((), things, seed=seed))
    found = list(DETECTOR.detect(scene.frame))
    assert found == [], [(d.position_world, d.posture, d.diagnostics.get("log_odds")) for d in found]


def test_scene_is_a_pure_function_of_its_spec() -> None:
    a, b = render_scene(SceneSpec(seed=42, night=True)), render_scene(SceneSpec(seed=42, night=True))
    assert range_checksum(a.frame.range_m) == range_checksum(b.frame.range_m)
    assert np.array_equal(a.frame.reflectivity, b.frame.reflectivity)
    c = render_scene(SceneSpec(seed=43, night=True))
    assert range_checksum(c.frame.range_m) != range_checksum(a.frame.range_m)
    # every person of a scene is 2-15 m from the sensor and its pixels are its own
    for k, p in enumerate(a.people):
        assert 2.0 <= p.range_m <= 15.0 + 1e-9
        assert p.pixels == int(np.sum(a.owner == k))


def test_a_drifted_frozen_set_is_refused_naming_the_scene(tmp_path) -> None:
    specs = [SceneSpec(seed=7, night=False)]
    path = tmp_path / "sets.json"
    write_manifest(path, [freeze("T", "test", specs)])
    assert len(list(read_manifest(path)["T"].scenes())) == 1  # as frozen: accepted
    doc = json.loads(path.read_text())
    doc["sets"]["T"]["scenes"][0]["range_sha256"] = "0" * 64
    path.write_text(json.dumps(doc))
    with pytest.raises(FrozenSetDrift, match="seed 7"):
        list(read_manifest(path)["T"].scenes())
    path.write_text("{not json")
    with pytest.raises(FrozenSetDrift, match="not JSON"):
        read_manifest(path)


def test_committed_frozen_sets_still_render_as_frozen() -> None:
    """The first scene of each committed set re-renders to its checksum (a changed generator is caught)."""
    from pathlib import Path
    manifest = read_manifest(Path(__file__).resolve().parents[1] / "bench" / "data" / "detection_ood_sets.json")
    for name in ("A", "B"):
        s = manifest[name]
        assert len(s.specs) == 80
        assert range_checksum(render_scene(s.specs[0]).frame.range_m) == s.checksums[0]


@pytest.mark.parametrize("heights", [(0.45, 1.1), (1.1, 2.0), (1.9, 1.9)])
def test_sensor_is_mounted_within_the_spec_s_heights(heights: tuple[float, float]) -> None:
    """The sensor's height above the origin's ground is drawn from ``sensor_height_m`` (within 1 mm), and the
    spec survives its manifest form; the default range leaves the form (and frozen manifests) unchanged."""
    for seed in range(6):
        spec = SceneSpec(seed=seed, night=False, sensor_height_m=heights)
        z = float(sample_scene(spec).sensor_to_world[2, 3])
        assert heights[0] - 1e-3 <= z <= heights[1] + 1e-3
        assert SceneSpec.from_json(spec.to_json()) == spec
    assert ("sensor_height_m" in SceneSpec(seed=0, night=False, sensor_height_m=heights).to_json()) == (heights != (0.45, 1.1))
    with pytest.raises(ValueError, match="sensor_height_m"):
        SceneSpec(seed=0, night=False, sensor_height_m=(2.0, 1.0))



def test_the_fit_draws_no_frozen_scene_and_refuses_one() -> None:
    """The training draw shares no seed with frozen set A or B (and reaches a 2 m mount); a frozen seed is refused."""
    specs = fit.training_specs()
    fit.refuse_frozen_seeds(specs)  # accepted
    assert len(specs) == fit.TRAIN_SCENES and sum(s.sensor_height_m[1] >= 2.0 for s in specs) == fit.TRAIN_HIGH
    for seed, name in ((100004, "A"), (200079, "B")):
        with pytest.raises(SystemExit, match=f"frozen set {name}"):
            fit.refuse_frozen_seeds(specs + [SceneSpec(seed=seed, night=False)])


_SHAPES = st.sampled_from(["ellipsoid", "capsule", "cylinder", "box"])


def _shape(kind: str, axis: np.ndarray, size: float):
    rot = frame_from_axis(axis, 0.4)
    c = np.array([3.0, 0.5, 0.2])
    if kind == "ellipsoid":
        return Ellipsoid(centre=c, rotation=rot, material="wood", owner=0, radii=np.array([size, 0.6 * size, 0.3 * size]))
    if kind == "capsule":
        return Capsule(centre=c, rotation=rot, material="wood", owner=0, length=2 * size, radius=0.3 * size)
    if kind == "cylinder":
        return Cylinder(centre=c, rotation=rot, material="wood", owner=0, height=2 * size, radius=0.4 * size)
    return Box(centre=c, rotation=rot, material="wood", owner=0, half=np.array([size, 0.5 * size, 0.25 * size]))


def _inside(shape, p: np.ndarray) -> float:
    """Signed-ish distance test: <= 0 on or inside the shape (local frame)."""
    q = shape.rotation.T @ (p - shape.centre)
    if isinstance(shape, Ellipsoid):
        return float(np.linalg.norm(q / shape.radii) - 1.0)
    if isinstance(shape, Capsule):
        z = np.clip(q[2], 0.0, shape.length)
        return float(np.linalg.norm(q - np.array([0, 0, z])) - shape.radius)
    if isinstance(shape, Cylinder):
        return float(max(math.hypot(q[0], q[1]) - shape.radius, -q[2], q[2] - shape.height))
    return float(np.max(np.abs(q) - shape.half))


@settings(max_examples=60, deadline=None)
@given(kind=_SHAPES, ax=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.2, 1)), size=st.floats(0.1, 0.8),
       target=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)))
def test_ray_hits_lie_on_the_surface_with_outward_normals(kind, ax, size, target) -> None:
    """A ray from the sensor towards the shape: the first hit is on the surface (within 1 mm), the normal is
    a unit vector facing the ray, and the segment before the hit is outside the shape."""
    shape = _shape(kind, np.array(ax), size)
    origin = np.zeros(3)
    d = (shape.bound()[0] + np.array(target) * size) - origin
    d = (d / np.linalg.norm(d))[None]
    t, n = shape.intersect(origin, d)
    if not np.isfinite(t[0]):
        return
    p = origin + t[0] * d[0]
    assert abs(_inside(shape, p)) < 1e-3
    assert abs(np.linalg.norm(n[0]) - 1.0) < 1e-6 and float(n[0] @ d[0]) < 1e-9
    for frac in (0.25, 0.5, 0.9):
        assert _inside(shape, origin + frac * t[0] * d[0]) > -1e-6
