"""Frontier goals on LiDAR maps of simulated box worlds: on the known/unknown boundary, inside the fence,
reachable, nearest first, and gone once the fence has been seen."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hardware.sim.world import Box
from map_scenes import relabel, rigid, scan, scene
from skills.navigation.frontiers import frontier_cells, frontier_clusters, frontier_goals
from skills.navigation.geofence import Geofence
from skills.navigation.lidar_map import LidarMap
from skills.navigation.planning import OccupancyGrid, astar

BOXES = (Box(4.0, 0.0, 1.0, 3.0, height=1.5), Box(-3.0, 4.0, 2.0, 0.6, height=1.0))
WORLD = scene(*BOXES)
SMALL_FENCE = [(-7.0, -7.0), (8.0, -7.0), (8.0, 8.0), (-7.0, 8.0)]
ON_EDGE = 1e-4  # m: OpenCV's polygon test runs in float32, so a cell centre on an edge may come out just outside


def _outside_by(fence, x: float, y: float) -> float:
    """How far a point lies outside the fence polygon (negative: inside), by OpenCV's own polygon test."""
    contour = np.asarray(fence, dtype=np.float32).reshape(-1, 1, 2)
    return -cv2.pointPolygonTest(contour, (float(x), float(y)), True)


def _check_frontiers(m: LidarMap, fence, robot_xy) -> list:
    """Assert every frontier property on one map; returns the clusters."""
    clusters = frontier_clusters(m, fence, robot_xy)
    inside = Geofence.of(fence).mask(m.shape, m.x_min, m.y_min, m.resolution)
    known, free = m.known, m.free
    grid = m.planning_grid(0.6)
    for f in clusters:
        assert len(f.cells) >= 6
        for r, c in f.cells:
            assert free[r, c] and _outside_by(fence, *m.centre((r, c))) < ON_EDGE
            ring = (~known & inside)[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
            assert ring.any(), "a frontier cell must touch unknown ground inside the fence"
        gx, gy = f.goal
        assert _outside_by(fence, gx, gy) < ON_EDGE
        assert free[m.cell(gx, gy)] and grid.free(gx, gy)
        assert m.cell(*f.anchor) in {(int(r), int(c)) for r, c in f.cells}
        assert math.hypot(gx - f.anchor[0], gy - f.anchor[1]) <= 3.0 + 1e-9
        unknown_xy = np.array([m.centre((r, c)) for r, c in np.argwhere(~known)])
        if unknown_xy.size:  # it stands clear of ground that may hide a grazed face
            assert np.hypot(unknown_xy[:, 0] - gx, unknown_xy[:, 1] - gy).min() >= 0.6 - 1e-6
    d = [f.distance_m for f in clusters]
    assert d == sorted(d)
    assert all(math.isclose(f.distance_m, math.hypot(f.goal[0] - robot_xy[0], f.goal[1] - robot_xy[1])) for f in clusters)
    return clusters


def test_frontiers_lie_on_the_seen_boundary_inside_the_fence_and_astar_reaches_each():
    fence = [(-12.0, -12.0), (25.0, -12.0), (25.0, 12.0), (-12.0, 12.0)]
    m = LidarMap.for_fence(fence)
    m.integrate(scan(WORLD, 0.0, 0.0))
    clusters = _check_frontiers(m, fence, (0.0, 0.0))
    assert len(clusters) >= 3  # behind each box and the range limit towards x = 25
    grid = m.planning_grid(0.6)
    for f in clusters:
        assert astar(grid, (0.0, 0.0), [f.goal]) is not None
    cells = np.array([m.centre((r, c)) for f in clusters for r, c in f.cells])
    shadow_edge = (cells[:, 0] > 5.0) & (cells[:, 0] < 12.0) & (np.abs(cells[:, 1]) < 4.5)
    assert shadow_edge.sum() >= 10, "the edges of the shadow behind the box at x = 4 are frontier"
    assert frontier_goals(m, fence, (0.0, 0.0)) == [f.goal for f in clusters]


def test_visited_goals_are_left_out():
    fence = [(-12.0, -12.0), (25.0, -12.0), (25.0, 12.0), (-12.0, 12.0)]
    m = LidarMap.for_fence(fence)
    m.integrate(scan(WORLD, 0.0, 0.0))
    goals = frontier_goals(m, fence, (0.0, 0.0))
    near = (goals[0][0] + 0.5, goals[0][1] - 0.5)  # within 1 m of the first goal
    assert frontier_goals(m, fence, (0.0, 0.0), visited=[near]) == goals[1:]
    assert goals[0] not in frontier_goals(m, fence, goals[0])  # standing there did not resolve it
    with pytest.raises(ValueError, match=r"visited\[1\] must be finite"):
        frontier_goals(m, fence, (0.0, 0.0), visited=[near, (math.nan, 0.0)])


def test_frontiers_disappear_once_the_fence_is_fully_seen():
    m = LidarMap.for_fence(SMALL_FENCE)
    m.integrate(scan(WORLD, 0.0, 0.0))
    assert frontier_goals(m, SMALL_FENCE, (0.0, 0.0)), "one view leaves the boxes' shadows to explore"
    for i, (x, y) in enumerate([(7.0, 0.0), (-3.0, 6.5), (-6.0, 4.0), (0.0, -5.0)]):
        m.integrate(scan(WORLD, x, y, stamp=1.0 + i))
    assert frontier_goals(m, SMALL_FENCE, (0.0, -5.0)) == []
    assert not frontier_cells(m, Geofence.of(SMALL_FENCE).mask(m.shape, m.x_min, m.y_min, m.resolution)).any()


def test_unknown_ground_outside_the_fence_is_no_frontier():
    fence = [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)]
    m = LidarMap((-30.0, -30.0, 30.0, 30.0))  # maps far beyond the fence: its edge is not seen's edge
    m.integrate(scan(scene(), 0.0, 0.0))
    assert frontier_goals(m, fence, (0.0, 0.0)) == []
    wide = [(-25.0, -25.0), (25.0, -25.0), (25.0, 25.0), (-25.0, 25.0)]
    goals = frontier_goals(m, wide, (0.0, 0.0))
    # Open ground is seen out to the last ring of ground hits within max_range_m (17.4 m for beams from
    # 0.75 m, 0.35 degrees apart), less where a dropout ends a column early: the goals lie on that edge.
    assert goals and all(14.0 < math.hypot(x, y) < m.config.max_range_m for x, y in goals)


def test_small_clusters_are_dropped():
    m = LidarMap.for_fence(SMALL_FENCE)
    m.integrate(scan(WORLD, 0.0, 0.0))
    all_clusters = frontier_clusters(m, SMALL_FENCE, (0.0, 0.0), min_cells=1)
    sizes = sorted(len(f.cells) for f in all_clusters)
    cut = sizes[-1]
    assert sizes[0] < cut
    kept = frontier_clusters(m, SMALL_FENCE, (0.0, 0.0), min_cells=cut)
    assert len(kept) == sizes.count(cut) and all(len(f.cells) == cut for f in kept)


def test_a_tiny_unknown_pocket_is_no_frontier():
    """Two unseen cells in seen open ground (as between a body and the robot's blind spot): not worth a walk."""
    m = LidarMap.for_fence(SMALL_FENCE)
    m.integrate(scan(scene(), 0.0, 0.0))
    assert frontier_goals(m, SMALL_FENCE, (0.0, 0.0)) == []
    r, c = m.cell(4.0, 3.0)
    m._known[r, c:c + 2] = False  # unit-level: punch the pocket into the map a real scan made
    inside = Geofence.of(SMALL_FENCE).mask(m.shape, m.x_min, m.y_min, m.resolution)
    assert frontier_cells(m, inside, 1).sum() == 10  # the ring of free cells around the two
    assert not frontier_cells(m, inside, 6).any()
    assert frontier_clusters(m, SMALL_FENCE, (0.0, 0.0), min_unknown_cells=1)
    assert frontier_clusters(m, SMALL_FENCE, (0.0, 0.0)) == []


_FRAMES = [((0.0, 0.0), 0.0), ((6.0, 3.0), 1.0), ((-4.0, -2.0), 2.0)]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(yaw=st.floats(-math.pi, math.pi), tx=st.floats(-20.0, 20.0), ty=st.floats(-20.0, 20.0),
       views=st.integers(1, 3), cx=st.floats(-8.0, 8.0), cy=st.floats(-8.0, 8.0),
       radii=st.lists(st.floats(3.0, 16.0), min_size=3, max_size=9), spin=st.floats(0.0, 2.0 * math.pi))
def test_frontiers_never_leave_a_random_fence_in_any_odometry_frame(yaw, tx, ty, views, cx, cy, radii, spin):
    """Scans relabelled into a random odometry frame, a random star-shaped fence around a random centre."""
    odom = rigid(yaw, tx, ty)
    angles = spin + 2.0 * math.pi * np.arange(len(radii)) / len(radii)
    centre = odom[:2, :2] @ np.array([cx, cy]) + odom[:2, 3]
    fence = [(float(centre[0] + r * math.cos(a)), float(centre[1] + r * math.sin(a))) for r, a in zip(radii, angles)]
    m = LidarMap.for_fence(fence)
    for (x, y), stamp in _FRAMES[:views]:
        m.integrate(relabel(scan(WORLD, x, y, stamp=stamp), odom))
    robot = tuple(float(v) for v in odom[:2, :2] @ np.array(_FRAMES[views - 1][0]) + odom[:2, 3])
    _check_frontiers(m, fence, robot)


@settings(max_examples=60, deadline=None)
@given(radii=st.lists(st.floats(0.5, 20.0), min_size=3, max_size=12), spin=st.floats(0.0, 2.0 * math.pi),
       points=st.lists(st.tuples(st.floats(-25.0, 25.0), st.floats(-25.0, 25.0)), min_size=1, max_size=40))
def test_geofence_inside_test_agrees_with_opencv(radii, spin, points):
    angles = spin + 2.0 * math.pi * np.arange(len(radii)) / len(radii)
    fence = [(r * math.cos(a), r * math.sin(a)) for r, a in zip(radii, angles)]
    geofence = Geofence.of(fence)
    for x, y in points:
        outside = _outside_by(fence, x, y)
        if abs(outside) > 1e-3:  # OpenCV works in float32: skip points on an edge
            assert bool(geofence.contains(x, y)) == (outside < 0.0), (x, y, outside)


@pytest.mark.parametrize("fence, robot, words", [
    ([(0.0, 0.0), (1.0, 0.0)], (0.0, 0.0), "at least 3 vertices"),
    ([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)], (0.0, 0.0), "no area"),
    ([(0.0, 0.0), (1.0, math.nan), (2.0, 0.0)], (0.0, 0.0), "finite"),
    ([(0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (0.0, 1.0, 1.0)], (0.0, 0.0), "vertices"),
    ([(-7.0, -7.0), (30.0, -7.0), (30.0, 8.0)], (0.0, 0.0), "beyond the map's bounds"),
    (SMALL_FENCE, (math.inf, 0.0), "robot_xy must be finite"),
    (SMALL_FENCE, "here", "robot_xy must be two numbers"),
])
def test_bad_fence_or_robot_position_gives_a_clear_value_error(fence, robot, words):
    m = LidarMap.for_fence(SMALL_FENCE)
    m.integrate(scan(WORLD, 0.0, 0.0))
    with pytest.raises(ValueError, match=words):
        frontier_goals(m, fence, robot)
    with pytest.raises(ValueError, match="min_cells"):
        frontier_goals(m, SMALL_FENCE, (0.0, 0.0), min_cells=0)


def test_goals_are_chosen_on_the_callers_planner_grid_when_it_is_more_careful():
    fence = [(-12.0, -12.0), (25.0, -12.0), (25.0, 12.0), (-12.0, 12.0)]
    m = LidarMap.for_fence(fence)
    m.integrate(scan(WORLD, 0.0, 0.0))
    default = frontier_goals(m, fence, (0.0, 0.0))
    # The caller's planner also keeps 1.5 m off the first default goal (unseen ground behind a surface, say).
    rows, cols = np.indices(m.shape)
    gx, gy = default[0]
    xs, ys = m.x_min + (cols + 0.5) * m.resolution, m.y_min + (rows + 0.5) * m.resolution
    blocked = m.planning_grid(0.6).blocked | (np.hypot(xs - gx, ys - gy) < 1.5)
    grid = OccupancyGrid(blocked=blocked, x_min=m.x_min, y_min=m.y_min, resolution=m.resolution)
    goals = frontier_goals(m, fence, (0.0, 0.0), blocked=blocked)
    assert goals and default[0] not in goals
    for x, y in goals:  # every goal offered is one that planner reaches
        assert grid.free(x, y) and math.hypot(x - gx, y - gy) >= 1.5
        assert astar(grid, (0.0, 0.0), [(x, y)]) is not None
    with pytest.raises(ValueError, match="blocked must be a mask of the map's shape"):
        frontier_goals(m, fence, (0.0, 0.0), blocked=blocked[1:])
