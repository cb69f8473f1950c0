"""The fleet's messages, station and allocation, without a network: validation, drops, fusion, holds."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings, strategies as st

from mission.fleet import keys
from mission.fleet.allocation import Candidate, RobotPlan, allocate
from mission.fleet.messages import (BadMessage, Claims, Detections, Hold, Result, State, Stepped, Tick, TrackSeen,
                                    decode)
from mission.fleet.station import Station, StationConfig
from mission.runtime import MemoryReporter

TEAM = "t1"


def _station(timeout_s: float = 30.0) -> tuple[Station, MemoryReporter]:
    reporter = MemoryReporter()
    travel = lambda a, b: math.hypot(b[0] - a[0], b[1] - a[1])  # noqa: E731 (an open site: straight lines)
    return Station(StationConfig(team=TEAM, silence_timeout_s=timeout_s, speed_mps=1.0, inspect_s=60.0),
                   reporter, travel), reporter


def _send(station: Station, msg) -> None:
    station.receive(keys.robot_key(TEAM, msg.robot, msg.KIND), msg.encode())


def test_every_message_survives_the_wire_and_is_checked_against_its_key():
    msgs = [Detections(team=TEAM, robot="a", seq=1, t=2.5, tracks=[TrackSeen(3, 1.5, -2.0, "pending")]),
            State(team=TEAM, robot="a", seq=2, t=3.0, x=1.0, y=2.0, inspecting=4, remaining_s=100.0),
            Result(team=TEAM, robot="a", seq=3, t=4.0, result_id="a-1", track=3, casualty=1, held=True,
                   body={"casualty_id": 5, "team": "x"}),
            Claims(team=TEAM, robot="a", version=7, holds=[Hold(1, 2.0, 3.0, [3])], acked=["a-1"], settled=True),
            Stepped(team=TEAM, robot="a", k=9, seq=3)]
    for m in msgs:
        assert decode(keys.robot_key(TEAM, "a", m.KIND), m.encode(), TEAM) == m
    tick = Tick(team=TEAM, robot="station", k=2, t=0.5, plans={"a": 3})
    assert decode(keys.station_key(TEAM, "tick"), tick.encode(), TEAM) == tick
    state = msgs[1].encode()
    with pytest.raises(BadMessage, match="foreign team"):
        decode(keys.robot_key("t2", "a", "state"), state, TEAM)
    with pytest.raises(BadMessage, match="robot 'a' in a message on robot 'b'"):
        decode(keys.robot_key(TEAM, "b", "state"), state, TEAM)
    with pytest.raises(BadMessage, match="on the 'detections' key"):
        decode(keys.robot_key(TEAM, "a", "detections"), state, TEAM)


def _malformed(i: int) -> tuple[str, bytes]:
    """A hundred different ways a message on the fleet's keys can be wrong."""
    good = json.loads(State(team=TEAM, robot="a", seq=1, x=1.0, y=1.0, remaining_s=50.0).encode())
    key = keys.robot_key(TEAM, "a", "state")
    kind = i % 10
    if kind == 0:
        return key, bytes([i, 255, 0, 7]) * (i + 1)  # binary noise
    if kind == 1:
        return key, b"{" * (i + 1)  # broken JSON
    if kind == 2:
        return key, json.dumps([i, "state"]).encode()  # not an object
    if kind == 3:
        return key, json.dumps(good | {"v": 2 + i}).encode()  # another schema version
    if kind == 4:
        return key, json.dumps(good | {"team": f"other{i}"}).encode()  # a foreign team
    if kind == 5:
        return key, json.dumps(good | {"x": "far"}).encode()  # a wrong type
    if kind == 6:
        return key, json.dumps(good | {"seq": -i - 1}).encode()  # out of range
    if kind == 7:
        return key, json.dumps({k: v for k, v in good.items() if k != "robot"}).encode()  # a field missing
    if kind == 8:
        return keys.robot_key(TEAM, "a", "results"), json.dumps(
            good | {"kind": "results", "body": {"casualty_id": "seven"}}).encode()  # a body that is no report
    return key, json.dumps(good | {"extra_field": i}).encode()  # a field nobody knows


def test_a_hundred_malformed_messages_are_each_counted_and_dropped():
    station, reporter = _station()
    for i in range(100):
        station.receive(*_malformed(i))
    assert station.step(1.0) == []
    assert station.drops.total == 100
    assert station.robots == {} and station.fusion.casualties == {} and reporter.sent == []
    _send(station, State(team=TEAM, robot="a", seq=1, x=1.0, y=1.0, remaining_s=50.0))  # a good one still counts
    station.step(2.0)
    assert list(station.robots) == ["a"] and station.drops.total == 100


def test_one_casualty_seen_by_two_robots_is_one_entry_reported_once():
    station, reporter = _station()
    _send(station, State(team=TEAM, robot="a", seq=1, x=0.0, y=0.0, remaining_s=900.0))
    _send(station, State(team=TEAM, robot="b", seq=1, x=20.0, y=0.0, remaining_s=900.0))
    _send(station, Detections(team=TEAM, robot="a", seq=2, tracks=[TrackSeen(1, 10.0, 0.0, "pending")]))
    _send(station, Detections(team=TEAM, robot="b", seq=2, tracks=[TrackSeen(4, 10.6, 0.4, "pending")]))
    claims = {c.robot: c for c in station.step(1.0)}
    assert len(station.fusion.casualties) == 1
    c = station.fusion.casualties[1]
    assert sorted(c.tracks) == [("a", 1), ("b", 4)]
    assert math.isclose(c.x, 10.3, abs_tol=1e-9) and math.isclose(c.y, 0.2, abs_tol=1e-9)
    holders = [r for r, cl in claims.items() if cl.holds]
    assert len(holders) == 1  # held by one robot only; a tie in distance goes to the lower name
    body = {"casualty_id": 1001}
    for robot, track, seq in (("a", 1, 3), ("b", 4, 3)):  # both report it (b from a flush), a twice (re-sent)
        _send(station, Result(team=TEAM, robot=robot, seq=seq, result_id=f"{robot}-1", track=track, casualty=1,
                              held=robot == holders[0], body=body))
    _send(station, Result(team=TEAM, robot="a", seq=4, result_id="a-1", track=1, casualty=1, held=True, body=body))
    claims = {c.robot: c for c in station.step(2.0)}
    assert len(reporter.sent) == 1
    assert reporter.sent[0]["casualty_id"] == 1001  # the fallback id renumbered by the fused casualty (1)
    assert claims["a"].acked == ["a-1"] and claims["b"].acked == ["b-1"]
    assert station.duplicates["resent"] == 1


@settings(max_examples=60, deadline=None)
@given(casualties=st.lists(st.tuples(st.floats(0, 50), st.floats(0, 30)), min_size=0, max_size=12),
       robots=st.lists(st.tuples(st.floats(0, 50), st.floats(0, 30), st.floats(0, 2000)), min_size=1, max_size=5))
def test_allocation_gives_each_casualty_to_at_most_one_robot_within_its_time(casualties, robots):
    cands = [Candidate(i + 1, x, y) for i, (x, y) in enumerate(casualties)]
    plans = [RobotPlan(f"r{j}", x, y, remaining_s=t) for j, (x, y, t) in enumerate(robots)]
    travel = lambda a, b: math.hypot(b[0] - a[0], b[1] - a[1])  # noqa: E731
    plan = allocate(cands, plans, travel, speed_mps=1.0, inspect_s=60.0)
    held = [c for q in plan.queues.values() for c in q]
    assert len(held) == len(set(held))
    assert set(held) <= {c.casualty for c in cands}
    for r in plans:
        assert all(plan.finish_s[c] <= r.remaining_s + 1e-9 for c in plan.queues[r.name])
    # Whatever is left unheld, no robot could have finished it in time after its queue.
    for c in cands:
        if c.casualty not in held:
            for r in plans:
                last = plan.queues[r.name][-1] if plan.queues[r.name] else None
                at = (cands[last - 1].x, cands[last - 1].y) if last else (r.x, r.y)
                free = plan.finish_s[last] if last else 0.0
                assert free + math.hypot(c.x - at[0], c.y - at[1]) + 60.0 > r.remaining_s - 1e-9


@settings(max_examples=25, deadline=None)
@given(points=st.lists(st.tuples(st.floats(0, 40), st.floats(0, 30)), min_size=1, max_size=8, unique=True),
       timeout=st.floats(5.0, 60.0))
def test_a_silent_robot_loses_its_holds_to_the_others(points, timeout):
    station, _ = _station(timeout_s=timeout)
    spread = [(x / 40.0 + 3.0 * i, y) for i, (x, y) in enumerate(points)]  # 2 m or more apart: past the gate
    _send(station, State(team=TEAM, robot="a", seq=1, x=0.0, y=0.0, remaining_s=1e5))
    _send(station, State(team=TEAM, robot="b", seq=1, x=60.0, y=30.0, remaining_s=1e5))
    _send(station, Detections(team=TEAM, robot="a", seq=2, tracks=[TrackSeen(i, x, y, "pending")
                                                                    for i, (x, y) in enumerate(spread)]))
    station.step(0.0)
    before = station.plan.holder()
    assert len(before) == len(spread)  # every casualty held, each by one robot
    a_held = {c for c, r in before.items() if r == "a"}
    seq = 2
    t = 0.0
    while t <= timeout + 1.0:  # b keeps talking, a says nothing
        t += 1.0
        seq += 1
        _send(station, State(team=TEAM, robot="b", seq=seq, x=60.0, y=30.0, remaining_s=1e5))
        station.step(t)
        if t < timeout:
            assert station.robots["a"].link == "up"
    after = station.plan.holder()
    assert station.robots["a"].link == "silent" and station.robots["a"].holds == []
    assert set(after) == set(before) and set(after.values()) == {"b"}
    assert a_held <= set(after)


@pytest.mark.parametrize("text, where", [
    ("team: ok\nmode: client\n", ":1: connect: a client station needs connect: endpoints"),
    ("team: ok\nlisten: [tcp/127.0.0.1:7447]\nsilence_timeout_s: -3\n", ":3: silence_timeout_s: must be positive"),
    ("team: ok\nlisten: [localhost]\n", ":2: listen[0]: expected a Zenoh locator"),
    ("team: two words\nlisten: [tcp/127.0.0.1:7447]\n", ":1: team: team name 'two words' must be"),
    ("team: ok\nlisten: [tcp/127.0.0.1:7447]\nbounds: [0, 0, -1, 5]\n", ":3: bounds: expected [x_min, y_min, x_max"),
])
def test_a_bad_station_file_is_one_message_naming_file_line_and_field(tmp_path, capsys, text, where):
    from mission.cli import main

    path = tmp_path / "station.yaml"
    path.write_text(text)
    assert main(["station", str(path), "--headless", "--for", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {path}{where}"), err


@pytest.mark.parametrize("robots, message", [
    ("robots:\n  - {name: a, start: {x: 1, y: 1}}\n  - {name: a, start: {x: 2, y: 2}}\n",
     "robots[1].name: robot name 'a' is used twice"),
    ("robot: {start: {x: 1, y: 1}}\nrobots:\n  - {name: a, start: {x: 2, y: 2}}\n",
     "robots: give either robot: (one robot) or robots: (a fleet), not both"),
    ("robots:\n  - {name: station, start: {x: 1, y: 1}}\n", "robots[0].name: robot name 'station' is the station's key"),
    ("robots:\n  - {name: a}\n", "robots[0]: missing required key 'start'"),
])
def test_a_bad_robots_list_names_the_field(write_scenario, capsys, robots, message):
    from mission.cli import main

    head = ("name: t\nsite: {bounds: [0, 0, 10, 10], origin: {latitude: 39.0, longitude: -77.0}}\n"
            "casualties:\n  - {name: A, position: [5, 5]}\n")
    assert main(["validate", write_scenario(head + robots)]) == 2
    assert message in capsys.readouterr().err


def test_a_result_the_robot_sent_itself_is_recorded_and_never_sent_again():
    station, reporter = _station()
    _send(station, State(team=TEAM, robot="a", seq=1, x=0.0, y=0.0, remaining_s=900.0))
    _send(station, State(team=TEAM, robot="b", seq=1, x=30.0, y=0.0, remaining_s=900.0))
    _send(station, Detections(team=TEAM, robot="a", seq=2, tracks=[TrackSeen(1, 2.0, 0.0, "pending"),
                                                                   TrackSeen(2, 28.0, 0.0, "pending")]))
    station.step(1.0)
    # a, back from an outage, says its own outbox sent casualty 1 (as id 1001, the id the station would give)
    _send(station, Result(team=TEAM, robot="a", seq=3, result_id="a-1", track=1, casualty=1, held=True, complete=True,
                          body={"casualty_id": 1001}, reported=True))
    claims = {c.robot: c for c in station.step(2.0)}
    assert reporter.sent == [] and [r["casualty_id"] for r in station.reports] == [1001]
    assert claims["a"].acked == ["a-1"] and station.fusion.casualties[1].reported_by == "a"
    assert all(1 not in [h.casualty for h in c.holds] for c in claims.values())  # nobody is sent to it again
    _send(station, Result(team=TEAM, robot="b", seq=2, result_id="b-1", track=9, casualty=1, held=False,
                          body={"casualty_id": 1009}))  # b's flush of the same casualty: dropped
    _send(station, Result(team=TEAM, robot="b", seq=3, result_id="b-2", track=2, casualty=2, held=True, complete=True,
                          body={"casualty_id": 1002}))
    station.step(3.0)
    assert [r["casualty_id"] for r in reporter.sent] == [1002] and station.duplicates["flush_dropped"] == 1
    # a robot's own report of a casualty the station had already sent is the one duplicate, and it is counted
    _send(station, Result(team=TEAM, robot="a", seq=4, result_id="a-2", track=2, casualty=2, held=True, complete=True,
                          body={"casualty_id": 1002}, reported=True))
    station.step(4.0)
    assert station.duplicates["sent_twice"] == 1 and len(reporter.sent) == 1


def _holds(claims) -> dict[int, list[int]]:
    return {h.casualty: h.tracks for h in claims.holds}


def test_a_body_one_robot_splits_into_two_tracks_is_one_entry_reported_once():
    """The field test's flake, fed by hand: the detector splits one lying body (5, 4) into two tracks 1.3 m apart,
    farther than the registry's 1.2 m fragment gate, so the robot keeps both pending. The station must give both
    tracks as one casualty: given two, the robot inspects the second after reporting the first (its tag unread
    when the time runs out: a fallback id), and the station sends a second report of the same body."""
    station, reporter = _station()
    _send(station, State(team=TEAM, robot="r", seq=1, x=0.0, y=0.0, remaining_s=900.0))
    _send(station, Detections(team=TEAM, robot="r", seq=2, tracks=[TrackSeen(1, 5.0, 4.0, "pending"),
                                                                   TrackSeen(2, 6.3, 4.0, "pending")]))
    [claims] = station.step(1.0)
    assert [row["tracks"] for row in station.table()] == [["r:1", "r:2"]]
    assert _holds(claims) == {1: [1, 2]}
    _send(station, State(team=TEAM, robot="r", seq=3, x=4.0, y=4.0, inspecting=1, remaining_s=800.0))
    _send(station, Detections(team=TEAM, robot="r", seq=4, tracks=[TrackSeen(1, 5.0, 4.0, "inspecting"),
                                                                   TrackSeen(2, 6.3, 4.0, "pending")]))
    _send(station, Result(team=TEAM, robot="r", seq=5, result_id="r-1", track=1, casualty=1, held=True, complete=True,
                          body={"casualty_id": 5}))
    [claims] = station.step(2.0)
    given = {t: c for c, ts in _holds(claims).items() for t in ts}
    # What the robot does with track 2: held, it walks there and its inspection is cut short by the end; not held,
    # the end's flush reports its location under the casualty the station last named for it.
    _send(station, Result(team=TEAM, robot="r", seq=6, result_id="r-2", track=2, casualty=given.get(2, 1),
                          held=2 in given, body={"casualty_id": 1002}))
    station.step(3.0)
    assert [r["casualty_id"] for r in reporter.sent] == [5]
    assert len(station.table()) == 1 and station.table()[0]["reported_by"] == "r"


def test_a_track_the_robot_merged_away_takes_its_entry_with_it():
    """A fragment 2 m off (the registry merges it by the body's footprint once the casualty is inspected) is an
    entry of its own until the robot lists it as merged: then the entry has no source left and is gone, not held,
    and its id names the casualty the fragment merged into."""
    station, reporter = _station()
    _send(station, State(team=TEAM, robot="r", seq=1, x=0.0, y=0.0, remaining_s=900.0))
    _send(station, Detections(team=TEAM, robot="r", seq=2, tracks=[TrackSeen(1, 5.0, 4.0, "pending"),
                                                                   TrackSeen(2, 7.0, 4.0, "pending")]))
    [claims] = station.step(1.0)
    assert _holds(claims) == {1: [1], 2: [2]}
    _send(station, State(team=TEAM, robot="r", seq=3, x=4.0, y=4.0, inspecting=1, remaining_s=800.0))
    _send(station, Detections(team=TEAM, robot="r", seq=4, tracks=[TrackSeen(1, 5.0, 4.0, "inspecting"),
                                                                   TrackSeen(2, 7.0, 4.0, "merged")]))
    [claims] = station.step(2.0)
    assert _holds(claims) == {1: [1]} and [row["casualty"] for row in station.table()] == [1]
    _send(station, Detections(team=TEAM, robot="r", seq=1, tracks=[TrackSeen(2, 7.0, 4.0, "pending")]))
    station.step(3.0)  # an old message arriving late (its seq is older) brings nothing back
    assert [row["casualty"] for row in station.table()] == [1]
    # b was once given casualty 2 (a track of its own made for it, never seen, so never in its detections): its
    # flush at the end names casualty 2, which is casualty 1, r's: dropped, not a report at b's position
    _send(station, State(team=TEAM, robot="b", seq=1, x=30.0, y=4.0, remaining_s=10.0))
    _send(station, Result(team=TEAM, robot="b", seq=2, result_id="b-1", track=1_000_000, casualty=2, held=False,
                          body={"casualty_id": 1000}))
    station.step(4.0)
    assert reporter.sent == [] and station.duplicates["flush_dropped"] == 1
    assert [row["casualty"] for row in station.table()] == [1]



def test_every_leg_of_a_queue_is_the_planned_path_and_is_planned_once(monkeypatch):
    """A wall (x = 20, open above y = 18) between casualty 1 (12, 2) and casualty 2 (26, 2): in a straight line 2 is
    14 m past 1, so robot a, there first, would take both (finishing 2 at 62 + 14 + 60 = 136 s) before b, busy
    until 70 s and 12 m off (142 s). Round the wall it is ~37 m (7 m and 16.5 m up to its 0.5 m clearance, 2 m
    across, 5 m and 16.5 m down), so 2 goes to b. Re-planning the same picture searches nothing again, and a new
    grid (the wall gone) is a new version: its legs are planned afresh."""
    from mission.fleet import travel as travel_module
    from mission.fleet.travel import GridTravel, site_grid

    searches, search = [], travel_module.astar
    monkeypatch.setattr(travel_module, "astar", lambda *a: searches.append(a) or search(*a))
    wall = [(19.5, 0.0), (20.5, 0.0), (20.5, 18.0), (19.5, 18.0)]
    travel = GridTravel(site_grid((0, 0, 40, 20), [wall]))
    cands = [Candidate(1, 12.0, 2.0), Candidate(2, 26.0, 2.0)]
    plans = [RobotPlan("a", 10.0, 2.0, remaining_s=1000.0),
             RobotPlan("b", 38.0, 2.0, remaining_s=1000.0, busy_s=70.0, inspecting=Candidate(3, 38.0, 2.0))]
    round_the_wall = math.hypot(7, 16.5) + 2 + math.hypot(5, 16.5)
    assert travel((12.0, 2.0), (26.0, 2.0)) == pytest.approx(round_the_wall, abs=1.5)
    plan = allocate(cands, plans, travel, speed_mps=1.0, inspect_s=60.0)
    assert plan.queues == {"a": [1], "b": [3, 2]} and plan.finish_s[2] == pytest.approx(142.0)
    straight = lambda a, b: math.hypot(b[0] - a[0], b[1] - a[1])  # noqa: E731
    assert allocate(cands, plans, straight, speed_mps=1.0, inspect_s=60.0).queues == {"a": [1, 2], "b": [3]}
    assert searches  # round the wall is a search
    before = len(searches)
    assert allocate(cands, plans, travel, speed_mps=1.0, inspect_s=60.0) == plan and len(searches) == before
    travel.replace_grid(site_grid((0, 0, 40, 20)))
    assert travel((12.0, 2.0), (26.0, 2.0)) == pytest.approx(14.0)
    assert allocate(cands, plans, travel, speed_mps=1.0, inspect_s=60.0).queues == {"a": [1, 2], "b": [3]}


@pytest.mark.parametrize("selected, kept", [(None, 0), (1, 1)])
def test_a_robot_merges_its_tracks_the_station_holds_as_one_casualty(selected, kept):
    """The other half of one body, one entry: the robot given one casualty with two of its tracks (1.3 m apart, past
    its registry's own 1.2 m gate) merges the pending one into the one it is inspecting (else into the first), so it
    neither walks to the fragment nor reports it at the end (the field test once saw that location-only report)."""
    from types import SimpleNamespace

    import numpy as np

    from hardware.clock import SimClock
    from mission.fleet.robot_link import RobotLink
    from mission.registry import CasualtyRegistry
    from skills.navigation.people_detection import PersonDetection

    registry = CasualtyRegistry()
    for k in range(5):  # a lying body scanned as two people, until both tracks are confirmed
        registry.update([PersonDetection(bbox=(0, 0, 1, 1), position=(x, 4.0, 0.2), position_world=(x, 4.0, 0.2),
                                         points=50, mask=np.zeros((1, 1), bool), score=0.9, stamp=float(k))
                         for x in (5.0, 6.3)], float(k))
    tracks = [t for t in registry.tracks if t.confirmed]
    assert len(tracks) == 2 and len(registry.pending()) == 2
    if selected is not None:
        tracks[selected].state = "inspecting"
    link = RobotLink(TEAM, "r", lambda key, payload: None, budget_s=100.0)
    link.ctx = SimpleNamespace(registry=registry, clock=SimClock(5.0))
    ids = [t.track_id for t in tracks]
    claims = Claims(team=TEAM, robot="r", version=1, holds=[Hold(1, 5.65, 4.0, ids)], settled=True)
    link.receive(keys.robot_key(TEAM, "r", "claims"), claims.encode())
    link.apply()
    other = tracks[1 - kept]
    assert other.state == "merged" and other.merged_into == tracks[kept].track_id
    assert tracks[kept].state == ("pending" if selected is None else "inspecting")
    assert registry.pending() == ([tracks[kept]] if selected is None else [])


def test_a_leg_to_or_from_a_casualty_beside_an_obstacle_ends_at_the_nearest_free_ring():
    """A casualty at (10, 10) inside a 2 x 2 m box's 0.5 m clearance (blocked from 8.5 to 11.5): the walk ends at the
    nearest free ring round it, 2 m out (x = 8 from the west: 6 m from (2, 10), up to 7.5 m as the ring's nearest
    reachable point may lie off the axis), never infinity; the allocation asks for such legs from a casualty too."""
    from mission.fleet.travel import GridTravel, site_grid

    travel = GridTravel(site_grid((0, 0, 20, 20), [[(9.0, 9.0), (11.0, 9.0), (11.0, 11.0), (9.0, 11.0)]]))
    assert 6.0 <= travel((2.0, 10.0), (10.0, 10.0)) <= 7.5
    assert 8.0 <= travel((10.0, 10.0), (2.0, 10.0)) <= 9.0  # out of the clearance first, then the 6 m
    plan = allocate([Candidate(1, 10.0, 10.0), Candidate(2, 18.0, 10.0)], [RobotPlan("a", 2.0, 10.0, remaining_s=1e4)],
                    travel, speed_mps=1.0, inspect_s=60.0)
    assert plan.queues == {"a": [1, 2]}
