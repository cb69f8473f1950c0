"""Frontier exploration goals: where the known free ground of the LiDAR map meets ground not yet seen.

A frontier cell is a known-free cell inside the geofence with an unknown neighbour inside the fence
(unknown ground outside the fence is not worth walking to). Frontier cells are clustered
(``cv2.connectedComponentsWithStats``, 8-connected); clusters smaller than ``min_cells`` are dropped
(gaps between a box's hit cells, single shadowed cells). Each cluster is anchored at its cell nearest its
centroid (a point on the frontier, even when the cluster is a curved arc); its goal is the cell nearest
that anchor where the robot can stand: known free, outside every inflated obstacle, at least the
clearance away from unknown ground (which may hide a face the beams grazed), inside the fence and in the
robot's connected free space of the planning grid (unknown counted passable, as ``astar`` does). When
nothing reachable inside the fence is unknown next to free ground, there are no frontiers. One empty list
does not mean the site is covered (a first scan from a cramped start may offer no standable goal yet):
``mission.exploration.FrontierExploration`` judges that over several scans.

A frontier the robot cannot resolve (a slot too narrow to see into) would bring it back for ever: the
caller passes the goals it has already reached as ``visited`` and clusters whose goal lies within
``visited_radius_m`` of one, or of the robot itself, are left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from skills.navigation.geofence import Geofence
from skills.navigation.lidar_map import LidarMap

_START_REACH_M = 2.0  # astar's start search: a robot in an inflated obstacle starts from a free cell this near


@dataclass(frozen=True)
class FrontierConfig:
    """Frontier search parameters.

    - ``min_cells`` (cells): smaller frontier clusters are noise, not a way into unseen ground.
    - ``clearance_m`` (m): obstacles are grown by this much, and unknown ground kept this far, where the
      robot may stand.
    - ``goal_search_m`` (m): how far from its frontier anchor a cluster's goal may lie.
    - ``visited_radius_m`` (m): a cluster whose goal lies this close to a visited goal is left out.
    - ``min_unknown_cells`` (cells): smaller unknown patches (a cell hidden between a body and the robot's
      own blind spot) are not worth walking to.
    """

    min_cells: int = 6
    clearance_m: float = 0.6
    goal_search_m: float = 3.0
    visited_radius_m: float = 1.0
    min_unknown_cells: int = 6


@dataclass(frozen=True)
class Frontier:
    """One frontier cluster: its goal (x, y), its anchor on the frontier, its centroid, its cells (K x 2 rows
    and columns) and the straight-line distance from the robot to the goal, the cost ``frontier_goals``
    orders by."""

    goal: tuple[float, float]
    anchor: tuple[float, float]
    centroid: tuple[float, float]
    cells: np.ndarray
    distance_m: float


def frontier_cells(lidar_map: LidarMap, inside: np.ndarray, min_unknown_cells: int = 1) -> np.ndarray:
    """Rows x columns mask of known-free cells inside the fence with an unknown 8-neighbour inside it, that
    neighbour part of an unknown patch of at least ``min_unknown_cells`` cells."""
    return _frontier_mask(lidar_map.known, lidar_map.free, inside, min_unknown_cells)


def _frontier_mask(known: np.ndarray, free: np.ndarray, inside: np.ndarray, min_unknown_cells: int) -> np.ndarray:
    unknown = (~known & inside).astype(np.uint8)
    if min_unknown_cells > 1:
        _, labels, stats, _ = cv2.connectedComponentsWithStats(unknown, connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= min_unknown_cells
        keep[0] = False
        unknown = keep[labels].astype(np.uint8)
    near_unknown = cv2.dilate(unknown, np.ones((3, 3), dtype=np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return free & inside & (near_unknown > 0)


def _checked_xy(xy: tuple[float, float], what: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in xy)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be two numbers (x, y), got {xy!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{what} must be finite, got {xy!r}")
    return x, y


def _checked_distance(value: float, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < math.inf:
        raise ValueError(f"{what} must be a finite number of metres >= 0, got {value!r}")
    return float(value)


def _reachable(passable: np.ndarray, r: int, c: int, resolution: float) -> np.ndarray:
    """Passable cells 8-connected to cell (r, c) (from the nearest passable cell within ``_START_REACH_M``
    if it is blocked, as ``astar`` starts); all False when there is none."""
    r = min(max(r, 0), passable.shape[0] - 1)
    c = min(max(c, 0), passable.shape[1] - 1)
    start = _nearest(passable, r, c, int(math.ceil(_START_REACH_M / resolution)))
    if start is None:
        return np.zeros_like(passable)
    _, labels = cv2.connectedComponents(passable.astype(np.uint8), connectivity=8)
    return labels == labels[start]


def _nearest(mask: np.ndarray, r: int, c: int, reach: int) -> tuple[int, int] | None:
    """The True cell of ``mask`` nearest (r, c) within ``reach`` cells, or None."""
    r0, c0 = max(0, r - reach), max(0, c - reach)
    rows, cols = np.nonzero(mask[r0:r + reach + 1, c0:c + reach + 1])
    if rows.size == 0:
        return None
    d2 = (rows + r0 - r) ** 2 + (cols + c0 - c) ** 2
    best = int(np.argmin(d2))
    if d2[best] > reach * reach:
        return None
    return int(rows[best] + r0), int(cols[best] + c0)


def _fence_window(lidar_map: LidarMap, geofence: Geofence, margin_m: float) -> tuple[int, int, int, int]:
    """Rows r0:r1 and columns c0:c1 of the map around the fence, ``margin_m`` wider (unknown ground just
    outside the fence still keeps goals back): frontiers live there, whatever the map's size."""
    gx0, gy0, gx1, gy1 = geofence.bounds()
    mx0, my0, mx1, my1 = lidar_map.bounds
    if gx0 < mx0 - 1e-9 or gy0 < my0 - 1e-9 or gx1 > mx1 + 1e-9 or gy1 > my1 + 1e-9:
        raise ValueError(f"the fence (x {gx0:g}..{gx1:g}, y {gy0:g}..{gy1:g}) reaches beyond the map's bounds "
                         f"{lidar_map.bounds}: ground there could never be explored (LidarMap.for_fence covers it)")
    res = lidar_map.resolution
    fx0, fy0, fx1, fy1 = geofence.bounds(margin_m)
    r0 = max(0, int(math.floor((fy0 - lidar_map.y_min) / res)))
    c0 = max(0, int(math.floor((fx0 - lidar_map.x_min) / res)))
    r1 = min(lidar_map.shape[0], int(math.ceil((fy1 - lidar_map.y_min) / res)))
    c1 = min(lidar_map.shape[1], int(math.ceil((fx1 - lidar_map.x_min) / res)))
    return r0, r1, c0, c1


def frontier_clusters(lidar_map: LidarMap, fence: Sequence[tuple[float, float]], robot_xy: tuple[float, float], *,
                      min_cells: int = FrontierConfig.min_cells, clearance_m: float = FrontierConfig.clearance_m,
                      goal_search_m: float = FrontierConfig.goal_search_m,
                      visited: Sequence[tuple[float, float]] = (),
                      visited_radius_m: float = FrontierConfig.visited_radius_m,
                      min_unknown_cells: int = FrontierConfig.min_unknown_cells,
                      blocked: np.ndarray | None = None) -> list[Frontier]:
    """Frontier clusters with a reachable goal each, nearest goal first (see the module docstring).

    ``blocked`` (the map's shape): the cells the caller's planner will not enter, when it is more careful
    than ``lidar_map.planning_grid(clearance_m)`` (unseen ground behind a seen surface, say). Goals are then
    chosen on the planner's own free cells, so a goal offered is a goal the planner reaches.
    """
    for name, value in (("min_cells", min_cells), ("min_unknown_cells", min_unknown_cells)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a whole number >= 1, got {value!r}")
    clearance_m = _checked_distance(clearance_m, "clearance_m")
    goal_search_m = _checked_distance(goal_search_m, "goal_search_m")
    visited_radius_m = _checked_distance(visited_radius_m, "visited_radius_m")
    xy = _checked_xy(robot_xy, "robot_xy")
    try:
        visited = list(visited)
    except TypeError:
        raise ValueError(f"visited must be a list of (x, y) goals, got {visited!r}") from None
    # Where the robot stands counts as visited: the scans it took here left these frontiers unresolved.
    done = [xy] + [_checked_xy(v, f"visited[{i}]") for i, v in enumerate(visited)]
    geofence = Geofence.of(fence)
    res = lidar_map.resolution
    r0, r1, c0, c1 = _fence_window(lidar_map, geofence, clearance_m + 2.0 * res)
    known, free = lidar_map.known[r0:r1, c0:c1], lidar_map.free[r0:r1, c0:c1]
    inside = geofence.mask((r1 - r0, c1 - c0), lidar_map.x_min + c0 * res, lidar_map.y_min + r0 * res, res)
    frontier = _frontier_mask(known, free, inside, min_unknown_cells)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(frontier.astype(np.uint8), connectivity=8)
    big = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= min_cells]
    if not big:
        return []
    if blocked is None:
        blocked = lidar_map.planning_grid(clearance_m).blocked
    elif getattr(blocked, "shape", None) != lidar_map.shape:
        raise ValueError(f"blocked must be a mask of the map's shape {lidar_map.shape}, "
                         f"got {getattr(blocked, 'shape', type(blocked).__name__)}")
    passable = ~np.asarray(blocked, dtype=bool)[r0:r1, c0:c1] & inside
    # Distance (cells) from every known cell to the nearest unknown one; 0 on unknown cells.
    to_unknown = cv2.distanceTransform(known.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    rr, rc = lidar_map.cell(*xy)
    standable = free & (to_unknown * res >= clearance_m) & _reachable(passable, rr - r0, rc - c0, res)
    reach = int(math.floor(goal_search_m / res))
    out = []
    for k in big:
        cu, cv = float(centroids[k][0]), float(centroids[k][1])  # column, row of the centroid
        x0, y0 = stats[k, cv2.CC_STAT_LEFT], stats[k, cv2.CC_STAT_TOP]
        box = labels[y0:y0 + stats[k, cv2.CC_STAT_HEIGHT], x0:x0 + stats[k, cv2.CC_STAT_WIDTH]]
        cells = np.argwhere(box == k) + (y0, x0)
        ar, ac = (int(v) for v in cells[int(np.argmin((cells[:, 0] - cv) ** 2 + (cells[:, 1] - cu) ** 2))])
        goal_cell = _nearest(standable, ar, ac, reach)
        if goal_cell is None:
            continue
        goal = lidar_map.centre((goal_cell[0] + r0, goal_cell[1] + c0))
        if any(math.hypot(goal[0] - vx, goal[1] - vy) <= visited_radius_m for vx, vy in done):
            continue
        out.append(Frontier(goal=goal, anchor=lidar_map.centre((ar + r0, ac + c0)),
                            centroid=(lidar_map.x_min + (cu + c0 + 0.5) * res, lidar_map.y_min + (cv + r0 + 0.5) * res),
                            cells=cells + (r0, c0), distance_m=math.hypot(goal[0] - xy[0], goal[1] - xy[1])))
    out.sort(key=lambda f: (f.distance_m, f.goal))
    return out


def frontier_goals(lidar_map: LidarMap, fence: Sequence[tuple[float, float]], robot_xy: tuple[float, float], *,
                   min_cells: int = FrontierConfig.min_cells, clearance_m: float = FrontierConfig.clearance_m,
                   visited: Sequence[tuple[float, float]] = (),
                   blocked: np.ndarray | None = None) -> list[tuple[float, float]]:
    """Exploration goals (x, y, odometry frame), one per frontier cluster, nearest the robot first;
    empty when the known area covers the fence (or nothing of it is reachable now: whether exploration is
    done is the caller's judgement over several scans). ``visited``: goals already reached; ``blocked``: the
    planner's blocked cells (see ``frontier_clusters``)."""
    return [f.goal for f in frontier_clusters(lidar_map, fence, robot_xy, min_cells=min_cells,
                                              clearance_m=clearance_m, visited=visited, blocked=blocked)]
