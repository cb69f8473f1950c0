"""Generator version 2 (set D) rests people and objects on the terrain; version 1 (set C) stays as frozen.

The oracle here is exact geometry, not the generator's own samples: a solid's lowest height above a plane
z = a + b x + c y is m . centre - (its support along m), m = (-b, -c, 1), in closed form per kind.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.lidar_c import lookalikes, resting
from bench.lidar_c import people as bodies
from bench.lidar_c.frozen import MANIFEST_D, read_manifest
from bench.lidar_c.scenes import _put
from bench.lidar_c.sensor import Ground
from bench.lidar_c.shapes import Primitive

SLOPE = 0.10  # 10 %


def lowest_above(p: Primitive, ground: Ground) -> float:
    """Exact lowest height of a solid above a plane ground (no waves): min over the solid of z - ground(x, y)."""
    m = np.array([-ground.gx, -ground.gy, 1.0])
    u, s = np.asarray(p.rotation).T @ m, np.asarray(p.size, dtype=float)
    if p.kind == "ellipsoid":
        support = float(np.linalg.norm(u * s))
    elif p.kind == "box":
        support = float(np.abs(u) @ s)
    else:
        support = abs(float(u[2])) * s[2] + s[0] * float(np.hypot(u[0], u[1]))
    return float(m @ np.asarray(p.centre)) - support - ground.z0


def slope(az: float) -> Ground:
    return Ground(z0=0.3, gx=SLOPE * np.cos(az), gy=SLOPE * np.sin(az), reflectivity=0.3, material="dirt")


@settings(max_examples=12, deadline=None)
@given(posture=st.sampled_from(bodies.POSTURES), seed=st.integers(0, 50), heading=st.floats(-np.pi, np.pi), az=st.floats(-np.pi, np.pi))
def test_a_body_on_a_10_percent_slope_rests_its_lowest_points_within_5_cm_of_the_terrain(posture: str, seed: int, heading: float,
                                                                                          az: float) -> None:
    """Every solid a body lies, sits, kneels or stands on (lowest point within 3 cm of its own ground) has its
    lowest point within 5 cm of the terrain and none is more than 5 mm under it. A body turned onto the slope
    (lying, sitting, kneeling) has nothing under it; a standing body stays level, so a solid off the ground (a
    raised foot) keeps its lift less what the slope rises from the base to it: a foot raised 3.4 cm and 0.4 m
    uphill of the other goes a few mm under the terrain (set D's frozen generator does not step onto it)."""
    rng = np.random.default_rng(seed)
    local, pelvis = bodies.body_primitives(posture, float(rng.uniform(1.5, 1.95)), 1.0, bodies.random_outfit(rng), 0, rng)
    ground = slope(az)
    placed, pelvis_w = resting.rest_person(local, pelvis, posture, 4.0, -2.0, heading, ground)
    lows = np.array([lowest_above(p, ground) for p in placed])
    base = np.array([p.lowest_z() for p in local]) <= 0.03
    assert base.any()
    assert np.all(np.abs(lows[base]) <= 0.05), f"{posture}: base solids {np.round(lows[base], 3)} m above the terrain"
    base_height = min(ground.height(*p.centre[:2]) for p, b in zip(placed, base) if b)
    for p, lo, low, b in zip(placed, local, lows, base):
        floor = -0.005  # turned onto the slope, nothing of it goes under
        if posture in resting.UPRIGHT_POSTURES and not b:  # level: its lift less the terrain's rise to its edge
            rise = ground.height(*p.centre[:2]) - base_height + SLOPE * float(np.max(p.size))
            floor = min(floor, lo.lowest_z() - rise - 0.005)
        assert low >= floor, f"{posture}: a solid {lo.lowest_z():.3f} m off its own ground sinks to {low:.4f} m"
    assert np.hypot(pelvis_w[0] - 4.0, pelvis_w[1] + 2.0) < 0.1  # the pelvis stays over its spot


def test_a_lying_body_along_a_10_percent_slope_lies_as_it_lies_on_flat_ground() -> None:
    """Supine, lying along the slope: every solid, the head end's and the heel end's too, is as high above the
    terrain as on flat ground, within 1 cm (an untilted body would float its downhill end by 10 % of its
    distance from the pelvis, about 8 cm, and sink the uphill end as much)."""
    rng = np.random.default_rng(4)
    local, pelvis = bodies.body_primitives("supine", 1.8, 1.0, bodies.random_outfit(rng), 0, rng)
    flat = Ground(z0=0.3, gx=0.0, gy=0.0, reflectivity=0.3, material="dirt")
    ground = slope(0.0)  # rising along +x, and the body (heading 0) lies along x
    on_flat, _ = resting.rest_person(local, pelvis, "supine", 0.0, 0.0, 0.0, flat)
    on_slope, _ = resting.rest_person(local, pelvis, "supine", 0.0, 0.0, 0.0, ground)
    xs = np.array([p.centre[0] for p in on_slope])
    assert xs.max() - xs.min() > 1.2  # a body's length along the slope
    want = np.array([lowest_above(p, flat) for p in on_flat])
    got = np.array([lowest_above(p, ground) for p in on_slope])
    assert np.abs(got - want).max() <= 0.01, np.round(got - want, 3)
    assert abs(got.min()) <= 0.005


def test_version_1_floats_a_sleeping_bag_by_the_slope_times_its_reach_and_version_2_lays_it_down() -> None:
    """A known answer for set C's flaw: version 1 stands the bag at the ground height under its middle,
    so the foot section (centre x_f from the middle) sinks by 10 % of x_f uphill; version 2 lays it on."""
    local = lookalikes.sleeping_bag(np.random.default_rng(2), 0)
    ground = slope(0.0)
    v1 = _put(local, ground, 1.0, 0.5, 0.0)
    foot = local[1]
    sx, sz = float(foot.size[0]), float(foot.size[2])  # an upright ellipsoid's lowest point over a slope is off its centre
    assert lowest_above(v1[1], ground) == pytest.approx(-SLOPE * float(foot.centre[0]) - (np.hypot(sz, SLOPE * sx) - sz), abs=1e-9)
    assert abs(lowest_above(v1[1], ground)) > 0.07
    _, v2 = resting.rest_object(local, "sleeping_bag", 1.0, 0.5, 0.0, ground)
    assert all(abs(lowest_above(p, ground)) <= 0.01 for p in v2)


def test_a_wall_down_a_slope_steps_with_it_and_leaves_no_gap_under_it() -> None:
    """A 6 m wall along a 10 % slope: version 1 floats its downhill end by 0.30 m; version 2 makes 1 m steps,
    each reaching below the terrain everywhere under it, each as tall above its own ground as the wall."""
    wall = [Primitive("box", np.array([0.0, 0.0, 1.0]), np.eye(3), np.array([0.1, 3.0, 1.0]), 0.4, 0, "concrete")]
    ground = slope(np.pi / 2)  # rising along +y, the wall's length
    v1 = _put(wall, ground, 0.0, 0.0, 0.0)
    corners = np.array([[x, y] for x in (-0.1, 0.1) for y in (-3.0, 3.0)])
    gaps = v1[0].lowest_z() - ground.height(corners[:, 0], corners[:, 1])
    assert gaps.max() == pytest.approx(0.30, abs=1e-9)
    pieces, placed = resting.rest_object(wall, "wall", 0.0, 0.0, 0.0, ground)
    assert len(placed) == 6
    for p in placed:
        y0, y1 = p.centre[1] - p.size[1], p.centre[1] + p.size[1]
        assert p.lowest_z() <= float(ground.height(0.0, min(y0, y1))) - resting.BURY_M + 1e-9
        top = p.centre[2] + p.size[2]
        assert top - float(ground.height(0.0, p.centre[1])) == pytest.approx(2.0, abs=1e-9)
    err = resting.contact_error(pieces, placed, ground)
    assert err.max() <= -resting.BURY_M + 1e-9


def test_the_cheapest_frozen_d_scene_re_renders_to_its_checksum() -> None:
    entries = read_manifest(MANIFEST_D)["D"].entries
    assert len(entries) == 120 and sum(e.spec.night for e in entries) == 60
    assert {e.spec.version for e in entries} == {2} and min(e.spec.seed for e in entries) == 2_800_000
    data = json.loads(MANIFEST_D.read_text())["sets"][0]["scenes"]
    i = min(range(120), key=lambda k: data[k]["sensor"]["beams"] * data[k]["sensor"]["columns"])
    entries[i].scene()  # raises FrozenSetDrift if version 2 changed


def test_bench_sets_are_named_and_a_frozen_set_is_never_refrozen(capsys: pytest.CaptureFixture[str]) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import detection_eval_c

    with pytest.raises(SystemExit) as exc:
        detection_eval_c.main(["--sets", "C,E"])
    assert exc.value.code == 2 and "--sets" in capsys.readouterr().err
    before = MANIFEST_D.read_bytes()
    assert detection_eval_c.main(["--sets", "D", "--freeze"]) == 2
    assert "never re-frozen" in capsys.readouterr().err
    assert MANIFEST_D.read_bytes() == before
    with pytest.raises(ValueError, match="version"):
        from bench.lidar_c.scenes import SceneSpec, build_scene

        build_scene(SceneSpec(1, False, version=3))
