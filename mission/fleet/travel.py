"""Travel cost for the allocation: the A* path length on the station's site grid, cached per metre cell pair.

The station plans on a coarse grid (0.5 m) of what it knows of the site, so a re-plan with eight robots and
two dozen casualties stays in milliseconds; a point the grid cannot reach costs infinity. The allocation asks
for every leg of every robot's queue (the robot to its first casualty, then each to the next), so the cache
is what keeps it cheap: casualties stay put, and a leg between two of them is planned once per grid (its
``version`` is in the key, so a new grid never answers with an old one's paths). A leg in plain sight costs
no search: the planner's path would be that straight segment.
"""

from __future__ import annotations

import math
from functools import lru_cache

from skills.navigation.planning import OccupancyGrid, astar, path_length

STATION_RESOLUTION_M = 0.5
GOAL_REACH_M = 3.0  # how far from a casualty in an obstacle's clearance a walk may end (the inspection standoff)
CACHE_LEGS = 65536  # a few hundred casualty pairs and every metre cell a robot stood in, for hours of re-plans


class GridTravel:
    """``travel(a, b)``: metres along the planned path from ``a`` to ``b`` on ``grid`` (straight line without one)."""

    def __init__(self, grid: OccupancyGrid | None) -> None:
        self.grid = grid
        self.version = 0
        self._cached = lru_cache(maxsize=CACHE_LEGS)(self._metres)

    def replace_grid(self, grid: OccupancyGrid | None) -> None:
        """Plan on ``grid`` from now on (the station learned more of the site): a new version, no old path reused."""
        self.grid = grid
        self.version += 1

    def __call__(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        return self._cached(self.version, round(a[0]), round(a[1]), round(b[0]), round(b[1])) \
            if self.grid is not None else math.hypot(b[0] - a[0], b[1] - a[1])

    def _metres(self, version: int, ax: int, ay: int, bx: int, by: int) -> float:
        grid = self.grid
        assert grid is not None and version == self.version
        start, goal = (float(ax), float(ay)), (float(bx), float(by))
        if grid.free(*start) and grid.free(*goal) and grid.segment_free(start, goal):
            return math.hypot(bx - ax, by - ay)  # A*'s path, shortened to what stays free, is this one segment
        path = astar(grid, start, _goals(grid, goal))
        return path_length(path) if path is not None else math.inf


def _goals(grid: OccupancyGrid, goal: tuple[float, float]) -> list[tuple[float, float]]:
    """Where a walk to ``goal`` may end: the point, or for a casualty lying beside an obstacle (in its clearance)
    the free points of the nearest square ring round it within ``GOAL_REACH_M``; the robot inspects from a
    standoff circle anyway (2-3 m). None free that close: no goal, and the leg costs infinity."""
    if grid.free(*goal):
        return [goal]
    step = grid.resolution
    for k in range(1, int(GOAL_REACH_M / step) + 1):
        ring = [(goal[0] + dx * step, goal[1] + dy * step) for dx in range(-k, k + 1) for dy in range(-k, k + 1)
                if max(abs(dx), abs(dy)) == k]
        free = [g for g in ring if grid.free(*g)]
        if free:
            return free
    return []


def site_grid(bounds: tuple[float, float, float, float], footprints=(), clearance_m: float = 0.5) -> OccupancyGrid:
    """The station's coarse planning grid over the site (obstacle footprints where the station knows them)."""
    return OccupancyGrid.from_footprints(bounds, list(footprints), resolution=STATION_RESOLUTION_M,
                                         clearance_m=clearance_m)
