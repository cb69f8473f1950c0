"""Simulated legged base: speed and yaw-rate limits, collisions with obstacles, drifting odometry."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hardware.clock import Clock
from hardware.command import CommandHandle
from hardware.geometry import SE2, wrap_angle
from hardware.lifecycle import DeviceLifecycle
from hardware.sim.world import World

POSITION_TOLERANCE_M = 0.01
YAW_TOLERANCE_RAD = math.radians(0.2)
_REACH_SLACK_M = 1e-6  # far above rounding: an obstacle skipped by its bounding circle cannot touch the body


@dataclass(frozen=True)
class BaseLimits:
    """Kinematic limits and odometry error of the simulated base."""

    max_speed_mps: float = 1.2
    max_yaw_rate_rps: float = math.radians(60.0)
    odometry_scale_error: float = 0.005
    odometry_yaw_error: float = 0.0005
    body_radius_m: float = 0.35
    power_on_s: float = 2.0
    stand_s: float = 3.0


class SimBase:
    """A holonomic base that walks straight lines in odometry while turning, and stops at obstacles.

    Odometry integrates the true motion scaled by a small error, so it drifts from the truth as a real
    base's does; the mission only ever sees the odometry pose.
    """

    def __init__(self, *, world: World, clock: Clock, start: SE2, limits: BaseLimits) -> None:
        self.name = "base"
        self.lifecycle = DeviceLifecycle("base")
        self.world = world
        self.clock = clock
        self.limits = limits
        self.true_pose = start
        self._odom = start
        self._goal: SE2 | None = None
        self._velocity: tuple[float, float, float] | None = None
        self._caps = (limits.max_speed_mps, limits.max_yaw_rate_rps)
        self._handle: CommandHandle | None = None
        self._timed: tuple[CommandHandle, float, str] | None = None
        # Each obstacle's centre and half-diagonal: a cheap test rules most of them out at every step
        self._reach = [(box, box.x, box.y, math.hypot(box.size_x, box.size_y) / 2.0) for box in world.obstacles]

    def odom_pose(self) -> SE2:
        """Where the base believes it is."""
        return self._odom

    def _replace(self, handle: CommandHandle) -> CommandHandle:
        if self._handle is not None and not self._handle.status.done:
            self._handle.fail("preempted by a newer motion command")
        self._handle = handle
        return handle

    def move_relative(self, move: SE2, max_speed_mps: float | None = None,
                      max_yaw_rate_rps: float | None = None) -> CommandHandle:
        """Walk to ``move`` in the current body frame (Spot's trajectory command in odom).

        ``max_speed_mps`` and ``max_yaw_rate_rps`` cap this move below the base's limits, as Spot's
        mobility parameters do.
        """
        handle = CommandHandle(f"move({move.x:.2f}, {move.y:.2f}, {math.degrees(move.yaw):.0f} deg)")
        refused = self.lifecycle.require("standing")
        if refused:
            handle.fail(refused)
            return handle
        self._goal, self._velocity = self._odom.compose(move), None
        self._caps = (min(self.limits.max_speed_mps, max_speed_mps or math.inf),
                      min(self.limits.max_yaw_rate_rps, max_yaw_rate_rps or math.inf))
        return self._replace(handle)

    def set_velocity(self, vx: float, vy: float, yaw_rate: float) -> CommandHandle:
        """Hold a body-frame velocity until cancelled."""
        handle = CommandHandle("velocity")
        refused = self.lifecycle.require("standing")
        if refused:
            handle.fail(refused)
            return handle
        self._goal, self._velocity = None, (vx, vy, yaw_rate)
        return self._replace(handle)

    def _lifecycle_command(self, trigger: str, duration: float, needs: str) -> CommandHandle:
        handle = CommandHandle(trigger)
        refused = self.lifecycle.require(needs)
        if refused:
            handle.fail(refused)
        else:
            self._timed = (handle, self.clock.now() + duration, trigger)
        return handle

    def power_on(self) -> CommandHandle:
        """Power the motors after ``power_on_s``."""
        return self._lifecycle_command("power_on", self.limits.power_on_s, "connected")

    def stand(self) -> CommandHandle:
        """Stand up after ``stand_s``."""
        return self._lifecycle_command("stand", self.limits.stand_s, "powered")

    def stop(self) -> CommandHandle:
        """Cancel the running motion and stand still: done at once."""
        handle = CommandHandle("stop")
        if self._handle is not None:
            self._handle.cancel()
        self._goal = self._velocity = None
        handle.succeed()
        return handle

    def power_off(self) -> CommandHandle:
        """Sit and cut power after ``stand_s`` (sitting takes as long as standing)."""
        self.stop()
        needs = "standing" if self.lifecycle.state == "standing" else "powered"
        trigger = "power_off"
        return self._lifecycle_command(trigger, self.limits.stand_s, needs)

    def estop(self) -> None:
        """Cut motion at once: every running command fails."""
        self.lifecycle.go("estop", "e-stop pressed")
        if self._handle is not None:
            self._handle.fail("e-stop")
        self._goal = self._velocity = None

    def _odom_increment(self, dt: float) -> SE2 | None:
        """The next step toward the goal or along the held velocity, in the body frame."""
        lim = self.limits
        if self._velocity is not None:
            vx, vy, wz = self._velocity
            speed = math.hypot(vx, vy)
            k = min(1.0, lim.max_speed_mps / speed) if speed > 0 else 1.0
            return SE2(vx * k * dt, vy * k * dt, max(-lim.max_yaw_rate_rps, min(lim.max_yaw_rate_rps, wz)) * dt)
        if self._goal is None:
            return None
        dx, dy = self._goal.x - self._odom.x, self._goal.y - self._odom.y
        dist = math.hypot(dx, dy)
        dyaw = wrap_angle(self._goal.yaw - self._odom.yaw)
        if dist <= POSITION_TOLERANCE_M and abs(dyaw) <= YAW_TOLERANCE_RAD:
            return None
        step = min(dist, self._caps[0] * dt)
        max_turn = self._caps[1] * dt
        turn = max(-max_turn, min(max_turn, dyaw))
        wx, wy = (dx / dist * step, dy / dist * step) if dist > 0 else (0.0, 0.0)
        c, s = math.cos(self._odom.yaw), math.sin(self._odom.yaw)
        return SE2(c * wx + s * wy, -s * wx + c * wy, turn)

    def _blocked(self, pose: SE2) -> bool:
        """Whether the body at ``pose`` touches an obstacle; boxes whose bounding circle is out of reach are
        skipped (a footprint is never nearer than its centre less its half-diagonal), so the answer is exact."""
        margin = self.limits.body_radius_m
        for box, bx, by, reach in self._reach:
            if math.hypot(pose.x - bx, pose.y - by) > reach + margin + _REACH_SLACK_M:
                continue
            if box.contains(pose.x, pose.y, margin):
                return True
        return False

    def step(self, dt: float) -> None:
        """Advance the base by ``dt`` seconds of the clock."""
        if self._timed is not None:
            handle, done_at, trigger = self._timed
            if self.clock.now() >= done_at:
                refused = self.lifecycle.go(trigger)
                handle.fail(refused) if refused else handle.succeed()
                self._timed = None
        if self._handle is None or self._handle.status.done:
            self._goal = self._velocity = None
            return
        inc = self._odom_increment(dt)
        if inc is None:
            self._handle.succeed()
            self._goal = None
            return
        lim = self.limits
        true_inc = SE2(inc.x / (1 + lim.odometry_scale_error), inc.y / (1 + lim.odometry_scale_error),
                       inc.yaw / (1 + lim.odometry_yaw_error))
        nxt = self.true_pose.compose(true_inc)
        if self._blocked(nxt):
            self._handle.fail(f"blocked by an obstacle at ({nxt.x:.1f}, {nxt.y:.1f})")
            self._goal = self._velocity = None
            return
        self.true_pose = nxt
        # Yaw in odometry is the commanded increment; only its error differs from the truth.
        self._odom = self._odom.compose(inc)
        self._handle.feedback = {"odom": (round(self._odom.x, 3), round(self._odom.y, 3), round(self._odom.yaw, 4))}
