"""The composition every backend shares: devices, skills and a mission configuration become a mission to tick.

A backend's builder (the simulator's, the field drivers') makes the devices and says what it knows (a map
from truth, simulated skills); ``build_mission`` adds the services, the casualty registry and the tree. It
never asks which backend it is given, so ``triage run`` and ``triage field`` differ only in those inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import py_trees

from hardware.clock import Clock
from hardware.devices import Devices
from hardware.geometry import SE2
from mission.context import MissionContext, Reporter, Workers
from mission.events import RecentEvents
from mission.debrief.record import site_event
from mission.georeferencing import LiveGeoreference
from mission.exploration import Exploration, FrontierExploration, LatticeExploration
from mission.mapping import LiveMap
from mission.mission_config import MissionConfig
from mission.perception import Perception
from mission.registry import CasualtyRegistry
from mission.skill_executor import SkillExecutor
from mission.skill_process import ProcessSkillExecutor
from mission.trees.mission_tree import build_mission_tree
from mission.workers import make_worker
from skills.navigation.georeference import SurveyedPose
from skills.navigation.people_detection import PeopleDetector
from skills.navigation.planning import OccupancyGrid
from skills.outcome import WindowSkill

Journal = Callable[[dict[str, Any]], None]


class MemoryReporter:
    """Keeps every body sent: the inbox of a run with no server."""

    wants_images = False

    def __init__(self) -> None:
        self.sent: list[dict[str, Any]] = []

    def send(self, body: dict[str, Any], image: bytes | None = None) -> str | None:
        """Accept the report."""
        self.sent.append(body)
        return None


@dataclass
class MissionInputs:
    """What a backend's builder hands the mission.

    ``lockstep`` is true in a simulation: services run between ticks and the mission waits for window skills
    with the clock stopped, so a run is reproducible. ``known_grid`` is a map the backend knows beforehand
    (the simulator's true footprints, for ``mapping: truth``). ``odom_to_site`` places the odometry frame in
    the site frame (identity when odometry starts in site coordinates, as in the simulator).
    """

    config: MissionConfig
    devices: Devices
    clock: Clock
    lockstep: bool
    skills: dict[str, WindowSkill] = field(default_factory=dict)
    people_detector: PeopleDetector | None = None
    known_grid: OccupancyGrid | None = None
    odom_to_site: SE2 = SE2()
    survey: SurveyedPose | None = None  # the surveyed start, as the GNSS fusion's prior
    reporter: Reporter = field(default_factory=MemoryReporter)
    wait_for_skills: bool | None = None  # default: wait in lockstep (simulation), poll otherwise
    known_casualties: dict[int, tuple[float, float]] = field(default_factory=dict)  # id -> (lat, lon), from an outbox
    skill_process: bool = False  # run the skills in a process (mission.skill_process): only skills that keep no state
    keep_evidence: bool = True  # cut each window's debrief evidence; False when no journal keeps it (CPU saved)


def build_mission(inputs: MissionInputs, journal: Journal = lambda e: None
                  ) -> tuple[MissionContext, py_trees.trees.BehaviourTree]:
    """The mission context over the given devices, and its tree, set up and ready to tick."""
    py_trees.blackboard.Blackboard.clear()
    params, site = inputs.config.params, inputs.config.site
    workers = Workers(*(make_worker(n, lockstep=inputs.lockstep) for n in ("perception", "planner", "tags")))
    live_map: LiveMap | None = None
    exploration: Exploration
    if params.mapping == "truth":
        if inputs.known_grid is None:
            raise ValueError("mapping: truth needs a backend that knows the site's map (the simulator)")
        exploration = LatticeExploration(inputs.known_grid, site.bounds, params.exploration_spacing_m)
    else:
        fence_odom = [inputs.odom_to_site.to_local(x, y) for x, y in site.fence]
        base = inputs.devices.base
        live_map = LiveMap(fence_odom, clearance_m=params.standoff_clearance_m,
                           robot_xy=lambda: (base.odom_pose().x, base.odom_pose().y))
    perception = Perception(inputs.devices, workers.perception, detector=inputs.people_detector,
                            map_update=live_map.integrate if live_map is not None else None)
    if live_map is not None:  # frontiers mean something once a whole scan is in: mapped and searched for people
        exploration = FrontierExploration(lambda: live_map.frontiers, lambda: perception.scans > 0,
                                          progress=lambda: (live_map.scans, live_map.known_m2))
    block = inputs.lockstep if inputs.wait_for_skills is None else inputs.wait_for_skills
    executor: SkillExecutor | ProcessSkillExecutor = (ProcessSkillExecutor(block=block) if inputs.skill_process
                                                      else SkillExecutor(block=block))
    georeference = LiveGeoreference(inputs.odom_to_site, site.origin, gnss=inputs.devices.gnss, survey=inputs.survey,
                                    worker=workers.planner)
    recent = RecentEvents(journal)  # the journal, with the last few events kept for the operator view
    ctx = MissionContext(clock=inputs.clock, devices=inputs.devices, params=params, site=site,
                         georeference=georeference,
                         known_grid=inputs.known_grid, live_map=live_map, reporter=inputs.reporter, executor=executor,
                         workers=workers, perception=perception, exploration=exploration,
                         skills=dict(inputs.skills), registry=CasualtyRegistry(), journal=recent, recent=recent,
                         keep_evidence=inputs.keep_evidence)
    journal(site_event(site, inputs.odom_to_site))
    for casualty_id, (lat, lon) in sorted(inputs.known_casualties.items()):  # a resumed run: reported before
        ctx.registry.add_known(casualty_id, *inputs.odom_to_site.to_local(*site.origin.to_local(lat, lon)))
    tree = build_mission_tree(ctx)
    tree.setup(context=ctx)
    return ctx, tree
