"""The simulated Spot: base, arm with hand camera, gimbal with iPhone camera and ARKit, speaker, people sensor.

``SimRobot.step(dt)`` advances every device on the shared clock; the runner calls it once per tick before
ticking the tree. Scripted faults (a camera dropout, a stalled gimbal, an e-stop) fire from a timeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hardware.clock import Clock
from hardware.geometry import BODY_FROM_OPTICAL, SE2, look_rotation, rot_y, rot_z, wrap_angle
from hardware.sim.actuators import GimbalLimits, SimArm, SimGimbal, SimSpeaker
from hardware.sim.base import BaseLimits, SimBase
from hardware.sim.cameras import CameraModel, SimArkit, SimCamera
from hardware.sim.close_ups import close_up_renderers
from hardware.sim.lidar_device import SimLidarDevice
from hardware.sim.people_sensor import ModelledPeopleSensor, SensorModel
from hardware.sim.world import World

GIMBAL_MOUNT_BODY = np.array([0.25, 0.0, 0.65])
HAND_CAMERA_BODY = np.array([0.6, 0.0, 0.9])
FaultKind = Literal["camera_dropout", "gimbal_stall", "estop"]


@dataclass(frozen=True)
class Fault:
    """A scripted fault: ``kind`` hits ``device`` at ``at_s`` for ``duration_s`` seconds."""

    at_s: float
    kind: FaultKind
    device: str = ""
    duration_s: float = 0.0


@dataclass(frozen=True)
class RobotConfig:
    """Everything about the simulated robot a scenario may set."""

    start: SE2 = SE2()
    base: BaseLimits = field(default_factory=BaseLimits)
    gimbal: GimbalLimits = field(default_factory=GimbalLimits)
    gimbal_camera: CameraModel = field(default_factory=CameraModel)
    hand_camera: CameraModel = field(default_factory=lambda: CameraModel(width=640, height=480, horizontal_fov_deg=60.0, fps=15.0, max_zoom=1.0))
    people_sensor: SensorModel = field(default_factory=SensorModel)
    people_source: str = "lidar"  # "lidar": simulated Ouster + detector skill; "modelled": ModelledPeopleSensor


def _pose_matrix(pose: SE2, position_body: np.ndarray, rotation_body: np.ndarray) -> np.ndarray:
    """A body-mounted sensor's 4x4 pose in the world (run every tick for the gimbal camera: kept lean)."""
    body = pose.matrix()
    rot = body[:3, :3]
    m = np.empty((4, 4))
    m[:3, :3] = rot @ rotation_body
    m[:3, 3] = rot @ position_body + body[:3, 3]
    m[3] = (0.0, 0.0, 0.0, 1.0)
    return m


class SimRobot:
    """All simulated devices of one robot over one world, stepped together on one clock."""

    def __init__(self, *, world: World, clock: Clock, config: RobotConfig, seed: int,
                 occluded_tags: frozenset[str] = frozenset(), faults: tuple[Fault, ...] = ()) -> None:
        self.world = world
        self.clock = clock
        self.config = config
        self.base = SimBase(world=world, clock=clock, start=config.start, limits=config.base)
        self.gimbal = SimGimbal(clock=clock, limits=config.gimbal)
        self.arm = SimArm(clock=clock)
        self.speaker = SimSpeaker(clock=clock)
        self.gimbal_camera = SimCamera(name="gimbal_camera", world=world, clock=clock, model=config.gimbal_camera,
                                       pose=self._gimbal_camera_pose, seed=seed * 7 + 1, occluded_tags=occluded_tags)
        self.hand_camera = SimCamera(name="hand_camera", world=world, clock=clock, model=config.hand_camera,
                                     pose=self._hand_camera_pose, seed=seed * 7 + 2, occluded_tags=occluded_tags)
        self.gimbal_camera.close_ups = close_up_renderers(world, seed)
        self.arkit = SimArkit(world=world, clock=clock, camera=self.gimbal_camera, seed=seed * 7 + 3)
        self.people_sensor = ModelledPeopleSensor(world=world, clock=clock, true_pose=lambda: self.base.true_pose,
                                                  model=config.people_sensor, seed=seed * 7 + 4)
        self.lidar = SimLidarDevice(world=world, clock=clock, true_pose=lambda: self.base.true_pose,
                                    odom_pose=self.base.odom_pose, seed=seed * 7 + 5)
        self.faults = sorted(faults, key=lambda f: f.at_s)
        self._next_fault = 0
        self._estop_release_at: float | None = None

    def _gimbal_rotation(self) -> np.ndarray:
        a = self.gimbal.joint_angles()
        return rot_z(a.yaw) @ rot_y(a.pitch) @ BODY_FROM_OPTICAL

    def _gimbal_camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        r = self._gimbal_rotation()
        return (_pose_matrix(self.base.true_pose, GIMBAL_MOUNT_BODY, r),
                _pose_matrix(self.base.odom_pose(), GIMBAL_MOUNT_BODY, r))

    def _hand_camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        r = look_rotation(self.arm.direction_body)
        return (_pose_matrix(self.base.true_pose, HAND_CAMERA_BODY, r),
                _pose_matrix(self.base.odom_pose(), HAND_CAMERA_BODY, r))

    def _arm_direction(self) -> np.ndarray | None:
        target = self.arm.gaze_target_odom
        if target is None:
            return None
        odom = self.base.odom_pose()
        bx, by = odom.to_local(float(target[0]), float(target[1]))
        d = np.array([bx, by, float(target[2])]) - HAND_CAMERA_BODY
        return d if np.linalg.norm(d) > 1e-6 else None

    def _apply_faults(self) -> None:
        now = self.clock.now()
        while self._next_fault < len(self.faults) and self.faults[self._next_fault].at_s <= now:
            fault = self.faults[self._next_fault]
            self._next_fault += 1
            if fault.kind == "camera_dropout":
                cameras = [c for c in (self.gimbal_camera, self.hand_camera) if fault.device in ("", c.name)]
                for camera in cameras:
                    camera.dropout_until = now + fault.duration_s
            elif fault.kind == "gimbal_stall":
                self.gimbal.stalled_until = now + fault.duration_s
            elif fault.kind == "estop":
                self.base.estop()
                if fault.duration_s > 0:  # the operator releases it again: the base is connected, not standing
                    self._estop_release_at = now + fault.duration_s
        if self._estop_release_at is not None and now >= self._estop_release_at:
            self._estop_release_at = None
            self.base.lifecycle.go("release_estop")

    def step(self, dt: float) -> None:
        """Advance every device by ``dt`` seconds of the clock."""
        self._apply_faults()
        yaw_before = self.base.true_pose.yaw
        self.base.step(dt)
        # The gimbal is stabilised: its yaw joint holds heading against the base's turn, as a 3-axis gimbal does.
        self.gimbal.stabilise_yaw(-wrap_angle(self.base.true_pose.yaw - yaw_before))
        self.gimbal.step(dt)
        self.arm.step(dt, self._arm_direction())
        self.speaker.step(dt)

