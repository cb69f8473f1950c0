"""Circular viewpoint traversal (thesis 3.4): walk a regular N-gon around the casualty, gaze fixed on it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hardware.geometry import SE2


@dataclass(frozen=True)
class PolygonStep:
    """One side of the polygon: walk forward ``chord_m`` then rotate by ``turn_rad`` (thesis Fig. 3.8)."""

    index: int
    forward: SE2
    rotate: SE2


def polygon_steps(radius_m: float, steps: int, direction: str = "ccw", centred: bool = True) -> list[PolygonStep]:
    """theta = 2 pi / N and c = 2 |r| sin(theta / 2); at each step move forward c, then rotate theta.

    Counter-clockwise (casualty on the left, after tangent alignment with -pi/2) turns left; clockwise
    turns right. After N steps the robot is back where it started, facing the same way.

    Read literally (``centred=False``), the thesis walks the first chord along the tangent, which puts the
    polygon's centre 2 r sin(theta / 4) off the casualty (0.77 r for N = 4, 0.26 r for N = 12) and brings the
    robot that much closer to it. ``centred=True`` (the default) turns theta / 2 before the first chord and
    theta / 2 after the last, so every vertex lies on the inspection circle around the casualty; the moves
    in between are the thesis' own.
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
    out = [PolygonStep(i, SE2(chord, 0.0, 0.0), SE2(0.0, 0.0, turn)) for i in range(steps)]
    if centred:
        out[0] = PolygonStep(0, SE2(0.0, 0.0, turn / 2.0).compose(SE2(chord, 0.0, 0.0)), SE2(0.0, 0.0, turn))
        out[-1] = PolygonStep(steps - 1, out[-1].forward, SE2(0.0, 0.0, turn / 2.0))
    return out


@dataclass(frozen=True)
class InspectionPace:
    """Speed caps for the polygon walk."""

    speed_mps: float
    yaw_rate_rps: float


def inspection_pace(radius_m: float, steps: int, *, kp: float = 2.0, error_budget_rad: float = math.radians(3.5),
                    camera_lever_m: float = 0.3) -> InspectionPace:
    """The fastest polygon walk a proportional gimbal tracker follows within ``error_budget_rad``.

    A P tracker lags a bearing ramp by rate / K_P. Walking at v past the casualty at distance d turns its
    bearing at up to v / d, and the centred polygon comes no closer than d = r cos(pi / N), mid-chord.
    Turning in place at w swings a camera mounted ``camera_lever_m`` from the turning centre sideways at
    w * lever, which turns the bearing at w * lever / d (a stabilised gimbal cancels the turn itself).
    """
    d_min = abs(radius_m) * math.cos(math.pi / steps)
    bearing_rate = kp * error_budget_rad
    return InspectionPace(speed_mps=bearing_rate * d_min, yaw_rate_rps=bearing_rate * d_min / camera_lever_m)


def viewpoints(start: SE2, radius_m: float, steps: int, direction: str = "ccw", centred: bool = True) -> list[SE2]:
    """The poses the traversal visits, starting pose first, in the frame of ``start``'s parent."""
    poses = [start]
    pose = start
    for step in polygon_steps(radius_m, steps, direction, centred):
        pose = pose.compose(step.forward)
        poses.append(pose)
        pose = pose.compose(step.rotate)
    return poses


@dataclass(frozen=True)
class PolygonPlan:
    """The moves to walk (relative, in order), the viewpoints reached and those given up.

    Viewpoint i is the vertex reached by step i; the last one, N - 1, is the start, always walked back to.
    """

    moves: list[SE2]
    visited: list[int]
    lost: list[int]


def plan_polygon_walk(start: SE2, radius_m: float, steps: int, direction: str = "ccw", *,
                      free: Callable[[float, float], bool],
                      segment_free: Callable[[tuple[float, float], tuple[float, float]], bool],
                      route: Callable[[tuple[float, float], tuple[float, float]], list[tuple[float, float]] | None] | None = None,
                      push_out_m: tuple[float, ...] = (0.4, 0.8, 1.2, 1.6)) -> PolygonPlan:
    """The thesis' polygon walk with viewpoints inside obstacles moved out or skipped (thesis 4.1).

    ``start`` is the tangent-aligned pose on the circle (casualty on the left for "ccw"). A vertex that is
    not free is pushed outwards along its radius by each of ``push_out_m`` in turn; one that cannot be
    reached on a clear straight line is reached along ``route`` (a planner's waypoints) when given; if
    neither works it is skipped and the robot walks on to the next vertex. When nothing is in the way the
    moves are exactly the thesis' forward-then-rotate pairs. ``segment_free`` and ``route`` should keep the
    robot off the casualty's body as well as off obstacles.
    """
    plan = polygon_steps(radius_m, steps, direction)
    side = 1.0 if direction == "ccw" else -1.0
    cx, cy = start.to_world(0.0, side * abs(radius_m))
    vertex_poses, pose = [], start
    for step in plan:
        arrive = pose.compose(step.forward)
        pose = arrive.compose(step.rotate)
        vertex_poses.append((arrive, pose))  # arriving, and after the turn
    moves: list[SE2] = []
    visited, lost = [], []
    here = start
    for i, (arrive, leave) in enumerate(vertex_poses):
        candidates = [(arrive, leave)]
        if i < steps - 1:  # the last vertex is the start: always walked back to as planned
            for push in push_out_m:
                k = (abs(radius_m) + push) / abs(radius_m)
                x, y = cx + k * (arrive.x - cx), cy + k * (arrive.y - cy)
                candidates.append((SE2(x, y, arrive.yaw), SE2(x, y, leave.yaw)))
        for a, b in candidates:
            if i < steps - 1 and not free(a.x, a.y):
                continue
            legs = _legs(here, a, segment_free, route)
            if legs is not None:
                moves += legs + [b.relative_to(a)]
                here = b
                visited.append(i)
                break
        else:
            lost.append(i)
    return PolygonPlan(moves=moves, visited=visited, lost=lost)


def _legs(here: SE2, goal: SE2, segment_free, route) -> list[SE2] | None:
    """Relative moves from ``here`` to ``goal``: one straight leg if clear, else along the planner's route."""
    if segment_free((here.x, here.y), (goal.x, goal.y)):
        return [goal.relative_to(here)]
    path = route((here.x, here.y), (goal.x, goal.y)) if route is not None else None
    if not path:
        return None
    legs, pose = [], here
    for x, y in path[1:-1]:
        nxt = SE2(x, y, math.atan2(y - pose.y, x - pose.x))
        legs.append(nxt.relative_to(pose))
        pose = nxt
    legs.append(goal.relative_to(pose))
    return legs


def gaze_target_odom(casualty_body_xyz: tuple[float, float, float], robot_odom: SE2) -> np.ndarray:
    """Fix the arm's gaze point in odometry once, so it stays on the casualty however the base moves."""
    x, y = robot_odom.to_world(casualty_body_xyz[0], casualty_body_xyz[1])
    return np.array([x, y, casualty_body_xyz[2]])
