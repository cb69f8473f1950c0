"""A fake Spot with an arm on loopback: the bosdyn-api gRPC services over TLS, driven by the simulator.

The real ``bosdyn-client`` talks to it as to a robot: it finds services through the directory, connects with
TLS to the ``*.spot.robot`` authorities on one port, authenticates, syncs time, takes the lease, registers an
e-stop endpoint and sends robot commands. Behind the services sits the simulator's ``SimRobot`` on a scaled wall
clock: a trajectory command walks ``SimBase`` to its goal, a gaze points ``SimArm``'s hand camera, and the hand
camera's frames come from the simulated scene. The newest robot commands received (``COMMANDS_KEPT`` of them)
are kept in ``commands`` so a test can see what arrived on the wire. A test can also revoke the lease, press an e-stop, inject a behaviour fault
or make the robot refuse power.

The loopback backend hands it the ``SimRobot`` of a whole scenario (``FakeSpot(robot=...)``), whose world the
other fakes share; the fake then steps that robot on its clock under ``lock``, the one lock of the world.

A synchronised command replaces the parts it carries (mobility, arm); a part it leaves out keeps running.

``python -m backends.loopback.spot_robot --port 0`` starts one for a user to try the driver against.
"""

from __future__ import annotations

import argparse
import itertools
import math
import secrets
import tempfile
import threading
import time
from collections import deque
from concurrent import futures
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import grpc
import numpy as np
from bosdyn.api import (arm_command_pb2, auth_pb2, auth_service_pb2_grpc, basic_command_pb2, directory_pb2,
                        directory_service_pb2_grpc, estop_pb2, estop_service_pb2_grpc, geometry_pb2,
                        header_pb2, image_pb2, image_service_pb2_grpc, lease_pb2, lease_service_pb2_grpc,
                        power_pb2, power_service_pb2_grpc, robot_command_pb2, robot_command_service_pb2_grpc,
                        robot_id_pb2, robot_id_service_pb2_grpc, robot_state_pb2, robot_state_service_pb2_grpc,
                        time_sync_pb2, time_sync_service_pb2_grpc)
from bosdyn.api.spot import robot_command_pb2 as spot_command_pb2
from bosdyn.client.server_util import populate_response_header
from bosdyn.util import now_timestamp, set_timestamp_from_nsec

from backends.loopback.certificates import ServerCertificate, make_server_certificate
from hardware.clock import WallClock
from hardware.command import CommandHandle, CommandStatus
from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from hardware.sim.base import BaseLimits
from hardware.sim.robot import RobotConfig, SimRobot
from hardware.sim.world import Site, World

HAND_CAMERA_SOURCE = "hand_color_image"
HAND_CAMERA_FRAME = "hand_color_image_sensor"
STEP_S = 0.02  # wall seconds between simulator steps
COMMANDS_KEPT = 256  # robot commands remembered for inspection: a long mission sends thousands
#: (service name, service type, authority) as a Spot's directory lists them.
SERVICES = (
    ("auth", "bosdyn.api.AuthService", "auth.spot.robot"),
    ("directory", "bosdyn.api.DirectoryService", "api.spot.robot"),
    ("robot-id", "bosdyn.api.RobotIdService", "id.spot.robot"),
    ("time-sync", "bosdyn.api.TimeSyncService", "api.spot.robot"),
    ("lease", "bosdyn.api.LeaseService", "api.spot.robot"),
    ("estop", "bosdyn.api.EstopService", "estop.spot.robot"),
    ("power", "bosdyn.api.PowerService", "power.spot.robot"),
    ("robot-command", "bosdyn.api.RobotCommandService", "command.spot.robot"),
    ("robot-state", "bosdyn.api.RobotStateService", "state.spot.robot"),
    ("image", "bosdyn.api.ImageService", "api.spot.robot"),
)
UNAUTHENTICATED_SERVICES = ("auth", "robot-id")


def _ok(response, request):
    populate_response_header(response, request)
    return response


def _se3(matrix: np.ndarray) -> geometry_pb2.SE3Pose:
    """A 4x4 homogeneous transform as the API's SE3Pose (rotation as a unit quaternion, Shepperd's method)."""
    r = matrix[:3, :3]
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        w, x, y, z = s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        w, x, y, z = (r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return geometry_pb2.SE3Pose(position=geometry_pb2.Vec3(x=matrix[0, 3], y=matrix[1, 3], z=matrix[2, 3]),
                                rotation=geometry_pb2.Quaternion(w=w / n, x=x / n, y=y / n, z=z / n))


def _timestamp_secs(ts) -> float:
    return ts.seconds + ts.nanos * 1e-9


@dataclass
class _Command:
    """One robot command as the fake executes it: which parts it carried and their sim handles."""

    id: int
    mobility: str = ""  # "trajectory", "velocity", "stand", "sit", "safe_power_off", "stop" or ""
    arm: str = ""  # "gaze", "stow" or ""
    base_handle: CommandHandle | None = None
    arm_handle: CommandHandle | None = None
    end_time: float = math.inf  # robot (wall) seconds after which a trajectory or velocity lapses
    timed_out: bool = False


@dataclass
class FakeSpotOptions:
    """What kind of robot the fake is."""

    username: str = "user"
    password: str = "password"
    time_scale: float = 4.0
    refuse_power: bool = False
    expired_certificate: bool = False
    start: SE2 = SE2()
    world: World = field(default_factory=lambda: World(site=Site(-20, -20, 20, 20), origin=GeoOrigin(39.0, -77.0)))


class FakeSpot:
    """The robot's state and services; ``start()`` serves them on 127.0.0.1 at an ephemeral port.

    ``robot`` is a simulated robot to stand for, on its own (wall) clock; without one the fake builds its own over
    ``options.world``. ``lock`` guards the simulated world for anyone else who reads or drives it.
    """

    def __init__(self, options: FakeSpotOptions | None = None, *, robot: SimRobot | None = None,
                 lock: threading.RLock | None = None, commands_kept: int = COMMANDS_KEPT,
                 on_step: Callable[[], None] | None = None) -> None:
        self.options = options or FakeSpotOptions()
        if robot is None:
            self.clock = WallClock(time_scale=self.options.time_scale)
            limits = BaseLimits(odometry_scale_error=0.0, odometry_yaw_error=0.0, power_on_s=1.0, stand_s=1.0)
            robot = SimRobot(world=self.options.world, clock=self.clock,
                             config=RobotConfig(start=self.options.start, base=limits), seed=1)
        else:
            self.clock = robot.clock
        self.sim = robot
        self.sim.base.lifecycle.go("connect")
        self.lock = lock if lock is not None else threading.RLock()
        self.commands: deque[robot_command_pb2.RobotCommand] = deque(maxlen=commands_kept)
        self.on_step = on_step  # called after each simulator step, under the lock (the world's state published)
        self.token = ""
        self.certificate: ServerCertificate = make_server_certificate(expired=self.options.expired_certificate)
        self._ids = itertools.count(1)
        self._records: dict[int, _Command] = {}
        self._mobility: _Command | None = None
        self._arm: _Command | None = None
        self._sit_at: float | None = None
        self._power: dict[int, CommandHandle] = {}
        self._lease: lease_pb2.Lease | None = None
        self._lease_owner = ""
        self._lease_sequence = 0
        self._lease_revoked = False
        self._estop_config = estop_pb2.EstopConfig(unique_id="config-0")
        self._estop_levels: dict[str, int] = {}
        self._challenges: dict[str, int] = {}
        self._external_estop = ""
        self.behavior_faults: list[robot_state_pb2.BehaviorFault] = []
        self._server: grpc.Server | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.port = 0
        self._tmp = tempfile.TemporaryDirectory(prefix="fake_spot_")
        self.ca_path = self.certificate.write_ca(Path(self._tmp.name) / "ca.pem")

    # --- what a test does to the robot --------------------------------------------------------------------
    def revoke_lease(self, new_owner: str = "tablet") -> None:
        """Another client takes the body lease: ours is revoked and the body stops."""
        with self.lock:
            self._lease_revoked = True
            self._lease_owner = new_owner
            self.sim.base.stop()

    def press_estop(self, name: str = "operator e-stop") -> None:
        """An e-stop endpoint other than the driver's cuts motor power."""
        with self.lock:
            self._external_estop = name
            self._apply_estop()

    def release_estop(self) -> None:
        """The other endpoint allows motion again (the motors stay off until powered on)."""
        with self.lock:
            self._external_estop = ""
            self._apply_estop()

    def add_behavior_fault(self, cause: int = robot_state_pb2.BehaviorFault.CAUSE_FALL) -> None:
        """The robot faults (a fall, say) and stops."""
        with self.lock:
            fault = robot_state_pb2.BehaviorFault(behavior_fault_id=len(self.behavior_faults) + 1, cause=cause,
                                                  status=robot_state_pb2.BehaviorFault.STATUS_CLEARABLE)
            self.behavior_faults.append(fault)
            self.sim.base.stop()

    def reset(self) -> None:
        """Motors off, no e-stop, no fault, lease free: the robot as the next client should find it."""
        with self.lock:
            self._external_estop, self.behavior_faults = "", []
            self._lease, self._lease_owner, self._lease_revoked = None, "", False
            self._estop_levels = {}
            self._apply_estop()
            base = self.sim.base
            base.stop()
            if base.lifecycle.state == "fault":
                base.lifecycle.go("clear_fault")
            if base.lifecycle.state in ("powered", "standing"):
                base.lifecycle.go("power_off")

    def odom_pose(self) -> SE2:
        """Where the fake's body is in its odometry frame."""
        with self.lock:
            return self.sim.base.odom_pose()

    # --- serving ------------------------------------------------------------------------------------------
    def start(self, port: int = 0) -> int:
        """Serve every service over TLS on 127.0.0.1 (``port`` 0: an ephemeral one); return the port."""
        self._server = grpc.server(futures.ThreadPoolExecutor(max_workers=16))
        handlers = _Servicers(self)
        directory_service_pb2_grpc.add_DirectoryServiceServicer_to_server(handlers, self._server)
        auth_service_pb2_grpc.add_AuthServiceServicer_to_server(handlers, self._server)
        robot_id_service_pb2_grpc.add_RobotIdServiceServicer_to_server(handlers, self._server)
        time_sync_service_pb2_grpc.add_TimeSyncServiceServicer_to_server(handlers, self._server)
        lease_service_pb2_grpc.add_LeaseServiceServicer_to_server(handlers, self._server)
        estop_service_pb2_grpc.add_EstopServiceServicer_to_server(handlers, self._server)
        power_service_pb2_grpc.add_PowerServiceServicer_to_server(handlers, self._server)
        robot_command_service_pb2_grpc.add_RobotCommandServiceServicer_to_server(handlers, self._server)
        robot_state_service_pb2_grpc.add_RobotStateServiceServicer_to_server(handlers, self._server)
        image_service_pb2_grpc.add_ImageServiceServicer_to_server(handlers, self._server)
        creds = grpc.ssl_server_credentials([(self.certificate.key_pem, self.certificate.cert_pem)])
        try:
            self.port = self._server.add_secure_port(f"127.0.0.1:{port}", creds)
        except RuntimeError as exc:  # grpc raises (newer) or returns 0 (older) when the port cannot be bound
            self.port, why = 0, str(exc).split(";")[0]
        else:
            why = "the port is in use or not allowed"
        if not self.port:
            self._server = None
            raise OSError(f"fake spot cannot listen on 127.0.0.1:{port}: {why}")
        self._server.start()
        self._thread = threading.Thread(target=self._run, name="fake-spot-sim", daemon=True)
        self._thread.start()
        return self.port

    def stop(self) -> None:
        """Stop serving and stepping."""
        self._stop.set()
        if self._server is not None:
            self._server.stop(grace=0.2).wait()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._tmp.cleanup()

    def _run(self) -> None:
        last = self.clock.now()
        # The fake runs on the wall clock like the robot it stands for: one simulator step every STEP_S.
        while not self._stop.wait(STEP_S):
            now = self.clock.now()
            with self.lock:
                self._expire(time.time())
                if self._sit_at is not None and now >= self._sit_at:
                    self._sit_at = None
                    self.sim.base.lifecycle.go("sit")
                self.sim.step(now - last)
                if self.on_step is not None:
                    self.on_step()
            last = now

    def _expire(self, robot_now: float) -> None:
        """A trajectory or velocity past its end time stops the body, as Spot's do."""
        record = self._mobility
        if record is not None and not record.timed_out and robot_now > record.end_time:
            handle = record.base_handle
            if handle is not None and not handle.status.done:
                record.timed_out = True
                self.sim.base.stop()

    # --- state the services share -------------------------------------------------------------------------
    def powered(self) -> bool:
        return self.sim.base.lifecycle.state in ("powered", "standing")

    def estopped(self) -> str:
        """The name of the endpoint that stops the robot, or ""."""
        if self._external_estop:
            return self._external_estop
        for uid, level in self._estop_levels.items():
            if level != estop_pb2.ESTOP_LEVEL_NONE:
                return next((e.name for e in self._estop_config.endpoints if e.unique_id == uid), uid)
        return ""

    def _apply_estop(self) -> None:
        base = self.sim.base
        if self.estopped():
            if base.lifecycle.state != "estopped":
                base.estop()
                self.sim.arm.stow()
        elif base.lifecycle.state == "estopped":
            base.lifecycle.go("release_estop")

    def lease_result(self, attempted: lease_pb2.Lease) -> lease_pb2.LeaseUseResult:
        """Whether ``attempted`` is the body lease the fake last granted and still honours."""
        result = lease_pb2.LeaseUseResult(attempted_lease=attempted)
        if self._lease is not None:
            result.latest_known_lease.CopyFrom(self._lease)
        result.owner.client_name = self._lease_owner
        if self._lease is None or attempted.epoch != self._lease.epoch:
            result.status = lease_pb2.LeaseUseResult.STATUS_UNMANAGED if self._lease is None else \
                lease_pb2.LeaseUseResult.STATUS_WRONG_EPOCH
        elif self._lease_revoked or attempted.sequence[:1] != self._lease.sequence[:1]:
            # The SDK's wallet advances the last sequence number with every command: the first one is the grant.
            result.status = lease_pb2.LeaseUseResult.STATUS_REVOKED
        else:
            result.status = lease_pb2.LeaseUseResult.STATUS_OK
        return result

    def snapshot(self, extra: dict[str, np.ndarray] | None = None) -> geometry_pb2.FrameTreeSnapshot:
        """The frame tree rooted at ``body``: odom as Spot gives it, and any sensor frames in ``extra``."""
        snap = geometry_pb2.FrameTreeSnapshot()
        odom_t_body = self.sim.base.odom_pose().matrix()
        snap.child_to_parent_edge_map["body"].SetInParent()
        edge = snap.child_to_parent_edge_map["odom"]
        edge.parent_frame_name = "body"
        edge.parent_tform_child.CopyFrom(_se3(np.linalg.inv(odom_t_body)))
        for name, body_t_frame in (extra or {}).items():
            edge = snap.child_to_parent_edge_map[name]
            edge.parent_frame_name = "body"
            edge.parent_tform_child.CopyFrom(_se3(body_t_frame))
        return snap

    # --- robot commands -----------------------------------------------------------------------------------
    def execute(self, command: robot_command_pb2.RobotCommand) -> tuple[int, int]:
        """Start ``command`` on the simulator: (status, command id)."""
        base, arm = self.sim.base, self.sim.arm
        record = _Command(id=next(self._ids))
        if command.HasField("full_body_command"):
            body = command.full_body_command
            if body.HasField("safe_power_off_request"):
                record.mobility, record.base_handle = "safe_power_off", base.power_off()
            elif body.HasField("stop_request"):
                record.mobility, record.base_handle = "stop", base.stop()
            else:
                return robot_command_pb2.RobotCommandResponse.STATUS_UNSUPPORTED, 0
        elif command.HasField("synchronized_command"):
            if not self.powered():
                return robot_command_pb2.RobotCommandResponse.STATUS_NOT_POWERED_ON, 0
            sync = command.synchronized_command
            if sync.HasField("mobility_command"):
                status = self._mobility_command(sync.mobility_command, record)
                if status != robot_command_pb2.RobotCommandResponse.STATUS_OK:
                    return status, 0
            if sync.HasField("arm_command"):
                request = sync.arm_command
                if request.HasField("arm_gaze_command"):
                    gaze = request.arm_gaze_command
                    if gaze.frame1_name != "odom":
                        return robot_command_pb2.RobotCommandResponse.STATUS_UNKNOWN_FRAME, 0
                    p = gaze.target_trajectory_in_frame1.points[-1].point
                    record.arm, record.arm_handle = "gaze", arm.gaze_at(np.array([p.x, p.y, p.z]))
                elif request.HasField("named_arm_position_command"):
                    record.arm, record.arm_handle = "stow", arm.stow()
                else:
                    return robot_command_pb2.RobotCommandResponse.STATUS_UNSUPPORTED, 0
        else:
            return robot_command_pb2.RobotCommandResponse.STATUS_INVALID_REQUEST, 0
        self._records[record.id] = record
        if record.mobility:
            self._mobility = record
        if record.arm:
            self._arm = record
        return robot_command_pb2.RobotCommandResponse.STATUS_OK, record.id

    def _mobility_command(self, request, record: _Command) -> int:
        base = self.sim.base
        params = spot_command_pb2.MobilityParams()
        if request.HasField("params"):
            request.params.Unpack(params)
        max_speed = max_yaw = None
        if params.HasField("vel_limit"):
            v = params.vel_limit.max_vel
            max_speed, max_yaw = math.hypot(v.linear.x, v.linear.y) or None, v.angular or None
        if request.HasField("se2_trajectory_request"):
            traj = request.se2_trajectory_request
            if traj.se2_frame_name != "odom":
                return robot_command_pb2.RobotCommandResponse.STATUS_UNKNOWN_FRAME
            goal = traj.trajectory.points[-1].pose
            target = SE2(goal.position.x, goal.position.y, goal.angle)
            move = base.odom_pose().inverse().compose(target)
            record.mobility, record.base_handle = "trajectory", base.move_relative(move, max_speed, max_yaw)
            record.end_time = _timestamp_secs(traj.end_time) if traj.HasField("end_time") else math.inf
        elif request.HasField("se2_velocity_request"):
            vel = request.se2_velocity_request.velocity
            record.mobility = "velocity"
            record.base_handle = base.set_velocity(vel.linear.x, vel.linear.y, vel.angular)
            record.end_time = _timestamp_secs(request.se2_velocity_request.end_time)
        elif request.HasField("stand_request"):
            record.mobility = "stand"
            if base.lifecycle.state == "powered":
                record.base_handle = base.stand()
            else:
                record.base_handle = base.stop()
        elif request.HasField("sit_request"):
            record.mobility, record.base_handle = "sit", base.stop()
            if base.lifecycle.state == "standing":
                self._sit_at = self.clock.now() + base.limits.stand_s
        else:
            return robot_command_pb2.RobotCommandResponse.STATUS_UNSUPPORTED
        return robot_command_pb2.RobotCommandResponse.STATUS_OK

    def feedback(self, command_id: int) -> robot_command_pb2.RobotCommandFeedback | None:
        """Spot's feedback for one command: per part, still processing, overridden or done."""
        record = self._records.get(command_id)
        if record is None:
            return None
        fb = robot_command_pb2.RobotCommandFeedback()
        processing = basic_command_pb2.RobotCommandFeedbackStatus.STATUS_PROCESSING
        overridden = basic_command_pb2.RobotCommandFeedbackStatus.STATUS_COMMAND_OVERRIDDEN
        timed_out = basic_command_pb2.RobotCommandFeedbackStatus.STATUS_COMMAND_TIMED_OUT
        life = self.sim.base.lifecycle.state
        handle = record.base_handle
        if record.mobility == "safe_power_off":
            part = fb.full_body_feedback
            part.status = processing
            part.safe_power_off_feedback.status = (basic_command_pb2.SafePowerOffCommand.Feedback.STATUS_POWERED_OFF
                                                   if life == "connected" else
                                                   basic_command_pb2.SafePowerOffCommand.Feedback.STATUS_IN_PROGRESS)
        elif record.mobility == "stop":
            fb.full_body_feedback.status = processing
            fb.full_body_feedback.stop_feedback.status = basic_command_pb2.StopCommand.Feedback.STATUS_STOPPED
        elif record.mobility:
            mob = fb.synchronized_feedback.mobility_command_feedback
            # A walk stopped short (lease taken, e-stop, obstacle) was overridden by what stopped it.
            stopped = handle is not None and handle.status in (CommandStatus.FAILED, CommandStatus.CANCELLED)
            mob.status = (overridden if self._mobility is not record or (stopped and record.mobility == "trajectory")
                          else timed_out if record.timed_out else processing)
            if record.mobility == "trajectory":
                done = handle is not None and handle.status is CommandStatus.SUCCEEDED
                mob.se2_trajectory_feedback.status = (
                    basic_command_pb2.SE2TrajectoryCommand.Feedback.STATUS_AT_GOAL if done else
                    basic_command_pb2.SE2TrajectoryCommand.Feedback.STATUS_GOING_TO_GOAL)
            elif record.mobility == "velocity":
                mob.se2_velocity_feedback.SetInParent()
            elif record.mobility == "stand":
                mob.stand_feedback.status = (basic_command_pb2.StandCommand.Feedback.STATUS_IS_STANDING
                                             if life == "standing" else
                                             basic_command_pb2.StandCommand.Feedback.STATUS_IN_PROGRESS)
            elif record.mobility == "sit":
                mob.sit_feedback.status = (basic_command_pb2.SitCommand.Feedback.STATUS_IS_SITTING
                                           if life == "powered" else
                                           basic_command_pb2.SitCommand.Feedback.STATUS_IN_PROGRESS)
        if record.arm:
            arm = fb.synchronized_feedback.arm_command_feedback
            arm.status = overridden if self._arm is not record else processing
            arm_handle = record.arm_handle
            if record.arm == "gaze":
                arm.arm_gaze_feedback.status = arm_command_pb2.GazeCommand.Feedback.STATUS_IN_PROGRESS
            else:
                done = arm_handle is not None and arm_handle.status is CommandStatus.SUCCEEDED
                arm.named_arm_position_feedback.status = (
                    arm_command_pb2.NamedArmPositionsCommand.Feedback.STATUS_COMPLETE if done else
                    arm_command_pb2.NamedArmPositionsCommand.Feedback.STATUS_IN_PROGRESS)
        return fb

    def robot_state(self) -> robot_state_pb2.RobotState:
        """Power, e-stops, behaviour faults and the kinematic state with its frame tree."""
        state = robot_state_pb2.RobotState()
        state.power_state.motor_power_state = (robot_state_pb2.PowerState.MOTOR_POWER_STATE_ON if self.powered()
                                               else robot_state_pb2.PowerState.MOTOR_POWER_STATE_OFF)
        stopped_by = self.estopped()
        estop = state.estop_states.add(name=stopped_by or "software", type=robot_state_pb2.EStopState.TYPE_SOFTWARE)
        estop.state = (robot_state_pb2.EStopState.STATE_ESTOPPED if stopped_by
                       else robot_state_pb2.EStopState.STATE_NOT_ESTOPPED)
        state.behavior_fault_state.faults.extend(self.behavior_faults)
        state.kinematic_state.acquisition_timestamp.CopyFrom(now_timestamp())
        state.kinematic_state.transforms_snapshot.CopyFrom(self.snapshot())
        return state

    def hand_image(self, quality: int) -> image_pb2.ImageResponse:
        """A JPEG of the simulated hand camera with its intrinsics and its pose in the frame tree.

        The render and the JPEG happen outside the world's lock (only this service uses the hand camera), so a
        slow frame never holds up the robot's steps or the other fakes.
        """
        frame = self.sim.hand_camera.capture()
        response = image_pb2.ImageResponse(source=self.image_source())
        if frame is None:
            response.status = image_pb2.ImageResponse.STATUS_IMAGE_DATA_ERROR
            return response
        ok, jpeg = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, int(quality or 75)])
        shot = response.shot
        shot.acquisition_time.CopyFrom(now_timestamp())
        shot.frame_name_image_sensor = HAND_CAMERA_FRAME
        with self.lock:
            body_t_camera = np.linalg.inv(self.sim.base.odom_pose().matrix()) @ frame.camera_to_world
            shot.transforms_snapshot.CopyFrom(self.snapshot({HAND_CAMERA_FRAME: body_t_camera}))
        shot.image.CopyFrom(image_pb2.Image(cols=frame.image.shape[1], rows=frame.image.shape[0],
                                            data=jpeg.tobytes(), format=image_pb2.Image.FORMAT_JPEG,
                                            pixel_format=image_pb2.Image.PIXEL_FORMAT_RGB_U8))
        response.status = image_pb2.ImageResponse.STATUS_OK
        return response

    def image_source(self) -> image_pb2.ImageSource:
        """The hand camera as the image service lists it: size and pinhole intrinsics."""
        k = self.sim.config.hand_camera.intrinsics(1.0)
        source = image_pb2.ImageSource(name=HAND_CAMERA_SOURCE, cols=k.width, rows=k.height,
                                       image_type=image_pb2.ImageSource.IMAGE_TYPE_VISUAL)
        source.pinhole.intrinsics.focal_length.x, source.pinhole.intrinsics.focal_length.y = k.fx, k.fy
        source.pinhole.intrinsics.principal_point.x, source.pinhole.intrinsics.principal_point.y = k.cx, k.cy
        return source


class _Servicers(directory_service_pb2_grpc.DirectoryServiceServicer, auth_service_pb2_grpc.AuthServiceServicer,
                 robot_id_service_pb2_grpc.RobotIdServiceServicer, time_sync_service_pb2_grpc.TimeSyncServiceServicer,
                 lease_service_pb2_grpc.LeaseServiceServicer, estop_service_pb2_grpc.EstopServiceServicer,
                 power_service_pb2_grpc.PowerServiceServicer,
                 robot_command_service_pb2_grpc.RobotCommandServiceServicer,
                 robot_state_service_pb2_grpc.RobotStateServiceServicer, image_service_pb2_grpc.ImageServiceServicer):
    """Every service's RPCs over one ``FakeSpot``; each checks the user token as the robot does."""

    def __init__(self, robot: FakeSpot) -> None:
        self.robot = robot

    def _authorise(self, context: grpc.ServicerContext) -> None:
        metadata = dict(context.invocation_metadata())
        if not self.robot.token or metadata.get("authorization") != f"Bearer {self.robot.token}":
            context.abort(grpc.StatusCode.UNAUTHENTICATED, "401: a valid user token is required")

    # directory
    def ListServiceEntries(self, request, context):
        self._authorise(context)
        response = directory_pb2.ListServiceEntriesResponse()
        for name, kind, authority in SERVICES:
            response.service_entries.add(name=name, type=kind, authority=authority,
                                         user_token_required=name not in UNAUTHENTICATED_SERVICES)
        return _ok(response, request)

    def GetServiceEntry(self, request, context):
        self._authorise(context)
        response = directory_pb2.GetServiceEntryResponse()
        for name, kind, authority in SERVICES:
            if name == request.service_name:
                response.service_entry.CopyFrom(directory_pb2.ServiceEntry(name=name, type=kind, authority=authority))
                response.status = directory_pb2.GetServiceEntryResponse.STATUS_OK
                return _ok(response, request)
        response.status = directory_pb2.GetServiceEntryResponse.STATUS_NONEXISTENT_SERVICE
        return _ok(response, request)

    # auth and identity
    def GetAuthToken(self, request, context):
        opts = self.robot.options
        response = auth_pb2.GetAuthTokenResponse()
        if request.username == opts.username and request.password == opts.password:
            with self.robot.lock:
                self.robot.token = self.robot.token or secrets.token_hex(16)
            response.status, response.token = auth_pb2.GetAuthTokenResponse.STATUS_OK, self.robot.token
        else:
            response.status = auth_pb2.GetAuthTokenResponse.STATUS_INVALID_LOGIN
        return _ok(response, request)

    def GetRobotId(self, request, context):
        response = robot_id_pb2.RobotIdResponse()
        response.robot_id.CopyFrom(robot_id_pb2.RobotId(serial_number="loopback-0001", species="spot",
                                                        nickname="loopback spot"))
        return _ok(response, request)

    # time sync: the fake shares the client's clock, so its skew is zero
    def TimeSyncUpdate(self, request, context):
        self._authorise(context)
        response = time_sync_pb2.TimeSyncUpdateResponse(clock_identifier="loopback-clock")
        if request.clock_identifier:
            response.state.status = time_sync_pb2.TimeSyncState.STATUS_OK
            response.state.best_estimate.clock_skew.SetInParent()
            response.state.best_estimate.round_trip_time.SetInParent()
        else:
            response.state.status = time_sync_pb2.TimeSyncState.STATUS_MORE_SAMPLES_NEEDED
        populate_response_header(response, request)
        set_timestamp_from_nsec(response.header.response_timestamp, time.time_ns())
        return response

    # lease
    def AcquireLease(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = lease_pb2.AcquireLeaseResponse()
        with robot.lock:
            if request.resource not in ("body", "arm"):
                response.status = lease_pb2.AcquireLeaseResponse.STATUS_INVALID_RESOURCE
                return _ok(response, request)
            client = request.header.client_name
            if robot._lease is not None and robot._lease_owner != client and not robot._lease_revoked:
                response.status = lease_pb2.AcquireLeaseResponse.STATUS_RESOURCE_ALREADY_CLAIMED
                response.lease_owner.client_name = robot._lease_owner
                return _ok(response, request)
            robot._lease_sequence += 1
            robot._lease = lease_pb2.Lease(resource="body", epoch="loopback-epoch", sequence=[robot._lease_sequence],
                                           client_names=[client])
            robot._lease_owner, robot._lease_revoked = client, False
            response.status = lease_pb2.AcquireLeaseResponse.STATUS_OK
            response.lease.CopyFrom(robot._lease)
            response.lease_owner.client_name = client
        return _ok(response, request)

    TakeLease = AcquireLease

    def ReturnLease(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = lease_pb2.ReturnLeaseResponse()
        with robot.lock:
            if robot.lease_result(request.lease).status == lease_pb2.LeaseUseResult.STATUS_OK:
                robot._lease, robot._lease_owner = None, ""
                response.status = lease_pb2.ReturnLeaseResponse.STATUS_OK
            else:
                response.status = lease_pb2.ReturnLeaseResponse.STATUS_NOT_ACTIVE_LEASE
        return _ok(response, request)

    def RetainLease(self, request, context):
        self._authorise(context)
        with self.robot.lock:
            response = lease_pb2.RetainLeaseResponse(lease_use_result=self.robot.lease_result(request.lease))
        return _ok(response, request)

    def ListLeases(self, request, context):
        self._authorise(context)
        response = lease_pb2.ListLeasesResponse()
        with self.robot.lock:
            if self.robot._lease is not None:
                resource = response.resources.add(resource="body")
                resource.lease.CopyFrom(self.robot._lease)
                resource.lease_owner.client_name = self.robot._lease_owner
        return _ok(response, request)

    # e-stop
    def GetEstopConfig(self, request, context):
        self._authorise(context)
        with self.robot.lock:
            response = estop_pb2.GetEstopConfigResponse(active_config=self.robot._estop_config)
        return _ok(response, request)

    def SetEstopConfig(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = estop_pb2.SetEstopConfigResponse()
        with robot.lock:
            if request.target_config_id != robot._estop_config.unique_id:
                response.status = estop_pb2.SetEstopConfigResponse.STATUS_INVALID_ID
            elif robot.powered():
                response.status = estop_pb2.SetEstopConfigResponse.STATUS_MOTORS_ON
            else:
                config = estop_pb2.EstopConfig()
                config.CopyFrom(request.config)
                config.unique_id = f"config-{next(robot._ids)}"
                for endpoint in config.endpoints:
                    endpoint.unique_id = endpoint.unique_id or f"endpoint-{next(robot._ids)}"
                robot._estop_config = config
                robot._estop_levels = {e.unique_id: estop_pb2.ESTOP_LEVEL_CUT for e in config.endpoints}
                robot._apply_estop()
                response.status = estop_pb2.SetEstopConfigResponse.STATUS_SUCCESS
            response.active_config.CopyFrom(robot._estop_config)
        return _ok(response, request)

    def RegisterEstopEndpoint(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = estop_pb2.RegisterEstopEndpointResponse()
        with robot.lock:
            if request.target_config_id != robot._estop_config.unique_id:
                response.status = estop_pb2.RegisterEstopEndpointResponse.STATUS_CONFIG_MISMATCH
                return _ok(response, request)
            slot = next((e for e in robot._estop_config.endpoints if e.role == request.target_endpoint.role), None)
            if slot is None:
                response.status = estop_pb2.RegisterEstopEndpointResponse.STATUS_ENDPOINT_MISMATCH
                return _ok(response, request)
            uid = f"endpoint-{next(robot._ids)}"
            robot._estop_levels.pop(slot.unique_id, None)
            slot.CopyFrom(request.new_endpoint)
            slot.unique_id = uid
            robot._estop_levels[uid] = estop_pb2.ESTOP_LEVEL_CUT
            robot._apply_estop()
            response.new_endpoint.CopyFrom(slot)
            response.status = estop_pb2.RegisterEstopEndpointResponse.STATUS_SUCCESS
        return _ok(response, request)

    def DeregisterEstopEndpoint(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = estop_pb2.DeregisterEstopEndpointResponse()
        with robot.lock:
            if robot.powered():
                response.status = estop_pb2.DeregisterEstopEndpointResponse.STATUS_MOTORS_ON
                return _ok(response, request)
            robot._estop_levels.pop(request.target_endpoint.unique_id, None)
            robot._challenges.pop(request.target_endpoint.unique_id, None)
            response.status = estop_pb2.DeregisterEstopEndpointResponse.STATUS_SUCCESS
        return _ok(response, request)

    def EstopCheckIn(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = estop_pb2.EstopCheckInResponse()
        uid = request.endpoint.unique_id
        with robot.lock:
            if uid not in robot._estop_levels:
                response.status = estop_pb2.EstopCheckInResponse.STATUS_ENDPOINT_UNKNOWN
                return _ok(response, request)
            expected = robot._challenges.get(uid)
            challenge = secrets.randbits(63)
            robot._challenges[uid] = challenge
            response.challenge = challenge
            if expected is not None and request.response != (~expected & 0xFFFFFFFFFFFFFFFF):
                response.status = estop_pb2.EstopCheckInResponse.STATUS_INCORRECT_CHALLENGE_RESPONSE
                return _ok(response, request)
            robot._estop_levels[uid] = request.stop_level
            robot._apply_estop()
            response.status = estop_pb2.EstopCheckInResponse.STATUS_OK
        return _ok(response, request)

    def GetEstopSystemStatus(self, request, context):
        self._authorise(context)
        with self.robot.lock:
            response = estop_pb2.GetEstopSystemStatusResponse()
            response.status.stop_level = (estop_pb2.ESTOP_LEVEL_CUT if self.robot.estopped()
                                          else estop_pb2.ESTOP_LEVEL_NONE)
        return _ok(response, request)

    # power
    def PowerCommand(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = power_pb2.PowerCommandResponse()
        with robot.lock:
            response.lease_use_result.CopyFrom(robot.lease_result(request.lease))
            if response.lease_use_result.status != lease_pb2.LeaseUseResult.STATUS_OK:
                response.status = power_pb2.STATUS_SUCCESS
                return _ok(response, request)
            if request.request == power_pb2.PowerCommandRequest.REQUEST_ON_MOTORS:
                if robot.estopped():
                    response.status = power_pb2.STATUS_ESTOPPED
                elif robot.options.refuse_power or robot.behavior_faults:
                    response.status = power_pb2.STATUS_FAULTED
                else:
                    command_id = next(robot._ids)
                    robot._power[command_id] = robot.sim.base.power_on()
                    response.status, response.power_command_id = power_pb2.STATUS_IN_PROGRESS, command_id
            elif request.request == power_pb2.PowerCommandRequest.REQUEST_OFF_MOTORS:
                robot.sim.base.stop()
                robot.sim.base.lifecycle.go("power_off")
                response.status = power_pb2.STATUS_SUCCESS
            else:
                response.status = power_pb2.INCOMPATIBLE_HARDWARE_ERROR
        return _ok(response, request)

    def PowerCommandFeedback(self, request, context):
        self._authorise(context)
        response = power_pb2.PowerCommandFeedbackResponse()
        with self.robot.lock:
            handle = self.robot._power.get(request.power_command_id)
            if handle is None:
                response.status = power_pb2.STATUS_INTERNAL_ERROR
            elif handle.status is CommandStatus.SUCCEEDED:
                response.status = power_pb2.STATUS_SUCCESS
            elif handle.status.done:
                response.status = power_pb2.STATUS_FAULTED
            else:
                response.status = power_pb2.STATUS_IN_PROGRESS
        return _ok(response, request)

    # robot command
    def RobotCommand(self, request, context):
        self._authorise(context)
        robot = self.robot
        response = robot_command_pb2.RobotCommandResponse()
        with robot.lock:
            recorded = robot_command_pb2.RobotCommand()
            recorded.CopyFrom(request.command)
            robot.commands.append(recorded)
            response.lease_use_result.CopyFrom(robot.lease_result(request.lease))
            if response.lease_use_result.status != lease_pb2.LeaseUseResult.STATUS_OK:
                response.status = robot_command_pb2.RobotCommandResponse.STATUS_OK
                return _ok(response, request)
            if robot.behavior_faults:
                response.status = robot_command_pb2.RobotCommandResponse.STATUS_BEHAVIOR_FAULT
                return _ok(response, request)
            response.status, response.robot_command_id = robot.execute(request.command)
        return _ok(response, request)

    def RobotCommandFeedback(self, request, context):
        self._authorise(context)
        response = robot_command_pb2.RobotCommandFeedbackResponse()
        with self.robot.lock:
            feedback = self.robot.feedback(request.robot_command_id)
        if feedback is None:
            populate_response_header(response, request, header_pb2.CommonError.CODE_INVALID_REQUEST,
                                     f"unknown robot command id {request.robot_command_id}")
            return response
        response.feedback.CopyFrom(feedback)
        return _ok(response, request)

    def ClearBehaviorFault(self, request, context):
        self._authorise(context)
        response = robot_command_pb2.ClearBehaviorFaultResponse()
        with self.robot.lock:
            before = len(self.robot.behavior_faults)
            self.robot.behavior_faults = [f for f in self.robot.behavior_faults
                                          if f.behavior_fault_id != request.behavior_fault_id]
            response.status = (robot_command_pb2.ClearBehaviorFaultResponse.STATUS_CLEARED
                               if len(self.robot.behavior_faults) < before
                               else robot_command_pb2.ClearBehaviorFaultResponse.STATUS_NOT_CLEARED)
        return _ok(response, request)

    # robot state
    def GetRobotState(self, request, context):
        self._authorise(context)
        with self.robot.lock:
            response = robot_state_pb2.RobotStateResponse(robot_state=self.robot.robot_state())
        return _ok(response, request)

    # images
    def ListImageSources(self, request, context):
        self._authorise(context)
        response = image_pb2.ListImageSourcesResponse(image_sources=[self.robot.image_source()])
        return _ok(response, request)

    def GetImage(self, request, context):
        self._authorise(context)
        response = image_pb2.GetImageResponse()
        for wanted in request.image_requests:
            if wanted.image_source_name != HAND_CAMERA_SOURCE:
                response.image_responses.add(status=image_pb2.ImageResponse.STATUS_UNKNOWN_CAMERA)
                continue
            response.image_responses.append(self.robot.hand_image(wanted.quality_percent))
        return _ok(response, request)


def main(argv: list[str] | None = None) -> int:
    """Serve a fake Spot until Ctrl-C, printing its port and the CA to pass as ``--cert``."""
    parser = argparse.ArgumentParser(prog="python -m backends.loopback.spot_robot", description=__doc__.split("\n")[0])
    parser.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default 0: an ephemeral one)")
    parser.add_argument("--time-scale", type=float, default=1.0, help="simulated seconds per wall second")
    parser.add_argument("--refuse-power", action="store_true", help="refuse to power on (a faulted robot)")
    args = parser.parse_args(argv)
    robot = FakeSpot(FakeSpotOptions(time_scale=args.time_scale, refuse_power=args.refuse_power))
    port = robot.start(args.port)
    print(f"fake spot on 127.0.0.1:{port}  CA: {robot.ca_path}  user: {robot.options.username} "
          f"password: {robot.options.password}", flush=True)
    print(f"try: BOSDYN_CLIENT_USERNAME={robot.options.username} BOSDYN_CLIENT_PASSWORD={robot.options.password} "
          f"triage spot-check 127.0.0.1 --port {port} --cert {robot.ca_path}", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        robot.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
