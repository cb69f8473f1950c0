"""Non-blocking command handles: send a command, poll its status and feedback, cancel it.

This is Nav2's action pattern: a behaviour's ``initialise`` sends, ``update`` polls, ``terminate``
cancels. Devices own the handles they return and move them to a final state.
"""

from __future__ import annotations

import enum
from typing import Any


class CommandStatus(enum.Enum):
    """Where a command is in its life."""

    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"

    @property
    def done(self) -> bool:
        """True once the command can no longer change."""
        return self is not CommandStatus.RUNNING


class CommandHandle:
    """One command in flight: its status, the latest feedback, and why it ended if it failed."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.status = CommandStatus.RUNNING
        self.feedback: dict[str, Any] = {}
        self.reason: str = ""

    def cancel(self) -> None:
        """Stop the command if it is still running; a finished command stays as it ended."""
        if not self.status.done:
            self.status = CommandStatus.CANCELLED
            self.reason = "cancelled"

    def succeed(self) -> None:
        """Mark the command done (called by the device)."""
        if not self.status.done:
            self.status = CommandStatus.SUCCEEDED

    def fail(self, reason: str) -> None:
        """Mark the command failed with the reason an operator should read (called by the device)."""
        if not self.status.done:
            self.status = CommandStatus.FAILED
            self.reason = reason

    def __repr__(self) -> str:
        return f"CommandHandle({self.name!r}, {self.status.value}{', ' + self.reason if self.reason else ''})"
