"""The fleet's key expressions: ``triage/<team>/<robot>/<topic>`` for a robot, ``triage/<team>/station/<topic>``.

A team name keeps two fleets (or two engineers' tests) on the same Zenoh network apart; a robot's name is one
key chunk. Both are checked here, so a bad name is refused where it is configured, not by Zenoh later.
"""

from __future__ import annotations

import re

ROOT = "triage"
STATION = "station"
ROBOT_TOPICS = ("detections", "state", "claims", "results", "tree", "stepped")
STATION_TOPICS = ("tick", "casualties")
ALIVE = "alive"  # the liveliness token each participant declares
_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_name(kind: str, name: str) -> str:
    """``name`` if it is a valid key chunk (letters, digits, ``_`` and ``-``, up to 64), else ValueError."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"{kind} name {name!r} must be 1-64 letters, digits, '_' or '-'")
    if kind == "robot" and name == STATION:
        raise ValueError(f"robot name {name!r} is the station's key")
    return name


def robot_key(team: str, robot: str, topic: str) -> str:
    """The key a robot publishes ``topic`` on (or, for ``claims``, the station publishes to that robot)."""
    if topic not in ROBOT_TOPICS:
        raise ValueError(f"unknown robot topic {topic!r} (known: {', '.join(ROBOT_TOPICS)})")
    return f"{ROOT}/{check_name('team', team)}/{check_name('robot', robot)}/{topic}"


def station_key(team: str, topic: str) -> str:
    """The key the station publishes ``topic`` on (or answers, for the ``casualties`` queryable)."""
    if topic not in STATION_TOPICS:
        raise ValueError(f"unknown station topic {topic!r} (known: {', '.join(STATION_TOPICS)})")
    return f"{ROOT}/{check_name('team', team)}/{STATION}/{topic}"


def every_robot(team: str, topic: str) -> str:
    """The key expression matching ``topic`` of every robot of ``team`` (what the station subscribes to)."""
    return f"{ROOT}/{check_name('team', team)}/*/{topic}"


def alive_key(team: str, who: str) -> str:
    """The liveliness token of a robot or of the station."""
    return f"{ROOT}/{check_name('team', team)}/{who}/{ALIVE}"


def split(key: str) -> tuple[str, str, str] | None:
    """(team, robot or "station", topic) of a fleet key, or None for a key outside the fleet's shape."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != ROOT or not all(_NAME.match(p) for p in parts[1:3]):
        return None
    return parts[1], parts[2], parts[3]
