"""More views where a limb is unsure: the simulated mission walks to extra viewpoints within
``windows.extra_view_s``, decides again on every frame, and the record says what changed."""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import pytest

from backends.sim import Scenario, run_mission
from hardware.frames import CameraFrame
from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from hardware.sim.robot import RobotConfig
from hardware.sim.world import Casualty, Site, World
from mission.behaviours.extra_views import limb_viewpoints
from mission.mission_config import MissionParams
from skills.outcome import SkillOutcome

LIMB_NAMES = ("left_arm", "right_arm", "left_leg", "right_leg")


class SureOnlyWithMoreFrames:
    """A scripted multi-view skill: the left leg is not testable on the window's frames, normal once more
    frames come (the mission is what is under test here, not the amputation pipeline)."""

    window = "multiview"

    def __init__(self) -> None:
        self.frames: list[int] = []

    def analyse(self, frames: Sequence[CameraFrame]) -> SkillOutcome:
        first = not self.frames
        self.frames.append(len(frames))
        limbs = {limb: "normal" for limb in LIMB_NAMES}
        fields = {"trauma_upper_ext": 0}
        reasons = {}
        if first:
            limbs["left_leg"] = "not_testable"
            reasons["trauma_lower_ext"] = "not testable: left_leg"
        else:
            fields["trauma_lower_ext"] = 0
        return SkillOutcome(fields=fields, confidence=1.0, reasons=reasons,
                            diagnostics={"limbs": limbs, "skeleton": [None] * 17})


def _scenario(extra_view_s: float) -> Scenario:
    world = World(site=Site(0, 0, 24, 20), origin=GeoOrigin(39.0, -77.0), obstacles=(),
                  casualties=(Casualty("A", 10.0, 8.0, heading=0.3, tag_id=7),))
    params = MissionParams(time_budget_s=600.0)
    params = replace(params, windows=replace(params.windows, extra_view_s=extra_view_s, face_s=1.0, chest_s=1.0))
    return Scenario(name="test", path="<test>", seed=5, world=world, robot=RobotConfig(start=SE2(2.0, 2.0, 0.0)),
                    mission=params)


def test_an_unsure_limb_gets_extra_views_within_the_bound_and_the_record_says_what_changed() -> None:
    skill = SureOnlyWithMoreFrames()
    result = run_mission(_scenario(12.0), skills={"multiview": skill})
    assert len(skill.frames) == 2 and skill.frames[1] > skill.frames[0]  # decided again on more frames
    window = result.casualties[0]["windows"]["multiview"]
    extra = window["diagnostics"]["extra_views"]
    assert extra["limbs"] == ["left_leg"] and extra["changed"] == {"left_leg": "not_testable -> normal"}
    assert extra["frames_added"] == skill.frames[1] - skill.frames[0] > 0
    assert 0.0 < extra["seconds"] <= 12.0 + 0.1  # bounded by extra_view_s (one tick of slack)
    assert extra["viewpoints"]["reached"] >= 1
    assert result.reports[0]["trauma_lower_ext"] == 0  # the second decision is what is reported


def test_without_extra_time_or_with_every_limb_decided_there_are_no_extra_views() -> None:
    skill = SureOnlyWithMoreFrames()
    result = run_mission(_scenario(0.0), skills={"multiview": skill})
    assert len(skill.frames) == 1
    assert "extra_views" not in result.casualties[0]["windows"]["multiview"]["diagnostics"]
    assert "trauma_lower_ext" not in result.reports[0]


def test_viewpoints_face_the_unsure_limb_from_outside_the_body() -> None:
    skeleton = [None] * 17
    for j, xy in ((11, (0.0, 0.1)), (13, (0.4, 0.1)), (15, (0.8, 0.1)), (12, (0.0, -0.1)), (14, (0.4, -0.1))):
        skeleton[j] = [xy[0], xy[1], 0.1]
    points = limb_viewpoints((0.0, 0.0), skeleton, ["left_leg"], 2.0)
    assert len(points) == 3
    aim = (0.4, 0.1)  # the left leg's mean joint
    for x, y in points:
        assert ((x - aim[0]) ** 2 + (y - aim[1]) ** 2) ** 0.5 == pytest.approx(2.0)
        assert x > aim[0] - 1.0  # on the side of the legs, away from the body's centre
