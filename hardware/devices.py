"""The robot as the mission sees it: one bundle of devices, whichever backend built each of them."""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cache
from typing import Any

from hardware.interfaces import Arkit, Arm, Base, Camera, Gimbal, Lidar, PeopleSensor, Speaker

#: Devices every robot file must name, in connection order; the optional ones follow.
REQUIRED_DEVICES = ("base", "arm", "gimbal", "gimbal_camera", "hand_camera", "arkit", "speaker")
OPTIONAL_DEVICES = ("people_sensor", "lidar", "gnss")


@cache
def _field_names(devices_class: type) -> tuple[str, ...]:
    """A Devices class's field names, in declaration order: read once (``named`` runs every tick)."""
    return tuple(f.name for f in fields(devices_class))


@dataclass
class Devices:
    """Every device of one robot; a composition root (a backend's builder) fills it."""

    base: Base
    arm: Arm
    gimbal: Gimbal
    gimbal_camera: Camera
    hand_camera: Camera
    arkit: Arkit
    speaker: Speaker
    people_sensor: PeopleSensor | None = None
    lidar: Lidar | None = None
    gnss: Any | None = None

    def all(self) -> list[Any]:
        """Every device present, in connection order."""
        return list(self.named().values())

    def named(self) -> dict[str, Any]:
        """Device name in the robot file -> device, for the health table and the guard."""
        return {name: device for name in _field_names(type(self)) if (device := getattr(self, name)) is not None}
