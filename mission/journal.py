"""JSON-lines journal: every snapshot and event of a run, replayable later by ``triage replay``."""

from __future__ import annotations

import json
import math
import os
import threading
from typing import Any, Callable, Iterator, TextIO

from hardware.clock import Clock


#: Seconds of wall time between two fsyncs of the journal: a power cut loses at most this much of it.
SYNC_PERIOD_S = 1.0


class Journal:
    """Appends one JSON object per line and flushes, so a crash of the process loses at most the line being written.

    The file is also fsynced (to survive a power cut) at most once per ``sync_period_s`` of ``clock`` and at
    :meth:`close`. That clock is the wall clock, not the mission's: an fsync costs wall time and a power cut
    comes in wall time, while a simulated run passes 20 mission minutes in one wall minute (one fsync per
    mission second would then be 20 a second) and a field run at ``time_scale`` 1 reads the same either way.
    A write that fails (ENOSPC, EFBIG) raises OSError: the caller decides what a failing journal means.
    """

    def __init__(self, stream: TextIO, *, clock: Clock | None = None, sync_period_s: float = SYNC_PERIOD_S,
                 fsync: Callable[[int], None] = os.fsync) -> None:
        self.stream = stream
        self._lock = threading.Lock()  # the outbox's sender thread journals its transitions beside the tick
        self.clock = clock
        self.sync_period_s = sync_period_s
        self._fsync = fsync
        self._last_sync: float | None = None
        self.syncs = 0

    def write(self, kind: str, payload: dict[str, Any]) -> None:
        """Write one record of ``kind`` ("header", "snapshot", "event")."""
        line = json.dumps({"type": kind, **payload}, sort_keys=True, separators=(",", ":")) + "\n"
        with self._lock:
            self.stream.write(line)
            self.stream.flush()
            if self.clock is not None:
                now = self.clock.now()
                if self._last_sync is None or now - self._last_sync >= self.sync_period_s:
                    self.sync()
                    self._last_sync = now

    def sync(self) -> None:
        """Flush and fsync what was written so far (a stream without a file descriptor is only flushed)."""
        self.stream.flush()
        try:
            fd = self.stream.fileno()
        except (AttributeError, OSError, ValueError):  # io.StringIO and the like: nothing to sync
            return
        self._fsync(fd)
        self.syncs += 1

    def snapshot(self, snap: dict[str, Any]) -> None:
        """Observer for the runner's snapshots."""
        self.write("snapshot", snap)

    def event(self, event: dict[str, Any]) -> None:
        """Observer for mission events (reports, failures, confirmed tracks)."""
        self.write("event", event)

    def close(self) -> None:
        """The last fsync, then close the file (raises OSError when what is buffered cannot be written)."""
        try:
            self.sync()
        finally:
            self.stream.close()


#: Deeper than any mission tree nests (it indents the operator view by two spaces a level).
MAX_TREE_DEPTH = 64


class JournalError(ValueError):
    """A journal file that cannot be replayed, with the line that is wrong."""


Check = Callable[[Any], bool]
_MISSING = object()


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _text(value: Any) -> bool:
    return isinstance(value, str)


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _depth(value: Any) -> bool:
    return _whole(value) and 0 <= value <= MAX_TREE_DEPTH


def _present(value: Any) -> bool:
    return value is not _MISSING


def _row(*checks: Check) -> Check:
    return lambda v: isinstance(v, list) and len(v) == len(checks) and all(c(x) for c, x in zip(checks, v))


def _mapping(**fields: Check) -> Check:
    return lambda v: isinstance(v, dict) and all(check(v.get(key, _MISSING)) for key, check in fields.items())


def _each(check: Check) -> Check:
    return lambda v: isinstance(v, list) and all(check(item) for item in v)


def _optional(check: Check) -> Check:
    return lambda v: v is None or v is _MISSING or check(v)


#: What the operator view and the headless lines read of a snapshot, field by field: (check, what it must be).
SNAPSHOT_FIELDS: dict[str, tuple[Check, str]] = {
    "t": (_number, "a finite number of seconds"),
    "changes": (lambda v: v is _MISSING or _each(_row(_text, _text, _text))(v),  # absent when nothing changed
                "a list of [name, status, feedback] strings"),
    "nodes": (_each(_row(_depth, _text, _text, _text)), "a list of [depth, name, status, feedback]"),
    "window": (_optional(_mapping(name=_text, remaining_s=_number, instruction=_text,
                                  progress=lambda v: v is _MISSING or _text(v))),
               "null or {name, remaining_s, instruction[, progress]}"),
    "gimbal": (_mapping(yaw_deg=_number, limit_deg=_number), "{yaw_deg, limit_deg} in degrees"),
    "robot": (_mapping(x=_number, y=_number, yaw_deg=_number, state=_text), "{x, y, yaw_deg, state}"),
    "casualties": (_each(_mapping(track=_present, casualty_id=_present, state=_text, odom=_row(_number, _number),
                                  fields=lambda v: isinstance(v, dict))),
                   "a list of {track, casualty_id, state, odom, fields}"),
    "reports": (_whole, "a whole number"),
    "outbox": (lambda v: v is _MISSING or _mapping(queued=_optional(_whole), oldest_s=_optional(_number))(v),
               "absent (no server) or {queued, oldest_s}"),
    # Absent in journals written before the site map and the recent-events line.
    "site": (lambda v: v is _MISSING or _mapping(fence=_each(_row(_number, _number)))(v),
             "absent or {fence: [[x, y], ...]}"),
    "events": (lambda v: v is _MISSING or _each(_row(_number, _text, _text))(v), "absent or a list of [t, text, kind]"),
    "faults": (lambda v: v is _MISSING or (_whole(v) and v >= 0), "absent or the number of faults open"),
}


def snapshot_problem(record: dict[str, Any]) -> str:
    """The first field of a snapshot record the replay cannot draw, as "field: what it must be", or ''.

    A journal is a file a user may have cut, merged or edited; checked here, a bad record is one message
    naming its line instead of a traceback from deep in the renderer.
    """
    for key, (check, must_be) in SNAPSHOT_FIELDS.items():
        value = record.get(key, _MISSING)
        if not check(value):
            return f"{key}: expected {must_be}, got {'nothing' if value is _MISSING else json.dumps(value)[:60]}"
    return ""


#: Far longer than any line a run writes (a snapshot of a 12-casualty run is ~10 KB): a longer "line" is not a
#: journal's, and reading stops there instead of holding a whole video or a 50 MB one-line file in memory.
MAX_LINE_BYTES = 1 << 20


def read_journal(path: str, *, allow_cut: bool = False) -> Iterator[dict[str, Any]]:
    """Records of a journal file in order; raises JournalError naming the file and line of a bad record
    (a snapshot is checked against :data:`SNAPSHOT_FIELDS`), of binary data or of a line over MAX_LINE_BYTES.

    ``allow_cut``: a last line without its newline that does not parse (a run killed mid-write) ends the
    records with ``{"type": "cut", "line": n}`` instead of an error; any other bad line is still one.
    """
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise JournalError(f"{path}: cannot open journal ({exc.strerror})") from None
    with fh:
        n = 0
        while True:
            try:
                raw = fh.readline(MAX_LINE_BYTES + 1)
            except OSError as exc:  # a directory, a device that refuses reads
                raise JournalError(f"{path}: cannot read journal ({exc.strerror})") from None
            if not raw:
                return
            n += 1
            if len(raw) > MAX_LINE_BYTES:
                raise JournalError(f"{path}:{n}: a line over {MAX_LINE_BYTES >> 20} MB: not a JSON-lines journal")
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError:
                raise JournalError(f"{path}:{n}: binary data, not a JSON-lines journal") from None
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                if allow_cut and not raw.endswith(b"\n") and not fh.read(1):
                    yield {"type": "cut", "line": n}
                    return
                raise JournalError(f"{path}:{n}: not a JSON journal line ({exc.msg})") from None
            if not isinstance(record, dict) or "type" not in record:
                raise JournalError(f"{path}:{n}: journal line without a 'type'")
            problem = snapshot_problem(record) if record["type"] == "snapshot" else ""
            if problem:
                raise JournalError(f"{path}:{n}: snapshot {problem}")
            yield record
