"""The journal records a debrief needs beyond the snapshots: the site, the evidence, the map, the end.

Each is one journal event (``{"t": ..., "event": ...}``), so ``triage replay`` skips them as it skips any event
and a run without a journal pays only for building them. They are written by the mission (the site, the
map it built, each window's evidence) and by a backend for what only it knows (the simulator's truth).
"""

from __future__ import annotations

import base64
from typing import Any, Callable

import cv2
import numpy as np

from hardware.geometry import SE2
from mission.mission_config import SiteConfig
from skills.outcome import SkillOutcome

Journal = Callable[[dict[str, Any]], None]

#: Cell values of a journalled map image.
UNKNOWN, FREE, OCCUPIED = 0, 128, 255


def site_event(site: SiteConfig, odom_to_site: SE2) -> dict[str, Any]:
    """The geofence, the geodetic origin and where odometry starts in the site frame."""
    return {"t": 0.0, "event": "site", "fence": [[float(x), float(y)] for x, y in site.fence],
            "origin": {"latitude": site.origin.latitude, "longitude": site.origin.longitude},
            "odom_to_site": [odom_to_site.x, odom_to_site.y, odom_to_site.yaw]}


def evidence_event(t: float, track: int, window: str, outcome: SkillOutcome,
                   evidence: dict[str, Any]) -> dict[str, Any]:
    """One window's evidence: a few frames, the skill's own series and the debrief's (see ``evidence``)."""
    return {"t": round(t, 3), "event": "evidence", "track": track, "window": window,
            "signals": {k: list(v) for k, v in outcome.signals.items()}, **evidence}


def tag_event(t: float, track: int, tag_id: int, crop: dict[str, Any]) -> dict[str, Any]:
    """The crop of the frame the deciding tag read came from."""
    return {"t": round(t, 3), "event": "evidence", "track": track, "window": "tag", "tag_id": tag_id, **crop}


def map_image(occupied: np.ndarray, known: np.ndarray | None) -> str:
    """A map as base64 PNG, row 0 at y_min: OCCUPIED, FREE, or UNKNOWN where never seen."""
    img = np.full(occupied.shape, FREE if known is None else UNKNOWN, dtype=np.uint8)
    if known is not None:
        img[known] = FREE
    img[occupied] = OCCUPIED
    ok, data = cv2.imencode(".png", img)
    if not ok:
        raise ValueError("PNG encoding failed")
    return base64.b64encode(data.tobytes()).decode("ascii")


def map_event(t: float, *, occupied: np.ndarray, known: np.ndarray | None, x_min: float, y_min: float,
              resolution: float, source: str) -> dict[str, Any]:
    """The robot's map (``source`` "lidar": what it built; "known": the map it was given) in odometry metres."""
    return {"t": round(t, 3), "event": "map", "source": source, "x_min": float(x_min), "y_min": float(y_min),
            "resolution": float(resolution), "shape": list(occupied.shape), "png": map_image(occupied, known)}


def end_event(t: float, status: str, stopped: str) -> dict[str, Any]:
    """The last record of a run that ended (a killed run has none: the debrief says it was cut short)."""
    return {"t": round(t, 3), "event": "end", "status": status, "stopped": stopped}


def final_map_event(t: float, live_map: Any, known_grid: Any) -> dict[str, Any] | None:
    """The map at the end of a run: the LiDAR map the robot built, else the known map it planned on."""
    if live_map is not None:
        m = live_map.map
        return map_event(t, occupied=np.asarray(m.occupied), known=np.asarray(m.known), x_min=m.x_min,
                         y_min=m.y_min, resolution=m.resolution, source="lidar")
    if known_grid is not None:
        return map_event(t, occupied=np.asarray(known_grid.blocked), known=None, x_min=known_grid.x_min,
                         y_min=known_grid.y_min, resolution=known_grid.resolution, source="known")
    return None
