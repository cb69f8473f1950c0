"""Known answers for the body classifier: a person beside a box, person-sized look-alikes, the tree model itself.

Scenes are hand-made layouts of the out-of-family generator (``hardware.sim.ood_lidar``): a level sensor
0.7 m up at the origin facing +x, flat soil. Truth is the pelvis centre; errors are horizontal.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hardware.sim.ood_lidar.clutter import Clutter
from hardware.sim.ood_lidar.people import make_person
from hardware.sim.ood_lidar.primitives import Box, Cylinder, Ellipsoid, Plane, frame_from_axis, yaw_rotation
from hardware.sim.ood_lidar.scenes import _moved, layout_of, render_layout
from skills.navigation.body_classifier import BoostedTrees
from skills.navigation.people_detection import ClassicalPeopleDetector

DETECTOR = ClassicalPeopleDetector()
FLAT = Plane(centre=np.zeros(3), rotation=np.eye(3), material="soil", owner=-1)


def _horizontal(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _box(owner: int, size: tuple[float, float, float], material: str = "cardboard", reflectivity: float = 60.0) -> Clutter:
    half = np.array(size) / 2
    shape = Box(centre=np.array([0.0, 0.0, half[2]]), rotation=yaw_rotation(0.3), material=material, owner=owner,
                reflectivity=reflectivity, half=half)
    return Clutter(shapes=(shape,), family="box", kind=f"{material}_x1", position=np.zeros(3), owner=owner)


def _beside(person, obstacle: Clutter, gap: float, angle: float) -> Clutter:
    """``obstacle`` moved so its surface is ``gap`` from the person's along direction ``angle`` (world)."""
    u = np.array([math.cos(angle), math.sin(angle), 0.0])
    reach_p = person.support(u) - float(person.pelvis @ u)
    reach_o = obstacle.support(-u) - float(obstacle.position @ -u)
    return _moved(obstacle, person.pelvis[:2] + u[:2] * (reach_p + gap + reach_o), FLAT)


@pytest.mark.parametrize("posture,seed,night", [("standing", 21, False), ("sitting", 22, True), ("lying", 23, False)])
def test_person_beside_a_box_at_0_4_m_is_found_and_the_box_is_not(posture: str, seed: int, night: bool) -> None:
    """A person 7 m out with a 0.8 x 0.6 x 0.9 m crate 0.4 m to one side (across the line of sight): one
    detection, within 0.3 m of the pelvis and nearer the person than the box."""
    rng = np.random.default_rng(seed)
    person = make_person(rng, posture, np.array([7.0, -1.0]), heading=1.1, owner=0)
    box = _beside(person, _box(1, (0.8, 0.6, 0.9)), 0.4, math.atan2(-1.0, 7.0) + math.pi / 2)
    scene = render_layout(layout_of((person,), (box,), night=night, seed=seed))
    found = list(DETECTOR.detect(scene.frame))
    assert len(found) == 1, [(d.position_world, d.posture, d.diagnostics.get("log_odds")) for d in found]
    assert _horizontal(found[0].position_world, person.pelvis) < 0.3
    assert _horizontal(found[0].position_world, person.pelvis) < _horizontal(found[0].position_world, box.position)


def _duffel(owner: int, x: float, y: float) -> Clutter:
    """A 1.0 m canvas duffel bag lying on the ground: the size of a curled or lying body."""
    shape = Ellipsoid(centre=np.array([x, y, 0.2]), rotation=yaw_rotation(0.8), material="canvas", owner=owner, reflectivity=35.0,
                      radii=np.array([0.5, 0.24, 0.2]))
    return Clutter(shapes=(shape,), family="bag", kind="duffel", position=np.array([x, y, 0.0]), owner=owner)


def _barrels(owner: int, x: float, y: float, count: int, material: str) -> Clutter:
    """``count`` upright 0.9 m barrels side by side: a seated or standing person's size."""
    shapes = tuple(Cylinder(centre=np.array([x + 0.62 * k * math.sin(0.4), y + 0.62 * k * math.cos(0.4), 0.0]), rotation=np.eye(3),
                            material=material, owner=owner, reflectivity=30.0, height=0.9, radius=0.3) for k in range(count))
    return Clutter(shapes=shapes, family="barrel", kind=f"{material}_x{count}", position=np.array([x, y, 0.0]), owner=owner)


def _barrel_on_side(owner: int, x: float, y: float) -> Clutter:
    axis = np.array([math.cos(1.2), math.sin(1.2), 0.0])
    shape = Cylinder(centre=np.array([x, y, 0.29]) - axis * 0.45, rotation=frame_from_axis(axis), material="plastic", owner=owner,
                     reflectivity=55.0, height=0.9, radius=0.29)
    return Clutter(shapes=(shape,), family="barrel", kind="plastic_on_side", position=np.array([x, y, 0.0]), owner=owner)


@pytest.mark.parametrize("night", [False, True], ids=["day", "night"])
def test_person_sized_bag_and_barrels_are_not_people(night: bool) -> None:
    """A lying-body-sized duffel, a barrel on its side, one and two upright barrels, 4-9 m away: no detection."""
    things = (_duffel(0, 4.0, 1.5), _barrel_on_side(1, -3.0, 4.0), _barrels(2, -6.0, -3.0, 1, "painted_metal"),
              _barrels(3, 2.0, -8.5, 2, "metal"))
    scene = render_layout(layout_of((), things, night=night, seed=5))
    found = list(DETECTOR.detect(scene.frame))
    assert found == [], [(d.position_world, d.posture, d.diagnostics.get("log_odds")) for d in found]


def _stump(value_left: float, value_right: float, missing_left: bool) -> BoostedTrees:
    """One tree: feature 0 <= 0.5 goes left."""
    return BoostedTrees(features=("a", "b"), feature=np.array([[0, -1, -1]]), threshold=np.array([[0.5, 0.0, 0.0]]),
                        missing_left=np.array([[missing_left, False, False]]), left=np.array([[1, 0, 0]]),
                        right=np.array([[2, 0, 0]]), value=np.array([[0.0, value_left, value_right]]), bias=0.25, depth=2)


def test_boosted_trees_add_the_leaves_they_reach_and_send_missing_values_their_way() -> None:
    model = _stump(-1.0, 2.0, missing_left=True)
    out = model.log_odds(np.array([[0.2, 9.0], [0.5, 0.0], [0.51, 0.0], [np.nan, 0.0]]))
    assert np.allclose(out, [-0.75, -0.75, 2.25, -0.75])
    assert np.allclose(_stump(-1.0, 2.0, missing_left=False).log_odds(np.array([[np.nan, 0.0]])), [2.25])
    two = BoostedTrees.from_json({**model.to_json(), "feature": [[0, -1, -1], [1, -1, -1]], "threshold": [[0.5, 0, 0], [3.0, 0, 0]],
                                  "missing_left": [[1, 0, 0], [0, 0, 0]], "left": [[1, 0, 0], [1, 0, 0]], "right": [[2, 0, 0], [2, 0, 0]],
                                  "value": [[0, -1, 2], [0, 0.5, -0.5]]})
    assert np.allclose(two.log_odds(np.array([[0.9, 1.0], [0.1, 4.0]])), [2.75, -1.25])
    assert BoostedTrees.from_json(json.loads(json.dumps(model.to_json()))).log_odds(np.array([[0.9, 0.0]]))[0] == pytest.approx(2.25)


def test_boosted_trees_refuse_a_wrong_feature_count_and_a_wrong_file(tmp_path) -> None:
    with pytest.raises(ValueError, match="expected 2 features"):
        _stump(0.0, 1.0, True).log_odds(np.zeros((1, 3)))
    bad = tmp_path / "trees.json"
    bad.write_text('{"features": ["a"]}')
    with pytest.raises(ValueError, match="not a model written by bench/detection_fit.py"):
        BoostedTrees.load(bad)
    with pytest.raises(FileNotFoundError, match="detection_fit.py --write"):
        BoostedTrees.load(tmp_path / "none.json")
