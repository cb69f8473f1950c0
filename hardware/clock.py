"""The one injected clock every timer, window, timeout and simulated device reads.

A simulated run advances ``SimClock`` tick by tick, so a 20-minute mission runs as fast as the machine
allows and is deterministic; a real run uses ``WallClock``.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """Seconds since the mission started."""

    def now(self) -> float:
        """Current mission time in seconds."""
        ...


class SimClock:
    """A clock that moves only when the runner advances it."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)

    def now(self) -> float:
        """Current simulated time in seconds."""
        return self._now

    def advance(self, dt: float) -> None:
        """Move time forward by ``dt`` seconds (never backwards)."""
        if dt < 0:
            raise ValueError(f"clock cannot go backwards (dt={dt})")
        self._now += dt


class WallClock:
    """Monotonic wall time since construction, for real robots."""

    def __init__(self) -> None:
        self._start = time.monotonic()

    def now(self) -> float:
        """Seconds since this clock was made."""
        return time.monotonic() - self._start

    def sleep_until(self, t: float) -> None:
        """Block until mission time ``t``: only the real-run tick loop calls this."""
        delay = t - self.now()
        if delay > 0:
            time.sleep(delay)
