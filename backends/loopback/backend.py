"""The loopback backend: the scenario's simulated robot behind the real drivers' wire protocols.

The mission's base, arm and hand camera are ``hardware.spot`` over bosdyn-client (gRPC, TLS) to the fake Spot;
its gimbal is ``hardware.simplebgc`` over pyserial to the fake board's pseudo-terminal; its gimbal camera and
ARKit body tracking are ``hardware.arkit`` over a WebSocket from the fake phone. The fakes and the simulated
robot behind them run in a process of their own (``robot_process``). Devices with no driver here (the LiDAR,
the modelled people sensor, the speaker) are the simulator's own, in the mission's process, placed by the pose
the fakes' process publishes. What only the simulator knows (the map for ``mapping: truth``, truth for scoring,
the simulated keypoint model) comes from the same scenario.

Everything runs on one scaled wall clock: ``time_scale`` mission seconds per wall second. The drivers' patience
(silence before a fault, a command's hold, a frame's age) is given in wall seconds on a robot; here each is
multiplied by the scale, so it keeps its wall meaning while the world runs faster.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from hardware.arkit.alignment import WorldAlignment, pan_tilt_camera_pose
from hardware.clock import WallClock
from hardware.devices import Devices
from hardware.sim.lidar_device import SimLidarDevice
from hardware.sim.people_sensor import ModelledPeopleSensor
from hardware.sim.robot import GIMBAL_MOUNT_BODY
from mission.scoring import Truth
from skills.navigation.people_detection import PeopleDetector
from skills.navigation.planning import OccupancyGrid
from skills.outcome import WindowSkill

from backends.loopback.robot_process import RobotProcess
from backends.loopback.world_bridge import Endpoints, LoopbackError
from backends.sim.backend import SimBackend
from backends.sim.scenario import Scenario

DEFAULT_TIME_SCALE = 4.0  # the demo's ~140 mission seconds in ~35 wall seconds, with room for the fakes to keep up
HAND_CAMERA_FPS = 5.0  # wall frames per second asked of the image service (each is rendered and JPEG-encoded)
SPOT_COMMS_TIMEOUT_S = 1.5  # wall seconds without robot state before comms count as lost
GIMBAL_SILENCE_S = 1.0  # wall seconds the board may stay silent (a robot uses 0.3: the fakes share the machine)
GIMBAL_HOLD_S = 0.25  # wall seconds a rate command holds (driver) and the board's own control timeout
PHONE_STALE_S = 0.5  # wall seconds before a phone frame is a dropout


class LoopbackBackend:
    """The fakes' process over one scenario's world, and the drivers the mission uses on them."""

    name = "loopback"

    def __init__(self, scenario: Scenario, *, time_scale: float, spot_port: int = 0, phone_port: int = 0) -> None:
        self.scenario = scenario
        self.time_scale = time_scale
        self.fakes = RobotProcess(scenario, time_scale=time_scale, spot_port=spot_port, phone_port=phone_port)
        self.clock: WallClock | None = None
        self.sim: SimBackend | None = None
        self._devices: Devices | None = None
        self._closers: list[Any] = []

    def start(self) -> Endpoints:
        """Start the fakes and build the drivers on them (not connected yet: the mission connects them)."""
        self.fakes.launch()
        try:  # the drivers' SDKs load here while the fakes' process loads its own
            import hardware.arkit.link  # noqa: F401
            import hardware.simplebgc.device  # noqa: F401
            import hardware.spot.robot  # noqa: F401
        except ImportError as exc:
            self.fakes.close()
            raise LoopbackError(f"the drivers need their extras ({exc}): pip install 'triage-mission[loopback]'") \
                from None
        started = self.fakes.wait()
        self.clock = WallClock(time_scale=self.time_scale, start=started.clock_start)  # the fakes' mission time
        self.sim = SimBackend(self.scenario, self.clock)
        try:
            self._devices = self._build(started.endpoints)
        except Exception as exc:  # a driver refusing its settings must not leave the fakes serving
            self.close()
            raise LoopbackError(f"the drivers cannot be built on the fakes: {exc}") from None
        return started.endpoints

    def _build(self, at: Endpoints) -> Devices:
        from hardware.arkit.devices import ArkitBodyTracker, ArkitCamera
        from hardware.arkit.link import ArkitLink, LinkConfig
        from hardware.simplebgc.device import SimpleBgcConfig, SimpleBgcGimbal
        from hardware.spot.arm import SpotArm
        from hardware.spot.base import SpotBase
        from hardware.spot.camera import SpotHandCamera
        from hardware.spot.connection import SpotConfig
        from hardware.spot.robot import SpotRobot

        assert self.clock is not None and self.sim is not None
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
        config, seed, poses = self.scenario.robot, self.scenario.seed, self.fakes.poses
        world = self.scenario.world
        lidar = SimLidarDevice(world=world, clock=self.clock, true_pose=poses.true_pose, odom_pose=poses.odom_pose,
                               seed=seed * 7 + 5)  # the seeds SimRobot gives them
        people = (ModelledPeopleSensor(world=world, clock=self.clock, true_pose=poses.true_pose,
                                       model=config.people_sensor, seed=seed * 7 + 4)
                  if self.sim.modelled_people else None)
        return Devices(base=base, arm=arm, gimbal=gimbal,
                       gimbal_camera=ArkitCamera(link, fps=config.gimbal_camera.fps),
                       hand_camera=SpotHandCamera(spot), arkit=ArkitBodyTracker(link),
                       speaker=self.sim.robot.speaker, people_sensor=people, lidar=lidar)

    def steppers(self) -> list[Callable[[float], None]]:
        """What the loop steps each tick: the simulated speaker (the fakes step themselves)."""
        return [self.devices().speaker.step]

    def _sim(self) -> SimBackend:
        if self.sim is None:
            raise RuntimeError("LoopbackBackend.start() has not been called")
        return self.sim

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
        return self._sim().people_detector()

    def skills(self) -> dict[str, WindowSkill]:
        """The simulated run's window skills (the multi-view one reads the true skeletons)."""
        return self._sim().skills()

    def truth(self) -> list[Truth]:
        """The world's casualties, for scoring."""
        return self._sim().truth()

    def known_grid(self, clearance_m: float) -> OccupancyGrid:
        """The true obstacle footprints (``mapping: truth``)."""
        return self._sim().known_grid(clearance_m)

    def close(self) -> None:
        """Close the drivers (lease returned, motors off, streams closed), then stop the fakes."""
        for device in reversed(self._closers):
            try:
                device.close()
            except Exception:  # closing is best effort: one driver's failure must not keep a fake serving
                pass
        self._closers = []
        self.fakes.close()


def believed_phone_pose(spot: Any, base: Any, gimbal: Any) -> np.ndarray | None:
    """Where the drivers say the phone's camera is (base odometry, gimbal joints, mount), once both have spoken."""
    if not spot.connected or gimbal.counts().angle_updates == 0:
        return None
    return pan_tilt_camera_pose(base.odom_pose(), gimbal.joint_angles(), GIMBAL_MOUNT_BODY)
