"""The mission's list of casualties: tracks from people sightings, and what has been learnt about each.

Sightings are associated to tracks by distance in the odometry frame (a running mean of the positions),
a track is confirmed after two sightings, and each confirmed track is inspected and reported once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

ASSOCIATION_GATE_M = 1.0
CONFIRMATIONS = 2
FALLBACK_ID_BASE = 1000  # casualty ids for untagged casualties start above the tag36h11 range


@dataclass
class CasualtyRecord:
    """Everything the robot learnt about one casualty, and why anything is missing."""

    track_id: int
    position_odom: tuple[float, float]
    observed_at: float
    casualty_id: int | None = None
    id_source: str = ""
    fields: dict[str, tuple[float | int, float]] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)
    windows: dict[str, dict[str, Any]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def set_field(self, name: str, value: float | int, observed_at: float) -> None:
        """Record a report field and when it was observed."""
        self.fields[name] = (value, observed_at)
        self.reasons.pop(name, None)


@dataclass
class Track:
    """A person seen at least once: where, how often, and where the mission is with them."""

    track_id: int
    x: float
    y: float
    z: float
    hits: int = 1
    last_seen: float = 0.0
    state: str = "tentative"  # tentative -> pending -> inspecting -> reported
    record: CasualtyRecord | None = None

    @property
    def confirmed(self) -> bool:
        """Seen often enough to act on."""
        return self.hits >= CONFIRMATIONS


class CasualtyRegistry:
    """Tracks and records, owned by the mission and shown to the operator."""

    def __init__(self) -> None:
        self.tracks: list[Track] = []
        self.reports: list[dict[str, Any]] = []

    def observe(self, x: float, y: float, z: float, stamp: float) -> Track:
        """Associate one sighting (odometry frame) with the nearest track inside the gate, or start one."""
        best = min(self.tracks, key=lambda t: math.hypot(t.x - x, t.y - y), default=None)
        if best is not None and math.hypot(best.x - x, best.y - y) <= ASSOCIATION_GATE_M:
            best.hits += 1
            w = 1.0 / best.hits
            best.x, best.y, best.z = best.x + w * (x - best.x), best.y + w * (y - best.y), best.z + w * (z - best.z)
            best.last_seen = stamp
            if best.state == "tentative" and best.confirmed:
                best.state = "pending"
            return best
        track = Track(track_id=len(self.tracks) + 1, x=x, y=y, z=z, last_seen=stamp)
        self.tracks.append(track)
        return track

    def pending(self) -> list[Track]:
        """Confirmed tracks not yet inspected."""
        return [t for t in self.tracks if t.state == "pending"]

    def track(self, track_id: int) -> Track:
        """A track by id."""
        return self.tracks[track_id - 1]

    def used_ids(self) -> set[int]:
        """Casualty ids already given to a record."""
        return {t.record.casualty_id for t in self.tracks if t.record is not None and t.record.casualty_id is not None}
