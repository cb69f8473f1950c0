"""Gimbal hip tracking (thesis 2.5): PD on the hip's azimuth and altitude, 20 Hz rate commands, cable-wrap aware."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Rates about the camera's OpenCV axes (x right, y down, z forward) to gimbal joint rates (roll, pitch, yaw),
# where pitch is positive nose-down about the robot's left axis and yaw positive to the left.
R_GIMBAL_FROM_CAMERA = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
COMMAND_PERIOD_S = 0.05


def pointing_errors(hip_in_camera: np.ndarray) -> tuple[float, float]:
    """theta = atan2(x, z) (azimuth, positive right) and phi = atan2(y, sqrt(x^2 + z^2)) (altitude, positive down)."""
    x, y, z = (float(v) for v in hip_in_camera)
    return math.atan2(x, z), math.atan2(y, math.hypot(x, z))


@dataclass(frozen=True)
class GimbalCommand:
    """Joint rates to send, the errors they came from, and whether the tracker is recentring."""

    roll_rate: float
    pitch_rate: float
    yaw_rate: float
    theta: float
    phi: float
    recentring: bool
    at_limit: bool = False


class HipTracker:
    """A PD controller per axis that keeps the hip on the optical axis.

    The camera-frame rate vector is g_cam = [-u_phi, u_theta, 0] (a rotation about the camera's down axis
    turns it right; about its right axis, up) and R_gimbal<-cam maps it to joint rates. When following the
    hip would take yaw past ``yaw_limit - margin``, the tracker swings the other way round through the
    robot's front to meet the hip there, if that side is in range; if not, it holds at the margin and says
    so (the base must turn). Either way the cable never reaches its stop.
    """

    def __init__(self, *, kp: float = 2.0, kd: float = 0.05, yaw_limit_rad: float = math.radians(170.0),
                 recentre_margin_rad: float = math.radians(15.0), max_rate_rps: float = math.radians(120.0)) -> None:
        self.kp, self.kd = kp, kd
        self.yaw_limit = yaw_limit_rad
        self.margin = recentre_margin_rad
        self.max_rate = max_rate_rps
        self._prev: tuple[float, float, float] | None = None
        self._unwind_to: float | None = None

    def reset(self) -> None:
        """Forget the derivative history (a new target)."""
        self._prev = None
        self._unwind_to = None

    def command(self, hip_in_camera: np.ndarray | None, yaw: float, stamp: float) -> GimbalCommand:
        """Rates for the newest hip reading at ``stamp``; holds still when no hip is tracked."""
        if self._unwind_to is not None:
            return self._unwind(yaw)
        if hip_in_camera is None:
            self._prev = None
            return GimbalCommand(0.0, 0.0, 0.0, math.nan, math.nan, False)
        theta, phi = pointing_errors(hip_in_camera)
        d_theta = d_phi = 0.0
        if self._prev is not None and stamp > self._prev[2]:
            dt = stamp - self._prev[2]
            d_theta, d_phi = (theta - self._prev[0]) / dt, (phi - self._prev[1]) / dt
        self._prev = (theta, phi, stamp)
        u_theta = self.kp * theta + self.kd * d_theta
        u_phi = self.kp * phi + self.kd * d_phi
        roll, pitch, yaw_rate = R_GIMBAL_FROM_CAMERA @ np.array([-u_phi, u_theta, 0.0])
        target_yaw = yaw - theta
        safe = self.yaw_limit - self.margin
        if abs(target_yaw) > safe:
            other_side = target_yaw - math.copysign(2.0 * math.pi, target_yaw)
            if abs(other_side) <= safe:
                self._unwind_to = other_side
                return self._unwind(yaw)
            hold = float(np.clip(self.kp * (math.copysign(safe, target_yaw) - yaw), -self.max_rate, self.max_rate))
            return GimbalCommand(float(roll), float(pitch), hold, theta, phi, False, at_limit=True)
        # min/max is np.clip on one float (the same value, NaN included), without numpy's call cost at 20 Hz
        return GimbalCommand(float(roll), float(pitch), min(max(float(yaw_rate), -self.max_rate), self.max_rate),
                             theta, phi, False)

    def _unwind(self, yaw: float) -> GimbalCommand:
        error = self._unwind_to - yaw
        if abs(error) < math.radians(5.0):
            self._unwind_to = None
            self._prev = None
        rate = float(np.clip(self.kp * error, -self.max_rate, self.max_rate))
        return GimbalCommand(0.0, 0.0, rate, math.nan, math.nan, True)
