"""The health guard: an e-stop, a lost lease, lost comms or a device fault pauses the mission, then resumes it.

While paused the guarded subtree is not ticked: running walks are cancelled (their odometry targets kept),
window timers stop counting, and every goal, window and casualty stays where it was. When the condition
clears the guard powers the base on and stands it up again if it has to, then resumes what was running.
"""

from __future__ import annotations

from typing import Iterator

import py_trees
from py_trees.common import Status

from hardware.command import CommandHandle, CommandStatus
from mission.context import MissionContext

#: Lifecycle states in which a device cannot serve the mission.
DOWN_STATES = ("fault", "estopped", "disconnected")


def down_devices(ctx: MissionContext) -> list[tuple[str, str, str]]:
    """(device, lifecycle state, why) for every device that cannot serve the mission now."""
    down = []
    for name, device in ctx.devices.named().items():
        life = device.lifecycle
        if life.state in DOWN_STATES:
            why = f"{name} {life.state}" + (f": {life.reason}" if life.reason and life.reason != life.state else "")
            down.append((name, life.state, why))
    return down


def health_problem(ctx: MissionContext) -> str:
    """Why the mission cannot go on now ("" when every device is live)."""
    down = down_devices(ctx)
    return down[0][2] if down else ""


class HealthGuard(py_trees.decorators.Decorator):
    """Ticks its child only while every device is live and the base is standing; pauses and recovers otherwise."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour) -> None:
        super().__init__(name=name, child=child)
        self.ctx: MissionContext
        self._paused: list[py_trees.behaviour.Behaviour] = []
        self._recovery: CommandHandle | None = None
        self._down: set[tuple[str, str]] = set()  # (device, state) faults open in the fault log
        self.pauses = 0

    def setup(self, **kwargs) -> None:
        """Take the mission context handed down by ``tree.setup(context=...)``."""
        self.ctx = kwargs["context"]

    def _running_pausable(self) -> list[py_trees.behaviour.Behaviour]:
        return [n for n in self.decorated.iterate() if n.status is Status.RUNNING and hasattr(n, "pause")]

    def _pause(self, why: str) -> None:
        now = self.ctx.clock.now()
        if not self.ctx.paused:
            self.pauses += 1
            self._paused = self._running_pausable()
            for node in self._paused:
                node.pause()
            self.ctx.journal({"t": round(now, 3), "event": "paused", "reason": why,
                              "holding": [n.name for n in self._paused]})
        self.ctx.paused = why

    def _recover_base(self) -> str:
        """Power on and stand the base again after an e-stop release; "" once it stands."""
        base = self.ctx.devices.base
        if base.lifecycle.state == "standing":
            return ""
        if self._recovery is not None and self._recovery.status is CommandStatus.RUNNING:
            return f"recovering: {self._recovery.name}"
        if self._recovery is not None and self._recovery.status is CommandStatus.FAILED:
            failed, self._recovery = self._recovery, None
            return f"recovering: {failed.name} failed ({failed.reason}), retrying"
        self._recovery = base.power_on() if base.lifecycle.state == "connected" else base.stand()
        return f"recovering: {self._recovery.name}"

    def _log_faults(self, down: list[tuple[str, str, str]]) -> None:
        """Each device that went down opens a fault in the run's fault log; one that is back closes it."""
        now = {(name, state) for name, state, _ in down}
        for name, state, why in down:
            if (name, state) not in self._down:
                self.ctx.fault(name, state, why)
        for name, state in sorted(self._down - now):
            self.ctx.fault_cleared(name, state)
        self._down = now

    def _resume(self) -> None:
        self.ctx.journal({"t": round(self.ctx.clock.now(), 3), "event": "resumed", "after": self.ctx.paused,
                          "resuming": [n.name for n in self._paused]})
        for node in self._paused:
            if node.status is Status.RUNNING:
                node.resume()
        self._paused, self.ctx.paused, self._recovery = [], "", None

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status is not Status.RUNNING:
            self.initialise()
        down = down_devices(self.ctx)
        self._log_faults(down)
        problem = (down[0][2] if down else "") or (self._recover_base() if self.ctx.paused else "")
        if not problem and self.ctx.devices.base.lifecycle.state != "standing":
            problem = self._recover_base()
        if problem:
            self._pause(problem)
            self.feedback_message = f"paused: {problem}"
            self.status = Status.RUNNING
            yield self
            return
        if self.ctx.paused:
            self._resume()
        yield from super().tick()

    def update(self) -> Status:
        self.feedback_message = "all devices healthy"
        return self.decorated.status
