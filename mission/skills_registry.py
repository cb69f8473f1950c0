"""Which skill runs in which capture window of a simulated mission."""

from __future__ import annotations

from hardware.sim.keypoint_model import SimKeypointModel
from mission.scenario import Scenario
from skills.outcome import WindowSkill
from skills.physiology.amputation import AmputationSkill
from skills.physiology.heart_rate import HeartRateSkill
from skills.physiology.respiration import RespirationSkill


def default_skills(scenario: Scenario) -> dict[str, WindowSkill]:
    """The skills a simulated run registers, keyed by window ("face", "chest", "multiview").

    The multi-view window's keypoints come from the simulated pose model (on a robot: ``OnnxPoseDetector``).
    """
    return {
        "face": HeartRateSkill(),
        "chest": RespirationSkill(),
        "multiview": AmputationSkill(SimKeypointModel(scenario.world.casualties, seed=scenario.seed), seed=scenario.seed),
    }
