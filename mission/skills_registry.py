"""Which skill runs in which capture window of a simulated mission."""

from __future__ import annotations

from mission.scenario import Scenario
from skills.outcome import WindowSkill
from skills.physiology.heart_rate import HeartRateSkill


def default_skills(scenario: Scenario) -> dict[str, WindowSkill]:
    """The skills a simulated run registers, keyed by window ("face", "chest", "multiview")."""
    return {"face": HeartRateSkill()}
