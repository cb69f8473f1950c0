"""A modelled people sensor: a stand-in for LiDAR people detection, named as what it is.

It does not look at pixels or points. It reports each casualty within range and line of sight, with a
miss rate and position noise, which is how a real detector behaves from the mission's point of view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hardware.clock import Clock
from hardware.geometry import SE2
from hardware.interfaces import PersonSighting
from hardware.lifecycle import DeviceLifecycle
from hardware.sim.world import World

SENSOR_HEIGHT_M = 0.7


@dataclass(frozen=True)
class SensorModel:
    """How good the modelled detector is."""

    range_m: float = 12.0
    miss_rate: float = 0.1
    position_noise_m: float = 0.12
    scan_period_s: float = 0.5


def line_of_sight(world: World, a: tuple[float, float], b: tuple[float, float], height: float = SENSOR_HEIGHT_M) -> bool:
    """Whether the straight line from ``a`` to ``b`` clears every obstacle taller than ``height``."""
    dist = math.hypot(b[0] - a[0], b[1] - a[1])
    f = np.linspace(0.0, 1.0, max(2, int(dist / 0.1)) + 1)[1:-1]
    xs, ys = a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
    for box in world.obstacles:
        if box.height <= height:
            continue
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        lx, ly = c * (xs - box.x) + s * (ys - box.y), -s * (xs - box.x) + c * (ys - box.y)
        if np.any((np.abs(lx) <= box.size_x / 2.0) & (np.abs(ly) <= box.size_y / 2.0)):
            return False
    return True


class ModelledPeopleSensor:
    """Casualties within range and line of sight, each missed with ``miss_rate``, with Gaussian noise."""

    def __init__(self, *, world: World, clock: Clock, true_pose: Callable[[], SE2], model: SensorModel, seed: int) -> None:
        self.name = "people_sensor"
        self.lifecycle = DeviceLifecycle("people_sensor")
        self.world = world
        self.clock = clock
        self.true_pose = true_pose
        self.model = model
        self.seed = seed
        self._last_scan = -1

    def sightings(self) -> list[PersonSighting]:
        """The newest scan's people in the robot body frame; empty when no new scan has completed."""
        scan = int(math.floor(self.clock.now() / self.model.scan_period_s + 1e-9))
        if scan == self._last_scan:
            return []
        self._last_scan = scan
        pose = self.true_pose()
        rng = np.random.default_rng((self.seed, scan))
        seen = []
        for casualty in self.world.casualties:
            draw_miss, nx, ny = rng.random(), rng.normal(), rng.normal()
            dist = math.hypot(casualty.x - pose.x, casualty.y - pose.y)
            if dist > self.model.range_m or draw_miss < self.model.miss_rate:
                continue
            if not line_of_sight(self.world, (pose.x, pose.y), (casualty.x, casualty.y)):
                continue
            bx, by = pose.to_local(casualty.x + nx * self.model.position_noise_m, casualty.y + ny * self.model.position_noise_m)
            seen.append(PersonSighting(stamp=scan * self.model.scan_period_s, x=bx, y=by, z=0.2, confidence=0.9))
        return seen
