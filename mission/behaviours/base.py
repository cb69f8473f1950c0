"""The common shape of mission behaviours: context at setup, blackboard keys declared, failures with reasons."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import py_trees
from py_trees.common import Access, Status

from mission.context import MissionContext
from mission.registry import CasualtyRecord

NAMESPACE = "/mission"


@dataclass(frozen=True)
class FailureReason:
    """Why a behaviour failed, as the operator and the casualty report see it."""

    behaviour: str
    reason: str
    stamp: float


class MissionBehaviour(py_trees.behaviour.Behaviour):
    """A behaviour that reads the mission context and says why it fails.

    Subclasses list the blackboard keys they read and write in ``READS`` / ``WRITES`` so the activity
    stream shows who touched what; every behaviour may write ``failure``.
    """

    READS: tuple[str, ...] = ()
    WRITES: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        super().__init__(name=name)
        self.bb = self.attach_blackboard_client(name=name, namespace=NAMESPACE)
        for key in (set(self.READS) | {"target"}) - set(self.WRITES):
            self.bb.register_key(key=key, access=Access.READ)
        for key in set(self.WRITES) | {"failure"}:
            self.bb.register_key(key=key, access=Access.WRITE)
        self.ctx: MissionContext

    def setup(self, **kwargs: Any) -> None:
        """Take the mission context handed down by ``tree.setup(context=...)``."""
        self.ctx = kwargs["context"]

    @property
    def now(self) -> float:
        """Mission time from the injected clock."""
        return self.ctx.clock.now()

    def record(self) -> CasualtyRecord | None:
        """The record of the casualty being inspected, if any."""
        target = self.bb.get("target") if self.bb.exists("target") else None
        if target is None:
            return None
        return self.ctx.registry.track(target).record

    def fail(self, reason: str) -> Status:
        """Return FAILURE with a reason on the feedback line, the blackboard, the record and the journal."""
        self.feedback_message = reason
        self.bb.set("failure", FailureReason(self.name, reason, self.now))
        rec = self.record() if "target" in self.READS else None
        if rec is not None:
            rec.failures.append(f"{self.name}: {reason}")
        self.ctx.journal({"t": round(self.now, 3), "event": "failure", "behaviour": self.name, "reason": reason})
        return Status.FAILURE
