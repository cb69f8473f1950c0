"""The live operator view as an operator found it (issue 30): each fix rendered to text at 80 x 24 and 160 x 50.

Most tests draw hand-made snapshots; one short simulated run (stopped at 27 s of mission time, a few wall
seconds) gives the real thing for the multi-view window and a camera dropout: what the polygon walk
publishes, the fault's journal events, the report's ``faults`` and the recent-events line.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rich.console import Console

from backends.sim import Scenario, run_mission
from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from hardware.sim.robot import Fault, RobotConfig
from hardware.sim.world import Casualty, Site, Vitals, World
from mission.cli import build_parser
from mission.journal import snapshot_problem
from mission.loop import StopRequest
from mission.mission_config import MissionParams, WindowTimes
from mission.outputs import DEFAULT_RUN_SPEED, MissionOutputs
from mission.result import MissionResult
from mission.site_map import map_frame, robot_glyph, site_map
from mission.terminal import render
from skills.outcome import SkillOutcome

SIZES = [(80, 24), (160, 50)]
TABLE_ROW = re.compile(r"│ ([▶○✓≡])(?: [a-z]+)? +\d+ +(?:\d+\*?|-) ")  # a casualty's line: symbol, track, id


def draw(snap: dict, width: int, height: int) -> list[str]:
    """The screen as plain text lines, as a terminal of that size shows it."""
    console = Console(file=io.StringIO(), width=width, height=height, record=True, color_system=None)
    console.print(render(snap))
    lines = console.export_text().splitlines()
    assert len(lines) <= height and all(len(line) <= width for line in lines), (len(lines), max(map(len, lines)))
    return lines


def side_text(lines: list[str], width: int) -> str:
    """The right-hand column's words in reading order, borders gone: a line the panel wrapped reads as one."""
    side = [line[int(width * 0.58):] for line in lines]
    return " ".join(re.sub(r"[│╭╮╰╯─]", " ", "\n".join(side)).split())


# The site_12 tree during the multi-view window, as its journal holds it (at 160 x 50 the old view ended at
# "Multi-view window", at 80 x 24 at "Next casualty").
MULTIVIEW_NODES = [
    [0, "Mission", "RUNNING", ""], [1, "Setup", "SUCCESS", ""], [2, "Connect", "SUCCESS", "8 devices connected"],
    [2, "Power on", "SUCCESS", "power_on: done"], [2, "Stand", "SUCCESS", "stand: done"],
    [2, "Gimbal home", "SUCCESS", "gimbal home: done"], [1, "Triage", "RUNNING", ""],
    [2, "Detect people", "RUNNING", "4 people tracked"], [2, "Georeference", "RUNNING", "odometry is the site frame"],
    [2, "Time budget", "RUNNING", "1123 s of budget left"], [3, "Health guard", "RUNNING", "all devices healthy"],
    [4, "Until all reported", "RUNNING", "cycle 2"], [5, "Cycle", "RUNNING", ""], [6, "Next casualty", "RUNNING", ""],
    [7, "Select casualty", "SUCCESS", "track 3 at (6.0, 5.9)"], [7, "Keep the report", "RUNNING", ""],
    [8, "Inspect", "RUNNING", ""], [9, "Approach", "SUCCESS", "1 moves done"], [9, "Identify", "SUCCESS", ""],
    [10, "Read tag", "FAILURE", "no tag read in 20 s"], [10, "Use track id", "SUCCESS", "casualty_id 1003 (track)"],
    [9, "Tangent align", "SUCCESS", "3 moves done"], [9, "Face window", "SUCCESS", ""],
    [10, "Face capture", "SUCCESS", ""], [11, "Face timer", "SUCCESS", "face window closed"],
    [11, "Track face", "INVALID", "tracking face (arkit)"], [11, "Face frames", "INVALID", "225 frames"],
    [10, "Analyse face", "SUCCESS", "225 frames submitted"], [9, "Chest window", "SUCCESS", ""],
    [10, "Chest capture", "SUCCESS", ""], [11, "Chest timer", "SUCCESS", "chest window closed"],
    [11, "Track chest", "INVALID", "tracking chest (arkit)"], [11, "Chest frames", "INVALID", "300 frames"],
    [10, "Analyse chest", "SUCCESS", "300 frames submitted"], [9, "Multi-view window", "RUNNING", ""],
    [10, "Multi-view capture", "RUNNING", ""], [11, "Polygon walk", "RUNNING", "move 1/16"],
    [11, "Arm gaze", "RUNNING", "gazing 0.27"], [11, "Track hip", "RUNNING", "tracking hip (arkit)"],
    [11, "Watch for tag", "RUNNING", "looking for the tag"], [11, "Multi-view frames", "RUNNING", "12 frames"],
    [10, "Analyse multi-view", "INVALID", ""], [7, "Collect analyses", "INVALID", ""], [7, "Report", "INVALID", ""],
    [6, "Explore", "SUCCESS", "casualty detected"], [1, "Flush reports", "INVALID", ""],
]


def snapshot(**over) -> dict:
    snap = {"t": 74.8, "nodes": MULTIVIEW_NODES, "window": None, "gimbal": {"yaw_deg": 35.0, "limit_deg": 170.0},
            "robot": {"x": 4.2, "y": 4.4, "yaw_deg": 0.0, "state": "standing"},
            "casualties": [{"track": 3, "casualty_id": 1003, "id_source": "track", "state": "inspecting",
                            "odom": [5.94, 6.01], "fields": {"hr": 72.4}}],
            "reports": 0, "paused": "", "site": {"fence": [[0.0, 0.0], [40.0, 0.0], [40.0, 30.0], [0.0, 30.0]]},
            "events": [], "faults": 0}
    snap.update(over)
    assert snapshot_problem(snap) == ""  # a journal holding it replays
    return snap


# --- the multi-view window -------------------------------------------------------------------------------------


@pytest.mark.parametrize("width, height", SIZES)
def test_the_multiview_window_shows_its_instruction_countdown_and_viewpoint(width, height):
    window = {"name": "multiview", "remaining_s": 41.6, "instruction": "walk the polygon, gimbal on the hip",
              "progress": "viewpoint 3 of 8", "estimated": True}
    text = "\n".join(draw(snapshot(window=window), width, height))
    assert "no capture window open" not in text
    assert "MULTIVIEW window  ~42 s left" in text  # the walk's estimate, marked as one
    assert "viewpoint 3 of 8" in text and "walk the polygon" in text


# --- the tree -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("width, height", SIZES)
def test_the_running_branch_is_always_on_screen_and_finished_branches_are_folded(width, height):
    text = "\n".join(draw(snapshot(), width, height))
    for name in ("Polygon walk", "Arm gaze", "Track hip", "Watch for tag", "Multi-view frames", "Multi-view capture",
                 "Multi-view window", "Inspect", "Next casualty"):
        assert f"▶ {name}" in text, name
    assert "Face timer" not in text and "Connect" not in text  # inside finished windows and the setup: folded
    if height >= 50:  # room for the whole visible tree: the folded branches say how much they hold
        assert "✓ Setup ▸4" in text and "✓ Face window ▸5" in text and "○ Flush reports" in text
        assert "▶ Detect people" in text
    assert "▶ running" in text or "▶ run" in text  # the symbols' legend on the panel's border


# --- the casualty table ---------------------------------------------------------------------------------------


def _casualties(n: int) -> list[dict]:
    states = ["reported", "pending", "merged", "inspecting"]  # the one inspected is the fourth detected
    return [{"track": k + 1, "casualty_id": (7 + k) if k % 3 else 1001 + k, "id_source": "tag" if k % 3 else "track",
             "state": states[k % 4] if k < 4 else states[k % 3], "odom": [1.5 * k, 2.0 + k],
             "fields": {"hr": 60 + k} if k < 6 else {}} for k in range(n)]


@pytest.mark.parametrize("width, height", SIZES)
def test_the_casualty_table_shows_what_fits_and_says_how_many_more(width, height):
    lines = draw(snapshot(casualties=_casualties(14)), width, height)
    text = "\n".join(lines)
    rows = [line for line in lines if TABLE_ROW.match(line)]  # one table line per casualty shown
    more = re.search(r"… (\d+) more", text)
    if more:
        assert len(rows) + int(more.group(1)) == 14
        assert height < 50
    else:
        assert len(rows) == 14
    assert rows[0].startswith("│ ▶")  # the casualty being inspected comes first
    assert "casualties (14)" in text


@pytest.mark.parametrize("width, height", SIZES)
def test_status_symbols_the_odom_column_the_fallback_ids_and_the_compass_marks_are_explained(width, height):
    text = "\n".join(draw(snapshot(casualties=_casualties(4)), width, height))
    assert re.search("▶ inspect(ing)? +○ wait(ing)? +✓ reported +≡ merged", text)  # the legend of the state symbols
    rows = {TABLE_ROW.match(line).group(1) for line in text.splitlines() if TABLE_ROW.match(line)}
    assert rows == {"▶", "○", "✓", "≡"}  # each state its own symbol, not colour alone
    assert "1001*" in text and "id*: no tag read, 1000 + track" in text
    assert "odom" in text and "odom: x, y in metres, odometry frame" in text
    assert "F robot front, | cable-wrap limit" in text


# --- faults ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("width, height", SIZES)
def test_a_fault_is_on_screen_in_the_recent_events(width, height):
    events = [[63.0, "FAULT gimbal_camera: no frames for 3.0 s in the multiview window", "fault"]]
    text = side_text(draw(snapshot(events=events, faults=1), width, height), width)
    assert "63.0 s FAULT gimbal_camera: no frames for 3.0 s" in text
    assert "robot · 1 fault open" in text


class CountingSkill:
    """A multi-view skill that only counts its frames: the run is about the window, not the analysis."""

    def analyse(self, frames) -> SkillOutcome:
        return SkillOutcome(fields={}, reasons={"trauma_lower_ext": f"{len(frames)} frames counted"})


DROPOUT_AT_S, STOP_AT_S = 18.0, 27.0  # the polygon walk starts at 16.65 s in this scenario


@pytest.fixture(scope="module")
def short_run():
    """One casualty, short windows, the gimbal camera out for 6 s during the polygon walk; stopped at 27 s."""
    casualty = Casualty("A", 6.0, 5.0, heading=0.3, tag_id=7, vitals=Vitals(heart_rate_bpm=84.0))
    world = World(site=Site(0, 0, 12, 10), origin=GeoOrigin(39.0, -77.0), casualties=(casualty,))
    params = MissionParams(time_budget_s=200.0, polygon_steps=4, mapping="truth",
                           windows=WindowTimes(identify_s=5, settle_s=0.5, face_s=2, chest_s=2))
    scenario = Scenario(name="live view", path="<test>", seed=5, world=world,
                        robot=RobotConfig(start=SE2(1.5, 1.5, 0.0)), mission=params,
                        faults=(Fault(at_s=DROPOUT_AT_S, kind="camera_dropout", device="gimbal_camera", duration_s=6.0),))
    stop, snaps, events = StopRequest(), [], []

    def observe(snap: dict) -> None:
        snaps.append(json.loads(json.dumps(snap)))  # as the journal keeps it
        if snap["t"] >= STOP_AT_S:
            stop.request("test")
    result = run_mission(scenario, skills={"multiview": CountingSkill()}, observers=[observe],
                         journal=events.append, stop=stop)
    return result, snaps, events


def test_the_polygon_walk_publishes_the_multiview_window_with_a_falling_estimate(short_run):
    _, snaps, _ = short_run
    walking = [s for s in snaps if (s["window"] or {}).get("name") == "multiview" and s["window"].get("estimated")]
    assert len(walking) >= 5
    left = [s["window"]["remaining_s"] for s in walking]
    assert all(b <= a + 1e-6 for a, b in zip(left, left[1:]))  # a countdown: it never goes up
    # The estimate is the time the walk's moves take: 4 sides of 2 r sin(pi/4) = 3.54 m at the walk's pace.
    assert 20.0 < left[0] < 120.0
    assert walking[0]["window"]["progress"] == "viewpoint 1 of 4"
    for width, height in SIZES:
        text = "\n".join(draw(walking[-1], width, height))
        assert "MULTIVIEW window" in text and "no capture window open" not in text


def test_a_camera_dropout_leaves_a_trace_in_the_journal_the_report_and_on_screen(short_run, tmp_path):
    result, snaps, events = short_run
    faults = [e for e in events if e["event"] in ("fault", "fault_cleared")]
    assert [(e["event"], e["device"], e["kind"]) for e in faults] == [
        ("fault", "gimbal_camera", "no_frames"), ("fault_cleared", "gimbal_camera", "no_frames")]
    # At 1 frame a second a window calls a camera silent after 3 s; the frames come back when the 6 s are over.
    assert faults[0]["t"] == pytest.approx(DROPOUT_AT_S + 3.0, abs=1.05)
    assert faults[1]["t"] == pytest.approx(DROPOUT_AT_S + 6.0, abs=1.05)
    assert result.to_json()["faults"] == [{"t": faults[0]["t"], "device": "gimbal_camera", "kind": "no_frames",
                                           "reason": faults[0]["reason"], "cleared_t": faults[1]["t"]}]
    shown = next(s for s in snaps if s["t"] >= faults[0]["t"])
    assert shown["faults"] == 1
    for width, height in SIZES:
        assert "FAULT gimbal_camera: no frames" in side_text(draw(shown, width, height), width)
    # The report file a killed run leaves holds the faults seen so far, beside the reports.
    report = tmp_path / "report.json"
    args = argparse.Namespace(headless=True, report=str(report), journal=None)
    outputs = MissionOutputs.open(args, header={})
    for event in faults:
        outputs.event(event)
    outputs.event({"t": 30.0, "event": "report", "body": {"casualty_id": 7}})
    assert json.loads(report.read_text())["faults"] == result.to_json()["faults"]
    outputs.finish(MissionResult(reports=[], casualties=[], score=None, faults=result.faults))
    assert json.loads(report.read_text())["faults"] == result.to_json()["faults"]


# --- the pace ---------------------------------------------------------------------------------------------------


def test_the_live_view_runs_at_a_readable_pace_unless_told_and_headless_is_not_paced():
    run = build_parser().parse_args(["run", "scenarios/demo.yaml"])
    assert run.speed == DEFAULT_RUN_SPEED == 5.0
    assert build_parser().parse_args(["run", "scenarios/demo.yaml", "--speed", "20"]).speed == 20.0
    headless = MissionOutputs(argparse.Namespace(headless=True, report=None, journal=None, speed=5.0), None)
    assert headless.live is None and len(headless.observers) == 1  # the printer only: nothing waits on the wall


# --- the site map ---------------------------------------------------------------------------------------------


def _glyph_at(text: str, col: int, row: int) -> str:
    return text.splitlines()[row][col]


@pytest.mark.parametrize("yaw_deg, arrow", [(0.0, "→"), (90.0, "↑"), (180.0, "←"), (-90.0, "↓"), (45.0, "↗")])
def test_the_robot_glyph_is_in_the_cell_of_its_pose_and_points_along_its_heading(yaw_deg, arrow):
    # A 40 m x 20 m site in 40 x 10 cells: a cell is 1 m across and 2 m down, row 0 at the north edge.
    snap = snapshot(robot={"x": 10.5, "y": 4.5, "yaw_deg": yaw_deg, "state": "standing"}, casualties=[],
                    site={"fence": [[0.0, 0.0], [40.0, 0.0], [40.0, 20.0], [0.0, 20.0]]})
    text, frame = site_map(snap, 40, 10)
    assert (frame.cols, frame.rows, frame.scale) == (40, 10, pytest.approx(1.0))
    assert _glyph_at(text.plain, 10, 7) == arrow  # column 10 (10-11 m), row 7 (from the top: 6-4 m)
    assert text.plain.count(arrow) == 1


@settings(max_examples=60, deadline=None)
@given(w=st.floats(5.0, 200.0), h=st.floats(5.0, 200.0), fx=st.floats(0.0, 1.0), fy=st.floats(0.0, 1.0),
       yaw=st.floats(-180.0, 180.0), cols=st.integers(8, 70), rows=st.integers(4, 30))
def test_the_map_fits_its_space_and_puts_the_robot_within_a_cell_of_its_pose(w, h, fx, fy, yaw, cols, rows):
    x, y = fx * w, fy * h
    snap = snapshot(robot={"x": x, "y": y, "yaw_deg": yaw, "state": "standing"}, casualties=[],
                    site={"fence": [[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]})
    text, frame = site_map(snap, cols, rows)
    lines = text.plain.splitlines()
    assert len(lines) == frame.rows <= rows and all(len(line) == frame.cols <= cols for line in lines)
    assert frame.cols == cols or frame.rows == rows  # it uses the space it gets in one direction at least
    glyph = robot_glyph(yaw)
    (row, col), = [(r, c) for r, line in enumerate(lines) for c, ch in enumerate(line) if ch == glyph]
    # The cell's centre in metres is within half a cell of the pose (a cell: scale across, 2 x scale down).
    assert abs((col + 0.5) * frame.scale - x) <= frame.scale / 2 + 1e-6
    assert abs(h - (row + 0.5) * 2 * frame.scale - y) <= frame.scale + 1e-6
    assert abs(((math.degrees(math.atan2(*{"→": (0, 1), "↗": (1, 1), "↑": (1, 0), "↖": (1, -1), "←": (0, -1),
                                            "↙": (-1, -1), "↓": (-1, 0), "↘": (-1, 1)}[glyph])) - yaw) + 180) % 360
               - 180) <= 22.5 + 1e-6


def test_map_frame_keeps_the_sites_proportions():
    frame = map_frame([(0.0, 0.0), (60.0, 0.0), (60.0, 10.0), (0.0, 10.0)], 30, 20)
    assert frame.cols == 30 and frame.scale == pytest.approx(2.0) and frame.rows == 3  # 10 m / (2 x 2 m) -> 3 rows


@pytest.mark.parametrize("width, height", SIZES)
def test_the_site_map_panel_shows_the_site_the_robot_and_each_casualty_state(width, height):
    casualties = [{"track": 1, "casualty_id": 7, "id_source": "tag", "state": "reported", "odom": [30.0, 25.0],
                   "fields": {}},
                  {"track": 2, "casualty_id": None, "state": "pending", "odom": [35.0, 5.0], "fields": {}}]
    text = "\n".join(draw(snapshot(casualties=casualties), width, height))
    assert "site map" in text and "→" in text  # the robot, heading east
    map_lines = [line for line in text.splitlines() if "⡇" in line or "⢸" in line]
    assert any("✓" in line for line in map_lines) and any("○" in line for line in map_lines)
