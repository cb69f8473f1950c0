"""Lockstep simulation of a fleet: one simulated clock for the station and every robot process.

The station publishes tick k ("run until mission time t_k, holding claims of version v"), and waits until
every robot still there has answered "stepped k" and every message it sent before that has arrived; only
then does it apply them (in robot and sequence order), re-plan and publish tick k+1. So a run's outcome is
the same however loaded the machine is, and it runs as fast as the slowest robot. The waits are wall-clock
waits on message arrival (Zenoh I/O), bounded so a dead peer cannot hang the run; they never touch the
simulated clock.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Callable

from hardware.clock import SimClock
from mission.fleet import keys
from mission.fleet.messages import Tick
from mission.fleet.robot_link import RobotLink
from mission.fleet.station import Station
from mission.loop import TICK_S, StopRequest

SYNC_S = 0.25  # mission seconds per lockstep tick: five mission ticks between barriers
STEP_WAIT_S = 60.0  # wall seconds without any message before a robot (or the station) is given up as hung
HUNG_S = 900.0  # a robot whose process still runs is waited for this long (a loaded machine imports slowly)


class LockstepPacing:
    """A robot's pacing: tick the simulated clock up to the station's horizon, then report and wait for the next.

    Before each wait the link publishes what the last ticks changed; a tick's claims are applied before the
    clock moves on, so every robot sees the station's plan at the same mission time in every run.
    """

    def __init__(self, clock: SimClock, link: RobotLink, stop: StopRequest, wait_s: float = STEP_WAIT_S) -> None:
        self.clock, self.link, self.stop, self.wait_s = clock, link, stop, wait_s
        self.horizon = 0.0
        self.k = 0
        self.ended = False

    def next_tick(self) -> float:
        """Publish, wait for the station when the horizon is reached, then advance one tick."""
        self.link.after_tick()
        if not self.ended and self.clock.now() + TICK_S > self.horizon + 1e-9:
            self.link.stepped(self.k)
            tick = self._wait_tick(self.k + 1)
            if tick is None:
                self.ended = True
                self.stop.request("the station stopped answering")
            else:
                self._wait_claims(tick.plans.get(self.link.name, 0))
                self.k, self.horizon = tick.k, tick.t
                if tick.end:
                    self.ended = True
                    self.stop.request("the station ended the run")
        self.link.apply()
        self.clock.advance(TICK_S)
        return TICK_S

    def _wait_tick(self, k: int) -> Tick | None:
        while True:
            with self.link._lock:
                ready = [t for t in self.link.ticks if t.k >= k or t.end]
                self.link.ticks = [t for t in self.link.ticks if t.k > k and not t.end]
                self.link.arrived.clear()
            if ready:
                return min(ready, key=lambda t: t.k)
            if not self.link.arrived.wait(self.wait_s):  # wall-clock bound on a peer that died
                return None

    def _wait_claims(self, version: int) -> None:
        while self.link.newest_claims() < version:
            self.link.arrived.clear()
            if self.link.newest_claims() >= version or not self.link.arrived.wait(self.wait_s):
                return


@dataclass
class StationLockstep:
    """The station's side: publish ticks, wait for every robot's step, apply, re-plan, repeat."""

    station: Station
    put: Callable[[str, bytes], None]
    robots: list[str]
    sync_s: float = SYNC_S
    limit_s: float = 1e9
    on_tick: Callable[[int, float], None] = lambda k, t: None
    running: Callable[[str], bool] = lambda robot: False  # whether its process still runs (then it is slow, not hung)
    gone: set[str] = field(default_factory=set)
    done: set[str] = field(default_factory=set)
    ticks: int = 0

    def __post_init__(self) -> None:
        self._arrived = threading.Event()
        self._lock = threading.Lock()
        self._latest: dict[str, tuple[int, int, bool]] = {}

    def receive(self, key: str, payload: bytes) -> None:
        """Every fleet message goes to the station; a step also wakes the barrier."""
        self.station.receive(key, payload)
        self._arrived.set()

    def presence(self, key: str, alive: bool) -> None:
        """A robot's token: gone means its process died (or its session closed), so the barrier stops waiting."""
        self.station.presence(key, alive)
        where = keys.split(key)
        if where is not None and not alive and where[1] != keys.STATION:
            with self._lock:
                self.gone.add(where[1])
        self._arrived.set()

    def run(self) -> None:
        """Run ticks until every robot is done or gone, or mission time reaches ``limit_s``."""
        k = 0
        team = self.station.config.team
        while True:
            self._barrier(k)
            now = k * self.sync_s
            for claims in self.station.step(now):
                self.put(keys.robot_key(team, claims.robot, "claims"), claims.encode())
            self.on_tick(k, now)
            with self._lock:
                waiting = [r for r in self.robots if r not in self.gone and r not in self.done]
            end = not waiting or now >= self.limit_s
            k += 1
            self.ticks = k
            self.put(keys.station_key(team, "tick"), Tick(team=team, robot=keys.STATION, k=k, t=k * self.sync_s,
                                                          plans=self.station.plans(), end=end).encode())
            if end:
                return

    def _barrier(self, k: int) -> None:
        """Wait until each robot not gone or done has stepped ``k`` and all it sent before has arrived.

        A robot whose token vanished is gone at once; one silent for STEP_WAIT_S is gone unless its process
        still runs (a loaded machine), which is waited for up to HUNG_S.
        """
        silent_s = 0.0
        while True:
            self._arrived.clear()
            for s in self.station.take_stepped():
                if s.robot in self.robots:
                    self._latest[s.robot] = (s.k, s.seq, s.done)
            with self._lock:
                pending = []
                for r in self.robots:
                    if r in self.gone or r in self.done:
                        continue
                    k_r, seq, done = self._latest.get(r, (-1, 0, False))
                    if k_r >= k and self.station.received(r) >= seq:
                        if done:
                            self.done.add(r)
                        continue
                    pending.append(r)
            if not pending:
                return
            if self._arrived.wait(STEP_WAIT_S / 6):  # wall-clock bounds on a peer that hung with its token there
                silent_s = 0.0
                continue
            silent_s += STEP_WAIT_S / 6
            hung = [r for r in pending if silent_s >= (HUNG_S if self.running(r) else STEP_WAIT_S)]
            if hung:
                with self._lock:
                    self.gone.update(hung)
