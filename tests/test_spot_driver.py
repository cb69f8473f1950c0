"""The Spot driver through the real bosdyn-client against the fake Spot on loopback (gRPC over TLS).

Walks are read back from robot state, gaze and walk must arrive in one synchronised command, and a revoked
lease, an e-stop and a behaviour fault each move the lifecycle with the reason the operator reads, which the
mission's health guard turns into a pause.
"""

from __future__ import annotations

import math
import time
import types

import numpy as np
import py_trees
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("bosdyn.client")
pytest.importorskip("cryptography")

from backends.loopback.spot_robot import FakeSpot, FakeSpotOptions, _se3  # noqa: E402
from bosdyn.client.math_helpers import SE3Pose  # noqa: E402
from mission.backends import load_backend  # noqa: E402
from hardware.geometry import look_rotation  # noqa: E402
from hardware.clock import SimClock, WallClock  # noqa: E402
from hardware.command import CommandStatus  # noqa: E402
from hardware.devices import Devices  # noqa: E402
from hardware.geometry import SE2  # noqa: E402
from hardware.sim.robot import HAND_CAMERA_BODY, RobotConfig, SimRobot  # noqa: E402
from hardware.spot.arm import SpotArm  # noqa: E402
from hardware.spot.base import SpotBase  # noqa: E402
from hardware.spot.camera import SpotHandCamera  # noqa: E402
from hardware.spot.connection import SpotConfig  # noqa: E402
from hardware.spot.robot import SpotRobot  # noqa: E402
from mission.behaviours.health import HealthGuard, health_problem  # noqa: E402

WAIT_S = 10.0


@pytest.fixture(scope="module")
def fake():
    robot = FakeSpot(FakeSpotOptions(time_scale=4.0))
    robot.start()
    yield robot
    robot.stop()


@pytest.fixture
def spot(fake):
    """A connected, standing Spot driver over the module's fake; the fake is reset afterwards."""
    fake.reset()
    robot = SpotRobot(SpotConfig("127.0.0.1", fake.port, str(fake.ca_path), "user", "password",
                                 lease_check_s=0.1, state_period_s=0.05, camera_fps=0.0), WallClock())
    base, arm, camera = SpotBase(robot), SpotArm(robot), SpotHandCamera(robot)
    for device in (base, arm, camera):
        assert device.connect() is None
    assert wait_for(base.power_on()) is CommandStatus.SUCCEEDED
    assert wait_for(base.stand()) is CommandStatus.SUCCEEDED
    yield types.SimpleNamespace(robot=robot, base=base, arm=arm, camera=camera, fake=fake)
    robot.close()
    fake.reset()


def wait_for(handle_or_test, timeout_s: float = WAIT_S):
    """Wait (wall clock: the driver's threads talk to the fake in real time) for a handle or a condition."""
    end = time.monotonic() + timeout_s
    test = handle_or_test if callable(handle_or_test) else (lambda: handle_or_test.status.done)
    while not test():
        if time.monotonic() > end:
            break
        time.sleep(0.02)
    return handle_or_test.status if not callable(handle_or_test) else test()


def guarded(spot):
    """A HealthGuard over the driver's devices (the rest of the robot simulated) and a child that counts ticks."""
    clock = SimClock()
    sim = SimRobot(world=spot.fake.options.world, clock=clock, config=RobotConfig(), seed=1)
    for device in (sim.gimbal, sim.gimbal_camera, sim.arkit, sim.speaker):
        device.lifecycle.go("connect")
    devices = Devices(base=spot.base, arm=spot.arm, gimbal=sim.gimbal, gimbal_camera=sim.gimbal_camera,
                      hand_camera=spot.camera, arkit=sim.arkit, speaker=sim.speaker)
    ctx = types.SimpleNamespace(devices=devices, clock=clock, paused="", journal=lambda event: None,
                                fault=lambda device, kind, reason: None, fault_cleared=lambda device, kind: None)
    child = py_trees.behaviours.Running(name="mission")
    guard = HealthGuard("guard", child)
    guard.setup(context=ctx)
    return guard, ctx, child


def test_a_relative_walk_is_read_back_from_robot_state_in_the_body_frame(spot):
    start = spot.base.odom_pose()
    assert (start.x, start.y, start.yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    first = spot.base.move_relative(SE2(1.0, 0.5, 0.6))
    assert wait_for(first) is CommandStatus.SUCCEEDED, first.reason
    wait_for(lambda: abs(spot.base.odom_pose().yaw - 0.6) < 1e-3)
    pose = spot.base.odom_pose()
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.0, 0.5, 0.6), abs=0.015)
    # The second move is in the body frame of the turned robot: 1 m forward is (cos 0.6, sin 0.6) in odom.
    second = spot.base.move_relative(SE2(1.0, 0.0, 0.0))
    assert wait_for(second) is CommandStatus.SUCCEEDED, second.reason
    wait_for(lambda: spot.base.odom_pose().x > pose.x + 0.8)
    expected = pose.compose(SE2(1.0, 0.0, 0.0))
    pose, truth = spot.base.odom_pose(), spot.fake.odom_pose()
    assert (pose.x, pose.y) == pytest.approx((expected.x, expected.y), abs=0.02)
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((truth.x, truth.y, truth.yaw), abs=0.02)
    assert second.feedback["odom"][0] == pytest.approx(pose.x, abs=0.02)


def test_gaze_and_walk_arrive_in_one_synchronised_command(spot):
    start = spot.base.odom_pose()
    target = np.array([2.0, 1.0, 0.0])
    gaze = spot.arm.gaze_at(target)
    assert wait_for(lambda: "command_id" in gaze.feedback)
    walk = spot.base.move_relative(SE2(0.5, 0.0, 0.0))
    expected = start.compose(SE2(0.5, 0.0, 0.0))
    assert wait_for(walk) is CommandStatus.SUCCEEDED, walk.reason
    last = spot.fake.commands[-1].synchronized_command
    assert last.HasField("mobility_command") and last.HasField("arm_command")
    goal = last.mobility_command.se2_trajectory_request.trajectory.points[-1].pose
    assert (goal.position.x, goal.position.y) == pytest.approx((expected.x, expected.y), abs=0.02)
    point = last.arm_command.arm_gaze_command.target_trajectory_in_frame1.points[-1].point
    assert (point.x, point.y, point.z) == pytest.approx(tuple(target))
    assert gaze.status is CommandStatus.RUNNING
    # A gaze asked for during a walk goes out with that walk, its goal unchanged.
    start = spot.base.odom_pose()
    long_walk = spot.base.move_relative(SE2(2.0, 0.0, 0.0), max_speed_mps=0.5)
    expected = start.compose(SE2(2.0, 0.0, 0.0))
    assert wait_for(lambda: math.dist(spot.fake.odom_pose().to_world(0, 0), start.to_world(0, 0)) > 0.2)
    spot.arm.gaze_at(np.array([3.0, -1.0, 0.5]))
    assert wait_for(lambda: spot.fake.commands[-1].synchronized_command.arm_command.HasField("arm_gaze_command")
                    and spot.fake.commands[-1].synchronized_command.arm_command.arm_gaze_command
                    .target_trajectory_in_frame1.points[-1].point.x == 3.0)
    both = spot.fake.commands[-1].synchronized_command
    goal = both.mobility_command.se2_trajectory_request.trajectory.points[-1].pose
    assert (goal.position.x, goal.position.y) == pytest.approx((expected.x, expected.y), abs=0.03)
    assert wait_for(long_walk) is CommandStatus.SUCCEEDED, long_walk.reason


def test_a_lease_revoked_mid_walk_faults_base_and_arm_with_the_reason_and_the_guard_pauses(spot):
    guard, ctx, child = guarded(spot)
    guard.tick_once()
    assert ctx.paused == "" and child.status is py_trees.common.Status.RUNNING
    start = spot.fake.odom_pose()
    walk = spot.base.move_relative(SE2(5.0, 0.0, 0.0), max_speed_mps=0.5)
    assert wait_for(lambda: spot.fake.odom_pose().relative_to(start).x > 0.3)
    spot.fake.revoke_lease("tablet")
    assert wait_for(lambda: spot.base.lifecycle.state == "fault")
    assert "lease revoked" in spot.base.lifecycle.reason
    assert wait_for(lambda: spot.arm.lifecycle.state == "fault")  # faulted right after the base, on the lease thread
    assert wait_for(walk) is CommandStatus.FAILED  # overridden by the new owner, or failed by the fault
    guard.tick_once()
    assert ctx.paused.startswith("base fault: lease revoked")
    assert health_problem(ctx) == ctx.paused
    assert spot.fake.odom_pose().relative_to(start).x < 4.0  # the body stopped short of the walk's goal


def test_an_estop_moves_the_lifecycle_the_guard_pauses_and_recovers_after_release(spot):
    guard, ctx, child = guarded(spot)
    start = spot.fake.odom_pose()
    walk = spot.base.move_relative(SE2(5.0, 0.0, 0.0), max_speed_mps=0.5)
    assert wait_for(lambda: spot.fake.odom_pose().relative_to(start).x > 0.3)
    spot.fake.press_estop("operator e-stop")
    assert wait_for(lambda: spot.base.lifecycle.state == "estopped")
    assert spot.base.lifecycle.reason == "e-stop pressed (operator e-stop, software)"
    assert spot.arm.lifecycle.state == "estopped"
    assert wait_for(walk) is CommandStatus.FAILED
    guard.tick_once()
    assert ctx.paused == "base estopped: e-stop pressed (operator e-stop, software)"
    spot.fake.release_estop()
    assert wait_for(lambda: spot.base.lifecycle.state == "connected")

    def recovered() -> bool:  # the guard powers the base on and stands it up, then resumes the mission
        guard.tick_once()
        return ctx.paused == ""
    assert wait_for(recovered)
    assert spot.base.lifecycle.state == "standing"


def test_a_behaviour_fault_faults_the_base_with_its_cause(spot):
    spot.fake.add_behavior_fault()
    assert wait_for(lambda: spot.base.lifecycle.state == "fault")
    assert spot.base.lifecycle.reason == "behaviour fault: fall"


def test_hand_camera_frames_carry_intrinsics_and_the_pose_from_the_frame_tree(spot):
    start = spot.base.odom_pose()
    target = np.array([*start.to_world(1.5, 1.0), 0.0])
    gaze = spot.arm.gaze_at(target)
    assert wait_for(lambda: "command_id" in gaze.feedback), gaze
    time.sleep(0.5)  # the simulated arm slews at 90 deg/s (x4): settled well within this
    frame = spot.camera.grab()
    model = spot.fake.sim.config.hand_camera
    assert frame.image.shape == (model.height, model.width, 3)
    fx = model.width / 2.0 / math.tan(math.radians(model.horizontal_fov_deg) / 2.0)
    assert frame.intrinsics.fx == pytest.approx(fx, rel=1e-6)
    assert (frame.intrinsics.cx, frame.intrinsics.cy) == pytest.approx((model.width / 2, model.height / 2))
    pose = spot.base.odom_pose()
    mount = pose.to_world(HAND_CAMERA_BODY[0], HAND_CAMERA_BODY[1])
    assert frame.camera_to_world[:3, 3] == pytest.approx([*mount, HAND_CAMERA_BODY[2]], abs=1e-3)
    axis = frame.camera_to_world[:3, 2]
    to_target = target - frame.camera_to_world[:3, 3]
    angle = math.degrees(math.acos(min(1.0, float(axis @ to_target / np.linalg.norm(to_target)))))
    assert angle < 2.0
    assert spot.camera.capture() is frame and spot.camera.read_new(consumer="t") == [frame]


angles = st.floats(-math.pi, math.pi, allow_nan=False)
coords = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(yaw=angles, x=coords, y=coords, z=coords, dx=st.floats(-1, 1), dy=st.floats(-1, 1), dz=st.floats(-1, 1))
def test_the_fake_writes_any_pose_into_the_frame_tree_as_the_sdk_reads_it(yaw, x, y, z, dx, dy, dz):
    """The fake's rotation-matrix-to-quaternion conversion, read back by the SDK's SE3Pose, within 1e-9."""
    direction = np.array([dx, dy, dz])
    rotation = look_rotation(direction) if np.linalg.norm(direction) > 1e-3 else np.eye(3)
    m = np.eye(4)
    m[:3, :3] = SE2(0, 0, yaw).matrix()[:3, :3] @ rotation
    m[:3, 3] = (x, y, z)
    back = SE3Pose.from_proto(_se3(m)).to_matrix()
    assert np.allclose(back, m, atol=1e-9)


def test_the_spot_backend_builds_devices_that_connect_over_one_robot(fake):
    fake.reset()
    backend = load_backend("spot").open_backend({"host": "127.0.0.1", "port": fake.port, "cert": str(fake.ca_path)},
                                                 WallClock())
    try:
        base, arm = backend.device("base", {}), backend.device("arm", {})
        camera = backend.device("hand_camera", {"fps_hz": 0})
        assert base.robot is arm.robot is camera.robot
        import os
        os.environ.setdefault("BOSDYN_CLIENT_USERNAME", "user")
        os.environ.setdefault("BOSDYN_CLIENT_PASSWORD", "password")
        assert [d.connect() for d in (base, arm, camera)] == [None, None, None]
        assert [d.lifecycle.state for d in (base, arm, camera)] == ["connected"] * 3
    finally:
        backend.close()
    assert base.lifecycle.state == "disconnected"
    with pytest.raises(ValueError, match="backends.spot.host"):
        load_backend("spot").open_backend({}, WallClock())


def test_lost_comms_faults_every_spot_device_with_the_reason():
    robot = FakeSpot(FakeSpotOptions(time_scale=4.0))
    robot.start()
    driver = SpotRobot(SpotConfig("127.0.0.1", robot.port, str(robot.ca_path), "user", "password",
                                  rpc_timeout_s=2.0, state_period_s=0.05, comms_timeout_s=0.3, camera_fps=0.0),
                       WallClock())
    base, camera = SpotBase(driver), SpotHandCamera(driver)
    try:
        assert base.connect() is None and camera.connect() is None  # the RPC timeout leaves room for a busy machine
        robot.stop()
        # the monitor thread faults the devices one after another: wait for each, not only the first
        assert wait_for(lambda: base.lifecycle.state == "fault" and camera.lifecycle.state == "fault")
        assert base.lifecycle.reason.startswith("lost comms with spot at 127.0.0.1:")
        assert camera.lifecycle.reason == base.lifecycle.reason
    finally:
        driver.close()


def test_a_held_velocity_moves_the_body_with_the_gaze_and_stops_when_cancelled(spot):
    start = spot.fake.odom_pose()
    gaze = spot.arm.gaze_at(np.array([*start.to_world(3.0, 0.0), 0.0]))
    assert wait_for(lambda: "command_id" in gaze.feedback)
    held = spot.base.set_velocity(0.4, 0.0, 0.0)
    assert wait_for(lambda: spot.fake.odom_pose().relative_to(start).x > 0.5)
    assert held.status is CommandStatus.RUNNING
    renewals = [c.synchronized_command for c in spot.fake.commands
                if c.synchronized_command.mobility_command.HasField("se2_velocity_request")]
    assert len(renewals) >= 2  # renewed before each lapse, every one with the gaze
    assert all(c.arm_command.HasField("arm_gaze_command") for c in renewals)
    held.cancel()
    wait_for(lambda: spot.fake.commands[-1].synchronized_command.mobility_command.HasField("stand_request"))
    time.sleep(0.2)
    stopped = spot.fake.odom_pose()
    time.sleep(0.3)
    assert spot.fake.odom_pose().relative_to(stopped).x == pytest.approx(0.0, abs=1e-3)
    # The stop went out with the gaze, so the gaze is still held, not overridden by its own stop.
    assert gaze.status is CommandStatus.RUNNING, gaze.reason
