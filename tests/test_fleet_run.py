"""Two simulated robots and the station in separate processes over loopback Zenoh, in lockstep.

A small site (two casualties, a modelled people sensor, short windows, no window skills) keeps each run to a
few seconds of CPU; the site_24_two figures are ``bench/fleet_acceptance.py``'s.
"""

from __future__ import annotations

import collections

import pytest

pytest.importorskip("zenoh")
httpx = pytest.importorskip("httpx")

from backends.sim import load_scenario  # noqa: E402
from backends.sim.fleet import FleetResult, run_fleet  # noqa: E402
from mission.fleet import keys  # noqa: E402
from mission.fleet.transport import Endpoints, Transport  # noqa: E402

SITE = """
name: fleet_tiny
seed: 4
site:
  bounds: [0, 0, 18, 10]
  origin: {latitude: 39.0002, longitude: -77.0004}
casualties:
  - {name: A, position: [4, 5], heading_deg: 30, posture: supine, tag_id: 5}
  - {name: B, position: [14, 5], heading_deg: 200, posture: supine, tag_id: 7}
robots:
  - {name: alpha, start: {x: 1, y: 1, yaw_deg: 30}}
  - {name: bravo, start: {x: 17, y: 9, yaw_deg: 210}}
people_sensor: {kind: modelled}
mission:
  radius_m: 2.0
  polygon_steps: 4
  time_budget_s: 150
  exploration_spacing_m: 6
  mapping: truth
  windows: {identify_s: 10, settle_s: 1, face_s: 4, chest_s: 4}
"""


def _check_shared_work(result: FleetResult) -> None:
    ids = [r["casualty_id"] for r in result.reports]
    assert sorted(ids) == [5, 7] and result.score["matched"] == 2  # both casualties, each reported once
    assert result.inspected_by_two() == []
    assert {c["reported_by"] for c in result.casualties} == {"alpha", "bravo"}  # the work was shared
    assert all(a["exit"] == 0 and a["unacked"] == [] for a in result.robots.values())


def _junk(team: str, i: int) -> tuple[str, bytes]:
    """Malformed or foreign messages on the keys the station (90) and the robots (10) listen to."""
    if i >= 90:
        key = keys.robot_key(team, ("alpha", "bravo")[i % 2], "claims")
        return key, b'{"v": 1, "kind": "claims", "team": "' + team.encode() + b'", "robot": 3}'
    topic = ("detections", "state", "results", "tree", "stepped")[i % 5]
    payloads = [b"\x00\xff" * i, b'{"v": 99, "kind": "' + topic.encode() + b'"}',
                b'{"v": 1, "kind": "' + topic.encode() + b'", "team": "someone-else", "robot": "alpha"}']
    return keys.robot_key(team, ("alpha", "bravo")[i % 2], topic), payloads[i % 3]


def test_two_robots_share_the_site_deterministically_and_ignore_malformed_messages(write_scenario):
    scenario = load_scenario(write_scenario(SITE))
    first = run_fleet(scenario, skills=False)
    _check_shared_work(first)
    assert first.dropped == 0

    where: list[str] = []
    sent: list[int] = []

    def inject(k: int, t: float, procs) -> None:
        if k == 40 and not sent:
            noise = Transport(Endpoints(mode="client", connect=(where[0],)))
            try:
                for i in range(100):
                    noise.put(*_junk(where[1], i))
                    sent.append(i)
            finally:
                noise.close()

    second = run_fleet(scenario, skills=False, on_tick=inject, endpoint_out=where)
    assert len(sent) == 100
    assert second.dropped == 90 and sum(a["dropped"] for a in second.robots.values()) == 10
    _check_shared_work(second)
    # The same run, byte for byte: reports, the casualty table, when each robot finished.
    assert second.reports == first.reports
    assert second.casualties == first.casualties
    assert [(a["t"], a["inspected_tracks"]) for a in second.robots.values()] == \
        [(a["t"], a["inspected_tracks"]) for a in first.robots.values()]


def test_a_cut_station_link_loses_no_result_and_duplicates_no_report(write_scenario, tmp_path):
    """alpha's link is cut for 70 s from 40 s. The station gives up on it after 15 s (its holds go to bravo,
    busy with B until after the link is back); alpha, 10 s out of reach, sends the result it makes in the cut
    through its own outbox to the reference server. Once the link is back the station learns of it and sends
    it no second time: the server holds each casualty once, and every result reached the station."""
    from backends.dtc_server.config import ServerConfig
    from backends.dtc_server.serve import ServerThread
    from backends.sim.fleet import RobotOutboxes
    from hardware.clock import WallClock
    from mission.reporting.session import ReportSession, ServerOptions

    token = tmp_path / "token.txt"
    token.write_text("fleet-fallback-token-1\n")
    path = write_scenario(SITE)
    server = ServerThread(ServerConfig(scenario_path=path, token="fleet-fallback-token-1", store_path=tmp_path / "runs.db"))
    server.start()
    try:
        options = ServerOptions(url=server.url, api="event2", outbox=str(tmp_path / "station.db"),
                                token_file=str(token), drain_s=10.0)
        session = ReportSession.open(options, {"station": "test"}, WallClock())
        session.start()
        result = run_fleet(load_scenario(path), skills=False, reporter=session.reporter, silence_timeout_s=15.0,
                           cuts={"alpha": [(40.0, 70.0)]},
                           robot_outboxes=RobotOutboxes(server.url, str(token), str(tmp_path), after_s=10.0))
        counts, _ = session.finish()
        board = httpx.get(f"{server.url}/api/scoreboard", timeout=5).json()
    finally:
        server.stop()
    events = [e["event"] for e in result.events if e["robot"] == "alpha"]
    assert "silent" in events and "back" in events  # the station gave up on it, then heard it again
    alpha = result.robots["alpha"]
    assert [what for _, what in alpha["link_log"] if what.startswith("link")] == ["link cut", "link restored"]
    assert alpha["self_reported"] == ["alpha-1"], alpha["link_log"]  # its result in the cut: by its own outbox
    assert alpha["outbox"]["accepted"] == 1
    assert [e["casualty_id"] for e in result.events if e.get("by") == "robot outbox"] == [5]  # the station learnt it
    assert counts["accepted"] == 1  # and sent only bravo's
    accepted = collections.Counter(r["casualty_id"] for r in board["reports"] if r["status"] == "accepted")
    assert accepted == {5: 1, 7: 1}  # no report lost, none sent twice
    ids = [r["casualty_id"] for r in result.reports]
    assert len(ids) == len(set(ids)) and result.score["matched"] == 2 and result.duplicates["sent_twice"] == 0
    assert all(a["exit"] == 0 and a["unacked"] == [] for a in result.robots.values())
    sent = sum(a["results_sent"] for a in result.robots.values())
    acked = len(result.reports) + sum(result.duplicates[k] for k in ("inspected_again", "flush_dropped", "same_tag"))
    assert acked == sent  # every result a robot made reached the station: reported once, or known a duplicate


FIELD_WORLD = """
name: fleet_field
seed: 3
site: {bounds: [0, 0, 10, 8], origin: {latitude: 39.0002, longitude: -77.0004}}
casualties:
  - {name: A, position: [5, 4], heading_deg: 30, posture: supine, tag_id: 5}
robot: {start: {x: 1.5, y: 1.5, yaw_deg: 30}}
people_sensor: {kind: modelled}
"""
FIELD_MISSION = """
name: fleet_field
site: {bounds: [0, 0, 10, 8], origin: {latitude: 39.0002, longitude: -77.0004}}
mission: {radius_m: 2.0, polygon_steps: 4, time_budget_s: 100, windows: {identify_s: 10, settle_s: 1, face_s: 4, chest_s: 4}}
"""
FIELD_ROBOT = "name: rover\nmission: mission.yaml\nbackends:\n  sim: {world: world.yaml}\ndevices:\n" + "".join(
    f"  {d}: {{backend: sim}}\n" for d in ("base", "arm", "gimbal", "gimbal_camera", "hand_camera", "arkit", "speaker",
                                            "lidar"))


def test_a_field_robot_joins_the_station_holds_and_reports_through_it(tmp_path):
    """``triage field robot.yaml --fleet station.yaml`` (all devices simulated, 10x wall clock) and ``triage
    station`` as two processes over loopback Zenoh: the robot joins, is given its casualty, and the station
    sends its report (the robot file has no server: the station's report is the only one)."""
    import json
    import math
    import os
    import signal
    import socket
    import subprocess
    import sys
    import threading
    from pathlib import Path

    from hardware.geodesy import GeoOrigin
    from mission.fleet.transport import free_loopback_endpoint

    for name, text in (("world.yaml", FIELD_WORLD), ("mission.yaml", FIELD_MISSION), ("robot.yaml", FIELD_ROBOT)):
        (tmp_path / name).write_text(text)
    endpoint = free_loopback_endpoint()
    (tmp_path / "station.yaml").write_text(f"team: fieldtest\nlisten: [{endpoint}]\nconnect: [{endpoint}]\n"
                                           "inspect_s: 40\n")
    repo = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(repo) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cli = [sys.executable, "-m", "mission.cli"]
    station = subprocess.Popen(cli + ["station", str(tmp_path / "station.yaml"), "--headless", "--for", "120",
                                      "--report", str(tmp_path / "station.json")],
                               cwd=repo, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(endpoint.rsplit(":", 1)[1])
        listening, pause = False, threading.Event()
        for _ in range(300):  # a wall-clock wait for a real socket, never asserted on
            with socket.socket() as s:
                listening = s.connect_ex(("127.0.0.1", port)) == 0
            if listening or station.poll() is not None:
                break
            pause.wait(0.05)
        assert listening, station.communicate()
        robot = subprocess.run(cli + ["field", str(tmp_path / "robot.yaml"), "--fleet", str(tmp_path / "station.yaml"),
                                      "--headless", "--time-scale", "10", "--report", str(tmp_path / "robot.json")],
                               cwd=repo, env=env, capture_output=True, text=True, timeout=120)
        assert robot.returncode == 0, robot.stderr[-2000:]
    finally:
        station.send_signal(signal.SIGINT)
        out, err = station.communicate(timeout=60)
    assert station.returncode == 0, err[-2000:]
    report = json.loads((tmp_path / "station.json").read_text())
    assert len(report["reports"]) == 1, report  # one report, from the station (tag 5, or a fallback id if the budget ran out first)
    [sent] = report["reports"]
    x, y = GeoOrigin(39.0002, -77.0004).to_local(sent["location"]["latitude"], sent["location"]["longitude"])
    assert sent["casualty_id"] in (5, 1001) and math.hypot(x - 5.0, y - 4.0) < 1.0
    [row] = report["casualties"]
    assert row["reported_by"] == "rover" and row["inspected_by"] == ["rover"]  # it held it and inspected it
    events = [(e["robot"], e["event"]) for e in report["events"]]
    assert events[0] == ("rover", "joined") and ("rover", "reported") in events and ("rover", "finished") in events
    assert [r["casualty_id"] for r in json.loads((tmp_path / "robot.json").read_text())["reports"]] == \
        [sent["casualty_id"]]
