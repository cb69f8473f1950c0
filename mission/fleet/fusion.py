"""The station's one casualty list: every robot's people tracks (site frame) fused into casualties.

A robot's track joins the nearest casualty within ``gate_m`` that holds no other track of that robot (the
robot's own registry has already merged fragments of one body), else it starts a casualty: one casualty
seen by two robots is one entry with both tracks. Ids are given in order of first sight, so the list is the
same whenever the same messages arrive in the same order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

GATE_M = 1.5  # two robots' estimates of one lying body: the registry's 1.2 m fragment gate plus detector spread


@dataclass
class FusedCasualty:
    """One casualty as the station knows it: where, whose tracks, who inspected it, whether it is reported."""

    casualty: int
    x: float
    y: float
    first_seen: float
    tracks: dict[tuple[str, int], tuple[float, float]] = field(default_factory=dict)
    inspected_by: set[str] = field(default_factory=set)
    reported_by: str = ""
    report_id: int | None = None  # the casualty_id of the report sent
    complete: bool = False  # reported from a whole inspection, not a location-only flush

    @property
    def reported(self) -> bool:
        """Whether its report has gone to the outbox."""
        return bool(self.reported_by)

    def tracks_of(self, robot: str) -> list[int]:
        """``robot``'s track ids in this casualty."""
        return sorted(t for r, t in self.tracks if r == robot)

    def _recentre(self) -> None:
        if not self.reported:  # a reported casualty keeps the position it was reported at
            self.x = sum(p[0] for p in self.tracks.values()) / len(self.tracks)
            self.y = sum(p[1] for p in self.tracks.values()) / len(self.tracks)


class CasualtyFusion:
    """Fuses tracks from every robot into ``casualties``, in order of first sight."""

    def __init__(self, gate_m: float = GATE_M) -> None:
        self.gate_m = gate_m
        self.casualties: dict[int, FusedCasualty] = {}
        self._of_track: dict[tuple[str, int], int] = {}

    def observe(self, robot: str, track: int, x: float, y: float, t: float) -> FusedCasualty:
        """Fold one of ``robot``'s tracks in; the casualty it belongs to."""
        key = (robot, track)
        known = self._of_track.get(key)
        if known is not None:
            c = self.casualties[known]
        else:
            free = [c for c in self.casualties.values() if not c.tracks_of(robot)
                    and math.hypot(c.x - x, c.y - y) <= self.gate_m]
            if free:
                c = min(free, key=lambda c: (math.hypot(c.x - x, c.y - y), c.casualty))
            else:
                c = FusedCasualty(casualty=len(self.casualties) + 1, x=x, y=y, first_seen=t)
                self.casualties[c.casualty] = c
            self._of_track[key] = c.casualty
        c.tracks[key] = (x, y)
        c._recentre()
        return c

    def of_track(self, robot: str, track: int) -> FusedCasualty | None:
        """The casualty ``robot``'s track belongs to, if the station has seen that track."""
        known = self._of_track.get((robot, track))
        return self.casualties[known] if known is not None else None

    def open(self) -> list[FusedCasualty]:
        """Casualties not yet reported, by id."""
        return [c for c in self.casualties.values() if not c.reported]
