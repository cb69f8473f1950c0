"""What a window skill hands back to the mission: report fields, how sure it is, and why not."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence

from hardware.frames import CameraFrame


@dataclass(frozen=True)
class SkillOutcome:
    """The result of analysing one capture window.

    ``fields`` holds the DTC report fields this outcome supports (``{"rr": 14.2,
    "respiratory_distress": 0}``); a field the skill could not measure is absent and ``reasons`` says why,
    keyed by field name. ``diagnostics`` is JSON-serialisable and goes to the report's casualty notes.
    ``signals`` holds short float series a person can look at (a pulse trace and its spectrum, a few hundred
    values each): evidence for the debrief page, kept out of the report notes so those stay small.
    """

    fields: dict[str, float | int] = field(default_factory=dict)
    confidence: float = 0.0
    reasons: dict[str, str] = field(default_factory=dict)
    diagnostics: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, list[float]] = field(default_factory=dict)


class WindowSkill(Protocol):
    """A skill the mission can register for a capture window ("face", "chest" or "multiview")."""

    window: str

    def analyse(self, frames: Sequence[CameraFrame]) -> SkillOutcome:
        """Turn the window's timestamped frames (with camera poses) into report fields."""
        ...
