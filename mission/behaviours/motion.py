"""Walking: a plan computed on the planner worker, then a queue of moves sent one at a time.

Each move is fixed in the odometry frame when it is first sent, so a move cut by a pause (an e-stop, a lost
lease) is sent again from wherever the robot stands when the mission resumes, and still ends where planned.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import Any, Callable

from py_trees.common import Status

from hardware.command import CommandHandle, CommandStatus
from hardware.geometry import SE2
from mission.behaviours.base import MissionBehaviour
from mission.skill_executor import SkillJob
from skills.navigation.planning import OccupancyGrid, astar, path_length, standoff_candidates
from skills.navigation.tangent_alignment import plan_tangent_alignment

Move = SE2 | tuple[float, float]


@dataclass
class Plan:
    """What a planner job returns: the moves, or why there are none, and what the journal should keep."""

    moves: list[Move] = field(default_factory=list)
    error: str | None = None
    info: dict[str, Any] = field(default_factory=dict)


class MoveQueue(MissionBehaviour, abc.ABC):
    """Plans on the planner worker, then sends body-frame moves in order, each when the last has finished.

    ``plan()`` runs on the tick and only captures its inputs: it returns the function the planner worker
    runs. A move is an ``SE2`` relative to the pose at the time it is first sent, or an ``(x, y)`` odometry
    waypoint that the robot walks to, facing its direction of travel.
    """

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.moves: list[Move] = []
        self.max_speed_mps: float | None = None
        self.max_yaw_rate_rps: float | None = None
        self._handle: CommandHandle | None = None
        self._target: SE2 | None = None
        self._index = 0
        self._job: SkillJob | None = None
        self._plan_error: str | None = None

    @abc.abstractmethod
    def plan(self) -> Callable[[], Plan]:
        """Capture the inputs on the tick; return the computation the planner worker runs."""

    def accept(self, plan: Plan) -> None:
        """On the tick, once the plan is back: journal it, keep what the record needs."""

    def initialise(self) -> None:
        self.moves, self._index, self._handle, self._target, self._plan_error = [], 0, None, None, None
        self._job = self.ctx.workers.planner.submit(self.plan())

    def _odom_target(self, move: Move) -> SE2:
        pose = self.ctx.devices.base.odom_pose()
        if isinstance(move, SE2):
            return pose.compose(move)
        heading = math.atan2(move[1] - pose.y, move[0] - pose.x)
        if math.hypot(move[0] - pose.x, move[1] - pose.y) < 0.05:
            heading = pose.yaw
        return SE2(move[0], move[1], heading)

    def _send(self) -> CommandHandle:
        assert self._target is not None
        move = self._target.relative_to(self.ctx.devices.base.odom_pose())
        return self.ctx.devices.base.move_relative(move, self.max_speed_mps, self.max_yaw_rate_rps)

    def _await_plan(self) -> bool:
        """True once the plan is in; fills ``moves`` or the reason to fail."""
        if self._job is None:
            return True
        if not self._job.done:
            return False
        try:
            plan = self._job.result()
        except Exception as exc:  # a planner bug fails this behaviour, with its reason
            plan = Plan(error=f"planner failed: {type(exc).__name__}: {exc}")
        self._job = None
        self.moves, self._plan_error = list(plan.moves), plan.error
        self.accept(plan)
        return True

    def update(self) -> Status:
        if not self._await_plan():
            self.feedback_message = "planning"
            return Status.RUNNING
        if self._plan_error:
            return self.fail(self._plan_error)
        if self._handle is not None:
            if self._handle.status is CommandStatus.RUNNING:
                return Status.RUNNING
            if self._handle.status is not CommandStatus.SUCCEEDED:
                return self.fail(f"move {self._index + 1} of {len(self.moves)} {self._handle.status.value}: {self._handle.reason}")
            self._index += 1
            self._handle = self._target = None
        if self._index >= len(self.moves):
            self.feedback_message = f"{len(self.moves)} moves done"
            return Status.SUCCESS
        self._target = self._odom_target(self.moves[self._index])
        self._handle = self._send()
        self.feedback_message = f"move {self._index + 1}/{len(self.moves)}"
        return Status.RUNNING

    def pause(self) -> None:
        """Stop walking and keep the current move's odometry target for ``resume``."""
        if self._handle is not None:
            self._handle.cancel()

    def resume(self) -> None:
        """Send the current move again, from where the robot now stands."""
        if self._target is not None:
            self._handle = self._send()

    def terminate(self, new_status: Status) -> None:
        if self._handle is not None:
            self._handle.cancel()
        if self._job is not None:
            self._job.cancel()
            self._job = None


class Approach(MoveQueue):
    """Walk a planned path (A* with clearance) to the nearest reachable point on the inspection circle."""

    READS = ("target",)

    def plan(self) -> Callable[[], Plan]:
        track = self.ctx.registry.track(self.bb.get("target"))
        pose, grid, radius = self.ctx.devices.base.odom_pose(), self.ctx.grid, self.ctx.params.radius_m
        track_id, centre = track.track_id, (track.x, track.y)

        def compute() -> Plan:
            path = astar(grid, (pose.x, pose.y), standoff_candidates(centre, radius))
            if path is None:
                return Plan(error=f"no path to a stand-off point {radius:.1f} m from track {track_id}")
            return Plan(moves=list(path[1:]), info={"track": track_id, "legs": len(path) - 1,
                                                    "length_m": round(path_length(path), 2),
                                                    "waypoints": [[round(x, 2), round(y, 2)] for x, y in path]})
        return compute

    def accept(self, plan: Plan) -> None:
        if plan.error is None:
            self.ctx.journal({"t": round(self.now, 3), "event": "path", "behaviour": self.name, **plan.info})


class TangentAlign(MoveQueue):
    """Thesis 3.4: face the casualty, step onto the circle of radius r, turn onto its tangent."""

    READS = ("target",)

    def plan(self) -> Callable[[], Plan]:
        track = self.ctx.registry.track(self.bb.get("target"))
        local = self.ctx.devices.base.odom_pose().to_local(track.x, track.y)
        radius, direction = self.ctx.params.radius_m, self.ctx.params.direction
        return lambda: Plan(moves=list(plan_tangent_alignment(local, radius, direction).moves()))


def nearest_reachable(grid: OccupancyGrid, start: tuple[float, float], goals: list[tuple[float, float]]
                      ) -> tuple[tuple[float, float] | None, list[tuple[float, float]], list[tuple[float, float]]]:
    """The nearest goal (straight-line order) that A* reaches, its path, and the goals tried and found unreachable."""
    unreachable = []
    for goal in sorted(goals, key=lambda g: (math.hypot(g[0] - start[0], g[1] - start[1]), g)):
        path = astar(grid, start, [goal])
        if path is not None:
            return goal, path, unreachable
        unreachable.append(goal)
    return None, [], unreachable


class Explore(MoveQueue):
    """Walk to the next exploration goal; succeed early once a casualty is waiting, fail when the site is covered.

    A goal leaves the list when it is reached or found unreachable; a walk cut short (a casualty seen, a
    failed move) keeps it for later. No goal left is not yet the site covered: the exploration says
    (``covered``); until it does the robot stands and plans again on each new map (``version``).
    """

    def initialise(self) -> None:
        self._goal: tuple[float, float] | None = None
        self._waiting_for: int | None = None  # the map version that offered no goal
        self._deferred = not self.ctx.exploration.ready()
        if not self._deferred:
            super().initialise()

    def plan(self) -> Callable[[], Plan]:
        pose, grid = self.ctx.devices.base.odom_pose(), self.ctx.grid
        goals = list(self.ctx.exploration.goals())

        def compute() -> Plan:
            goal, path, unreachable = nearest_reachable(grid, (pose.x, pose.y), goals)
            info = {"goal": goal, "unreachable": unreachable, "left": len(goals) - len(unreachable) - (goal is not None)}
            return Plan(moves=list(path[1:]), info=info)
        return compute

    def accept(self, plan: Plan) -> None:
        exploration = self.ctx.exploration
        exploration.drop(plan.info.get("unreachable", []))
        self._goal = plan.info.get("goal")
        if self._goal is not None:
            self.feedback_message = f"to ({self._goal[0]:.1f}, {self._goal[1]:.1f}), {plan.info['left']} goals left"
        elif exploration.covered():
            self.ctx.exploration_done = True
            self._plan_error = "site covered: no exploration goal left"
        else:
            self._waiting_for = exploration.version()

    def update(self) -> Status:
        if self.ctx.registry.pending():
            self.feedback_message = "casualty detected"
            return Status.SUCCESS
        if self._deferred:
            if not self.ctx.exploration.ready():
                self.feedback_message = "waiting for the first map"
                return Status.RUNNING
            self._deferred = False
            super().initialise()
        if self._waiting_for is not None:
            if self.ctx.exploration.version() == self._waiting_for:
                return Status.RUNNING
            self._waiting_for = None
            super().initialise()  # a new map: plan again
        status = super().update()
        if self._waiting_for is not None:  # this plan found no goal, and the site is not covered yet
            self.feedback_message = "no exploration goal yet: waiting for the map to settle"
            return Status.RUNNING
        if self._goal is not None and status is Status.SUCCESS:
            self.ctx.exploration.reached(self._goal)
        elif self._goal is not None and status is Status.FAILURE:
            self.ctx.exploration.failed(self._goal)
        return status
