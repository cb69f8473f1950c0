"""A run read back for its debrief: the journal's records and the report file, checked against each other.

Everything the page draws comes from here, in site metres (odometry turned through the journalled
``odom_to_site``; reported latitudes and longitudes through the site's origin). What the journal does not hold
(a killed run's end and map, an older journal's evidence) is listed in ``missing`` instead of guessed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from mission.journal import JournalError, read_journal

#: The tree's phases the path and the timeline are coloured by, the most specific first.
PHASES = ("Approach", "Identify", "Tangent align", "Face window", "Chest window", "Multi-view window",
          "Collect analyses", "Report", "Explore", "Setup", "Flush reports")
INSPECTION_PHASES = PHASES[:8]


class DebriefError(ValueError):
    """Input a debrief cannot be made from, with the one message the command prints (exit 2)."""


@dataclass(frozen=True)
class Sample:
    """The robot at one snapshot: where (site metres), doing what, for which casualty (track), paused why."""

    t: float
    x: float
    y: float
    phase: str
    track: int | None
    paused: str


@dataclass
class CasualtyView:
    """One reported casualty: the report as sent, its points, its track, its evidence, where it was drawn."""

    casualty_id: int
    body: dict[str, Any]
    site_xy: tuple[float, float] | None
    track: int | None = None
    points: dict[str, Any] | None = None
    truth: dict[str, Any] | None = None
    notes: dict[str, Any] = field(default_factory=dict)  # the report file's per-casualty entry
    evidence: dict[str, dict[str, Any]] = field(default_factory=dict)  # window -> evidence event


@dataclass
class Debrief:
    """Everything the page shows of one run."""

    journal_path: str
    header: dict[str, Any]
    site: dict[str, Any] | None = None
    truth: dict[str, Any] | None = None
    map: dict[str, Any] | None = None
    end: dict[str, Any] | None = None
    cut_line: int | None = None
    samples: list[Sample] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    journal_reports: list[dict[str, Any]] = field(default_factory=list)
    casualties: list[CasualtyView] = field(default_factory=list)
    score: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    report_path: str | None = None
    track_of: dict[int, int] = field(default_factory=dict)  # casualty id -> track, from the snapshots

    @property
    def duration_s(self) -> float:
        """Mission time of the last record read."""
        return self.samples[-1].t if self.samples else 0.0

    @property
    def odom_to_site(self) -> SE2:
        """Where odometry lies in the site frame (identity when the journal does not say)."""
        if self.site and isinstance(self.site.get("odom_to_site"), list):
            return SE2(*[float(v) for v in self.site["odom_to_site"]])
        return SE2()

    @property
    def origin(self) -> GeoOrigin | None:
        """The site's geodetic origin, when journalled."""
        if not self.site:
            return None
        o = self.site["origin"]
        return GeoOrigin(float(o["latitude"]), float(o["longitude"]))

    def to_site(self, x: float, y: float) -> tuple[float, float]:
        """An odometry point in site metres."""
        return self.odom_to_site.to_world(x, y)

    def events_of(self, kind: str) -> list[dict[str, Any]]:
        """The journal's events of one kind, in order."""
        return [e for e in self.events if e.get("event") == kind]


def phase_of(nodes: list[list[Any]]) -> str:
    """The most specific running phase of a snapshot's tree ("" when none of :data:`PHASES` runs)."""
    running = {n[1] for n in nodes if n[2] == "RUNNING"}
    return next((p for p in PHASES if p in running), "")


def inspected_track(casualties: list[dict[str, Any]]) -> int | None:
    """The track under inspection at a snapshot, if any."""
    return next((c["track"] for c in casualties if c.get("state") == "inspecting"), None)


def read_run(journal_path: str) -> Debrief:
    """The journal's records as a :class:`Debrief` (no report file yet); DebriefError when it is not a run's."""
    model: Debrief | None = None
    try:
        for record in read_journal(journal_path, allow_cut=True):
            kind = record["type"]
            if model is None:
                if kind != "header":
                    raise DebriefError(f"{journal_path}: no header record first: not a journal of 'triage run' "
                                       "or 'triage field'")
                model = Debrief(journal_path=journal_path, header=record)
                continue
            if kind == "cut":
                model.cut_line = record["line"]
            elif kind == "snapshot":
                _sample(model, record)
            elif kind == "event":
                _event(model, record)
    except JournalError as exc:
        raise DebriefError(str(exc)) from None
    if model is None:
        raise DebriefError(f"{journal_path}: empty: not a journal")
    if not model.samples:
        raise DebriefError(f"{journal_path}: no snapshots in this journal")
    return model


def _sample(model: Debrief, snap: dict[str, Any]) -> None:
    robot = snap["robot"]
    x, y = model.to_site(float(robot["x"]), float(robot["y"]))
    paused = snap.get("paused")
    for c in snap["casualties"]:
        if isinstance(c.get("casualty_id"), int) and isinstance(c.get("track"), int):
            model.track_of[c["casualty_id"]] = c["track"]
    model.samples.append(Sample(float(snap["t"]), x, y, phase_of(snap["nodes"]), inspected_track(snap["casualties"]),
                                paused if isinstance(paused, str) else ""))


def _event(model: Debrief, event: dict[str, Any]) -> None:
    kind = event.get("event")
    if kind == "site" and model.site is None:
        model.site = event
    elif kind == "truth":
        model.truth = event
    elif kind == "map":
        model.map = event
    elif kind == "end":
        model.end = event
    elif kind == "report" and isinstance(event.get("body"), dict):
        model.journal_reports.append(event["body"])
    model.events.append(event)


def load_report(path: str) -> dict[str, Any]:
    """A ``--report`` file's JSON; DebriefError when it cannot be read or is not a report file."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(64 << 20)
    except OSError as exc:
        raise DebriefError(f"{path}: cannot read report file ({exc.strerror})") from None
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise DebriefError(f"{path}: not a JSON report file") from None
    if not isinstance(data, dict) or not isinstance(data.get("reports"), list) or \
            not all(isinstance(r, dict) and "casualty_id" in r for r in data["reports"]):
        raise DebriefError(f"{path}: not a report file of 'triage run' (no list of reports with casualty ids)")
    return data


def check_same_run(model: Debrief, report: dict[str, Any], report_path: str) -> None:
    """The report file must hold this journal's reports, in order: all of them when the run ended, at least
    those the journal shows when it was cut short (the report file is written before the journal line)."""
    theirs, ours = report["reports"], model.journal_reports
    complete = model.end is not None and model.cut_line is None
    for i, body in enumerate(ours):
        if i >= len(theirs) or theirs[i] != body:
            got = f"casualty {theirs[i].get('casualty_id')}" if i < len(theirs) else "nothing"
            raise DebriefError(f"{report_path}: not this run's report file: report {i + 1} is {got} there, "
                               f"casualty {body.get('casualty_id')} in {model.journal_path}")
    if complete and len(theirs) != len(ours):
        raise DebriefError(f"{report_path}: not this run's report file: {len(theirs)} reports there, {len(ours)} in "
                           f"{model.journal_path}")
    if not ours and theirs and model.truth is not None:
        from mission.registry import FALLBACK_ID_BASE  # only here: the registry pulls in the body geometry
        ids = {c.get("tag_id") for c in model.truth["casualties"]}
        if not all(r.get("casualty_id") in ids or r.get("casualty_id", 0) > FALLBACK_ID_BASE for r in theirs):
            raise DebriefError(f"{report_path}: not this run's report file: casualty ids the scenario does not have")


def build(journal_path: str, report_path: str | None) -> Debrief:
    """The debrief of a run from its journal and (optionally) its report file."""
    model = read_run(journal_path)
    report: dict[str, Any] = {"reports": model.journal_reports}
    if report_path is not None:
        report = load_report(report_path)
        check_same_run(model, report, report_path)
        model.report_path = report_path
        model.score = report.get("score") if isinstance(report.get("score"), dict) else None
        model.notes = [str(n) for n in report.get("notes") or []]
    _casualties(model, report)
    _missing(model, report_path)
    return model


def _casualties(model: Debrief, report: dict[str, Any]) -> None:
    origin = model.origin
    notes = {c.get("casualty_id"): c for c in report.get("casualties") or [] if isinstance(c, dict)}
    points = {c.get("casualty_id"): c for c in (model.score or {}).get("casualties") or [] if isinstance(c, dict)}
    truth = {c["name"]: c for c in (model.truth or {}).get("casualties", [])}
    evidence: dict[int, dict[str, dict[str, Any]]] = {}
    for e in model.events_of("evidence"):
        evidence.setdefault(e.get("track"), {})[e.get("window")] = e
    tracks = model.track_of
    latest: dict[int, dict[str, Any]] = {}
    for body in report["reports"]:  # an update replaces the casualty's earlier report on the page
        latest[body["casualty_id"]] = body
    for cid, body in latest.items():
        loc = body.get("location") or {}
        xy = None
        if origin is not None and _finite(loc.get("latitude")) and _finite(loc.get("longitude")):
            xy = origin.to_local(float(loc["latitude"]), float(loc["longitude"]))
        note = notes.get(cid, {})
        track = note.get("track", tracks.get(cid))
        score = points.get(cid)
        view = CasualtyView(casualty_id=cid, body=body, site_xy=xy, track=track, points=score,
                            truth=truth.get(score.get("casualty")) if score else None, notes=note,
                            evidence=evidence.get(track, {}))
        model.casualties.append(view)


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _missing(model: Debrief, report_path: str | None) -> None:
    m = model.missing
    if model.cut_line is not None:
        m.append(f"the journal's last line ({model.cut_line}) was cut short: the run was killed while writing it")
    if model.end is None:
        m.append(f"no end record: the run stopped at t={model.duration_s:.1f} s without ending (killed, or the "
                 "journal failed); what came after is not in this page")
    if model.site is None:
        m.append("no site record (geofence, origin): reported locations cannot be placed on the map")
    if model.map is None:
        m.append("the robot's map was not recorded (it is journalled when a run ends)")
    if model.truth is None:
        m.append("no truth: not a simulated run, so the map shows what was reported only")
    if report_path is None:
        m.append("no --report file: points and per-casualty notes are not shown")
    elif model.score is None:
        m.append("the report file has no score (the run did not end, or it ran without truth)")
