"""The map the robot builds from its own LiDAR scans, published for the planner and for exploration.

The perception worker integrates each scan, then publishes a new planning grid and the frontier goals inside
the geofence. Both are replaced whole, so a planner job on another worker always reads one consistent snapshot.

Planning treats unseen ground as passable (exploration needs it), except just behind a surface the LiDAR
has seen: a box or a wall seen from one side is assumed to be ``assumed_depth_m`` deep until its far side
is seen, so a walk around an obstacle is not planned through its unseen back half.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from hardware.frames import LidarFrame
from skills.navigation.frontiers import frontier_goals
from skills.navigation.lidar_map import LidarMap
from skills.navigation.planning import OccupancyGrid, grow_mask

Point = tuple[float, float]


class LiveMap:
    """A ``LidarMap`` over the geofence (odometry frame) and the newest grid and frontiers made from it."""

    def __init__(self, fence_odom: Sequence[Point], *, clearance_m: float, robot_xy: Callable[[], Point],
                 assumed_depth_m: float = 1.0) -> None:
        self.fence = list(fence_odom)
        self.map = LidarMap.for_fence(self.fence)
        self.clearance_m, self.robot_xy, self.assumed_depth_m = clearance_m, robot_xy, assumed_depth_m
        self.grid: OccupancyGrid = self.planning_grid()
        self.frontiers: list[Point] = []
        self.known_m2 = 0.0  # known ground inside the fence after the newest scan: has the map settled?
        self.scans = 0

    def planning_grid(self) -> OccupancyGrid:
        """Occupied cells and the unseen cells just behind them, grown by the clearance; outside the fence blocked."""
        m = self.map
        occupied = m.occupied
        solid = occupied | (~m.known & grow_mask(occupied, self.assumed_depth_m, m.resolution))
        blocked = grow_mask(solid, self.clearance_m, m.resolution) | ~m.inside_fence
        return OccupancyGrid(blocked=blocked, x_min=m.x_min, y_min=m.y_min, resolution=m.resolution)

    def integrate(self, frame: LidarFrame) -> None:
        """Worker side: fold one scan in, then publish the new grid and frontiers."""
        self.map.integrate(frame)
        grid = self.planning_grid()
        frontiers = frontier_goals(self.map, self.fence, self.robot_xy(), blocked=grid.blocked)
        self.grid, self.frontiers = grid, frontiers
        self.known_m2 = float(np.count_nonzero(self.map.known & self.map.inside_fence)) * self.map.resolution ** 2
        self.scans += 1  # last: a reader that sees the new count sees the grid and frontiers made with it
