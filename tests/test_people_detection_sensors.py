"""People detection on scans it was not tuned on: sloping ground, a coarse 32-beam sensor mounted high,
and person-sized look-alikes lying on the ground.

Scenes are hand-made layouts of ``hardware.sim.ood_lidar`` rendered by sensors of ``BeamModel``'s other
settings; truth is the pelvis centre, errors are horizontal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.sim.ood_lidar.beams import BeamModel
from hardware.sim.ood_lidar.clutter import Clutter
from hardware.sim.ood_lidar.people import make_person
from hardware.sim.ood_lidar.primitives import Cylinder, Ellipsoid, Plane, frame_from_axis, yaw_rotation
from hardware.sim.ood_lidar.scenes import GROUND_OWNER, _ground_z, layout_of, render_layout
from hardware.sim.ood_lidar.variety import VariedSpec, varied_layout
from skills.navigation.people_detection import ClassicalPeopleDetector

DETECTOR = ClassicalPeopleDetector()
FOUND_M = 0.3


def _nearest(found, xy) -> float:
    return min((math.hypot(d.position_world[0] - xy[0], d.position_world[1] - xy[1]) for d in found), default=math.inf)


def _sloped(slope_deg: float, people_at: list[tuple[str, float, float]], sensor_height_m: float, model: BeamModel, seed: int):
    """People (posture, x, y) on ground rising at ``slope_deg`` along +x, seen by ``model`` from ``sensor_height_m``."""
    a = math.radians(slope_deg)
    ground = Plane(centre=np.zeros(3), rotation=frame_from_axis(np.array([-math.sin(a), 0.0, math.cos(a)])), material="soil",
                   owner=GROUND_OWNER, reflectivity=16.0)
    rng = np.random.default_rng(seed)
    people = tuple(make_person(rng, posture, np.array([x, y]), rng.uniform(-math.pi, math.pi), k, _ground_z(ground, x, y))
                   for k, (posture, x, y) in enumerate(people_at))
    layout = layout_of(people, (), sensor_height_m=sensor_height_m, seed=seed)
    from dataclasses import replace
    return render_layout(replace(layout, ground=ground), model), people


def test_person_on_a_ten_degree_slope_is_found_within_0_3_m() -> None:
    scene, people = _sloped(10.0, [("standing", 8.0, 1.0), ("lying", 6.0, -3.0)], 0.8, BeamModel(), seed=3)
    found = list(DETECTOR.detect(scene.frame))
    for p in people:
        assert _nearest(found, p.pelvis) <= FOUND_M, (p.posture, [d.position_world for d in found])
    assert len(found) == len(people)


def test_a_32_beam_sensor_mounted_at_1_5_m_finds_a_standing_and_a_lying_person() -> None:
    coarse = BeamModel(rows=32, columns=1024, el_centre_deg=0.0, el_half_deg=45.0, gradient=0.0)
    scene, people = _sloped(0.0, [("standing", 9.0, 0.0), ("lying", -6.0, 1.0)], 1.5, coarse, seed=7)
    found = list(DETECTOR.detect(scene.frame))
    for p in people:
        assert _nearest(found, p.pelvis) <= FOUND_M, (p.posture, [d.position_world for d in found])
    assert len(found) == len(people)


def _lying_lookalikes() -> list[Clutter]:
    """A canvas duffel and a plastic drum on its side, each the length of a lying body."""
    duffel = Ellipsoid(centre=np.array([5.0, 2.0, 0.2]), rotation=yaw_rotation(0.4), material="canvas", owner=0, reflectivity=34.0,
                       radii=np.array([0.85, 0.24, 0.2]))
    axis = np.array([math.cos(2.0), math.sin(2.0), 0.0])
    drum = Cylinder(centre=np.array([6.0, -2.5, 0.3]) - axis * 0.85, rotation=frame_from_axis(axis), material="plastic", owner=1,
                    reflectivity=58.0, height=1.7, radius=0.3)
    return [Clutter(shapes=(duffel,), family="bag", kind="duffel", position=np.array([5.0, 2.0, 0.0]), owner=0),
            Clutter(shapes=(drum,), family="barrel", kind="plastic_on_side", position=np.array([6.0, -2.5, 0.0]), owner=1)]


def test_a_bag_and_a_drum_the_size_of_a_lying_body_are_not_reported() -> None:
    clutter = _lying_lookalikes()
    for night in (False, True):
        scene = render_layout(layout_of((), tuple(clutter), sensor_height_m=0.7, night=night, seed=11), BeamModel())
        found = list(DETECTOR.detect(scene.frame))
        for c in clutter:
            assert _nearest(found, c.position) > 1.0, (c.kind, night, [d.position_world for d in found])


def test_varied_layouts_are_a_pure_function_of_the_seed() -> None:
    (a, ma), (b, mb), (c, mc) = (varied_layout(VariedSpec(s, True)) for s in (920_001, 920_001, 920_002))
    assert ma == mb and np.array_equal(a.sensor_to_world, b.sensor_to_world)
    assert [p.pelvis.tolist() for p in a.people] == [p.pelvis.tolist() for p in b.people]
    assert ma != mc


def test_a_classifier_for_other_features_is_refused_by_name() -> None:
    from skills.navigation.body_classifier import BoostedTrees
    stump = BoostedTrees(features=("a",), feature=np.array([[-1]]), threshold=np.zeros((1, 1)), missing_left=np.zeros((1, 1), bool),
                         left=np.zeros((1, 1), np.int64), right=np.zeros((1, 1), np.int64), value=np.zeros((1, 1)), bias=0.0, depth=1)
    with pytest.raises(ValueError, match="refit"):
        ClassicalPeopleDetector(classifier=stump)


def _lying_slab(rows_spanned: int, range_m: float = 10.0, top_m: float = 0.2, row_step: float = 0.01):
    """A lying piece's returns: ``rows_spanned`` beams, 20 columns, heights up to ``top_m``."""
    from skills.navigation.body_shape import shape_features
    rows = np.repeat(np.arange(50, 50 + rows_spanned), 20)
    cols = np.tile(np.arange(300, 320), rows_spanned)
    along = (cols - 300) * 0.08
    height = top_m - (rows - 50) * (top_m / max(rows_spanned, 1)) - 0.01 * np.sin(along * 3.0) ** 2
    ground = np.column_stack([np.full(rows.size, range_m) + 0.02 * (rows - 50), along - 0.8, height])
    return shape_features(ground, rows, cols, np.full(rows.size, 30.0), range_m, False, 0.0061,
                          np.full(rows.size, range_m), row_step_rad=row_step), float(height.max())


def test_top_is_the_midpoint_between_the_highest_return_and_the_beam_above() -> None:
    f, highest = _lying_slab(3, range_m=10.0, row_step=0.01)
    assert f.top == pytest.approx(highest + 0.5 * 10.0 * 0.01, abs=1e-9)
    assert f.beam_gap == pytest.approx(0.1, abs=1e-9)


def test_under_four_beams_the_top_shape_is_unmeasured_and_from_four_it_is_measured() -> None:
    from skills.navigation.body_shape import FEATURES
    coarse, _ = _lying_slab(3)
    fine, _ = _lying_slab(4)
    at = [FEATURES.index("flat_top"), FEATURES.index("top_relief")]
    assert {"flat_top", "top_relief"} <= coarse.unmeasured and np.all(np.isnan(coarse.vector()[at]))
    assert not {"flat_top", "top_relief"} & fine.unmeasured
    assert not np.isnan(fine.vector()[FEATURES.index("top")]) and not np.isnan(coarse.vector()[FEATURES.index("top")])


def test_a_varied_training_draw_places_people_in_its_own_range() -> None:
    layout, _ = varied_layout(VariedSpec(920_003, False, person_range_m=(16.0, 18.0)))
    centre = layout.sensor_to_world[:2, 3]
    ranges = [float(np.hypot(*(p.pelvis[:2] - centre))) for p in layout.people]
    assert ranges and all(16.0 <= r <= 18.0 for r in ranges), ranges


def test_a_body_whose_legs_are_below_a_narrow_field_of_view_is_still_found() -> None:
    # 24 degrees of field from 1.4 m: the lowest beam passes 0.55 m above the ground at 4 m, so the body's lowest
    # return is at its knees; the ground under it is not seen, and is not asked for
    narrow = BeamModel(rows=64, columns=1024, el_centre_deg=0.0, el_half_deg=12.0, gradient=0.0)
    scene, people = _sloped(0.0, [("standing", 4.0, 0.5), ("standing", -3.0, -2.5)], 1.4, narrow, seed=5)
    lowest = scene.frame.range_m.shape[0] - 1
    for k in range(len(people)):
        assert np.any(scene.owner[lowest] == k)  # each body is cut by the bottom of the field of view
    found = list(DETECTOR.detect(scene.frame))
    for p in people:
        assert _nearest(found, p.pelvis) <= FOUND_M, (p.posture, [d.position_world for d in found])
    assert len(found) == len(people)
