"""The chest window in the mission: the clip it films gives the same rate in the report as the skill alone."""

from __future__ import annotations

from hardware.geometry import SE2
from hardware.sim.robot import RobotConfig
from backends.sim import Scenario, run_mission
from hardware.geodesy import GeoOrigin
from hardware.sim.world import Casualty, Site, Vitals, World
from mission.mission_config import MissionParams, WindowTimes
from skills.physiology.respiration import RespirationSkill, estimate_respiration


class RecordingSkill(RespirationSkill):
    """The real respiration skill, keeping the frames it was handed."""

    def analyse(self, frames):
        self.frames = list(frames)
        return super().analyse(frames)


# The chest window as the mission times it (20 s at 15 frames a second); the face window before it and the
# polygon walk after it are cut short, since only the chest clip is under test here.
CHEST_FIRST = WindowTimes(face_s=1.0)


def test_chest_window_reports_the_rate_of_the_clip_it_filmed():
    casualty = Casualty("A", 10.0, 8.0, heading=0.3, tag_id=7, vitals=Vitals(respiration_rate_bpm=13.0))
    world = World(site=Site(0, 0, 24, 20), origin=GeoOrigin(39.0, -77.0), casualties=(casualty,))
    scenario = Scenario(name="chest", path="<test>", seed=9, world=world, robot=RobotConfig(start=SE2(2.0, 2.0, 0.0)),
                        mission=MissionParams(time_budget_s=300.0, polygon_steps=4, windows=CHEST_FIRST))
    skill = RecordingSkill()
    result = run_mission(scenario, skills={"chest": skill})
    report = result.reports[0]
    frames = skill.frames
    assert len(frames) >= 15 * 19 and all(f.source == "gimbal_camera:chest:A" for f in frames)
    alone = estimate_respiration([f.image for f in frames], [f.stamp for f in frames])
    assert report["rr"]["value"] == round(alone.rr_bpm, 1)
    assert abs(report["rr"]["value"] - 13.0) <= 3.0
    assert report["respiratory_distress"]["value"] == 0
    assert result.score["casualties"][0]["points"]["rr"] == 1
