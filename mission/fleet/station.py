"""The operator station's core: robots' messages in, the fused casualty list, the allocation, the one outbox.

It owns no socket and no clock thread: ``receive`` (from Zenoh's threads) only decodes and queues, and
``step(now)`` (from one thread, at a tick boundary in a simulation or a few times a second in the field)
applies the queued messages in (robot, sequence) order, times out silent robots, re-plans on an event and
returns the claims to publish. So the same messages give the same casualty list, plan and reports.

Every report goes through the station's reporter (the outbox, ``mission.reporting``) once per casualty: a
result whose casualty is already reported is acknowledged and dropped, whoever inspected it. A result marked
``reported`` was sent by the robot's own outbox while the station was out of its reach: the station records
the casualty as reported (under the id the robot sent) and sends nothing.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

from mission.context import Reporter
from mission.fleet import keys
from mission.fleet.allocation import Allocation, Candidate, RobotPlan, Travel, allocate
from mission.fleet.fusion import CasualtyFusion, FusedCasualty
from mission.fleet.messages import (BadMessage, Claims, Detections, DropCounter, Hold, Message, Result, State,
                                    Stepped, Tree, decode)
from mission.registry import FALLBACK_ID_BASE

SILENCE_TIMEOUT_S = 30.0


@dataclass
class RobotView:
    """What the station knows of one robot."""

    name: str
    joined_at: float
    last_heard: float
    state: State | None = None
    tree: list[str] = field(default_factory=list)
    link: str = "up"  # up | silent (no message for the silence timeout) | finished
    present: bool = True  # its liveliness token is there
    received: int = 0  # data messages applied (detections, state, results): the lockstep barrier counts them
    acked: set[str] = field(default_factory=set)
    holds: list[int] = field(default_factory=list)
    detections_seq: int = -1  # the newest detections applied: an older one (its track set out of date) is ignored
    claims_version: int = 0
    last_claims: tuple | None = None
    resend: bool = True


@dataclass(frozen=True)
class StationConfig:
    """The station's policy: the team, when a silent robot loses its holds, what the allocation assumes."""

    team: str
    silence_timeout_s: float = SILENCE_TIMEOUT_S
    speed_mps: float = 1.0
    inspect_s: float = 100.0  # approach, tag, alignment and the three windows, as the default windows add up


def _merged_into(msg: Detections) -> dict[int, int]:
    """track -> the track it most likely merged into: the robot's registry merges a fragment into a casualty under
    inspection or reported, so the nearest such track in the same message (the wire does not carry the link)."""
    worked = [s for s in msg.tracks if s.state in ("inspecting", "reported")]
    return {m.track: min(worked, key=lambda s: (math.hypot(s.x - m.x, s.y - m.y), s.track)).track
            for m in msg.tracks if m.state == "merged" and worked}


class Station:
    """Fusion, allocation and reporting for one fleet."""

    def __init__(self, config: StationConfig, reporter: Reporter, travel: Travel) -> None:
        keys.check_name("team", config.team)
        self.config, self.reporter, self.travel = config, reporter, travel
        self.robots: dict[str, RobotView] = {}
        self.fusion = CasualtyFusion()
        self.plan = Allocation()
        self.reports: list[dict[str, Any]] = []  # every report the server was sent, by this station or a robot
        self.drops = DropCounter()
        self.duplicates = {"inspected_again": 0, "flush_dropped": 0, "same_tag": 0, "resent": 0, "sent_twice": 0}
        self.used_ids: set[int] = set()  # casualty ids the server has had, from this station or a robot's outbox
        self.events: list[dict[str, Any]] = []
        self._inbox: list[Message] = []
        self._stepped: list[Stepped] = []
        self._lock = threading.Lock()
        self._replan = False
        self._presence: list[tuple[str, bool]] = []
        self.now = 0.0

    # --- from Zenoh's threads ----------------------------------------------------------------------------
    def receive(self, key: str, payload: bytes) -> None:
        """Decode and queue one message, or count and drop it."""
        try:
            msg = decode(key, payload, self.config.team)
            if isinstance(msg, Claims) or keys.split(key)[1] == keys.STATION:
                raise BadMessage("a station message from someone else")
        except BadMessage as exc:
            with self._lock:
                self.drops.drop(key, str(exc))
            return
        with self._lock:
            (self._stepped if isinstance(msg, Stepped) else self._inbox).append(msg)

    def presence(self, key: str, alive: bool) -> None:
        """A robot's liveliness token came or went."""
        where = keys.split(key)
        if where is not None and where[0] == self.config.team and where[1] != keys.STATION:
            with self._lock:
                self._presence.append((where[1], alive))

    def take_stepped(self) -> list[Stepped]:
        """The lockstep reports that arrived since the last call (the simulation's driver reads them)."""
        with self._lock:
            out, self._stepped = self._stepped, []
        return out

    def received(self, robot: str) -> int:
        """Data messages from ``robot`` that arrived (applied or still queued)."""
        with self._lock:
            queued = sum(1 for m in self._inbox if m.robot == robot and not isinstance(m, Tree))
        view = self.robots.get(robot)
        return queued + (view.received if view else 0)

    # --- from the station's one thread -------------------------------------------------------------------
    def step(self, now: float) -> list[Claims]:
        """Apply what arrived, time out the silent, re-plan if anything changed; the claims to publish."""
        self.now = now
        with self._lock:
            inbox, self._inbox = self._inbox, []
            presence, self._presence = self._presence, []
        for name, alive in presence:
            if name in self.robots:
                self.robots[name].present = alive
                self._event(name, "present" if alive else "absent")
        inbox.sort(key=lambda m: (m.robot, getattr(m, "seq", 0)))
        for msg in inbox:
            self._apply(msg)
        for view in self.robots.values():
            if view.link == "up" and now - view.last_heard > self.config.silence_timeout_s:
                view.link = "silent"
                self._event(view.name, "silent", holds=list(view.holds))
                self._replan = True
        if self._replan:
            self._allocate()
        return self._claims()

    def _event(self, robot: str, what: str, **detail: Any) -> None:
        self.events.append({"t": round(self.now, 3), "robot": robot, "event": what, **detail})

    def _view(self, msg: Message) -> RobotView:
        view = self.robots.get(msg.robot)
        if view is None:
            view = self.robots[msg.robot] = RobotView(msg.robot, joined_at=self.now, last_heard=self.now)
            self._event(msg.robot, "joined")
            self._replan = True
        return view

    def _apply(self, msg: Message) -> None:
        view = self._view(msg)
        if isinstance(msg, Tree):
            view.tree = list(msg.lines)
            return
        view.received += 1
        view.last_heard = self.now
        if view.link == "silent":
            view.link = "up"
            view.resend = True
            self._event(view.name, "back")
            self._replan = True
        if isinstance(msg, Detections):
            self._detections(view, msg)
        elif isinstance(msg, State):
            before = view.state.inspecting if view.state else None
            view.state = msg
            if msg.reconnected:
                view.resend = True
            inspecting = self.fusion.get(msg.inspecting)
            if inspecting is not None:
                inspecting.inspected_by.add(msg.robot)
            if msg.inspecting != before:
                self._replan = True
            if msg.finished and view.link != "finished":
                view.link = "finished"
                self._event(view.name, "finished")
                self._replan = True
        elif isinstance(msg, Result):
            self._result(view, msg)

    def _detections(self, view: RobotView, msg: Detections) -> None:
        """Fold in the robot's whole current track set: tracks it merged away (or no longer lists) leave the list."""
        if msg.seq <= view.detections_seq:
            return
        view.detections_seq = msg.seq
        listed = {seen.track for seen in msg.tracks if seen.state != "merged"}
        for seen in msg.tracks:
            if seen.track in listed:
                c = self.fusion.observe(msg.robot, seen.track, seen.x, seen.y, self.now)
                if not c.reported and c.casualty not in self.plan.holder():
                    self._replan = True
        if self.fusion.forget(msg.robot, listed, _merged_into(msg)) | self.fusion.consolidate():
            self._replan = True

    def _result(self, view: RobotView, msg: Result) -> None:
        """Report a casualty once: the first result for it goes to the outbox, any later one is dropped."""
        if msg.result_id in view.acked:
            self.duplicates["resent"] += 1
            return
        view.acked.add(msg.result_id)
        view.resend = True  # the ack goes out with the next claims
        c = self.fusion.of_track(msg.robot, msg.track)
        if c is None:
            c = self.fusion.get(msg.casualty)
        if c is None:  # a track the station never heard of (detections lost): place it by the result
            c = self.fusion.observe(msg.robot, msg.track, *self._result_xy(msg), self.now)
        if msg.held:
            c.inspected_by.add(msg.robot)
        if msg.reported:
            self._reported_by_robot(c, msg)
            return
        if c.reported:
            self.duplicates["inspected_again" if msg.held else "flush_dropped"] += 1
            return
        holder = self.plan.holder().get(c.casualty)
        if not msg.held and holder not in (None, msg.robot) and self.robots[holder].link == "up":
            self.duplicates["flush_dropped"] += 1  # its holder is on it: a location-only flush would pre-empt it
            return
        body = dict(msg.body)
        tag = body["casualty_id"]
        if tag < FALLBACK_ID_BASE and any(o.report_id == tag for o in self.fusion.casualties.values()):
            self.duplicates["same_tag"] += 1  # one body fused as two casualties: its tag says so
            c.reported_by, c.report_id = msg.robot, tag
            return
        if tag >= FALLBACK_ID_BASE:  # robots number their fallback ids by their own tracks: renumber by casualty
            body["casualty_id"] = FALLBACK_ID_BASE + c.casualty
            while body["casualty_id"] in self.used_ids:  # a robot's own outbox took it (its track numbering)
                body["casualty_id"] += len(self.fusion.casualties)
        c.reported_by, c.report_id, c.complete = msg.robot, body["casualty_id"], msg.complete
        self.used_ids.add(body["casualty_id"])
        self.reports.append(body)
        error = self.reporter.send(body)
        self._event(msg.robot, "reported", casualty=c.casualty, casualty_id=body["casualty_id"],
                    **({"error": error} if error else {}))
        self._replan = True

    def _reported_by_robot(self, c: FusedCasualty, msg: Result) -> None:
        """The robot's own outbox sent this report: record it so no one sends it again (twice counts as twice)."""
        body = dict(msg.body)
        if c.reported:
            self.duplicates["sent_twice"] += 1
        else:
            c.reported_by, c.report_id, c.complete = msg.robot, body["casualty_id"], msg.complete
        self.used_ids.add(body["casualty_id"])
        self.reports.append(body)
        self._event(msg.robot, "reported", casualty=c.casualty, casualty_id=body["casualty_id"], by="robot outbox")
        self._replan = True

    def _result_xy(self, msg: Result) -> tuple[float, float]:
        state = self.robots[msg.robot].state
        return (state.x, state.y) if state is not None else (0.0, 0.0)

    def active(self) -> list[RobotView]:
        """Robots the allocation may give work: up and not finished, by name."""
        return [v for _, v in sorted(self.robots.items()) if v.link == "up" and v.state is not None]

    def _allocate(self) -> None:
        self._replan = False
        robots = []
        inspecting: set[int] = set()
        for v in self.active():
            s = v.state
            assert s is not None
            current = self.fusion.get(s.inspecting)
            hand = Candidate(current.casualty, current.x, current.y) if current and not current.reported else None
            if hand is not None:
                inspecting.add(hand.casualty)
            robots.append(RobotPlan(v.name, s.x, s.y, remaining_s=s.remaining_s,
                                    busy_s=self.config.inspect_s / 2 if hand else 0.0, inspecting=hand))
        open_ = [Candidate(c.casualty, c.x, c.y) for c in self.fusion.open() if c.casualty not in inspecting]
        self.plan = allocate(open_, robots, self.travel, speed_mps=self.config.speed_mps,
                             inspect_s=self.config.inspect_s)
        for v in self.robots.values():
            v.holds = list(self.plan.queues.get(v.name, []))

    def settled(self) -> bool:
        """Every unreported casualty is held by a robot that is up."""
        held = self.plan.holder()
        return all(c.casualty in held for c in self.fusion.open())

    def _claims(self) -> list[Claims]:
        out = []
        settled = self.settled()
        for v in [v for _, v in sorted(self.robots.items()) if v.state is not None and v.link in ("up", "finished")]:
            holds = [Hold(c, self.fusion.casualties[c].x, self.fusion.casualties[c].y,
                          self.fusion.casualties[c].tracks_of(v.name)) for c in v.holds]
            content = (tuple(holds), tuple(sorted(v.acked)), settled)
            if content == v.last_claims and not v.resend:
                continue
            v.claims_version += 1
            v.last_claims, v.resend = content, False
            out.append(Claims(team=self.config.team, robot=v.name, version=v.claims_version, t=self.now,
                              holds=holds, acked=sorted(v.acked), settled=settled))
        return out

    def plans(self) -> dict[str, int]:
        """robot -> the claims version it must hold before its next step (lockstep)."""
        return {name: v.claims_version for name, v in sorted(self.robots.items()) if v.link == "up"}

    def table(self) -> list[dict[str, Any]]:
        """The fused casualty list with who holds what: the operator view's table and the casualties queryable."""
        held = self.plan.holder()
        return [{"casualty": c.casualty, "x": round(c.x, 2), "y": round(c.y, 2), "holder": held.get(c.casualty, ""),
                 "tracks": sorted(f"{r}:{t}" for r, t in c.tracks), "inspected_by": sorted(c.inspected_by),
                 "reported_by": c.reported_by, "casualty_id": c.report_id, "complete": c.complete}
                for c in self.fusion.casualties.values()]
