"""The operator's recent-events line: the last few events that matter to someone watching (faults, pauses,
failures, reports), as short text with their mission time, kept beside the journal that stores them all."""

from __future__ import annotations

from collections import deque
from typing import Any, Callable

#: How many recent events a snapshot carries (the view shows as many of them as it has room for).
KEEP = 4


def event_text(event: dict[str, Any]) -> tuple[str, str] | None:
    """(text, kind) for an event the operator should see, kind one of fault/warn/info; None for the others."""
    kind = event.get("event")
    if kind == "fault":
        device, reason = str(event.get("device", "?")), str(event.get("reason", ""))
        return f"FAULT {reason if reason.startswith(device) else f'{device}: {reason}'}", "fault"
    if kind == "fault_cleared":
        return f"{event.get('device', '?')} back after {float(event.get('after_s', 0.0)):.0f} s", "info"
    if kind == "paused":
        return f"paused: {event.get('reason', '')}", "fault"
    if kind == "resumed":
        return f"resumed after {event.get('after', '')}", "info"
    if kind == "failure":
        return f"{event.get('behaviour', '?')} failed: {event.get('reason', '')}", "warn"
    if kind == "viewpoints_lost":
        return f"track {event.get('track')}: viewpoints {event.get('lost')} lost", "warn"
    if kind == "report":
        return f"report sent: casualty {(event.get('body') or {}).get('casualty_id', '?')}", "info"
    if kind == "internal_error":
        return f"internal error: {event.get('error', '')}", "fault"
    return None


class RecentEvents:
    """Passes every event on to ``journal`` and keeps the last ``keep`` the operator should see."""

    def __init__(self, journal: Callable[[dict[str, Any]], None], keep: int = KEEP) -> None:
        self.journal = journal
        self._recent: deque[list[Any]] = deque(maxlen=keep)

    def __call__(self, event: dict[str, Any]) -> None:
        shown = event_text(event)
        if shown is not None:
            self._recent.append([round(float(event.get("t", 0.0)), 1), shown[0], shown[1]])
        self.journal(event)

    def lines(self) -> list[list[Any]]:
        """[t, text, kind] of each kept event, oldest first (JSON-serialisable, for the snapshot)."""
        return [list(line) for line in self._recent]
