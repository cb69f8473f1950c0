"""Runs window skills on a worker thread, off the tick loop: same call, same result, in simulation and on a robot.

``submit`` returns a job to poll. ``block`` says whether the mission may wait for a job: true in simulation,
where waiting stops the simulated clock too (so results and timing do not depend on the machine's speed),
false on a robot, where the tree keeps ticking and polls.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable, Sequence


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
    """One worker (jobs run in submission order, so a seeded skill gives the same results every run)."""

    def __init__(self, *, block: bool, workers: int = 1) -> None:
        self.block = block
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="skill")

    def submit(self, fn: Callable[..., Any], *args: Any) -> SkillJob:
        """Start ``fn(*args)`` on the worker."""
        return SkillJob(self._pool.submit(fn, *args))

    def render_ahead(self, frames: Sequence[Any]) -> None:
        """Nothing: on a thread, frames render where they are read (see ``ProcessSkillExecutor.render_ahead``)."""

    def shutdown(self) -> None:
        """Stop the workers, dropping jobs not started."""
        self._pool.shutdown(wait=False, cancel_futures=True)
