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
    """Monotonic wall time since construction, for real robots.

    ``time_scale`` > 1 runs mission time faster than the wall (10 = ten mission seconds per wall second): for
    simulated devices on the field loop, so a test of the real-run path finishes quickly. Real hardware runs at 1.
    ``start`` is a ``time.monotonic()`` reading to count from instead of now: another process's clock (its
    ``start``), so both read the same mission time.
    """

    def __init__(self, time_scale: float = 1.0, *, start: float | None = None) -> None:
        if not time_scale > 0:
            raise ValueError(f"time_scale must be positive, got {time_scale}")
        self.time_scale = float(time_scale)
        self._start = time.monotonic() if start is None else float(start)

    @property
    def start(self) -> float:
        """The ``time.monotonic()`` reading this clock counts from."""
        return self._start

    def now(self) -> float:
        """Mission seconds since this clock was made."""
        return (time.monotonic() - self._start) * self.time_scale

    def sleep_until(self, t: float) -> None:
        """Block until mission time ``t``: only the real-run tick loop calls this."""
        delay = (t - self.now()) / self.time_scale
        if delay > 0:
            time.sleep(delay)


class Stopwatch:
    """Wall time spent on a piece of work, in seconds: what the field loop measures each tick's work with."""

    def __init__(self) -> None:
        self._start = time.perf_counter()

    def elapsed(self) -> float:
        """Seconds since the stopwatch was made."""
        return time.perf_counter() - self._start
