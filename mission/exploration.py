"""Where to explore next: a lattice over a known map, or the frontiers of the map the robot is building.

The behaviours ask for the goals, and say which one was reached, failed or found unreachable; the goals
themselves (and what has been given up on) live here, so a pause or a cut-short walk loses none of them.
"""

from __future__ import annotations

from typing import Callable, Protocol, Sequence

from skills.navigation.planning import OccupancyGrid, coverage_goals

Goal = tuple[float, float]
MAX_FAILURES = 2  # a goal whose walk failed this often (blocked, say) is given up


class Exploration(Protocol):
    """The exploration goals the mission still has."""

    def ready(self) -> bool:
        """Whether the goals mean anything yet (a map from scans needs its first scan)."""
        ...

    def goals(self) -> list[Goal]:
        """Goals still worth walking to."""
        ...

    def reached(self, goal: Goal) -> None:
        """The robot stood at ``goal``."""
        ...

    def failed(self, goal: Goal) -> None:
        """A walk to ``goal`` failed (blocked, say); after a few failures it is given up."""
        ...

    def drop(self, goals: Sequence[Goal]) -> None:
        """These goals cannot be reached on the current map."""
        ...

    def version(self) -> int:
        """Changes whenever the goals may have changed (a new scan in the map): time to plan again."""
        ...

    def covered(self) -> bool:
        """Asked when no goal is left: True when the site is explored, False to wait for the map to grow."""
        ...


class LatticeExploration:
    """Free points of a lattice ``spacing_m`` apart over the site: walking them sweeps the sensors over it."""

    def __init__(self, grid: OccupancyGrid, bounds: tuple[float, float, float, float], spacing_m: float) -> None:
        self._goals = coverage_goals(grid, bounds, spacing_m)
        self._failures: dict[Goal, int] = {}

    def ready(self) -> bool:
        """A lattice over a known map is ready from the start."""
        return True

    def goals(self) -> list[Goal]:
        """The lattice points not yet reached or given up."""
        return list(self._goals)

    def _remove(self, goal: Goal) -> None:
        if goal in self._goals:
            self._goals.remove(goal)

    def reached(self, goal: Goal) -> None:
        """Done with ``goal``."""
        self._remove(goal)

    def failed(self, goal: Goal) -> None:
        """Count a failure; give the goal up after ``MAX_FAILURES``."""
        self._failures[goal] = self._failures.get(goal, 0) + 1
        if self._failures[goal] >= MAX_FAILURES:
            self._remove(goal)

    def drop(self, goals: Sequence[Goal]) -> None:
        """Unreachable goals leave the lattice."""
        for goal in goals:
            self._remove(goal)

    def version(self) -> int:
        """A lattice over a known map never changes on its own."""
        return 0

    def covered(self) -> bool:
        """The lattice is the whole plan: no point left is the site covered."""
        return not self._goals


class FrontierExploration:
    """Goals at the frontiers of the robot's own map: where known free space meets the unknown, inside the fence.

    ``frontiers()`` returns the newest frontier goals (the perception worker recomputes them after each scan);
    goals reached or failed too often are remembered and not offered again. A goal the planner cannot reach
    is skipped only until the next scan: the map behind it may open up.

    When is the site covered? Not at the first empty frontier list: a first scan from a cramped start, or a
    map whose only frontier hides behind a surface seen from one side, offers no reachable goal yet, and a
    robot that stopped there would leave the site unexplored. The criterion: the frontier list (less what was
    reached or given up, and what is unreachable on the current map) has stayed empty over the last
    ``settle_scans`` scans, and over those scans the known ground inside the fence grew by less than
    ``settle_m2``. Then every standable, reachable cell next to unknown ground inside the fence has been
    stood near, and standing still no longer adds anything to the map: the reachable free space is explored.
    Meanwhile the robot waits where it is (its LiDAR sees all round; turning would not add a view).
    ``progress()`` gives (scans in the map, known area inside the fence in m^2).
    """

    def __init__(self, frontiers: Callable[[], list[Goal]], ready: Callable[[], bool],
                 progress: Callable[[], tuple[int, float]], near_m: float = 1.5, settle_scans: int = 3,
                 settle_m2: float = 1.0) -> None:
        if isinstance(settle_scans, bool) or not isinstance(settle_scans, int) or settle_scans < 1:
            raise ValueError(f"settle_scans must be a whole number >= 1, got {settle_scans!r}")
        if not 0 <= settle_m2 < float("inf"):
            raise ValueError(f"settle_m2 must be a finite area >= 0 (m^2), got {settle_m2!r}")
        self._frontiers, self._ready, self.near_m = frontiers, ready, near_m
        self._progress, self.settle_scans, self.settle_m2 = progress, settle_scans, settle_m2
        self._given_up: list[Goal] = []
        self._failures: dict[Goal, int] = {}
        self._unreachable: list[Goal] = []
        self._unreachable_at = -1  # the scan the unreachable goals were found on
        self._empty_since: tuple[int, float] | None = None  # (scans, known m^2) when the list was first empty

    def _near(self, goal: Goal, goals: Sequence[Goal]) -> bool:
        return any((goal[0] - g[0]) ** 2 + (goal[1] - g[1]) ** 2 < self.near_m ** 2 for g in goals)

    def ready(self) -> bool:
        """Frontiers exist once the first scan is in the map."""
        return self._ready()

    def version(self) -> int:
        """The number of scans in the map."""
        return self._progress()[0]

    def goals(self) -> list[Goal]:
        """Current frontier goals, less those near a goal reached or given up, or unreachable on this scan's map."""
        skip = self._given_up + (self._unreachable if self._unreachable_at == self.version() else [])
        return [g for g in self._frontiers() if not self._near(g, skip)]

    def reached(self, goal: Goal) -> None:
        """Standing at a frontier reveals it; remember it in case the map still shows it."""
        self._given_up.append(goal)
        self._empty_since = None

    def failed(self, goal: Goal) -> None:
        """Count a failure; give the goal up after ``MAX_FAILURES``."""
        self._failures[goal] = self._failures.get(goal, 0) + 1
        if self._failures[goal] >= MAX_FAILURES:
            self._given_up.append(goal)

    def drop(self, goals: Sequence[Goal]) -> None:
        """Frontiers unreachable on the current map: skipped until the next scan."""
        scans = self.version()
        if scans != self._unreachable_at:
            self._unreachable, self._unreachable_at = [], scans
        self._unreachable.extend(goals)

    def covered(self) -> bool:
        """No goal now: covered once that has held for ``settle_scans`` scans of a map that stopped growing."""
        scans, known = self._progress()
        if self._empty_since is None or known - self._empty_since[1] >= self.settle_m2:
            self._empty_since = (scans, known)  # the map grew: its new ground may hold new frontiers
            return False
        return scans - self._empty_since[0] >= self.settle_scans
