"""Clock-aware decorators: py_trees' own Timeout reads wall time, these read the injected clock."""

from __future__ import annotations

from typing import Callable

import py_trees
from py_trees.common import Status

from hardware.clock import Clock


class TimeBudget(py_trees.decorators.Decorator):
    """Runs the child until the mission clock reaches ``budget_s``, then stops it and succeeds."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, clock: Clock, budget_s: float) -> None:
        super().__init__(name=name, child=child)
        self.clock, self.budget_s = clock, budget_s

    def update(self) -> Status:
        if self.clock.now() >= self.budget_s:
            if self.decorated.status is Status.RUNNING:
                self.decorated.stop(Status.INVALID)
            self.feedback_message = f"time budget of {self.budget_s:.0f} s spent"
            return Status.SUCCESS
        self.feedback_message = f"{self.budget_s - self.clock.now():.0f} s of budget left"
        return self.decorated.status


class RepeatUntil(py_trees.decorators.Decorator):
    """Re-runs the child each time it finishes until ``done()`` holds (all casualties reported, site covered)."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, done: Callable[[], bool]) -> None:
        super().__init__(name=name, child=child)
        self.done = done
        self.cycles = 0

    def update(self) -> Status:
        if self.decorated.status in (Status.SUCCESS, Status.FAILURE):
            self.cycles += 1
            if self.done():
                self.feedback_message = f"done after {self.cycles} cycles"
                return Status.SUCCESS
            self.feedback_message = f"cycle {self.cycles + 1}"
        return Status.RUNNING
