"""The health guard: an e-stop pauses the mission (motion stops, goals and windows kept) and the mission resumes
where it was once the e-stop is released."""

from __future__ import annotations

import dataclasses

import pytest

from backends.sim import Scenario, SimBackend
from hardware.clock import SimClock
from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from hardware.sim.robot import Fault, RobotConfig
from hardware.sim.world import Casualty, Site, World
from mission.loop import SimPacing, run_loop
from mission.mission_config import MissionParams, WindowTimes
from mission.runtime import MissionInputs, build_mission

ESTOP_AT, ESTOP_S = 8.0, 30.0


# Short capture windows: the guard's pause and resume, not the windows, are under test (no window skills run),
# and each casualty's inspection then takes seconds of the run instead of most of a minute.
SHORT_WINDOWS = WindowTimes(identify_s=10.0, settle_s=0.5, face_s=2.0, chest_s=2.0)


def _scenario(faults=(), mapping="truth") -> Scenario:
    world = World(site=Site(0, 0, 40, 20), origin=GeoOrigin(39.0, -77.0),
                  casualties=(Casualty("A", 30.0, 15.0, tag_id=4), Casualty("B", 8.0, 16.0, tag_id=5)))
    return Scenario(name="guard", path="<test>", seed=3, world=world, robot=RobotConfig(start=SE2(2.0, 2.0, 0.0)),
                    mission=MissionParams(time_budget_s=500.0, mapping=mapping, exploration_spacing_m=6.0,
                                          windows=SHORT_WINDOWS),
                    faults=tuple(faults))


def _run(scenario: Scenario):
    """Run and sample, at every tick: time, pause reason, goals left, the base's pose and lifecycle."""
    clock = SimClock()
    backend = SimBackend(scenario, clock)
    config = scenario.mission_config()
    ctx, tree = build_mission(MissionInputs(config=config, devices=backend.devices(), clock=clock, lockstep=True,
                                            people_detector=backend.people_detector(),
                                            known_grid=backend.known_grid(config.params.standoff_clearance_m)))
    samples = []

    def sample(dt: float) -> None:
        backend.step(dt)
        pose = ctx.devices.base.odom_pose()
        samples.append((clock.now(), ctx.paused, len(ctx.exploration.goals()), (pose.x, pose.y),
                        ctx.devices.base.lifecycle.state))
    events = []
    ctx.journal = events.append
    outcome = run_loop(ctx, tree, SimPacing(clock), steppers=[sample], limit_s=config.params.time_budget_s + 60)
    return outcome, samples, events, ctx


def test_an_estop_pauses_the_mission_keeps_its_goals_and_resumes():
    fault = Fault(at_s=ESTOP_AT, kind="estop", duration_s=ESTOP_S)
    outcome, samples, events, ctx = _run(_scenario([fault]))
    paused = [s for s in samples if s[1]]
    assert paused, "the guard never paused"
    start, end = paused[0][0], paused[-1][0]
    assert ESTOP_AT <= start < ESTOP_AT + 0.2
    # Released at 38 s, then power on (2 s) and stand (3 s) before the mission resumes.
    assert ESTOP_AT + ESTOP_S + 5.0 - 0.2 <= end <= ESTOP_AT + ESTOP_S + 5.5
    assert "base estopped: e-stop pressed" in paused[0][1]
    # While paused: no goal is dropped and the robot does not move.
    assert len({s[2] for s in paused}) == 1, "exploration goals changed while paused"
    before = next(s for s in reversed(samples) if s[0] < start)
    assert paused[0][2] == before[2]
    positions = {tuple(round(v, 3) for v in s[3]) for s in paused}
    assert len(positions) == 1, "the base moved while paused"
    assert [e["event"] for e in events if e["event"] in ("paused", "resumed")] == ["paused", "resumed"]
    # The e-stop is one fault of the base in the run's log (and the report), closed at its release.
    (estop,) = ctx.faults.to_json()
    assert (estop["device"], estop["kind"]) == ("base", "estopped") and "e-stop pressed" in estop["reason"]
    assert estop["t"] == pytest.approx(ESTOP_AT, abs=0.11) and estop["cleared_t"] == pytest.approx(ESTOP_AT + ESTOP_S, abs=0.11)
    assert [e["event"] for e in events if e["event"].startswith("fault")] == ["fault", "fault_cleared"]
    # ... and the mission went on afterwards to report both casualties.
    assert outcome.status == "SUCCESS"
    assert sorted(r["casualty_id"] for r in ctx.registry.reports) == [4, 5]


def test_without_the_estop_the_same_mission_reports_the_same_casualties():
    outcome, samples, events, ctx = _run(_scenario())
    assert not any(s[1] for s in samples)
    assert sorted(r["casualty_id"] for r in ctx.registry.reports) == [4, 5]


def test_a_permanent_estop_holds_the_mission_and_says_why_in_the_report():
    scenario = dataclasses.replace(_scenario([Fault(at_s=ESTOP_AT, kind="estop")]),
                                   mission=MissionParams(time_budget_s=60.0, mapping="truth"))
    outcome, samples, events, ctx = _run(scenario)
    assert all(s[1] for s in samples if s[0] > ESTOP_AT + 0.1)
    flushed = [t.record for t in ctx.registry.tracks if t.record is not None]
    assert all(any("paused since base estopped" in f for f in rec.failures) for rec in flushed)
