"""The simulated world's casualties as the scorer's ``Truth`` records."""

from __future__ import annotations

from typing import Any, Mapping

from hardware.sim.world import Casualty
from mission.scoring import Truth

from backends.sim.scenario import Scenario


def truth_fields(c: Casualty) -> dict[str, float | int]:
    """The report a perfect robot would send for this casualty.

    Respiratory distress is true for irregular breathing, apnoea, or a rate outside 10-30 breaths/min
    (the normal adult range the mission's own rule uses).
    """
    v, inj = c.vitals, c.injuries
    arms = any(inj.amputated(limb) for limb in ("left_arm", "right_arm"))
    legs = any(inj.amputated(limb) for limb in ("left_leg", "right_leg"))
    distress = v.breathing != "regular" or not 10.0 <= v.respiration_rate_bpm <= 30.0
    return {"hr": v.heart_rate_bpm, "rr": v.respiration_rate_bpm, "temp": v.temperature_c,
            "severe_hemorrhage": int(inj.severe_hemorrhage), "respiratory_distress": int(distress),
            "trauma_head": int(inj.trauma_head), "trauma_torso": int(inj.trauma_torso),
            "trauma_upper_ext": 2 if arms else 0, "trauma_lower_ext": 2 if legs else 0,
            "alertness_ocular": inj.alertness_ocular, "alertness_verbal": inj.alertness_verbal,
            "alertness_motor": inj.alertness_motor}


def truths(casualties: tuple[Casualty, ...],
           golden_windows: Mapping[str, tuple[float, float]] | None = None) -> list[Truth]:
    """Every casualty of a world, in scenario order, with its tag id and golden window (by casualty name)."""
    windows = golden_windows or {}
    return [Truth(c.name, c.x, c.y, truth_fields(c), tag_id=c.tag_id, golden_window_s=windows.get(c.name))
            for c in casualties]


def truth_event(scenario: Scenario) -> dict[str, Any]:
    """The simulated world as a journal event, so a debrief can draw truth beside what the robot reported:
    each casualty's name, place and tag, and each obstacle's footprint (site metres)."""
    world = scenario.world
    return {"t": 0.0, "event": "truth", "scenario": scenario.name, "seed": scenario.seed,
            "casualties": [{"name": c.name, "x": c.x, "y": c.y, "tag_id": c.tag_id} for c in world.casualties],
            "obstacles": [[[round(x, 3), round(y, 3)] for x, y in box.corners()] for box in world.obstacles]}
