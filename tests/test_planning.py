"""Planning: A* keeps clearance, stand-off points on the circle, coverage goals, grids from LiDAR points."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.frames import LidarFrame
from hardware.sim.lidar import SimLidar
from hardware.sim.world import Box
from lidar_scenes import pose, world
from skills.navigation.planning import OccupancyGrid, astar, coverage_goals, path_length, standoff_candidates

BOUNDS = (0.0, 0.0, 30.0, 20.0)
WALL = Box(15.0, 8.0, 1.0, 12.0, height=2.0)


def _grid(clearance=0.5) -> OccupancyGrid:
    return OccupancyGrid.from_footprints(BOUNDS, [WALL.corners()], clearance_m=clearance)


@settings(max_examples=30, deadline=None)
@given(ay=st.floats(1.0, 19.0), by=st.floats(1.0, 19.0))
def test_paths_around_a_wall_keep_their_clearance(ay, by):
    grid = _grid()
    path = astar(grid, (5.0, ay), [(25.0, by)])
    assert path is not None and path[0] == (5.0, ay) and path[-1] == (25.0, by)
    for a, b in zip(path, path[1:]):
        for f in np.linspace(0.0, 1.0, 40):
            x, y = a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
            assert WALL.distance(x, y) >= 0.5 - grid.resolution
    assert path_length(path) >= math.hypot(20.0, by - ay) - 1e-9


def test_unreachable_goal_gives_none():
    closed = OccupancyGrid.from_footprints(BOUNDS, [Box(15.0, 10.0, 1.0, 20.0).corners()], clearance_m=0.5)
    assert astar(closed, (5.0, 10.0), [(25.0, 10.0)]) is None


def test_standoff_candidates_lie_on_the_circle():
    for x, y in standoff_candidates((3.0, -2.0), 2.5, 36):
        assert math.isclose(math.hypot(x - 3.0, y + 2.0), 2.5)


def test_coverage_goals_are_free_and_span_the_site():
    grid = _grid()
    goals = coverage_goals(grid, BOUNDS, 6.0)
    assert all(grid.free(*g) for g in goals)
    xs, ys = [g[0] for g in goals], [g[1] for g in goals]
    assert min(xs) < 6 and max(xs) > 24 and min(ys) < 6 and max(ys) > 14


def test_grid_from_a_simulated_lidar_scan_blocks_the_box_and_not_the_open_ground():
    box = Box(6.0, 0.0, 1.0, 3.0, height=1.5)
    frame: LidarFrame = SimLidar(world(obstacles=(box,)), seed=2).scan(pose(), 0.0)
    pts = frame.xyz.reshape(-1, 3) @ frame.sensor_to_world[:3, :3].T + frame.sensor_to_world[:3, 3]
    grid = OccupancyGrid.from_points((-10.0, -10.0, 10.0, 10.0), pts[frame.range_m.reshape(-1) > 0], clearance_m=0.0)
    assert not grid.free(5.55, 0.0)   # the face of the box the sensor sees
    assert grid.free(3.0, 0.0) and grid.free(0.0, 5.0) and grid.free(-4.0, -4.0)
    path = astar(grid, (0.0, 0.0), [(8.0, 0.0)])
    assert path is not None and len(path) > 2  # around the box, not through it
