"""Runs a window skill off the tick loop on a real robot, inline in simulation: same call, same result.

``submit`` returns a job to poll; the tick loop never waits on it. In simulation the job completes
before ``submit`` returns, so results do not depend on how fast the machine is.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable


class SkillJob:
    """A submitted computation: poll ``done``, then read ``result`` (which re-raises its error)."""

    def __init__(self, future: Future) -> None:
        self._future = future

    @property
    def done(self) -> bool:
        """Whether the result is ready."""
        return self._future.done()

    def result(self) -> Any:
        """The computation's value; raises what it raised."""
        return self._future.result()

    def cancel(self) -> None:
        """Drop the job if it has not started."""
        self._future.cancel()


class SkillExecutor:
    """``mode="inline"`` for simulated runs, ``mode="thread"`` for real ones (a worker per core)."""

    def __init__(self, mode: str = "inline", workers: int = 1) -> None:
        if mode not in ("inline", "thread"):
            raise ValueError(f"executor mode must be 'inline' or 'thread', got {mode!r}")
        self.mode = mode
        self._pool = ThreadPoolExecutor(max_workers=workers) if mode == "thread" else None

    def submit(self, fn: Callable[..., Any], *args: Any) -> SkillJob:
        """Start ``fn(*args)``."""
        if self._pool is not None:
            return SkillJob(self._pool.submit(fn, *args))
        future: Future = Future()
        try:
            future.set_result(fn(*args))
        except Exception as exc:  # the behaviour turns it into a reason, never a crash
            future.set_exception(exc)
        return SkillJob(future)

    def shutdown(self) -> None:
        """Stop the workers."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
