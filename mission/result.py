"""What a run produced: the reports, what each casualty's windows saw, the score (when the truth is known)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

from hardware.geodesy import GeoOrigin
from mission.context import MissionContext
from mission.loop import LoopOutcome
from mission.scoring import Truth, score_run


@dataclass
class MissionResult:
    """Reports, per-casualty notes, the score and the tree's history of one run."""

    reports: list[dict[str, Any]]
    casualties: list[dict[str, Any]]
    score: dict[str, Any] | None
    transitions: list[tuple[float, str, str]] = field(default_factory=list)
    end_time_s: float = 0.0
    status: str = ""
    ticks: dict[str, Any] = field(default_factory=dict)
    safe_stop: list[dict[str, Any]] = field(default_factory=list)
    faults: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """The ``--report`` file's content (``score`` is null when nobody knows the truth, as on a robot)."""
        return {"reports": self.reports, "score": self.score, "casualties": self.casualties, "faults": self.faults}


def casualty_notes(ctx: MissionContext) -> list[dict[str, Any]]:
    """Per reported casualty: id and its source, each window's outcome, and why each field is missing."""
    notes = []
    for t in ctx.registry.tracks:
        rec = t.record
        if rec is None:
            continue
        notes.append({"casualty_id": rec.casualty_id, "id_source": rec.id_source, "track": rec.track_id,
                      "odom": [round(rec.position_odom[0], 3), round(rec.position_odom[1], 3)],
                      "windows": rec.windows, "missing": dict(sorted(rec.reasons.items())), "failures": rec.failures})
    return notes


def mission_result(ctx: MissionContext, outcome: LoopOutcome, truth: Sequence[Truth] | None,
                   origin: GeoOrigin) -> MissionResult:
    """Gather the run's result; scored only when the backend knows the truth."""
    reports = list(ctx.registry.reports)
    score = score_run(reports, truth, origin) if truth is not None else None
    return MissionResult(reports=reports, casualties=casualty_notes(ctx), score=score, transitions=outcome.transitions,
                         end_time_s=round(ctx.clock.now(), 3), status=outcome.status, ticks=outcome.stats.summary(),
                         safe_stop=outcome.safe_stop, faults=ctx.faults.to_json())
