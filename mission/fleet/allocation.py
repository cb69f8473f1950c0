"""Which robot inspects which casualty: greedy insertion by the time each robot would finish it.

A robot's cost for a casualty is when it could be done with it: the work it already has (the inspection in
hand, then its queue in order), the walk there (the planned path from its pose to the first in its queue,
then from each to the next: ``travel`` caches the legs) and one inspection. Each round gives the one (casualty,
robot) pair that finishes soonest, until no robot can finish another within its remaining time. Ties go to
the lower casualty id and the robot name, so the same inputs give the same plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

Travel = Callable[[tuple[float, float], tuple[float, float]], float]  # metres along a planned path (inf: none)


@dataclass(frozen=True)
class Candidate:
    """A casualty waiting for a robot."""

    casualty: int
    x: float
    y: float


@dataclass(frozen=True)
class RobotPlan:
    """What the allocation knows of one robot: pose, time left, and the casualty it is inspecting (kept)."""

    name: str
    x: float
    y: float
    remaining_s: float
    busy_s: float = 0.0  # the rest of the inspection in hand
    inspecting: Candidate | None = None


@dataclass
class Allocation:
    """Each robot's queue, in the order the plan expects it to work."""

    queues: dict[str, list[int]] = field(default_factory=dict)
    finish_s: dict[int, float] = field(default_factory=dict)  # casualty -> when the plan expects it done

    def holder(self) -> dict[int, str]:
        """casualty -> robot, for every casualty held."""
        return {c: r for r, q in self.queues.items() for c in q}


def allocate(candidates: Sequence[Candidate], robots: Sequence[RobotPlan], travel: Travel, *,
             speed_mps: float, inspect_s: float) -> Allocation:
    """The plan: a robot keeps the casualty it is inspecting; the others go by greedy soonest-finish insertion."""
    if speed_mps <= 0 or inspect_s < 0:
        raise ValueError(f"speed_mps must be positive and inspect_s not negative (got {speed_mps}, {inspect_s})")
    plan = Allocation(queues={r.name: [] for r in robots})
    avail: dict[str, float] = {}
    at: dict[str, tuple[float, float]] = {}
    for r in robots:
        avail[r.name] = r.busy_s
        at[r.name] = (r.x, r.y)
        if r.inspecting is not None:
            plan.queues[r.name].append(r.inspecting.casualty)
            plan.finish_s[r.inspecting.casualty] = r.busy_s
            at[r.name] = (r.inspecting.x, r.inspecting.y)
    taken = set(plan.finish_s)
    left = sorted((c for c in candidates if c.casualty not in taken), key=lambda c: c.casualty)
    while left:
        best: tuple[float, int, str] | None = None
        for c in left:
            for r in robots:
                finish = avail[r.name] + travel(at[r.name], (c.x, c.y)) / speed_mps + inspect_s
                if math.isfinite(finish) and finish <= r.remaining_s and (best is None or (finish, c.casualty, r.name) < best):
                    best = (finish, c.casualty, r.name)
        if best is None:
            break
        finish, casualty, name = best
        chosen = next(c for c in left if c.casualty == casualty)
        plan.queues[name].append(casualty)
        plan.finish_s[casualty] = finish
        avail[name], at[name] = finish, (chosen.x, chosen.y)
        left.remove(chosen)
    return plan
