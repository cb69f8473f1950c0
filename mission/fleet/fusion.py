"""The station's one casualty list: every robot's people tracks (site frame) fused into casualties.

A robot's track joins the nearest casualty within ``gate_m`` that holds no other track of that robot, else it
starts a casualty: one casualty seen by two robots is one entry with both tracks. A robot's detections
message is its whole current track set, so ``forget`` takes out the tracks it no longer lists (it merged
them into another of its tracks: fragments of one body): an entry left with no track that nobody inspected
or reported is gone. ``consolidate`` then joins any two entries within ``gate_m`` (not both reported), even
two of one robot's tracks: the detector splits a lying body into tracks (legs, torso) that the robot's
registry merges only once it inspects one of them and only within 1.2 m, and a station that kept them apart
would send a robot to the second fragment and report the body twice. Two people lying within 1.5 m of each
other are one entry too: rare, and the price of never reporting a body twice. Ids are given in order of first
sight and never reused, so the list is the same whenever the same messages arrive in the same order.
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

    @property
    def worked(self) -> bool:
        """Inspected or reported: an entry the station keeps whatever becomes of its tracks."""
        return self.reported or bool(self.inspected_by)

    def tracks_of(self, robot: str) -> list[int]:
        """``robot``'s track ids in this casualty."""
        return sorted(t for r, t in self.tracks if r == robot)

    def _recentre(self) -> None:
        if not self.reported and self.tracks:  # a reported casualty keeps the position it was reported at
            self.x = sum(p[0] for p in self.tracks.values()) / len(self.tracks)
            self.y = sum(p[1] for p in self.tracks.values()) / len(self.tracks)


class CasualtyFusion:
    """Fuses tracks from every robot into ``casualties``, in order of first sight."""

    def __init__(self, gate_m: float = GATE_M) -> None:
        self.gate_m = gate_m
        self.casualties: dict[int, FusedCasualty] = {}
        self._of_track: dict[tuple[str, int], int] = {}
        self._joined: dict[int, int] = {}  # casualty id -> the casualty it was joined into (``consolidate``)
        self._last_id = 0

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
                self._last_id += 1
                c = FusedCasualty(casualty=self._last_id, x=x, y=y, first_seen=t)
                self.casualties[c.casualty] = c
            self._of_track[key] = c.casualty
        c.tracks[key] = (x, y)
        c._recentre()
        return c

    def forget(self, robot: str, listed: set[int], merged_into: dict[int, int] | None = None) -> bool:
        """Take out ``robot``'s tracks not in ``listed`` (its current set); whether any casualty changed.

        A casualty left with no track is dropped unless someone inspected or reported it (then it stays,
        where it was, so a late result still finds it). ``merged_into`` (track -> the track it merged into)
        says where a dropped one went: its id then names that casualty, so another robot's result or flush
        under the old id finds the casualty it really was.
        """
        gone = [key for key in self._of_track if key[0] == robot and key[1] not in listed]
        for key in gone:
            c = self.casualties[self._of_track.pop(key)]
            del c.tracks[key]
            if not c.tracks and not c.worked:
                del self.casualties[c.casualty]
                into = self._of_track.get((robot, (merged_into or {}).get(key[1], key[1])))
                if into is not None and into != c.casualty:
                    self._joined[c.casualty] = into
            else:
                c._recentre()
        return bool(gone)

    def consolidate(self) -> bool:
        """Join every two casualties within the gate that are one (see the module's docstring); whether any were."""
        joined = False
        while True:
            pair = self._one_pair()
            if pair is None:
                return joined
            self._join(*pair)
            joined = True

    def _one_pair(self) -> tuple[FusedCasualty, FusedCasualty] | None:
        """The first (by id) two casualties that are one body: within the gate and not both reported."""
        entries = list(self.casualties.values())
        for i, a in enumerate(entries):
            for b in entries[i + 1:]:
                if not (a.reported and b.reported) and math.hypot(a.x - b.x, a.y - b.y) <= self.gate_m:
                    return a, b
        return None

    def _join(self, a: FusedCasualty, b: FusedCasualty) -> None:
        """One entry of ``a`` and ``b`` (never both reported): the reported one, else an inspected one, else the first
        seen, keeps its id and, if reported, its place."""
        keep, drop = sorted((a, b), key=lambda c: (not c.reported, not c.inspected_by, c.casualty))
        for key, xy in drop.tracks.items():
            keep.tracks[key] = xy
            self._of_track[key] = keep.casualty
        keep.inspected_by |= drop.inspected_by
        keep.first_seen = min(keep.first_seen, drop.first_seen)
        del self.casualties[drop.casualty]
        self._joined[drop.casualty] = keep.casualty
        keep._recentre()

    def get(self, casualty: int | None) -> FusedCasualty | None:
        """The casualty with this id, or the one it was joined into; None for one dropped or never seen."""
        while casualty is not None and casualty not in self.casualties:
            casualty = self._joined.get(casualty)
        return self.casualties.get(casualty) if casualty is not None else None

    def of_track(self, robot: str, track: int) -> FusedCasualty | None:
        """The casualty ``robot``'s track belongs to, if the station has seen that track."""
        known = self._of_track.get((robot, track))
        return self.casualties[known] if known is not None else None

    def open(self) -> list[FusedCasualty]:
        """Casualties not yet reported, by id."""
        return [c for c in self.casualties.values() if not c.reported]
