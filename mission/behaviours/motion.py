"""Walking: a queue of relative moves sent one at a time, and the behaviours built on it."""

from __future__ import annotations

import abc
import math

from py_trees.common import Status

from hardware.command import CommandHandle, CommandStatus
from hardware.geometry import SE2
from mission.behaviours.base import MissionBehaviour
from skills.navigation.planning import astar, path_length, standoff_candidates
from skills.navigation.tangent_alignment import plan_tangent_alignment


class MoveQueue(MissionBehaviour, abc.ABC):
    """Sends body-frame moves in order, each when the last has finished; cancels the current one if preempted.

    Subclasses fill ``self.moves`` in ``plan()``; a move is either an ``SE2`` relative to the pose at the
    time it is sent, or a ``(x, y)`` odometry waypoint that the robot walks to, facing its direction of travel.
    """

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.moves: list[SE2 | tuple[float, float]] = []
        self.max_speed_mps: float | None = None
        self.max_yaw_rate_rps: float | None = None
        self._handle: CommandHandle | None = None
        self._index = 0

    @abc.abstractmethod
    def plan(self) -> str | None:
        """Fill ``self.moves``; return a reason to fail instead."""

    def initialise(self) -> None:
        self.moves, self._index, self._handle = [], 0, None
        self._plan_error = self.plan()

    def _send(self, move: SE2 | tuple[float, float]) -> CommandHandle:
        base = self.ctx.devices.base
        if not isinstance(move, SE2):
            pose = base.odom_pose()
            heading = math.atan2(move[1] - pose.y, move[0] - pose.x)
            if math.hypot(move[0] - pose.x, move[1] - pose.y) < 0.05:
                heading = pose.yaw
            move = SE2(move[0], move[1], heading).relative_to(pose)
        return base.move_relative(move, self.max_speed_mps, self.max_yaw_rate_rps)

    def update(self) -> Status:
        if self._plan_error:
            return self.fail(self._plan_error)
        if self._handle is not None:
            if self._handle.status is CommandStatus.RUNNING:
                return Status.RUNNING
            if self._handle.status is not CommandStatus.SUCCEEDED:
                return self.fail(f"move {self._index + 1} of {len(self.moves)} {self._handle.status.value}: {self._handle.reason}")
            self._index += 1
            self._handle = None
        if self._index >= len(self.moves):
            self.feedback_message = f"{len(self.moves)} moves done"
            return Status.SUCCESS
        self._handle = self._send(self.moves[self._index])
        self.feedback_message = f"move {self._index + 1}/{len(self.moves)}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self._handle is not None:
            self._handle.cancel()


class Approach(MoveQueue):
    """Walk a planned path (A* with clearance) to the nearest reachable point on the inspection circle."""

    READS = ("target",)

    def plan(self) -> str | None:
        track = self.ctx.registry.track(self.bb.get("target"))
        pose = self.ctx.devices.base.odom_pose()
        candidates = standoff_candidates((track.x, track.y), self.ctx.params.radius_m)
        path = astar(self.ctx.grid, (pose.x, pose.y), candidates)
        if path is None:
            return f"no path to a stand-off point {self.ctx.params.radius_m:.1f} m from track {track.track_id}"
        self.moves = list(path[1:])
        self.ctx.journal({"t": round(self.now, 3), "event": "path", "behaviour": self.name, "track": track.track_id,
                          "legs": len(self.moves), "length_m": round(path_length(path), 2),
                          "waypoints": [[round(x, 2), round(y, 2)] for x, y in path]})
        return None


class TangentAlign(MoveQueue):
    """Thesis 3.4: face the casualty, step onto the circle of radius r, turn onto its tangent."""

    READS = ("target",)

    def plan(self) -> str | None:
        track = self.ctx.registry.track(self.bb.get("target"))
        pose = self.ctx.devices.base.odom_pose()
        plan = plan_tangent_alignment(pose.to_local(track.x, track.y), self.ctx.params.radius_m,
                                      self.ctx.params.direction)
        self.moves = plan.moves()
        return None


class Explore(MoveQueue):
    """Walk to the next coverage goal; succeed early once a casualty is waiting, fail when the site is covered."""

    def initialise(self) -> None:
        self._goal: tuple[float, float] | None = None
        super().initialise()

    def plan(self) -> str | None:
        pose = self.ctx.devices.base.odom_pose()
        goals = self.ctx.exploration_goals
        while goals:
            goal = min(goals, key=lambda g: math.hypot(g[0] - pose.x, g[1] - pose.y))
            goals.remove(goal)
            path = astar(self.ctx.grid, (pose.x, pose.y), [goal])
            if path is not None:
                self._goal = goal
                self.moves = list(path[1:])
                self.feedback_message = f"to ({goal[0]:.1f}, {goal[1]:.1f}), {len(goals)} goals left"
                return None
        self.ctx.exploration_done = True
        return "site covered: no exploration goal left"

    def update(self) -> Status:
        if self.ctx.registry.pending():
            if self._goal is not None:  # not reached: keep it for later
                self.ctx.exploration_goals.append(self._goal)
                self._goal = None
            self.feedback_message = "casualty detected"
            return Status.SUCCESS
        return super().update()
