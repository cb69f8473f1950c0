"""The one tick loop, over either clock: a simulated run advances ``SimClock``, a field run paces 20 Hz on the wall.

Each tick steps the backends' devices (the simulator moves its world; drivers need nothing), lets lockstep
workers run what the last tick submitted, ticks the tree and hands a snapshot to the observers whenever a
node's status changed or a second of mission time passed. On a wall clock the loop measures each tick's work
and counts overruns. A stop request (SIGINT, SIGTERM, the operator's ``q``) ends it with a safe stop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence

import numpy as np
import py_trees

from hardware.clock import SimClock, Stopwatch, WallClock
from hardware.command import CommandHandle
from mission.behaviours.reporting import flush_unreported
from mission.context import MissionContext
from mission.debrief.record import end_event, final_map_event
from mission.snapshot import TreeWatch, take_snapshot

TICK_S = 0.05  # 20 Hz: the gimbal tracker's command rate
SNAPSHOT_PERIOD_S = 1.0
SAFE_STOP_S = 10.0  # mission seconds the stow and home commands get before the loop gives up on them
Observer = Callable[[dict[str, Any]], None]
Stepper = Callable[[float], None]


class Pacing(Protocol):
    """How the loop waits for its next tick: by advancing a simulated clock, or by the wall."""

    def next_tick(self) -> float:
        """Wait for the next tick; the mission seconds since the last one."""
        ...


class SimPacing:
    """Advance the simulated clock one tick at a time, as fast as the machine allows."""

    def __init__(self, clock: SimClock) -> None:
        self.clock = clock

    def next_tick(self) -> float:
        """Move time on by one tick."""
        self.clock.advance(TICK_S)
        return TICK_S


class WallPacing:
    """Sleep until the next 20 Hz tick of the wall clock; a tick that is already late starts at once."""

    def __init__(self, clock: WallClock) -> None:
        self.clock = clock
        self._next = clock.now()
        self._last = self._next

    def next_tick(self) -> float:
        """Sleep to the next tick boundary; the mission time since the last tick."""
        self._next += TICK_S
        now = self.clock.now()
        if now < self._next:
            self.clock.sleep_until(self._next)
        else:  # late: do not try to catch up with a burst of ticks
            self._next = now
        now = self.clock.now()
        dt, self._last = now - self._last, now
        return dt


@dataclass
class TickStats:
    """Each tick's work in wall seconds, and how many took longer than a tick's share of the wall."""

    budget_s: float
    durations: list[float] = field(default_factory=list)
    overruns: int = 0

    def add(self, seconds: float) -> None:
        """Count one tick's work."""
        self.durations.append(seconds)
        self.overruns += seconds > self.budget_s

    def summary(self) -> dict[str, Any]:
        """Ticks, overruns, p50 and p99 tick time in milliseconds: what the journal records."""
        d = np.asarray(self.durations) * 1000.0
        return {"ticks": len(d), "overruns": self.overruns, "budget_ms": round(self.budget_s * 1000.0, 2),
                "p50_ms": round(float(np.percentile(d, 50)), 3) if len(d) else None,
                "p99_ms": round(float(np.percentile(d, 99)), 3) if len(d) else None}


class StopRequest:
    """Set by a signal handler or the operator; the loop checks it every tick.

    ``on_hard_exit`` holds what must be undone even when the process exits at once (a second Ctrl-C): the
    terminal's mode, say. Whoever changes such state adds its undo here and removes it when done.
    """

    def __init__(self) -> None:
        self.reason = ""
        self.on_hard_exit: list[Callable[[], None]] = []

    def request(self, reason: str) -> None:
        """Ask the loop to stop safely at the next tick."""
        self.reason = self.reason or reason


@dataclass
class LoopOutcome:
    """How the loop ended."""

    status: str
    transitions: list[tuple[float, str, str]]
    stats: TickStats
    stopped: str = ""
    safe_stop: list[dict[str, Any]] = field(default_factory=list)


def _drive(ctx: MissionContext, pacing: Pacing, steppers: Sequence[Stepper], handles: list[CommandHandle]) -> None:
    """Tick the devices (not the tree) until ``handles`` finish or SAFE_STOP_S passes."""
    end = ctx.clock.now() + SAFE_STOP_S
    while any(not h.status.done for h in handles) and ctx.clock.now() < end:
        dt = pacing.next_tick()
        for step in steppers:
            step(dt)


def safe_stop(ctx: MissionContext, tree: py_trees.trees.BehaviourTree, pacing: Pacing, steppers: Sequence[Stepper],
              why: str) -> list[dict[str, Any]]:
    """Cancel every command, stop the base, stow the arm, home the gimbal, flush the reports, power off.

    Each step is journalled with how it ended; a step that fails does not stop the ones after it.
    """
    steps: list[dict[str, Any]] = []

    def record(name: str, handle: CommandHandle | None = None, error: str = "") -> None:
        status = handle.status.value if handle is not None else ("failed" if error else "succeeded")
        step = {"step": name, "status": status, "reason": error or (handle.reason if handle is not None else "")}
        steps.append(step)
        ctx.journal({"t": round(ctx.clock.now(), 3), "event": "safe_stop", **step})

    tree.root.stop(py_trees.common.Status.INVALID)  # every running behaviour cancels its command
    record("cancel commands")
    d = ctx.devices
    stop = d.base.stop()
    stow, home = d.arm.stow(), d.gimbal.home()
    _drive(ctx, pacing, steppers, [stop, stow, home])
    for name, handle in (("stop base", stop), ("stow arm", stow), ("home gimbal", home)):
        record(name, handle)
    ctx.executor.shutdown()
    sent = flush_unreported(ctx, why)
    record(f"flush reports ({sent} unfinished)")
    if d.base.lifecycle.state in ("powered", "standing"):
        off = d.base.power_off()
        _drive(ctx, pacing, steppers, [off])
        record("power off and release", off)
    return steps


def run_loop(ctx: MissionContext, tree: py_trees.trees.BehaviourTree, pacing: Pacing, *,
             steppers: Sequence[Stepper] = (), observers: Sequence[Observer] = (), limit_s: float,
             stop: StopRequest | None = None, budget_s: float = TICK_S, stats: TickStats | None = None) -> LoopOutcome:
    """Tick the mission until its tree finishes, ``limit_s`` of mission time passes, or a stop is requested.

    ``stats`` collects each tick's work (a fresh ``TickStats(budget_s)`` unless a caller brings its own).
    """
    stop = stop or StopRequest()
    transitions: list[tuple[float, str, str]] = []
    stats = stats if stats is not None else TickStats(budget_s=budget_s)
    watch = TreeWatch(tree.root)
    last_snapshot = -SNAPSHOT_PERIOD_S
    status = ""
    while True:
        dt = pacing.next_tick()
        for step in steppers:  # the simulated world's own time, not the mission's: outside the tick's measure
            step(dt)
        work = Stopwatch()
        ctx.workers.step()
        try:
            tree.tick()
        except Exception as exc:  # a bug must not cost the reports already gathered
            status = f"ERROR {type(exc).__name__}: {exc}"
            ctx.journal({"t": round(ctx.clock.now(), 3), "event": "internal_error", "error": status[6:]})
            flush_unreported(ctx, f"internal error ({status[6:]})")
            break
        now = ctx.clock.now()
        changed = watch.changes()
        for name, node_status, _ in changed:
            transitions.append((round(now, 3), name, node_status))
        if observers and (changed or now - last_snapshot >= SNAPSHOT_PERIOD_S):
            snap = take_snapshot(ctx, watch.nodes())
            snap["changes"] = [list(c) for c in changed]
            for observe in observers:
                observe(snap)
            last_snapshot = now
        stats.add(work.elapsed())
        if tree.root.status in (py_trees.common.Status.SUCCESS, py_trees.common.Status.FAILURE) or now >= limit_s:
            status = tree.root.status.value
            break
        if stop.reason:
            break
    outcome = LoopOutcome(status=status, transitions=transitions, stats=stats, stopped=stop.reason)
    if stop.reason and not status:
        outcome.status = "STOPPED"
        outcome.safe_stop = safe_stop(ctx, tree, pacing, steppers, f"stopped ({stop.reason})")
    end = round(ctx.clock.now(), 3)
    built = final_map_event(end, ctx.live_map, ctx.known_grid)
    if built is not None:
        ctx.journal(built)
    ctx.journal(end_event(end, outcome.status, outcome.stopped))
    ctx.workers.shutdown()
    ctx.executor.shutdown()
    return outcome
