"""Travel cost for the allocation: the A* path length on the station's site grid, cached per metre cell.

The station plans on a coarse grid (0.5 m) of what it knows of the site, so a re-plan with eight robots and
two dozen casualties stays in milliseconds; a point the grid cannot reach costs infinity.
"""

from __future__ import annotations

import math
from functools import lru_cache

from skills.navigation.planning import OccupancyGrid, astar, path_length

STATION_RESOLUTION_M = 0.5


class GridTravel:
    """``travel(a, b)``: metres along the planned path from ``a`` to ``b`` on ``grid`` (straight line without one)."""

    def __init__(self, grid: OccupancyGrid | None) -> None:
        self.grid = grid
        self._cached = lru_cache(maxsize=4096)(self._metres)

    def __call__(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        return self._cached(round(a[0]), round(a[1]), round(b[0]), round(b[1])) if self.grid is not None \
            else math.hypot(b[0] - a[0], b[1] - a[1])

    def _metres(self, ax: int, ay: int, bx: int, by: int) -> float:
        assert self.grid is not None
        goal = (float(bx), float(by))
        if not self.grid.free(*goal):  # a casualty lies beside an obstacle: walk to the nearest free cell next to it
            ring = [(bx + dx * 0.5, by + dy * 0.5) for dx in (-2, -1, 0, 1, 2) for dy in (-2, -1, 0, 1, 2)]
            goals = [g for g in ring if self.grid.free(*g)]
        else:
            goals = [goal]
        path = astar(self.grid, (float(ax), float(ay)), goals) if goals else None
        return path_length(path) if path is not None else math.inf


def site_grid(bounds: tuple[float, float, float, float], footprints=(), clearance_m: float = 0.5) -> OccupancyGrid:
    """The station's coarse planning grid over the site (obstacle footprints where the station knows them)."""
    return OccupancyGrid.from_footprints(bounds, list(footprints), resolution=STATION_RESOLUTION_M,
                                         clearance_m=clearance_m)
