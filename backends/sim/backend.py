"""The simulator as a backend: one simulated robot over a scenario's world, and what only the simulator knows.

It builds every device a robot file may ask of it (all of them, for a scenario), steps them each tick, and
offers the truth: the footprint map for ``mapping: truth``, the casualties for scoring, and the keypoint model
that reads the true skeletons.
"""

from __future__ import annotations

from typing import Any

from hardware.clock import Clock
from hardware.devices import Devices
from hardware.sim.robot import SimRobot
from mission.scoring import Truth
from skills.navigation.people_detection import ClassicalPeopleDetector, PeopleDetector
from skills.navigation.planning import OccupancyGrid
from skills.outcome import WindowSkill

from backends.sim.scenario import Scenario
from backends.sim.skills import simulated_skills
from backends.sim.truth import truths


class SimBackend:
    """A simulated robot on ``clock`` over ``scenario``'s world."""

    name = "sim"

    def __init__(self, scenario: Scenario, clock: Clock, *, lazy_close_ups: bool = False) -> None:
        """``lazy_close_ups``: the face and chest close-ups render when read (by a skill process), not when taken."""
        self.scenario = scenario
        self.robot = SimRobot(world=scenario.world, clock=clock, config=scenario.robot, seed=scenario.seed,
                              occluded_tags=scenario.occluded_tags, faults=scenario.faults)
        self.robot.gimbal_camera.lazy_close_ups = lazy_close_ups

    @property
    def modelled_people(self) -> bool:
        """Whether people come from the modelled sensor instead of LiDAR detection."""
        return self.scenario.robot.people_source == "modelled"

    def device(self, kind: str, fields: dict[str, Any] | None = None) -> Any:
        """The simulated device a robot file names (``base``, ``lidar``, ...); None if it has none of that kind."""
        if kind == "people_sensor":
            return self.robot.people_sensor if self.modelled_people else None
        return getattr(self.robot, kind, None)

    def devices(self) -> Devices:
        """Every simulated device: what a scenario runs on."""
        r = self.robot
        return Devices(base=r.base, arm=r.arm, gimbal=r.gimbal, gimbal_camera=r.gimbal_camera,
                       hand_camera=r.hand_camera, arkit=r.arkit, speaker=r.speaker,
                       people_sensor=self.device("people_sensor"), lidar=r.lidar)

    def step(self, dt: float) -> None:
        """Advance the world's devices by ``dt`` mission seconds."""
        self.robot.step(dt)

    def people_detector(self) -> PeopleDetector | None:
        """The LiDAR detector skill, unless the scenario models the people sensor instead."""
        return None if self.modelled_people else ClassicalPeopleDetector()

    def skills(self) -> dict[str, WindowSkill]:
        """The window skills of a simulated run (the multi-view one reads the true skeletons)."""
        return simulated_skills(self.scenario.world.casualties, self.scenario.seed)

    def truth(self) -> list[Truth]:
        """The world's casualties, for scoring."""
        return truths(self.scenario.world.casualties, self.scenario.golden_windows)

    def known_grid(self, clearance_m: float) -> OccupancyGrid:
        """The true obstacle footprints as a planning grid (``mapping: truth``)."""
        site = self.scenario.world.site
        return OccupancyGrid.from_footprints((site.x_min, site.y_min, site.x_max, site.y_max),
                                             [b.corners() for b in self.scenario.world.obstacles],
                                             clearance_m=clearance_m)

    def close(self) -> None:
        """Nothing to release in a simulation."""
