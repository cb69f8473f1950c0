"""Casualty tracks: detections from successive scans merged into one filtered position per person.

Casualties do not walk away, so each track is a static-position Kalman filter in the odometry frame
(x, y; the height is averaged) whose measurement noise grows with range. Each scan's detections are
assigned to tracks by the Hungarian method inside a gate; a detection no track can take starts a new
tentative track unless it lies next to a track already updated in this scan (a second fragment of the same
person). A track is confirmed after ``confirm_hits`` detections; tentative tracks not seen again within
``tentative_timeout_s`` are dropped (one-off false positives). Confirmed tracks persist while out of view:
the robot turning away does not make a casualty disappear.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from skills.navigation.people_detection import PersonDetection


@dataclass(frozen=True)
class CasualtyTrack:
    """One person's track: filtered odometry-frame position, its covariance and how often it was seen."""

    track_id: int
    position: tuple[float, float, float]
    covariance: np.ndarray
    hits: int
    first_seen: float
    last_seen: float
    confirmed: bool
    posture: str = "unknown"
    postures: dict = field(default_factory=dict)

    @property
    def sigma_m(self) -> float:
        """1-sigma horizontal position uncertainty."""
        return float(np.sqrt(np.max(np.linalg.eigvalsh(self.covariance))))


class CasualtyTracker:
    """Merges per-scan detections into casualty tracks (see the module docstring)."""

    def __init__(self, *, gate_m: float = 0.8, fragment_m: float = 0.6, confirm_hits: int = 2,
                 tentative_timeout_s: float = 10.0, noise_m: float = 0.08, noise_per_m: float = 0.01,
                 merge_m: float = 0.4) -> None:
        if gate_m <= 0 or confirm_hits < 1:
            raise ValueError(f"gate_m must be > 0 and confirm_hits >= 1, got {gate_m}, {confirm_hits}")
        self.gate_m, self.fragment_m, self.confirm_hits = gate_m, fragment_m, confirm_hits
        self.tentative_timeout_s, self.noise_m, self.noise_per_m = tentative_timeout_s, noise_m, noise_per_m
        self.merge_m = merge_m
        self._tracks: list[CasualtyTrack] = []
        self._next_id = 1

    @property
    def tracks(self) -> list[CasualtyTrack]:
        """Every live track, confirmed or not."""
        return list(self._tracks)

    def confirmed(self) -> list[CasualtyTrack]:
        """Tracks seen often enough to send the robot to."""
        return [t for t in self._tracks if t.confirmed]

    def update(self, detections: Sequence[PersonDetection], stamp: float) -> list[CasualtyTrack]:
        """Fold one scan's detections (``position_world``) into the tracks; returns the live tracks."""
        dets = list(detections)
        pos = np.array([d.position_world for d in dets], dtype=float).reshape(-1, 3)
        assigned: dict[int, int] = {}
        if self._tracks and dets:
            centres = np.array([t.position[:2] for t in self._tracks])
            dist = np.linalg.norm(centres[:, None, :] - pos[None, :, :2], axis=2)
            cost = np.where(dist <= self.gate_m, dist, 1e6)
            for ti, di in zip(*linear_sum_assignment(cost)):
                if dist[ti, di] <= self.gate_m:
                    assigned[int(di)] = int(ti)
        updated = set(assigned.values())
        for di, ti in assigned.items():
            self._tracks[ti] = self._correct(self._tracks[ti], dets[di], stamp)
        for di, det in enumerate(dets):
            if di in assigned:
                continue
            near_updated = any(np.linalg.norm(np.array(self._tracks[ti].position[:2]) - pos[di, :2]) < self.fragment_m for ti in updated)
            if not near_updated:
                self._tracks.append(self._start(det, stamp))
                updated.add(len(self._tracks) - 1)
        self._merge()
        self._tracks = [t for t in self._tracks if t.confirmed or stamp - t.last_seen <= self.tentative_timeout_s]
        return self.tracks

    # ---- internals ------------------------------------------------------------------------------------
    def _noise(self, det: PersonDetection) -> float:
        return self.noise_m + self.noise_per_m * det.range_m

    def _start(self, det: PersonDetection, stamp: float) -> CasualtyTrack:
        track = CasualtyTrack(track_id=self._next_id, position=tuple(float(v) for v in det.position_world),
                              covariance=np.eye(2) * self._noise(det) ** 2, hits=1, first_seen=stamp, last_seen=stamp,
                              confirmed=self.confirm_hits <= 1, posture=det.posture, postures={det.posture: 1})
        self._next_id += 1
        return track

    def _correct(self, track: CasualtyTrack, det: PersonDetection, stamp: float) -> CasualtyTrack:
        """Kalman update of a static position with one detection."""
        p = track.covariance
        r = np.eye(2) * self._noise(det) ** 2
        gain = p @ np.linalg.inv(p + r)
        x = np.array(track.position[:2])
        x = x + gain @ (np.array(det.position_world[:2]) - x)
        hits = track.hits + 1
        z = track.position[2] + (det.position_world[2] - track.position[2]) / hits
        postures = dict(track.postures)
        postures[det.posture] = postures.get(det.posture, 0) + 1
        return replace(track, position=(float(x[0]), float(x[1]), float(z)), covariance=(np.eye(2) - gain) @ p, hits=hits,
                       last_seen=stamp, confirmed=track.confirmed or hits >= self.confirm_hits,
                       posture=max(postures, key=postures.get), postures=postures)

    def _merge(self) -> None:
        """Fuse tracks whose filtered positions converged onto the same person."""
        merged = True
        while merged:
            merged = False
            for i in range(len(self._tracks)):
                for j in range(i + 1, len(self._tracks)):
                    a, b = self._tracks[i], self._tracks[j]
                    if np.linalg.norm(np.subtract(a.position[:2], b.position[:2])) < self.merge_m:
                        wa, wb = a.hits, b.hits
                        pos = tuple((np.array(a.position) * wa + np.array(b.position) * wb) / (wa + wb))
                        postures = {k: a.postures.get(k, 0) + b.postures.get(k, 0) for k in {*a.postures, *b.postures}}
                        keep = a if a.first_seen <= b.first_seen else b
                        self._tracks[i] = replace(keep, position=tuple(float(v) for v in pos), hits=wa + wb,
                                                  covariance=np.linalg.inv(np.linalg.inv(a.covariance) + np.linalg.inv(b.covariance)),
                                                  last_seen=max(a.last_seen, b.last_seen), confirmed=a.confirmed or b.confirmed
                                                  or wa + wb >= self.confirm_hits, postures=postures,
                                                  posture=max(postures, key=postures.get))
                        del self._tracks[j]
                        merged = True
                        break
                if merged:
                    break
