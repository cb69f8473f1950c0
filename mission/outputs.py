"""What ``triage run`` and ``triage field`` share: the journal, the live or headless view, the report file, the verdict."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any, TextIO

from rich.console import Console
from rich.live import Live

from hardware.clock import WallClock
from mission.faults import FaultLog
from mission.file_lock import FileBusy, LockBeside, lock_open_file
from mission.files import is_special, write_json_atomic
from mission.journal import Journal
from mission.observers import ObserverGuard
from mission.result import MissionResult
from mission.terminal import HeadlessPrinter, print_score, render


#: The most redraws of the live view a wall second; a snapshot between two only updates what the next one shows.
REDRAW_HZ = 12.0
#: ``triage run``'s live view pace, in multiples of real time: slow enough to read on a first look (the one-casualty
#: demo takes about 40 s, a 20-minute site_12 about 4 minutes); ``--speed`` changes it, ``--headless`` is not paced.
DEFAULT_RUN_SPEED = 5.0


class _LiveView:
    """Redraws the operator screen from each snapshot, paced to ``speed`` x real time (0: as fast as it draws).

    It draws in the observer itself (Rich's auto-refresh thread is off), so a terminal that fails fails here,
    where the guard drops the view, and not in a thread of Rich's.
    """

    def __init__(self, live: Live, speed: float) -> None:
        self.live, self.speed, self.wall = live, speed, WallClock()
        self._drawn = -1.0

    def __call__(self, snap: dict[str, Any]) -> None:
        if self.speed > 0:
            self.wall.sleep_until(snap["t"] / self.speed)
        now = self.wall.now()
        due = now - self._drawn >= 1.0 / REDRAW_HZ
        self.live.update(render(snap), refresh=due)
        if due:
            self._drawn = now


def _say(message: str, stream: TextIO) -> None:
    """Print a line for the operator; a terminal that is gone cannot be told, and that is no failure of the run."""
    try:
        print(message, file=stream, flush=True)
    except (OSError, ValueError):  # EIO on a closed terminal, EPIPE, a closed stream
        pass


class MissionOutputs:
    """Opens the journal and the view before the mission, writes the report and prints the score after it.

    Every output is an observer the mission survives (:mod:`mission.observers`): a journal or a terminal that
    fails is dropped with one message and a note in the report file's ``notes``. The journal and the report
    path are locked (:mod:`mission.file_lock`) so that a second run on either is refused before it starts.
    """

    def __init__(self, args: argparse.Namespace, journal_file: TextIO | None,
                 report_lock: LockBeside | None = None) -> None:
        self.args = args
        self.journal_file = journal_file
        self.report_lock = report_lock
        self.notes: list[str] = []
        self.journal = Journal(journal_file, clock=WallClock()) if journal_file else None
        self.journal_guard = ObserverGuard(f"journal {args.journal}", self._dropped)
        self.observers: list = [self.journal_guard.wrap(self.journal.snapshot)] if self.journal else []
        self._journal_event = self.journal_guard.wrap(self.journal.event) if self.journal else None
        self.live: Live | None = None
        self._sent: list[dict[str, Any]] = []
        self._faults = FaultLog()  # from the event stream, for the report file a killed run leaves
        self._report_failed = ""
        self.view_guard = ObserverGuard("headless output" if args.headless else "live view", self._view_dropped)
        if args.headless:
            self.observers.append(self.view_guard.wrap(HeadlessPrinter(sys.stdout)))
        else:
            self.live = Live(console=Console(), auto_refresh=False, screen=False, transient=False)
            self.observers.append(self.view_guard.wrap(_LiveView(self.live, getattr(args, "speed", 0.0))))

    @staticmethod
    def add_arguments(p: argparse.ArgumentParser, *, default_speed: float | None) -> None:
        """The options both commands take."""
        p.add_argument("--headless", action="store_true", help="print one line per status change, no live view")
        p.add_argument("--report", metavar="FILE", help="write reports, score and per-casualty notes as JSON")
        p.add_argument("--journal", metavar="FILE", help="write every snapshot and event as JSON lines")
        if default_speed is not None:
            p.add_argument("--speed", type=float, default=default_speed,
                           help=f"live view pace in multiples of real time (0 = as fast as it can draw; default {default_speed:g})")

    @classmethod
    def open(cls, args: argparse.Namespace, header: dict[str, Any]) -> "MissionOutputs | None":
        """The outputs, or None after one message when an option or a file is wrong or in use (the exit-2 path)."""
        if getattr(args, "speed", 0.0) < 0:
            print("error: --speed must be 0 or more", file=sys.stderr)
            return None
        if args.journal and args.report and os.path.realpath(args.journal) == os.path.realpath(args.report):
            print(f"error: {args.report}: --journal and --report name the same file", file=sys.stderr)
            return None
        for path in (args.journal, args.report):
            if path and os.path.isdir(path):
                print(f"error: {path}: is a folder, not a file", file=sys.stderr)
                return None
        journal_file = report_lock = None
        opening = args.journal
        try:
            if args.journal:
                journal_file = _open_journal(args.journal)
            opening = args.report
            if args.report and not is_special(args.report):
                report_lock = LockBeside(args.report)
        except (FileBusy, OSError) as exc:
            if journal_file is not None:
                journal_file.close()
            if isinstance(exc, OSError):  # the report's lock file failing is the report's folder failing
                print(f"error: {opening}: cannot write ({exc.strerror})", file=sys.stderr)
            else:
                print(f"error: {exc}", file=sys.stderr)
            return None
        outputs = cls(args, journal_file, report_lock)
        if outputs.journal:
            outputs.journal_guard.wrap(lambda h: outputs.journal.write("header", h))(header)
        return outputs

    def _dropped(self, note: str) -> None:
        """An observer failed: tell the operator once, keep the note for the report file (rewritten now)."""
        self.notes.append(note)
        _say(f"warning: {note}; the mission goes on without it", sys.stderr)
        if self.args.report:
            self._write_report(self._partial())

    def _view_dropped(self, note: str) -> None:
        """The terminal failed: silence it (an exit that flushes into a dead terminal fails too), then as any."""
        if isinstance(self.view_guard.error, OSError):
            _silence_stdout()
        self._dropped(note)

    def _partial(self) -> dict[str, Any]:
        """The report file before the run's end: the reports and faults so far, no score yet."""
        return {"reports": self._sent, "score": None, "casualties": [], "faults": self._faults.to_json()}

    def _write_report(self, payload: dict[str, Any]) -> bool:
        """Write the report file with the notes so far; the first failure is told, later ones only counted."""
        try:
            write_json_atomic(self.args.report, {**payload, "notes": list(self.notes)})
        except OSError as exc:
            if not self._report_failed:
                self._report_failed = exc.strerror or str(exc)
                _say(f"error: {self.args.report}: report not written ({self._report_failed})", sys.stderr)
            return False
        return True

    def event(self, event: dict[str, Any]) -> None:
        """The mission's event stream, to the journal if there is one; each report also rewrites the report file,
        so a run killed later still leaves every report it made (``score`` null until the run ends). The report
        file is written first: a report the journal shows is in the report file too, whenever the run is killed."""
        if event.get("event") == "fault":
            self._faults.open(event["t"], event["device"], event["kind"], event["reason"])
        elif event.get("event") == "fault_cleared":
            self._faults.clear(event["t"], event["device"], event["kind"])
        if event.get("event") == "report" and self.args.report:
            self._sent.append(event["body"])
            self._write_report(self._partial())
        if self._journal_event:
            self._journal_event(event)

    def __enter__(self) -> "MissionOutputs":
        if self.live:
            try:
                self.live.start()
            except Exception as exc:  # a terminal that cannot be drawn on: the run goes on without the view
                self.view_guard.fail(exc)
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if self.live:
            try:
                self.live.stop()  # shows the cursor again, whatever ended the block
            except Exception as error:
                self.view_guard.fail(error)
        if self.journal:
            try:
                self.journal.close()  # the last fsync
            except Exception as error:
                self.journal_guard.fail(error)
        if exc_type is not None and self.report_lock:
            self.report_lock.release()

    def finish(self, result: MissionResult) -> bool:
        """Write the report file (atomically) and print the score; False when the file could not be written."""
        ok = True
        if self.args.report:
            ok = self._write_report(result.to_json())
        if result.score is not None:
            try:
                print_score(result.score, sys.stdout)
            except (OSError, ValueError):  # stdout gone (a closed terminal, a closed pipe): the file has it
                pass
        else:
            _say(f"{len(result.reports)} reports sent", sys.stdout)
        if result.status == "STOPPED":
            _say(f"stopped safely: {', '.join(s['step'] + ' ' + s['status'] for s in result.safe_stop)}", sys.stderr)
        if self.report_lock:
            self.report_lock.release()
        return ok


def _silence_stdout() -> None:
    """Point standard output (and standard error, when it is the same terminal) at /dev/null: what the run
    still prints then goes nowhere instead of failing, and so does the interpreter's flush at exit."""
    try:
        out = sys.__stdout__.fileno() if sys.__stdout__ else 1
        same = os.path.samestat(os.fstat(out), os.fstat(2))
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, out)
        if same:
            os.dup2(null, 2)
        os.close(null)
    except (OSError, ValueError):
        pass


def _open_journal(path: str) -> TextIO:
    """Open the journal for a new run: locked first, emptied after, so a refused second run truncates nothing."""
    fh = open(path, "a", encoding="utf-8")
    if is_special(path):  # /dev/null, a FIFO: nothing to lock or truncate
        return fh
    try:
        lock_open_file(fh.fileno(), path)
        fh.truncate(0)
    except BaseException:
        fh.close()
        raise
    return fh


def verdict(result: MissionResult, *, reported: int | None = None, min_score: float | None = None) -> list[str]:
    """What went wrong, printed; empty when the mission finished (or was stopped safely) and met its expectations."""
    if result.status == "STOPPED":
        return []
    problems = []
    if result.status != "SUCCESS":
        problems.append(f"mission ended {result.status}")
    if reported is not None and len(result.reports) < reported:
        problems.append(f"{len(result.reports)} reports sent, {reported} expected")
    if min_score is not None and result.score is not None and result.score["total"] < min_score:
        problems.append(f"score {result.score['total']} below the expected {min_score:g}")
    for p in problems:
        print(f"failed: {p}", file=sys.stderr)
    return problems
