"""Faults and the real-run skill path: a bad window or a dead base costs a field, never the report.

The clean runs (with the heart-rate skill, and without skills) are made once per module and shared: each test
asserts something different about the same run, and the faulty runs take their fault times from it.
"""

from __future__ import annotations

import pytest

from hardware.geometry import SE2
from hardware.sim.robot import Fault, RobotConfig
from backends.sim import Scenario, run_mission
from hardware.geodesy import GeoOrigin
from hardware.sim.world import Casualty, Site, Vitals, World
from mission.mission_config import MissionParams
from skills.physiology.heart_rate import HeartRateSkill


def _scenario(faults=(), budget_s: float = 400.0) -> Scenario:
    casualty = Casualty("A", 10.0, 8.0, heading=0.3, tag_id=7, vitals=Vitals(heart_rate_bpm=84.0))
    world = World(site=Site(0, 0, 24, 20), origin=GeoOrigin(39.0, -77.0), casualties=(casualty,))
    return Scenario(name="faults", path="<test>", seed=5, world=world, robot=RobotConfig(start=SE2(2.0, 2.0, 0.0)),
                    mission=MissionParams(time_budget_s=budget_s), faults=tuple(faults))


def _face_window_start(result) -> float:
    return next(t for t, n, s in result.transitions if n == "Face timer" and s == "RUNNING")


@pytest.fixture(scope="module")
def clean_hr():
    """The fault-free run with the heart-rate skill, waiting for each analysis (the simulated path)."""
    return run_mission(_scenario(), skills={"face": HeartRateSkill()})


@pytest.fixture(scope="module")
def clean():
    """The fault-free run without window skills."""
    return run_mission(_scenario())


def test_heart_rate_reaches_the_report(clean_hr):
    result = clean_hr
    hr = result.reports[0]["hr"]["value"]
    assert abs(hr - 84.0) < 5.0
    assert result.score["casualties"][0]["points"]["hr"] == 1


def test_camera_dropout_over_the_face_window_leaves_hr_out_with_a_reason(clean_hr):
    start = _face_window_start(clean_hr)
    faulty = run_mission(_scenario([Fault(at_s=start - 1.0, kind="camera_dropout", device="gimbal_camera", duration_s=40.0)]),
                         skills={"face": HeartRateSkill()})
    assert faulty.status == "SUCCESS"
    report, notes = faulty.reports[0], faulty.casualties[0]
    assert "hr" not in report and report["casualty_id"] == 7
    assert notes["windows"]["face"]["frames"] == 0
    assert notes["missing"]["hr"]


def test_estop_mid_inspection_still_reports_the_casualty(clean):
    start = _face_window_start(clean)
    # The e-stop is never released, so the mission holds until its budget: 40 s past the e-stop, not 400 s.
    result = run_mission(_scenario([Fault(at_s=start + 30.0, kind="estop")], budget_s=start + 70.0))
    assert len(result.reports) == 1
    notes = result.casualties[0]
    assert any("e-stop" in f or "estopped" in f for f in notes["failures"]), notes["failures"]
    assert result.score["casualties"][0]["points"]["location"] == 5


def test_polling_like_a_robot_gives_the_same_measurement_as_waiting(clean_hr):
    waited = clean_hr
    # Polling, the simulation's idle ticks cost next to no wall time, so the budget bounds how long the mission can
    # wait for the worker: a long one keeps a slow machine from cutting the inspection short (the run ends on its own).
    polled = run_mission(_scenario(budget_s=4000.0), skills={"face": HeartRateSkill()}, wait_for_skills=False)
    assert polled.reports[0]["hr"]["value"] == waited.reports[0]["hr"]["value"]
    assert polled.casualties[0]["windows"]["face"]["frames"] == waited.casualties[0]["windows"]["face"]["frames"]
    # The tree went on to the chest window while the face analysis ran on the worker.
    collect = [t for t, n, s in polled.transitions if n == "Collect analyses" and s == "SUCCESS"]
    chest = [t for t, n, s in polled.transitions if n == "Chest timer" and s == "RUNNING"]
    assert chest[0] < collect[0]


def test_an_internal_error_mid_mission_still_sends_the_reports(clean, monkeypatch):
    from hardware.sim.cameras import SimArkit

    start = _face_window_start(clean)
    real_read = SimArkit.read

    def broken_read(self):
        if self.clock.now() > start + 5.0:
            raise RuntimeError("ARKit session died")
        return real_read(self)

    monkeypatch.setattr(SimArkit, "read", broken_read)
    result = run_mission(_scenario())
    assert result.status == "ERROR RuntimeError: ARKit session died"
    assert [r["casualty_id"] for r in result.reports] == [7]
    assert any("internal error" in f for f in result.casualties[0]["failures"])
