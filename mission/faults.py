"""The run's fault log: each fault the mission noticed (a camera that stopped sending, a device down), once.

A fault opens when it is first seen and closes when it clears; the journal gets one ``fault`` and one
``fault_cleared`` event per fault and the report file the whole list, so a camera dropout that cost a
field leaves a trace beside the field it cost instead of only a missing value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass
class FaultRecord:
    """One fault: what failed, how, why, when it began and when (if ever) it cleared, in mission seconds."""

    device: str
    kind: str
    reason: str
    t: float
    cleared_t: float | None = None

    def to_json(self) -> dict[str, Any]:
        """The report file's entry."""
        return {"t": self.t, "device": self.device, "kind": self.kind, "reason": self.reason,
                "cleared_t": self.cleared_t}


class FaultLog:
    """The faults of one run in the order they began; a fault still open is opened only once."""

    def __init__(self) -> None:
        self.records: list[FaultRecord] = []
        self._open: dict[tuple[str, str], FaultRecord] = {}

    def open(self, t: float, device: str, kind: str, reason: str) -> dict[str, Any] | None:
        """Note a fault; the event to journal, or None when this fault is already open."""
        if (device, kind) in self._open:
            return None
        record = FaultRecord(device=device, kind=kind, reason=reason, t=round(t, 3))
        self.records.append(record)
        self._open[(device, kind)] = record
        return {"t": record.t, "event": "fault", "device": device, "kind": kind, "reason": reason}

    def clear(self, t: float, device: str, kind: str) -> dict[str, Any] | None:
        """Close a fault; the event to journal, or None when no such fault is open."""
        record = self._open.pop((device, kind), None)
        if record is None:
            return None
        record.cleared_t = round(t, 3)
        return {"t": record.cleared_t, "event": "fault_cleared", "device": device, "kind": kind,
                "after_s": round(record.cleared_t - record.t, 3)}

    def is_open(self, device: str, kind: str) -> bool:
        """Whether this fault is open now."""
        return (device, kind) in self._open

    def to_json(self) -> list[dict[str, Any]]:
        """Every fault, for the report file."""
        return [r.to_json() for r in self.records]
