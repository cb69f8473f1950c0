"""A robot's side of the fleet: what it tells the station, what it holds, and its results until acknowledged.

The link is the registry's gate (``CasualtyRegistry.gate``): the mission selects only tracks of casualties
the station gave this robot, and a held casualty the robot never saw itself becomes a track of its own
(``add_remote``). It is also the mission's reporter: a report becomes a ``Result`` that is re-sent until the
station acknowledges its id, so a link that drops loses nothing and, the station keeping every id it saw,
duplicates nothing. While the link is down the robot keeps working on what it held.

The fallback outbox: a robot out of reach of the station for ``fallback_after_s`` (a simulated cut, or the
station's liveliness token gone) sends its held results that the link never carried through its own
reporter (``fallback``, the robot file's outbox). A held casualty is one nobody else was given, so the
robot's report is the only one. Each such result stays queued for the station, marked ``reported``: once
the link is back the station learns the casualty is reported and sends it no second time. A result the
link did carry (the station acknowledges within a step) waits for the link instead: the station has it
and may already have sent it, and a second send is what this avoids. A location-only flush (not held)
always waits for the station, which knows whether another robot reported that casualty.

Everything here runs on the mission's thread: ``after_tick`` once per tick publishes, ``apply`` takes the
claims the receiver queued. Zenoh's threads only call ``receive``.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from typing import Any, Callable, Sequence

import py_trees

from hardware.geometry import SE2
from mission.context import MissionContext, Reporter
from mission.fleet import keys
from mission.fleet.messages import (BadMessage, Claims, Detections, DropCounter, Hold, Result, State, Stepped, Tick,
                                    TrackSeen, Tree, decode)
from mission.registry import FALLBACK_ID_BASE, Track

STATE_PERIOD_S = 1.0
RESEND_S = 5.0
FALLBACK_AFTER_S = 120.0  # longer than the station's silence timeout (30 s): a short outage never uses it
TREE_PERIOD_S = 1.0
INCOMPLETE = ("not inspected", "inspection cut short")  # how the flush at the end marks what it reports

Put = Callable[[str, bytes], None]


class RobotLink:
    """One robot's fleet link over ``put`` (the transport's publish); ``cuts`` are simulated link outages."""

    wants_images = False

    def __init__(self, team: str, name: str, put: Put, *, odom_to_site: SE2 = SE2(), budget_s: float,
                 cuts: Sequence[tuple[float, float]] = (), fallback: Reporter | None = None,
                 fallback_after_s: float = FALLBACK_AFTER_S) -> None:
        self.team, self.name = keys.check_name("team", team), keys.check_name("robot", name)
        self._put, self.odom_to_site, self.budget_s = put, odom_to_site, budget_s
        self.cuts = [(float(a), float(a) + float(d)) for a, d in cuts]
        if isinstance(fallback_after_s, bool) or not isinstance(fallback_after_s, (int, float)) \
                or not 0 <= fallback_after_s < math.inf:
            raise ValueError(f"fallback_after_s must be a finite number of seconds >= 0, got {fallback_after_s!r}")
        self.fallback, self.fallback_after_s = fallback, float(fallback_after_s)
        self.station_present = True  # the station's liveliness token (``presence``; the field link watches it)
        self.carried: set[str] = set()  # results published while the link was up
        self.self_reported: dict[str, str | None] = {}  # result id -> the fallback reporter's error (None: sent)
        self._down_since: float | None = None
        self.seq = 0
        self.holds: list[Hold] = []
        self.settled_flag = False
        self.claims_version = 0  # the newest claims that reached this robot (or were lost to a cut)
        self.unacked: dict[str, Result] = {}
        self.acked: set[str] = set()
        self.results = 0
        self.drops = DropCounter()
        self.ticks: list[Tick] = []
        self._claims: list[Claims] = []
        self._lock = threading.Lock()
        self.arrived = threading.Event()  # set on every message; the lockstep pacing waits on it
        self._casualty_of: dict[int, int] = {}  # local track -> fused casualty
        self._remote: dict[int, int] = {}  # fused casualty -> the local track made for it
        self._allowed: set[int] = set()
        self._sent_tracks: tuple | None = None
        self._last_state = -math.inf
        self._last_resend = -math.inf
        self._last_tree = -math.inf
        self._was_up = True
        self._reconnected = False
        self.ctx: MissionContext | None = None
        self.tree_lines: Callable[[], list[str]] = lambda: []
        self.behaviour: Callable[[], str] = lambda: ""
        self.link_log: list[tuple[float, str]] = []

    def attach(self, ctx: MissionContext) -> None:
        """Become ``ctx``'s registry gate and reporter."""
        self.ctx = ctx
        ctx.registry.gate = self
        ctx.reporter = self

    # --- Zenoh's threads ---------------------------------------------------------------------------------
    def receive(self, key: str, payload: bytes) -> None:
        """Queue the station's claims or tick for this robot, or count and drop what is not."""
        try:
            msg = decode(key, payload, self.team)
            if not isinstance(msg, (Claims, Tick)) or (isinstance(msg, Claims) and msg.robot != self.name):
                raise BadMessage(f"a {type(msg).__name__} is not for a robot")
        except BadMessage as exc:
            with self._lock:
                self.drops.drop(key, str(exc))
            return
        with self._lock:
            (self._claims if isinstance(msg, Claims) else self.ticks).append(msg)
        self.arrived.set()

    def presence(self, key: str, alive: bool) -> None:
        """The station's liveliness token came or went: the field's sign that the station is (un)reachable."""
        self.station_present = alive
        self.arrived.set()

    def newest_claims(self) -> int:
        """The newest claims version that arrived (applied or not)."""
        with self._lock:
            return max([self.claims_version] + [c.version for c in self._claims])

    # --- the registry's gate -----------------------------------------------------------------------------
    def allows(self, track: Track) -> bool:
        """Whether the mission may inspect ``track``: it belongs to a casualty this robot holds."""
        return track.track_id in self._allowed

    def settled(self) -> bool:
        """The station says nothing is left unheld, so a robot with nothing to do may finish."""
        return self.settled_flag and self.up()

    # --- the mission's reporter --------------------------------------------------------------------------
    def send(self, body: dict[str, Any], image: bytes | None = None) -> str | None:
        """Queue a report for the station; it is re-sent until acknowledged."""
        assert self.ctx is not None
        now = self.ctx.clock.now()
        owner = self.ctx.registry.owner_of(body["casualty_id"])
        track = owner.track_id if owner is not None else -1
        x, y = self.odom_to_site.to_world(owner.x, owner.y) if owner is not None else (0.0, 0.0)
        self.results += 1
        result_id = f"{self.name}-{self.results}"
        casualty = self._casualty_of.get(track)
        held = casualty is not None and any(h.casualty == casualty for h in self.holds)
        complete = owner is not None and owner.record is not None and not any(
            f.startswith(INCOMPLETE) for f in owner.record.failures)
        self.unacked[result_id] = Result(team=self.team, robot=self.name, t=now, result_id=result_id, track=track,
                                         casualty=casualty, held=held, complete=complete, body=body)
        if self.up(now):
            self._send_result(result_id)
        return None

    # --- the mission's thread ----------------------------------------------------------------------------
    def up(self, now: float | None = None) -> bool:
        """Whether the station link is up (a simulated cut holds it down, and so does the station's absence)."""
        if now is None:
            now = self.ctx.clock.now() if self.ctx is not None else 0.0
        return self.station_present and not any(a <= now < b for a, b in self.cuts)

    def apply(self) -> None:
        """Take the claims that arrived: the newest is what this robot holds (lost in a cut, it is not seen)."""
        with self._lock:
            claims, self._claims = self._claims, []
        if not claims:
            return
        newest = max(claims, key=lambda c: c.version)
        self.claims_version = max(self.claims_version, newest.version)
        if not self.up() or self.ctx is None:
            self.link_log.append((self.ctx.clock.now() if self.ctx else 0.0, f"claims v{newest.version} lost"))
            return
        self.holds, self.settled_flag = list(newest.holds), newest.settled
        for result_id in newest.acked:
            self.unacked.pop(result_id, None)
            self.acked.add(result_id)
        allowed = set()
        for h in self.holds:
            for t in h.tracks:
                self._casualty_of[t] = h.casualty
            self._one_body(h.tracks)
            local = list(h.tracks) or ([self._remote[h.casualty]] if h.casualty in self._remote else [])
            if not local:  # held but never seen here: the mission needs a track of its own to walk to
                track = self.ctx.registry.add_remote(*self.odom_to_site.to_local(h.x, h.y), stamp=self.ctx.clock.now())
                self._remote[h.casualty] = track.track_id
                self._casualty_of[track.track_id] = h.casualty
                local = [track.track_id]
            allowed.update(local)
        self._allowed = allowed

    def _one_body(self, tracks: Sequence[int]) -> None:
        """The station holds these tracks of this robot as one casualty (fragments of one body, ``fusion``): the
        pending ones merge into the one under inspection or reported, else into the first, so the robot neither
        walks to a fragment nor reports it at the end's flush."""
        assert self.ctx is not None
        mine = {t.track_id: t for t in self.ctx.registry.tracks if t.track_id in tracks}
        live = [t for _, t in sorted(mine.items()) if t.state in ("pending", "inspecting", "reported")]
        if len(live) < 2:
            return
        into = next((t for t in live if t.state != "pending"), live[0])
        for t in live:
            if t is not into and t.state == "pending":
                self.ctx.registry.merge(t.track_id, into.track_id)

    def after_tick(self, finished: bool = False) -> None:
        """Publish what changed: detections, the state about once a second, results not yet acknowledged."""
        assert self.ctx is not None
        now = self.ctx.clock.now()
        up = self.up(now)
        if up and not self._was_up:
            self._reconnected = True
            self._sent_tracks = None
            self._last_state = self._last_resend = -math.inf
            self.link_log.append((now, "link restored"))
        elif not up and self._was_up:
            self.link_log.append((now, "link cut"))
        if not up and (self._was_up or self._down_since is None):
            self._down_since = now
        self._was_up = up
        if not up:
            assert self._down_since is not None
            if self.fallback is not None and (now - self._down_since >= self.fallback_after_s - 1e-9 or finished):
                self._fall_back(now)
            return
        self._down_since = None
        seen = tuple((t.track_id, round(x, 2), round(y, 2), t.state) for t, (x, y) in
                     ((t, self.odom_to_site.to_world(t.x, t.y)) for t in self.ctx.registry.tracks
                      if t.confirmed and t.track_id not in self._remote.values() and t.track_id >= 0))
        if seen != self._sent_tracks:
            self._sent_tracks = seen
            self._publish("detections", Detections(team=self.team, robot=self.name, seq=self._next(), t=now,
                                                   tracks=[TrackSeen(*s) for s in seen]))
        inspecting = self._inspecting()
        if finished or now - self._last_state >= STATE_PERIOD_S - 1e-9 or inspecting != self._last_inspecting():
            self._publish_state(now, inspecting, finished)
        if now - self._last_resend >= RESEND_S - 1e-9 or finished:
            self._last_resend = now
            for result_id in sorted(self.unacked):
                self._send_result(result_id)
        if now - self._last_tree >= TREE_PERIOD_S - 1e-9:
            self._last_tree = now
            self._put(keys.robot_key(self.team, self.name, "tree"),
                      Tree(team=self.team, robot=self.name, t=now, lines=self.tree_lines()[:60]).encode())

    def stepped(self, k: int, done: bool = False) -> None:
        """Lockstep: every tick up to tick ``k``'s horizon is done (carries the last data message's number)."""
        self._put(keys.robot_key(self.team, self.name, "stepped"),
                  Stepped(team=self.team, robot=self.name, k=k, seq=self.seq, done=done).encode())

    def _inspecting(self) -> int | None:
        assert self.ctx is not None
        track = next((t for t in self.ctx.registry.tracks if t.state == "inspecting"), None)
        return self._casualty_of.get(track.track_id) if track is not None else None

    def _last_inspecting(self) -> int | None:
        return getattr(self, "_sent_inspecting", None)

    def _publish_state(self, now: float, inspecting: int | None, finished: bool) -> None:
        assert self.ctx is not None
        pose = self.ctx.devices.base.odom_pose()
        x, y = self.odom_to_site.to_world(pose.x, pose.y)
        self._last_state, self._sent_inspecting = now, inspecting
        window = py_trees.blackboard.Blackboard.storage.get("/mission/window") or {}  # the capture window's timer
        state = State(team=self.team, robot=self.name, seq=self._next(), t=now, x=round(x, 3), y=round(y, 3),
                      yaw=round(math.remainder(pose.yaw + self.odom_to_site.yaw, math.tau), 4),
                      remaining_s=round(self.budget_s - now, 3), behaviour=self.behaviour()[:200],
                      window=str(window.get("name", ""))[:40], window_left_s=window.get("remaining_s"),
                      gimbal_yaw=round(math.remainder(self.ctx.devices.gimbal.joint_angles().yaw, math.tau), 4),
                      inspecting=inspecting, exploration_done=self.ctx.exploration_done, finished=finished,
                      queued_results=len(self.unacked), reconnected=self._reconnected, dropped=self.drops.total)
        self._reconnected = False
        self._publish("state", state)

    def _fall_back(self, now: float) -> None:
        """Out of reach for too long: send the held results the link never carried through the robot's outbox."""
        assert self.fallback is not None
        for result_id in sorted(self.unacked):
            r = self.unacked[result_id]
            if not r.held or result_id in self.carried or self._sent_by_own_outbox(result_id):
                continue
            if r.body["casualty_id"] >= FALLBACK_ID_BASE and r.casualty is not None:  # the id the station would give
                r = self.unacked[result_id] = dataclasses.replace(
                    r, body={**r.body, "casualty_id": FALLBACK_ID_BASE + r.casualty})
            error = self.fallback.send(r.body)
            self.self_reported[result_id] = error
            self.link_log.append((now, f"{result_id} sent by the robot's own outbox" + (f": {error}" if error else "")))

    def _sent_by_own_outbox(self, result_id: str) -> bool:
        """Whether the robot's own outbox took this result (``self_reported`` holds its error, None when sent)."""
        return result_id in self.self_reported and self.self_reported[result_id] is None

    def _send_result(self, result_id: str) -> None:
        r = self.unacked[result_id]
        self.carried.add(result_id)
        self._publish("results", Result(team=r.team, robot=r.robot, seq=self._next(), t=r.t, result_id=r.result_id,
                                        track=r.track, casualty=r.casualty, held=r.held, complete=r.complete,
                                        body=r.body, reported=self._sent_by_own_outbox(result_id)))

    def _next(self) -> int:
        self.seq += 1
        return self.seq

    def _publish(self, topic: str, msg: Any) -> None:
        self._put(keys.robot_key(self.team, self.name, topic), msg.encode())
