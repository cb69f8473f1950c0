"""Set C's generator (``bench.lidar_c``): known ranges, truth that lands on its person, and the frozen check.

Set C is a LiDAR generator written apart from the project's renderers, so the detector can be measured on
scenes it was never fitted on; these tests pin the geometry that makes its figures mean anything.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.lidar_c import people as bodies
from bench.lidar_c import scenes as scene_mod
from bench.lidar_c.frozen import MANIFEST, FrozenScene, FrozenSetDrift, checksum, read_manifest
from bench.lidar_c.scenes import SceneSpec, build_scene
from bench.lidar_c.sensor import Ground, SensorSpec, render, sensor_pose
from bench.lidar_c.shapes import Primitive, intersect_local

EYE = np.eye(3)


def _sensor(beams: int, columns: int, fov: float, gradient: float, mount: float = 1.0) -> SensorSpec:
    return SensorSpec(beams=beams, columns=columns, fov_deg=fov, top_deg=fov / 2, gradient=gradient, mount_m=mount, roll_deg=0.0,
                      pitch_deg=0.0, range_10pct_m=80.0, max_range_m=120.0, noise_m=0.0, noise_per_m=0.0, mixed_fraction=0.0)


@settings(max_examples=12, deadline=None)
@given(d=st.floats(1.5, 30.0), beams=st.sampled_from([32, 64, 128]), fov=st.floats(22.0, 90.0), gradient=st.sampled_from([1.0, 1.7]))
def test_flat_wall_renders_its_distance_on_every_beam_that_hits_it(d: float, beams: int, fov: float, gradient: float) -> None:
    spec = _sensor(beams, 512, fov, gradient)
    wall = Primitive("box", np.array([d + 0.1, 0.0, 0.0]), EYE, np.array([0.1, 3.0, 1.5]), 0.5, 0)
    out = render(spec, np.eye(4), None, [wall], night=True, rng=np.random.default_rng(0), ideal=True)
    dirs = spec.directions()
    # which rays must hit the face x = d, |y| <= 3, |z| <= 1.5 (forward rays only)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = d / dirs[..., 0]
    must = (dirs[..., 0] > 0) & (np.abs(t * dirs[..., 1]) <= 2.99) & (np.abs(t * dirs[..., 2]) <= 1.49)
    assert must.any()
    hits = out.owner == 0
    assert np.all(hits[must])
    x = out.frame.xyz[..., 0][hits]
    assert np.max(np.abs(x - d)) < 0.01
    assert np.max(np.abs(out.frame.range_m[hits] - t[hits])) < 0.01


@settings(max_examples=20, deadline=None)
@given(kind=st.sampled_from(["ellipsoid", "box", "cylinder"]), d=st.floats(2.0, 40.0), a=st.floats(0.1, 1.0), h=st.floats(0.1, 1.0))
def test_a_ray_at_the_centre_stops_at_the_near_surface(kind: str, d: float, a: float, h: float) -> None:
    """Along -y of a solid at distance d, the hit is at d - (its extent along y), whatever the kind."""
    size = np.array([a, a, h])
    t, n = intersect_local(kind, size, np.array([0.0, -d, 0.0]), np.array([[0.0, 1.0, 0.0]]))
    assert t[0] == pytest.approx(d - a, abs=1e-9)
    assert abs(n[0, 1]) > 0 and n[0, 1] < 0


@pytest.mark.parametrize("posture", bodies.POSTURES)
def test_pelvis_truth_projects_onto_returns_of_that_person(posture: str) -> None:
    spec = _sensor(128, 1024, 60.0, 1.0, mount=1.2)
    ground = Ground(0.0, 0.0, 0.0, 0.2, "dirt")
    rng = np.random.default_rng(3)
    parts, pelvis = bodies.body_primitives(posture, 1.75, 1.0, bodies.random_outfit(rng), 0, rng)
    pose = sensor_pose(spec, ground, 0.0, 0.0, 0.4)
    heading = 1.0
    placed, pelvis = bodies.place(parts, pelvis, 5.0, 2.0, heading, 0.0)
    out = render(spec, pose, ground, placed, night=False, rng=rng, ideal=True)
    ps = np.linalg.inv(pose)[:3, :3] @ pelvis + np.linalg.inv(pose)[:3, 3]
    el, az = math.atan2(ps[2], math.hypot(ps[0], ps[1])), math.atan2(ps[1], ps[0])
    row = int(np.argmin(np.abs(spec.elevations() - el)))
    col = int(np.argmin(np.abs(np.angle(np.exp(1j * (spec.azimuths() - az))))))
    patch = out.owner[max(row - 1, 0): row + 2, col - 1: col + 2]
    assert (patch == 0).any(), f"{posture}: the pelvis projects onto {patch.tolist()}"
    rr = out.frame.range_m[max(row - 1, 0): row + 2, col - 1: col + 2][patch == 0]
    # the ray toward the pelvis stops on that body's near surface: in front of the pelvis, and not by more
    # than a lying body's length along a grazing ray
    assert np.all(rr < np.linalg.norm(ps) + 0.05) and np.all(rr > np.linalg.norm(ps) - 0.8)
    assert (out.owner == 0).sum() >= 100


def test_the_manifest_check_refuses_a_drifted_scene(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = SceneSpec(seed=11, night=False)
    frozen = FrozenScene(spec, checksum(build_scene(spec).frame.range_m))
    frozen.scene()  # unchanged: accepted
    drawn = scene_mod.random_sensor

    def higher(rng):
        s = drawn(rng)
        return SensorSpec(**{**s.__dict__, "mount_m": s.mount_m + 0.01})

    monkeypatch.setattr(scene_mod, "random_sensor", higher)
    with pytest.raises(FrozenSetDrift, match="seed 11"):
        frozen.scene()


def test_a_frozen_scene_re_renders_to_its_checksum() -> None:
    """Version 1 still renders set C: the scene with the fewest pixels (the cheapest to check) to its checksum."""
    entries = read_manifest(MANIFEST)["C"].entries
    assert len(entries) == 120 and sum(e.spec.night for e in entries) == 60
    assert {e.spec.version for e in entries} == {1}
    data = json.loads(MANIFEST.read_text())["sets"][0]["scenes"]
    i = min(range(120), key=lambda k: data[k]["sensor"]["beams"] * data[k]["sensor"]["columns"])
    scene = entries[i].scene()
    assert checksum(scene.frame.range_m) == entries[i].checksum


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match="seed"):
        build_scene(SceneSpec(seed=-1, night=False))
    with pytest.raises(ValueError, match="posture"):
        bodies.body_primitives("floating", 1.7, 1.0, bodies.random_outfit(np.random.default_rng(0)), 0, np.random.default_rng(0))
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import detection_eval_c

    with pytest.raises(SystemExit) as exc:
        detection_eval_c.main(["--detector-trees", "/nonexistent/body_trees.json"])
    assert exc.value.code == 2
