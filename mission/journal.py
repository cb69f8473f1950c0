"""JSON-lines journal: every snapshot and event of a run, replayable later by ``triage replay``."""

from __future__ import annotations

import json
from typing import Any, Iterator, TextIO


class Journal:
    """Appends one JSON object per line and flushes, so a crash loses at most the line being written."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, kind: str, payload: dict[str, Any]) -> None:
        """Write one record of ``kind`` ("header", "snapshot", "event")."""
        self.stream.write(json.dumps({"type": kind, **payload}, sort_keys=True, separators=(",", ":")) + "\n")
        self.stream.flush()

    def snapshot(self, snap: dict[str, Any]) -> None:
        """Observer for the runner's snapshots."""
        self.write("snapshot", snap)

    def event(self, event: dict[str, Any]) -> None:
        """Observer for mission events (reports, failures, confirmed tracks)."""
        self.write("event", event)


class JournalError(ValueError):
    """A journal file that cannot be replayed, with the line that is wrong."""


def read_journal(path: str) -> Iterator[dict[str, Any]]:
    """Records of a journal file in order; raises JournalError naming the file and line of a bad record."""
    try:
        fh = open(path, encoding="utf-8")
    except OSError as exc:
        raise JournalError(f"{path}: cannot open journal ({exc.strerror})") from None
    with fh:
        for n, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                raise JournalError(f"{path}:{n}: not a JSON journal line ({exc.msg})") from None
            if not isinstance(record, dict) or "type" not in record:
                raise JournalError(f"{path}:{n}: journal line without a 'type'")
            yield record
