"""The loopback backend: the scenario's simulated robot behind the real drivers' wire protocols.

The mission's base, arm and hand camera are ``hardware.spot`` over bosdyn-client (gRPC, TLS) to the fake Spot;
its gimbal is ``hardware.simplebgc`` over pyserial to the fake board's pseudo-terminal; its gimbal camera and
ARKit body tracking are ``hardware.arkit`` over a WebSocket from the fake phone. Devices with no driver here
(the LiDAR, the modelled people sensor, the speaker) are the simulator's own, as in ``triage run``. What only
the simulator knows (the map for ``mapping: truth``, truth for scoring, the simulated keypoint model) comes
from the same world.

Everything runs on one scaled wall clock: ``time_scale`` mission seconds per wall second. The drivers' patience
(silence before a fault, a command's hold, a frame's age) is given in wall seconds on a robot; here each is
multiplied by the scale, so it keeps its wall meaning while the world runs faster.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hardware.arkit.alignment import WorldAlignment, pan_tilt_camera_pose
from hardware.clock import WallClock
from hardware.devices import Devices
from hardware.sim.robot import GIMBAL_MOUNT_BODY
from mission.scoring import Truth
from skills.navigation.people_detection import PeopleDetector
from skills.navigation.planning import OccupancyGrid
from skills.outcome import WindowSkill

from backends.loopback.world_bridge import Endpoints, Locked, LoopbackError, LoopbackWorld
from backends.sim.backend import SimBackend
from backends.sim.scenario import Scenario

DEFAULT_TIME_SCALE = 4.0  # the demo's ~140 mission seconds in ~35 wall seconds, with room for the fakes to keep up
HAND_CAMERA_FPS = 5.0  # wall frames per second asked of the image service (each is rendered and JPEG-encoded)
SPOT_COMMS_TIMEOUT_S = 1.5  # wall seconds without robot state before comms count as lost
GIMBAL_SILENCE_S = 1.0  # wall seconds the board may stay silent (a robot uses 0.3; the fakes share the CPU)
GIMBAL_HOLD_S = 0.25  # wall seconds a rate command holds (driver) and the board's own control timeout
PHONE_STALE_S = 0.5  # wall seconds before a phone frame is a dropout


class LoopbackBackend:
    """The fakes over one scenario's world, and the drivers the mission uses on them."""

    name = "loopback"

    def __init__(self, scenario: Scenario, clock: WallClock, *, spot_port: int = 0, phone_port: int = 0) -> None:
        self.scenario = scenario
        self.clock = clock
        self.sim = SimBackend(scenario, clock)
        self.world = LoopbackWorld(self.sim.robot, clock, spot_port=spot_port, phone_port=phone_port)
        self._devices: Devices | None = None
        self._closers: list[Any] = []

    def start(self) -> Endpoints:
        """Serve the fakes and build the drivers on them (not connected yet: the mission connects them)."""
        endpoints = self.world.start()
        try:
            self._devices = self._build(endpoints)
        except Exception as exc:  # a driver refusing its settings must not leave the fakes serving
            self.close()
            raise LoopbackError(f"the drivers cannot be built on the fakes: {exc}") from None
        return endpoints

    def _build(self, at: Endpoints) -> Devices:
        from hardware.arkit.devices import ArkitBodyTracker, ArkitCamera
        from hardware.arkit.link import ArkitLink, LinkConfig
        from hardware.simplebgc.device import SimpleBgcConfig, SimpleBgcGimbal
        from hardware.spot.arm import SpotArm
        from hardware.spot.base import SpotBase
        from hardware.spot.camera import SpotHandCamera
        from hardware.spot.connection import SpotConfig
        from hardware.spot.robot import SpotRobot

        scale = self.clock.time_scale
        spot = SpotRobot(SpotConfig("127.0.0.1", at.spot_port, at.spot_ca, at.username, at.password,
                                    client_name="triage-loopback", comms_timeout_s=SPOT_COMMS_TIMEOUT_S * scale,
                                    camera_fps=HAND_CAMERA_FPS), self.clock)
        self._closers.append(spot)
        base, arm = SpotBase(spot), SpotArm(spot)
        limit = self.scenario.robot.gimbal.yaw_limit_rad
        gimbal = SimpleBgcGimbal(SimpleBgcConfig(port=at.gimbal_serial, yaw_limit_rad=limit,
                                                 max_rate_rps=self.scenario.robot.gimbal.max_rate_rps,
                                                 board_timeout_s=GIMBAL_HOLD_S * scale,
                                                 command_hold_s=GIMBAL_HOLD_S * scale,
                                                 silence_timeout_s=GIMBAL_SILENCE_S * scale), clock=self.clock)
        self._closers.append(gimbal)
        alignment = WorldAlignment(expected=lambda: believed_phone_pose(spot, base, gimbal))
        link = ArkitLink(LinkConfig(url=at.phone_url, stale_s=PHONE_STALE_S * scale), clock=self.clock,
                         alignment=alignment)
        self._closers.append(link)
        robot = self.sim.robot
        return Devices(base=base, arm=arm, gimbal=gimbal,
                       gimbal_camera=ArkitCamera(link, fps=self.scenario.robot.gimbal_camera.fps),
                       hand_camera=SpotHandCamera(spot), arkit=ArkitBodyTracker(link),
                       speaker=Locked(robot.speaker, self.world.lock),
                       people_sensor=self.sim.device("people_sensor"), lidar=robot.lidar)

    def devices(self) -> Devices:
        """The mission's devices: drivers on the fakes, the simulator's for what has no driver."""
        if self._devices is None:
            raise RuntimeError("LoopbackBackend.start() has not been called")
        return self._devices

    @property
    def alignment(self) -> WorldAlignment:
        """The phone's world alignment (estimated at the first tracked frame)."""
        return self.devices().arkit.link.alignment

    def people_detector(self) -> PeopleDetector | None:
        """The LiDAR detector skill, unless the scenario models the people sensor."""
        return self.sim.people_detector()

    def skills(self) -> dict[str, WindowSkill]:
        """The simulated run's window skills (the multi-view one reads the true skeletons)."""
        return self.sim.skills()

    def truth(self) -> list[Truth]:
        """The world's casualties, for scoring."""
        return self.sim.truth()

    def known_grid(self, clearance_m: float) -> OccupancyGrid:
        """The true obstacle footprints (``mapping: truth``)."""
        return self.sim.known_grid(clearance_m)

    def close(self) -> None:
        """Close the drivers (lease returned, motors off, streams closed), then stop the fakes."""
        for device in reversed(self._closers):
            try:
                device.close()
            except Exception:  # closing is best effort: one driver's failure must not keep a fake serving
                pass
        self._closers = []
        self.world.close()


def believed_phone_pose(spot: Any, base: Any, gimbal: Any) -> np.ndarray | None:
    """Where the drivers say the phone's camera is (base odometry, gimbal joints, mount), once both have spoken."""
    if not spot.connected or gimbal.counts().angle_updates == 0:
        return None
    return pan_tilt_camera_pose(base.odom_pose(), gimbal.joint_angles(), GIMBAL_MOUNT_BODY)
