"""Tangent alignment for circular inspection (thesis 3.4): face the casualty, reach radius r, turn onto the tangent."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hardware.geometry import SE2


@dataclass(frozen=True)
class TangentAlignmentPlan:
    """Three relative moves in the body frame, executed in order, plus what they were computed from."""

    face: SE2
    translate: SE2
    tangent: SE2
    heading_rad: float
    distance_m: float

    def moves(self) -> list[SE2]:
        """The moves to send, in order."""
        return [self.face, self.translate, self.tangent]


def plan_tangent_alignment(casualty_body_xy: tuple[float, float], radius_m: float,
                           direction: str = "ccw") -> TangentAlignmentPlan:
    """Plan the thesis' three manoeuvres from the casualty's position in the robot's body frame.

    1. yaw by theta = atan2(y_h, x_h) to face the casualty; 2. walk forward (or back) by d - r so the
    robot stands on the circle; 3. yaw by -pi/2 onto the tangent (casualty on the left, counter-clockwise
    traversal), or +pi/2 for clockwise.
    """
    if radius_m <= 0:
        raise ValueError(f"inspection radius must be positive, got {radius_m}")
    if direction not in ("ccw", "cw"):
        raise ValueError(f"direction must be 'ccw' or 'cw', got {direction!r}")
    x_h, y_h = casualty_body_xy
    distance = math.hypot(x_h, y_h)
    heading = math.atan2(y_h, x_h)
    turn = -math.pi / 2.0 if direction == "ccw" else math.pi / 2.0
    return TangentAlignmentPlan(face=SE2(0.0, 0.0, heading), translate=SE2(distance - radius_m, 0.0, 0.0),
                                tangent=SE2(0.0, 0.0, turn), heading_rad=heading, distance_m=distance)
