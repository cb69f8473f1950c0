"""Circular viewpoint traversal (thesis 3.4): walk a regular N-gon around the casualty, gaze fixed on it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hardware.geometry import SE2


@dataclass(frozen=True)
class PolygonStep:
    """One side of the polygon: walk forward ``chord_m`` then rotate by ``turn_rad`` (thesis Fig. 3.8)."""

    index: int
    forward: SE2
    rotate: SE2


def polygon_steps(radius_m: float, steps: int, direction: str = "ccw") -> list[PolygonStep]:
    """theta = 2 pi / N and c = 2 |r| sin(theta / 2); at each step move forward c, then rotate theta.

    Counter-clockwise (casualty on the left, after tangent alignment with -pi/2) turns left; clockwise
    turns right. After N steps the robot is back where it started, facing the same way.
    """
    if steps < 3:
        raise ValueError(f"a polygon needs at least 3 steps, got {steps}")
    if radius_m == 0:
        raise ValueError("inspection radius must be non-zero")
    if direction not in ("ccw", "cw"):
        raise ValueError(f"direction must be 'ccw' or 'cw', got {direction!r}")
    theta = 2.0 * math.pi / steps
    chord = 2.0 * abs(radius_m) * math.sin(theta / 2.0)
    turn = theta if direction == "ccw" else -theta
    return [PolygonStep(i, SE2(chord, 0.0, 0.0), SE2(0.0, 0.0, turn)) for i in range(steps)]


def viewpoints(start: SE2, radius_m: float, steps: int, direction: str = "ccw") -> list[SE2]:
    """The poses the traversal visits, starting pose first, in the frame of ``start``'s parent."""
    poses = [start]
    pose = start
    for step in polygon_steps(radius_m, steps, direction):
        pose = pose.compose(step.forward)
        poses.append(pose)
        pose = pose.compose(step.rotate)
    return poses


def gaze_target_odom(casualty_body_xyz: tuple[float, float, float], robot_odom: SE2) -> np.ndarray:
    """Fix the arm's gaze point in odometry once, so it stays on the casualty however the base moves."""
    x, y = robot_odom.to_world(casualty_body_xyz[0], casualty_body_xyz[1])
    return np.array([x, y, casualty_body_xyz[2]])
