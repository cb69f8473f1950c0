"""Window analyses in flight: submitted when a window closes, filed into the record before the report.

The robot goes on to its next window while a skill computes on a worker. In simulation the collector waits
for the worker with the clock stopped, so results and their timing are the same however fast the machine
is; on a robot it polls and the tree keeps ticking.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from mission.registry import CasualtyRecord
from mission.skill_executor import SkillJob
from skills.outcome import SkillOutcome


@dataclass
class PendingAnalysis:
    """One window's skill job and what its outcome will fill."""

    window: str
    fields: tuple[str, ...]
    job: SkillJob | None
    frames: int
    observed_at: float
    evidence: SkillJob | None = None  # the debrief's cut of the frames, computed beside the skill
    on_filed: Callable[[SkillOutcome, dict[str, Any]], None] | None = None  # journals outcome and evidence

    @property
    def ready(self) -> bool:
        """Whether filing it now waits for nothing (the skill's job and the evidence's are done)."""
        return self.job is None or (self.job.done and (self.evidence is None or self.evidence.done))


def file_outcome(record: CasualtyRecord, pending: PendingAnalysis, outcome: SkillOutcome) -> None:
    """Copy an outcome's fields (or the reasons they are missing) and its diagnostics into the record."""
    for name in pending.fields:
        if name in outcome.fields:
            record.set_field(name, outcome.fields[name], pending.observed_at)
        else:
            record.reasons[name] = outcome.reasons.get(name, f"the {pending.window} skill gave no {name}")
    record.windows[pending.window] = {"frames": pending.frames, "confidence": round(float(outcome.confidence), 3),
                                      "fields": dict(outcome.fields), "reasons": dict(outcome.reasons),
                                      "diagnostics": outcome.diagnostics}


def resolve(pending: PendingAnalysis) -> SkillOutcome:
    """The job's outcome; a missing skill or a skill's error becomes a reason, never an exception."""
    if pending.job is None:
        reason = f"no skill registered for the {pending.window} window"
        return SkillOutcome(reasons={f: reason for f in pending.fields})
    try:
        return pending.job.result()
    except Exception as exc:  # a skill's error is a missing measurement, never a lost mission
        reason = f"{pending.window} skill failed: {type(exc).__name__}: {exc}"
        return SkillOutcome(reasons={f: reason for f in pending.fields})


def resolve_evidence(pending: PendingAnalysis) -> dict[str, Any]:
    """The window's evidence for the debrief; its failure is said in it, and costs nothing else."""
    if pending.evidence is None:
        return {}
    try:
        return pending.evidence.result()
    except Exception as exc:  # evidence is for people to look at later: never worth a lost field
        return {"error": f"{type(exc).__name__}: {exc}"}


def collect(record: CasualtyRecord, queue: list[PendingAnalysis], *, block: bool) -> bool:
    """File every finished analysis of ``queue`` (all of them when ``block``); True when none is left."""
    while queue and (block or queue[0].ready):
        pending = queue.pop(0)
        outcome = resolve(pending)
        file_outcome(record, pending, outcome)
        if pending.on_filed is not None:
            pending.on_filed(outcome, resolve_evidence(pending))
    return not queue
