"""Builds a simulated mission from a scenario and runs its tick loop on the simulated clock.

Each tick advances the clock, steps the simulated robot, ticks the tree and hands a snapshot to the
observers (journal, terminal) whenever a node's status changed or a second of mission time passed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import py_trees

from hardware.clock import SimClock
from hardware.sim.robot import SimRobot
from mission.behaviours.reporting import flush_unreported
from mission.context import Devices, MissionContext
from mission.registry import CasualtyRegistry
from mission.scenario import Scenario
from mission.scoring import score_run
from mission.skill_executor import SkillExecutor
from mission.snapshot import status_changes, take_snapshot, tree_nodes
from mission.trees.mission_tree import build_mission_tree
from skills.navigation.people_detection import ClassicalPeopleDetector
from skills.navigation.planning import OccupancyGrid, coverage_goals
from skills.outcome import WindowSkill

TICK_S = 0.05  # 20 Hz: the gimbal tracker's command rate
SNAPSHOT_PERIOD_S = 1.0
Observer = Callable[[dict[str, Any]], None]


class MemoryReporter:
    """Keeps every body sent: the simulated scoring server's inbox."""

    def __init__(self) -> None:
        self.sent: list[dict[str, Any]] = []

    def send(self, body: dict[str, Any]) -> str | None:
        """Accept the report."""
        self.sent.append(body)
        return None


@dataclass
class MissionResult:
    """What a run produced: reports, what each casualty's windows saw, the score and the tree's history."""

    reports: list[dict[str, Any]]
    casualties: list[dict[str, Any]]
    score: dict[str, Any]
    transitions: list[tuple[float, str, str]] = field(default_factory=list)
    end_time_s: float = 0.0
    status: str = ""

    def to_json(self) -> dict[str, Any]:
        """The ``--report`` file's content."""
        return {"reports": self.reports, "score": self.score, "casualties": self.casualties}


def build_sim_mission(scenario: Scenario, skills: dict[str, WindowSkill] | None = None,
                      journal: Observer = lambda e: None, wait_for_skills: bool = True
                      ) -> tuple[MissionContext, py_trees.trees.BehaviourTree, SimRobot]:
    """The simulated robot, the mission context over it, and the tree, set up and ready to tick."""
    py_trees.blackboard.Blackboard.clear()
    clock = SimClock()
    robot = SimRobot(world=scenario.world, clock=clock, config=scenario.robot, seed=scenario.seed,
                     occluded_tags=scenario.occluded_tags, faults=scenario.faults)
    site = scenario.world.site
    bounds = (site.x_min, site.y_min, site.x_max, site.y_max)
    grid = OccupancyGrid.from_footprints(bounds, [b.corners() for b in scenario.world.obstacles],
                                         clearance_m=scenario.mission.standoff_clearance_m)
    devices = Devices(base=robot.base, arm=robot.arm, gimbal=robot.gimbal, gimbal_camera=robot.gimbal_camera,
                      hand_camera=robot.hand_camera, arkit=robot.arkit, speaker=robot.speaker,
                      people_sensor=robot.people_sensor if scenario.robot.people_source == "modelled" else None,
                      lidar=robot.lidar if scenario.robot.people_source == "lidar" else None)
    ctx = MissionContext(clock=clock, devices=devices, params=scenario.mission, origin=scenario.world.origin,
                         grid=grid, reporter=MemoryReporter(), executor=SkillExecutor(block=wait_for_skills),
                         skills=dict(skills or {}), registry=CasualtyRegistry(), journal=journal,
                         people_detector=ClassicalPeopleDetector() if devices.lidar is not None else None,
                         exploration_goals=coverage_goals(grid, bounds, scenario.mission.exploration_spacing_m))
    tree = build_mission_tree(ctx)
    tree.setup(context=ctx)
    return ctx, tree, robot


def casualty_notes(ctx: MissionContext) -> list[dict[str, Any]]:
    """Per reported casualty: id and its source, each window's outcome, and why each field is missing."""
    notes = []
    for t in ctx.registry.tracks:
        rec = t.record
        if rec is None:
            continue
        notes.append({"casualty_id": rec.casualty_id, "id_source": rec.id_source, "track": rec.track_id,
                      "odom": [round(rec.position_odom[0], 3), round(rec.position_odom[1], 3)],
                      "windows": rec.windows, "missing": dict(sorted(rec.reasons.items())), "failures": rec.failures})
    return notes


def run_mission(scenario: Scenario, *, skills: dict[str, WindowSkill] | None = None,
                observers: Sequence[Observer] = (), journal: Observer = lambda e: None,
                grace_s: float = 120.0, wait_for_skills: bool = True) -> MissionResult:
    """Tick the simulated mission to its end (or budget plus ``grace_s``) as fast as the machine allows.

    Window skills run on a worker while the mission goes on. ``wait_for_skills`` (the default) lets the
    mission wait for them with the clock stopped, which keeps a simulated run deterministic; False polls
    as a real robot does, so timing then depends on the machine.
    """
    ctx, tree, robot = build_sim_mission(scenario, skills, journal, wait_for_skills)
    transitions: list[tuple[float, str, str]] = []
    previous = None
    last_snapshot = -SNAPSHOT_PERIOD_S
    limit = scenario.mission.time_budget_s + grace_s
    error = None
    while True:
        ctx.clock.advance(TICK_S)
        robot.step(TICK_S)
        try:
            tree.tick()
        except Exception as exc:  # a bug must not cost the reports already gathered
            error = f"{type(exc).__name__}: {exc}"
            ctx.journal({"t": round(ctx.clock.now(), 3), "event": "internal_error", "error": error})
            flush_unreported(ctx, f"internal error ({error})")
            break
        now = ctx.clock.now()
        nodes = tree_nodes(tree.root)
        changed = status_changes(previous, nodes)
        for name, status, _ in changed:
            transitions.append((round(now, 3), name, status))
        if observers and (changed or now - last_snapshot >= SNAPSHOT_PERIOD_S):
            snap = take_snapshot(ctx, nodes)
            snap["changes"] = [list(c) for c in changed]
            for observe in observers:
                observe(snap)
            last_snapshot = now
        previous = nodes
        if tree.root.status in (py_trees.common.Status.SUCCESS, py_trees.common.Status.FAILURE) or now >= limit:
            break
    ctx.executor.shutdown()
    reports = list(ctx.registry.reports)
    score = score_run(reports, scenario.world.casualties, scenario.world.origin)
    return MissionResult(reports=reports, casualties=casualty_notes(ctx), score=score, transitions=transitions,
                         end_time_s=round(ctx.clock.now(), 3),
                         status=f"ERROR {error}" if error else tree.root.status.value)

