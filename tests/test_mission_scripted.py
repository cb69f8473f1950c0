"""Scripted missions on the simulated robot, on the simulated clock: what the tree did, in order.

The plain one-casualty run is made once per module and read by the tests that ask different things of it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.geodesy import GeoOrigin
from hardware.sim.world import Box, Casualty, Site, World
from hardware.sim.robot import RobotConfig
from hardware.geometry import SE2
from backends.sim import Scenario, load_scenario, run_mission
from mission.mission_config import MissionParams

INSPECTION_ORDER = ["Select casualty", "Approach", "Read tag", "Tangent align", "Face window", "Chest window",
                    "Multi-view window", "Report"]


def _scenario(casualties, obstacles=(), start=SE2(2.0, 2.0, 0.0), budget=600.0, **mission) -> Scenario:
    world = World(site=Site(0, 0, 24, 20), origin=GeoOrigin(39.0, -77.0), obstacles=tuple(obstacles),
                  casualties=tuple(casualties))
    return Scenario(name="test", path="<test>", seed=5, world=world, robot=RobotConfig(start=start),
                    mission=MissionParams(time_budget_s=budget, **mission))


def _first_success(transitions, name):
    return next(t for t, n, s in transitions if n == name and s == "SUCCESS")


@pytest.fixture(scope="module")
def one_casualty():
    """One tagged casualty in the open, no window skills: the run two tests read different things from."""
    return run_mission(_scenario([Casualty("A", 10.0, 8.0, heading=0.3, tag_id=7)]))


def test_one_casualty_passes_every_phase_in_order(one_casualty):
    result = one_casualty
    times = [_first_success(result.transitions, name) for name in INSPECTION_ORDER]
    assert times == sorted(times)
    assert result.status == "SUCCESS"
    assert [r["casualty_id"] for r in result.reports] == [7]
    assert result.score["casualties"][0]["points"]["location"] == 5
    # Each capture window lasted its configured time on the clock (settle + window).
    w = MissionParams().windows
    face_start = next(t for t, n, s in result.transitions if n == "Face timer" and s == "RUNNING")
    assert math.isclose(_first_success(result.transitions, "Face timer") - face_start, w.settle_s + w.face_s, abs_tol=0.06)


def test_window_without_skill_leaves_fields_out_with_reason(one_casualty):
    result = one_casualty
    report, notes = result.reports[0], result.casualties[0]
    assert "hr" not in report and "rr" not in report
    assert notes["missing"]["hr"] == "no skill registered for the face window"
    assert notes["missing"]["trauma_lower_ext"] == "no skill registered for the multiview window"


def _segment_clear(box: Box, a: list[float], b: list[float], margin: float) -> bool:
    return all(not box.contains(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), margin) for f in np.linspace(0, 1, 50))


def test_casualty_hidden_behind_a_wall_is_found_and_reached_by_a_planned_path():
    """The wall is taller than the LiDAR: the casualty is in its shadow, so only exploring the map's frontiers
    finds it, and the approach is planned on the map the robot built, around the wall."""
    wall = Box(10.0, 6.0, 1.0, 9.0, height=2.0)
    events = []
    result = run_mission(_scenario([Casualty("B", 15.0, 5.0, tag_id=9)], obstacles=[wall], start=SE2(4.0, 5.0, 0.0)),
                         journal=events.append)
    paths = [e for e in events if e["event"] == "path" and e["behaviour"] == "Approach"]
    assert paths
    # Every leg of the planned path keeps the body (0.35 m) clear of the wall.
    waypoints = paths[0]["waypoints"]
    assert all(_segment_clear(wall, a, b, 0.35) for a, b in zip(waypoints, waypoints[1:]))
    assert [r["casualty_id"] for r in result.reports] == [9]
    approach = next(n for n in result.casualties if n["casualty_id"] == 9)
    assert not any("Approach" in f for f in approach["failures"])
    assert result.score["casualties"][0]["points"]["location"] == 5


def test_unreadable_tag_is_reported_with_track_id_and_reason():
    result = run_mission(_scenario([Casualty("C", 10.0, 8.0, tag_id=None)]))
    assert len(result.reports) == 1
    notes = result.casualties[0]
    assert notes["id_source"] == "track"
    assert result.reports[0]["casualty_id"] >= 1000
    assert "no tag read in 20 s" in notes["missing"]["casualty_id"]


def test_time_budget_stops_the_mission_and_keeps_reports():
    casualties = [Casualty(f"P{i}", 6.0 + 4.0 * i, 14.0, tag_id=i + 1) for i in range(4)]
    result = run_mission(_scenario(casualties, budget=150.0))
    stop = _first_success(result.transitions, "Time budget")
    assert 150.0 <= stop <= 150.2
    assert result.end_time_s <= 150.2
    # Whatever was seen is reported: the one under inspection and any never reached (location only).
    assert len(result.reports) >= 1
    assert all("location" in r for r in result.reports)


def test_scenario_file_runs_and_meets_its_expectations(scenario_dir):
    scenario = load_scenario(str(scenario_dir / "obstacle.yaml"))
    result = run_mission(scenario)
    assert len(result.reports) == scenario.expected.reported
    assert result.score["total"] >= 5


def test_viewpoints_inside_an_obstacle_are_skipped_and_reported():
    # A crate 2.5 m east of the casualty sits on the inspection circle.
    crate = Box(12.6, 8.0, 0.8, 1.6, height=1.0)
    result = run_mission(_scenario([Casualty("D", 10.0, 8.0, tag_id=11)], obstacles=[crate], start=SE2(3.0, 3.0, 0.0)))
    assert len(result.reports) == 1
    notes = result.casualties[0]
    viewpoints = notes["windows"]["viewpoints"]
    assert len(viewpoints["visited"]) + len(viewpoints["lost"]) == viewpoints["planned"] == 8
    assert len(viewpoints["visited"]) >= 6, viewpoints  # moved out of the crate's way, not given up
    assert not any("blocked by an obstacle" in f for f in notes["failures"]), notes["failures"]
