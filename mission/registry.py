"""The mission's list of casualties: people tracks, where the mission is with each, and what it learnt.

Association and filtering are the tracking skill's (``skills.navigation.tracking``); the registry adds the
mission's view of each track (tentative, pending, inspecting, reported) and its casualty record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence

import numpy as np

from skills.navigation.body_footprint import footprint_distance
from skills.navigation.people_detection import PersonDetection
from skills.navigation.tracking import CasualtyTracker

FALLBACK_ID_BASE = 1000  # casualty ids for untagged casualties start above the tag36h11 range
DUPLICATE_M = 1.2  # a new track this close to an inspected casualty is another fragment of that body
BODY_MARGIN_M = 0.5  # a track of part of a body lies this close to the body's footprint (detector position error)
MAX_BODY_SPAN_M = 2.3  # a triangulated skeleton longer than anyone is tall is not a footprint to trust
REMOTE_ID_BASE = 1_000_000  # tracks of casualties another robot found (a fleet's hold) start above the tracker's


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

    def body_joints_xy(self) -> np.ndarray | None:
        """The ground positions of the joints the multi-view window triangulated, when they make a body."""
        skeleton = self.windows.get("multiview", {}).get("diagnostics", {}).get("skeleton") or []
        pts = np.array([p[:2] for p in skeleton if p is not None], dtype=float).reshape(-1, 2)
        if len(pts) < 3 or np.max(np.linalg.norm(pts[:, None] - pts[None], axis=2)) > MAX_BODY_SPAN_M:
            return None
        return pts


@dataclass
class Track:
    """A person the tracker knows, and where the mission is with them."""

    track_id: int
    x: float
    y: float
    z: float
    hits: int = 1
    last_seen: float = 0.0
    confirmed: bool = False
    state: str = "tentative"  # tentative -> pending -> inspecting -> reported (or merged into another)
    record: CasualtyRecord | None = None
    merged_into: int | None = None  # the track of the casualty this one turned out to be


class Gate(Protocol):
    """Which casualties this robot may inspect: in a fleet, those the station gave it (``mission.fleet``)."""

    def allows(self, track: Track) -> bool:
        """Whether the mission may select ``track``."""
        ...

    def settled(self) -> bool:
        """Whether nothing is left that this robot may yet be given (so it may finish)."""
        ...


class CasualtyRegistry:
    """Tracks and records, owned by the mission and shown to the operator.

    ``gate`` (none on a robot alone) limits ``pending`` to the casualties the fleet gave this robot.
    """

    def __init__(self, tracker: CasualtyTracker | None = None) -> None:
        self.tracker = tracker or CasualtyTracker()
        self._tracks: dict[int, Track] = {}
        self.reports: list[dict[str, Any]] = []
        self.gate: Gate | None = None

    @property
    def tracks(self) -> list[Track]:
        """Every track the mission has heard of, in order of appearance."""
        return [self._tracks[k] for k in sorted(self._tracks)]

    def update(self, detections: Sequence[PersonDetection], stamp: float) -> list[Track]:
        """Fold one scan's detections into the tracks; returns the tracks confirmed by this scan."""
        newly = []
        live = self.tracker.update(detections, stamp)
        for t in live:
            track = self._tracks.get(t.track_id)
            if track is None:
                track = self._tracks[t.track_id] = Track(t.track_id, *t.position)
            if track.state != "reported":  # a reported casualty keeps the position it was reported at
                track.x, track.y, track.z = t.position
            track.hits, track.last_seen = t.hits, t.last_seen
            if t.confirmed and not track.confirmed:
                track.confirmed = True
                newly.append(track)
                if track.state == "tentative":
                    track.state = "pending"
        alive = {t.track_id for t in live}
        for track_id in [k for k, v in self._tracks.items() if v.state == "tentative" and k not in alive]:
            del self._tracks[track_id]
        return newly

    def pending(self) -> list[Track]:
        """Confirmed tracks not yet inspected; one lying on or next to an inspected casualty is merged into it.

        The detector can split a lying body into two tracks (legs, torso) when seen from a new side; a
        person is rarely within 1.2 m of another, and inspecting the same body twice costs minutes. Once the
        casualty's skeleton is triangulated its footprint says where the body really is, however far the
        first track's centroid was from the part seen now.
        """
        done = [t for t in self.tracks if t.state in ("inspecting", "reported")]
        out = []
        for t in self.tracks:
            if t.state != "pending":
                continue
            near = [d for d in done if _same_body(t, d)]
            if near:
                self.merge(t.track_id, near[0].track_id)
                continue
            if self.gate is None or self.gate.allows(t):
                out.append(t)
        return out

    def settled(self) -> bool:
        """Whether the fleet (if any) has nothing more this robot may be given."""
        return self.gate is None or self.gate.settled()

    def add_remote(self, x: float, y: float, stamp: float) -> Track:
        """A confirmed casualty another robot found, given to this one: a pending track the mission can walk to."""
        track_id = REMOTE_ID_BASE + sum(1 for k in self._tracks if k >= REMOTE_ID_BASE)
        track = self._tracks[track_id] = Track(track_id, x, y, 0.0, last_seen=stamp, confirmed=True, state="pending")
        return track

    def merge(self, track_id: int, into: int) -> None:
        """Another fragment of ``into``'s body: never inspected or reported on its own."""
        track = self._tracks[track_id]
        track.state, track.merged_into = "merged", into

    def owner_of(self, casualty_id: int) -> Track | None:
        """The track whose record carries ``casualty_id``."""
        return next((t for t in self.tracks if t.record is not None and t.record.casualty_id == casualty_id), None)
    def add_known(self, casualty_id: int, x: float, y: float) -> Track:
        """A casualty reported by an earlier run (a resumed outbox): never inspected again, its id never reused.

        Its track id is negative, so it cannot collide with the tracker's; a new track within ``DUPLICATE_M`` of
        it is merged into it, as a fragment of an inspected body is.
        """
        track_id = -1 - sum(1 for k in self._tracks if k < 0)
        track = self._tracks[track_id] = Track(track_id, x, y, 0.0, confirmed=True, state="reported")
        track.record = CasualtyRecord(track_id=track_id, position_odom=(x, y), observed_at=0.0, casualty_id=casualty_id,
                                      id_source="outbox")
        track.record.failures.append("reported by an earlier run (resumed outbox): not inspected again")
        return track

    def tentative(self) -> list[Track]:
        """People seen but not yet confirmed: the mission is not done while one may still be a casualty."""
        return [t for t in self.tracks if t.state == "tentative"]

    def track(self, track_id: int) -> Track:
        """A track by id."""
        return self._tracks[track_id]

    def used_ids(self) -> set[int]:
        """Casualty ids already given to a record."""
        return {t.record.casualty_id for t in self.tracks if t.record is not None and t.record.casualty_id is not None}


def _same_body(track: Track, inspected: Track) -> bool:
    """Whether ``track`` is another fragment of the inspected casualty's body."""
    if math.hypot(track.x - inspected.x, track.y - inspected.y) < DUPLICATE_M:
        return True
    joints = inspected.record.body_joints_xy() if inspected.record is not None else None
    return joints is not None and footprint_distance(joints, (track.x, track.y)) <= BODY_MARGIN_M
