"""Simulated gimbal, arm and speaker: rate limits, a cable-wrap yaw stop, a gaze that slews."""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

from hardware.clock import Clock
from hardware.command import CommandHandle
from hardware.interfaces import GimbalAngles
from hardware.lifecycle import DeviceLifecycle

WATCHDOG_S = 0.25


@dataclass(frozen=True)
class GimbalLimits:
    """Dynamics of the simulated pan-tilt gimbal."""

    max_rate_rps: float = math.radians(120.0)
    yaw_limit_rad: float = math.radians(170.0)
    pitch_min_rad: float = math.radians(-30.0)
    pitch_max_rad: float = math.radians(80.0)


class SimGimbal:
    """Integrates rate commands under a rate limit; yaw stops hard at the cable-wrap limit.

    A rate command lapses after a short watchdog, as real gimbal drivers do, so a stalled tick loop
    cannot spin the gimbal into its stop.
    """

    def __init__(self, *, clock: Clock, limits: GimbalLimits) -> None:
        self.name = "gimbal"
        self.lifecycle = DeviceLifecycle("gimbal")
        self.clock = clock
        self.limits = limits
        self.yaw_limit = limits.yaw_limit_rad
        self._angles = np.zeros(3)
        self._rates = np.zeros(3)
        self._rates_at = -math.inf
        self._home: CommandHandle | None = None
        self.hit_limit = False
        self.stalled_until = -math.inf

    def command_rates(self, roll_rate: float, pitch_rate: float, yaw_rate: float) -> None:
        """Hold these joint rates (rad/s) until the next command or the watchdog."""
        top = self.limits.max_rate_rps  # min/max: np.clip's values, without its cost at every tick
        self._rates = np.array([min(max(float(v), -top), top) for v in (roll_rate, pitch_rate, yaw_rate)])
        self._rates_at = self.clock.now()
        if self._home is not None:
            self._home.fail("preempted by a rate command")
            self._home = None

    def joint_angles(self) -> GimbalAngles:
        """Current roll, pitch, yaw in radians."""
        r, p, y = self._angles
        return GimbalAngles(float(r), float(p), float(y))

    def home(self) -> CommandHandle:
        """Drive all joints back to zero at the rate limit."""
        handle = CommandHandle("gimbal home")
        if self._home is not None:
            self._home.fail("preempted by a newer home command")
        self._home = handle
        return handle

    def stabilise_yaw(self, delta: float) -> None:
        """Counter-rotate the yaw joint by ``delta`` (heading hold), stopping at the cable-wrap limit."""
        if self.clock.now() < self.stalled_until:
            return
        yaw = self._angles[2] + delta
        self.hit_limit = abs(yaw) > self.limits.yaw_limit_rad
        self._angles[2] = min(max(yaw, -self.limits.yaw_limit_rad), self.limits.yaw_limit_rad)

    def step(self, dt: float) -> None:
        """Advance the joints by ``dt`` seconds."""
        if self.clock.now() < self.stalled_until:
            return
        lim = self.limits
        if self._home is not None:
            rates = np.clip(-self._angles / max(dt, 1e-9), -lim.max_rate_rps, lim.max_rate_rps)
        elif self.clock.now() - self._rates_at <= WATCHDOG_S:
            rates = self._rates
        else:
            rates = np.zeros(3)
        angles = self._angles + rates * dt
        angles[1] = min(max(angles[1], lim.pitch_min_rad), lim.pitch_max_rad)
        self.hit_limit = abs(angles[2]) > lim.yaw_limit_rad
        angles[2] = min(max(angles[2], -lim.yaw_limit_rad), lim.yaw_limit_rad)
        self._angles = angles
        if self._home is not None and np.all(np.abs(self._angles) < 1e-4):
            self._home.succeed()
            self._home = None


class SimArm:
    """An arm whose hand camera holds a gaze on a fixed odometry point, slewing at a limited rate."""

    def __init__(self, *, clock: Clock, slew_rate_rps: float = math.radians(90.0)) -> None:
        self.name = "arm"
        self.lifecycle = DeviceLifecycle("arm")
        self.clock = clock
        self.slew_rate_rps = slew_rate_rps
        self.gaze_target_odom: np.ndarray | None = None
        self.direction_body = np.array([1.0, 0.0, 0.0])
        self._handle: CommandHandle | None = None
        self._stow_done_at: float | None = None

    def gaze_at(self, target_odom: np.ndarray) -> CommandHandle:
        """Point the hand camera at ``target_odom`` and keep it there until cancelled."""
        if self._handle is not None:
            self._handle.fail("preempted by a newer arm command")
        self._handle = CommandHandle("gaze")
        self.gaze_target_odom = np.asarray(target_odom, dtype=float).copy()
        return self._handle

    def stow(self) -> CommandHandle:
        """Fold the arm away (takes 1.5 s)."""
        if self._handle is not None:
            self._handle.fail("preempted by stow")
        self._handle = CommandHandle("stow")
        self.gaze_target_odom = None
        self._stow_done_at = self.clock.now() + 1.5
        return self._handle

    def step(self, dt: float, desired_direction_body: np.ndarray | None) -> None:
        """Slew the hand camera toward the gaze direction the robot computed for this instant."""
        if self._handle is not None and self._handle.status.done:
            self._handle = None
            self.gaze_target_odom = None
        if self._stow_done_at is not None and self.clock.now() >= self._stow_done_at and self._handle is not None:
            self._handle.succeed()
            self._stow_done_at = None
        target = desired_direction_body if desired_direction_body is not None else np.array([1.0, 0.0, 0.0])
        target = target / math.sqrt(float(target.dot(target)))  # np.linalg.norm's sqrt(v . v), without its checks
        angle = math.acos(min(max(float(self.direction_body @ target), -1.0), 1.0))  # np.clip's value, cheaper
        max_step = self.slew_rate_rps * dt
        if angle <= max_step or angle < 1e-9:
            self.direction_body = target
        else:
            k = max_step / angle
            blended = (1 - k) * self.direction_body + k * target
            self.direction_body = blended / np.linalg.norm(blended)
        if self._handle is not None and self.gaze_target_odom is not None:
            self._handle.feedback = {"gaze_error_deg": round(math.degrees(angle), 2)}


class SimSpeaker:
    """Plays a phrase for a time proportional to its length."""

    def __init__(self, *, clock: Clock, words_per_second: float = 2.5) -> None:
        self.name = "speaker"
        self.lifecycle = DeviceLifecycle("speaker")
        self.clock = clock
        self.words_per_second = words_per_second
        self._playing: list[tuple[CommandHandle, float]] = []
        self.said: list[tuple[float, str]] = []

    def say(self, phrase: str) -> CommandHandle:
        """Queue ``phrase``; its handle succeeds once it has been played."""
        handle = CommandHandle(f"say {phrase!r}")
        self.said.append((self.clock.now(), phrase))
        self._playing.append((handle, self.clock.now() + len(phrase.split()) / self.words_per_second))
        return handle

    def step(self, dt: float) -> None:
        """Finish phrases whose time is up."""
        now = self.clock.now()
        for handle, done_at in self._playing:
            if now >= done_at:
                handle.succeed()
        self._playing = [(h, t) for h, t in self._playing if not h.status.done]
