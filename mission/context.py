"""Everything a behaviour reaches at ``setup``: the clock, the devices, the services, the mission's state.

Behaviours take only configuration in ``__init__``; ``tree.setup(context=...)`` hands each one this object,
as py_trees passes setup keyword arguments down the tree. A composition root (``mission.runtime``) builds
it from the devices a backend made; nothing here knows which backend that was.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from hardware.clock import Clock
from hardware.devices import Devices
from hardware.frames import CameraFrame
from mission.analysis import PendingAnalysis
from mission.events import RecentEvents
from mission.exploration import Exploration
from mission.faults import FaultLog
from mission.georeferencing import LiveGeoreference
from mission.mapping import LiveMap
from mission.mission_config import MissionParams, SiteConfig
from mission.perception import Perception
from mission.registry import CasualtyRegistry
from mission.skill_executor import SkillExecutor
from mission.skill_process import ProcessSkillExecutor
from mission.workers import Worker
from skills.navigation.planning import OccupancyGrid
from skills.outcome import WindowSkill

class Reporter(Protocol):
    """Delivers one casualty report; returns None on success or the reason it failed.

    ``wants_images`` says whether it takes the casualty's image (``image``: JPEG bytes), so a run without one
    never spends a tick encoding it.
    """

    wants_images: bool

    def send(self, body: dict[str, Any], image: bytes | None = None) -> str | None:
        """Send a DTC report body (and the casualty's image, when given)."""
        ...


@dataclass
class Workers:
    """The services' workers: LiDAR perception, path planning, tag decoding."""

    perception: Worker
    planner: Worker
    tags: Worker

    def step(self) -> None:
        """Between ticks: run what lockstep workers hold (a simulation); threads need nothing."""
        for worker in (self.perception, self.planner, self.tags):
            worker.step()

    def shutdown(self) -> None:
        """Stop every worker."""
        for worker in (self.perception, self.planner, self.tags):
            worker.shutdown()


@dataclass
class MissionContext:
    """The mission's world: devices, services, parameters and the state the behaviours share.

    ``grid`` is the planning map's newest snapshot (the live map's, replaced whole and never edited, so a planner
    job on a worker reads a consistent one; or the known map); ``locate`` turns an odometry position into
    (latitude, longitude) through the georeference.
    """

    clock: Clock
    devices: Devices
    params: MissionParams
    site: SiteConfig
    georeference: LiveGeoreference
    known_grid: OccupancyGrid | None
    reporter: Reporter
    executor: SkillExecutor | ProcessSkillExecutor
    workers: Workers
    perception: Perception
    exploration: Exploration
    skills: dict[str, WindowSkill] = field(default_factory=dict)
    registry: CasualtyRegistry = field(default_factory=CasualtyRegistry)
    evidence: dict[str, list[CameraFrame]] = field(default_factory=dict)
    analyses: dict[int, list[PendingAnalysis]] = field(default_factory=dict)
    journal: Callable[[dict[str, Any]], None] = lambda event: None
    exploration_done: bool = False
    paused: str = ""  # why the health guard holds the mission, or "" while it runs
    live_map: LiveMap | None = None
    faults: FaultLog = field(default_factory=FaultLog)
    recent: RecentEvents | None = None  # the journal's last few events the operator should see
    keep_evidence: bool = True  # whether window evidence is cut for the debrief (only a journal keeps it)

    def fault(self, device: str, kind: str, reason: str) -> None:
        """A fault the mission noticed: into the fault log and, the first time, the journal."""
        event = self.faults.open(self.clock.now(), device, kind, reason)
        if event is not None:
            self.journal(event)

    def fault_cleared(self, device: str, kind: str) -> None:
        """The fault is over: closed in the log and journalled (nothing when it was not open)."""
        event = self.faults.clear(self.clock.now(), device, kind)
        if event is not None:
            self.journal(event)

    def locate(self, x: float, y: float) -> tuple[float, float]:
        """An odometry position as (latitude, longitude), through the newest georeference."""
        return self.georeference.locate(x, y)

    @property
    def grid(self) -> OccupancyGrid:
        """The newest planning grid."""
        if self.live_map is not None:
            return self.live_map.grid
        assert self.known_grid is not None, "a mission needs a live map or a known one"
        return self.known_grid
