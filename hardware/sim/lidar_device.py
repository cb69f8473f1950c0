"""The simulated Ouster on the robot's back: panoramas rendered from the true pose, labelled with odometry."""

from __future__ import annotations

import dataclasses
import math
from typing import Callable


from hardware.clock import Clock
from hardware.frames import LidarFrame
from hardware.geometry import SE2
from hardware.lifecycle import DeviceLifecycle
from hardware.sim.lidar import SimLidar
from hardware.sim.world import World

LIDAR_HEIGHT_M = 0.75


class SimLidarDevice:
    """Spins at ``period_s``; ``scan()`` returns a frame when a new one is complete, else None."""

    def __init__(self, *, world: World, clock: Clock, true_pose: Callable[[], SE2], odom_pose: Callable[[], SE2],
                 seed: int, period_s: float = 0.1) -> None:
        self.name = "lidar"
        self.lifecycle = DeviceLifecycle("lidar")
        self.clock = clock
        self.true_pose, self.odom_pose = true_pose, odom_pose
        self.period_s = period_s
        self._lidar = SimLidar(world, seed=seed)
        self._last = -1

    def scan(self) -> LidarFrame | None:
        """The newest complete panorama, rendered only when asked for (rendering is the costly part)."""
        index = int(math.floor(self.clock.now() / self.period_s + 1e-9))
        if index == self._last:
            return None
        self._last = index
        frame = self._lidar.scan(self.true_pose().matrix(LIDAR_HEIGHT_M), index * self.period_s)
        return dataclasses.replace(frame, sensor_to_world=self.odom_pose().matrix(LIDAR_HEIGHT_M))
