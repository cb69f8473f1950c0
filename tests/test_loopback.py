"""The loopback backend: the demo scenario's world behind the fake Spot, SimpleBGC board and phone, reached only
through the real drivers, reports what the simulator reports; ARKit's world is aligned to odometry; the fake
Spot's record of commands is bounded; a fake that cannot start is one message and exit 2."""

from __future__ import annotations

import functools
import json
import math
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("bosdyn.client")
pytest.importorskip("cryptography")
pytest.importorskip("websockets")
pytest.importorskip("serial")

from backends.loopback import run as loopback_run  # noqa: E402
from backends.loopback.arkit_sender import ArkitSender, SimPhone  # noqa: E402
from backends.loopback.simplebgc_board import SimpleBgcBoard  # noqa: E402
from backends.loopback.spot_robot import FakeSpot, FakeSpotOptions  # noqa: E402
from backends.sim.scenario import load_scenario  # noqa: E402
from bosdyn.client.robot_command import NotPoweredOnError, RobotCommandBuilder  # noqa: E402
from hardware.arkit.alignment import WorldAlignment, level, transform_from_config  # noqa: E402
from hardware.arkit.devices import ArkitCamera  # noqa: E402
from hardware.arkit.link import ArkitLink, LinkConfig  # noqa: E402
from hardware.clock import SimClock, WallClock  # noqa: E402
from hardware.command import CommandHandle, CommandStatus  # noqa: E402
from hardware.geodesy import GeoOrigin  # noqa: E402
from hardware.geometry import rot_z  # noqa: E402
from hardware.sim.actuators import GimbalLimits, SimGimbal  # noqa: E402
from hardware.sim.cameras import CameraModel, SimArkit, SimCamera  # noqa: E402
from hardware.sim.world import Casualty, Site, World  # noqa: E402
from hardware.simplebgc import commands as cmd  # noqa: E402
from hardware.simplebgc.device import SimpleBgcConfig, SimpleBgcGimbal  # noqa: E402
from hardware.geometry import SE2  # noqa: E402
from hardware.spot.base import SpotBase  # noqa: E402
from hardware.spot.connection import SpotConfig  # noqa: E402
from hardware.spot.robot import SpotRobot  # noqa: E402
from mission.backends import BackendError  # noqa: E402
from mission.cli import main  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.yaml"
ORIGIN = GeoOrigin(39.0002, -77.0004)  # scenarios/demo.yaml
WAIT_S = 10.0


def wait_for(condition, timeout_s: float = WAIT_S) -> bool:
    """Poll ``condition`` on the wall clock (the fakes and drivers run on it) until true or ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rigid(r: np.ndarray, t) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, t
    return m


# -- the acceptance line: triage run --backend loopback -----------------------------------------------------------

def test_the_loopback_run_reports_the_demo_casualty_as_the_simulator_does(demo_run, tmp_path, capsys):
    """Same report fields as ``triage run`` on the simulator, the location within 0.5 m; the sim reference is
    the session's headless demo run (conftest.py), made before this one, so the wall-clock loopback run has the
    machine's cores to itself."""
    sim, loop = demo_run.report, tmp_path / "loopback.json"
    journal = tmp_path / "loopback.jsonl"
    code = main(["run", str(DEMO), "--backend", "loopback", "--headless", "--time-scale", "8", "--report", str(loop),
                 "--journal", str(journal)])
    assert code == 0, capsys.readouterr().err
    [a], [b] = (json.loads(p.read_text())["reports"] for p in (sim, loop))
    assert a["casualty_id"] == b["casualty_id"] == 12
    assert set(a) == set(b), (sorted(a), sorted(b), json.loads(loop.read_text())["casualties"])
    (xa, ya), (xb, yb) = (ORIGIN.to_local(r["location"]["latitude"], r["location"]["longitude"]) for r in (a, b))
    assert math.hypot(xa - xb, ya - yb) <= 0.5
    stats = [json.loads(line) for line in journal.read_text().splitlines() if '"tick_stats"' in line]
    assert stats and stats[0]["time_scale"] == 8.0  # ticked on the wall clock, twice the default pace


# -- ARKit's world in odometry ----------------------------------------------------------------------------------

level_transforms = st.builds(lambda yaw, x, y, z: rigid(rot_z(yaw), [x, y, z]), st.floats(-math.pi, math.pi),
                             *[st.floats(-30, 30)] * 3)
camera_poses = st.builds(lambda yaw, tilt, x, y: rigid(rot_z(yaw) @ rot_x(tilt), [x, y, 1.2]),
                         st.floats(-math.pi, math.pi), st.floats(-1.2, 1.2), *[st.floats(-20, 20)] * 2)


@settings(max_examples=80, deadline=None)
@given(level_transforms, st.lists(camera_poses, min_size=2, max_size=6))
def test_the_first_tracked_frame_aligns_every_later_pose(odom_from_world, poses_odom):
    """Poses in ARKit's world (odometry moved by an unknown heading and offset) come back in odometry once the
    first normally tracked frame is matched with the robot's belief; later frames need no belief at all."""
    world_from_odom = np.linalg.inv(odom_from_world)
    believed = {"pose": None}
    alignment = WorldAlignment(expected=lambda: believed["pose"])
    believed["pose"] = poses_odom[0]
    limited = alignment.to_odom(world_from_odom @ poses_odom[1], tracking="limited")
    np.testing.assert_allclose(limited, poses_odom[0], atol=1e-9)  # no estimate from a limited frame: the belief
    assert alignment.odom_from_world is None
    first = alignment.to_odom(world_from_odom @ poses_odom[0])
    np.testing.assert_allclose(first, poses_odom[0], atol=1e-9)
    np.testing.assert_allclose(alignment.odom_from_world, odom_from_world, atol=1e-9)
    believed["pose"] = np.full((4, 4), np.nan)  # the belief is not read again
    for pose in poses_odom[1:]:
        np.testing.assert_allclose(alignment.to_odom(world_from_odom @ pose), pose, atol=1e-9)


def test_a_configured_transform_places_arkit_world_in_odometry():
    """ARKit's origin surveyed at (2, -1, 0.5) in odometry, its x axis 30 degrees left of odometry's."""
    alignment = WorldAlignment(fixed=transform_from_config(2.0, -1.0, 0.5, 30.0))
    phone_at_origin_facing_x = rigid(rot_z(0.0), [1.0, 0.0, 0.0])  # 1 m along ARKit's x
    pose = alignment.to_odom(phone_at_origin_facing_x)
    np.testing.assert_allclose(pose[:3, 3], [2.0 + math.cos(math.radians(30)), -1.0 + math.sin(math.radians(30)), 0.5],
                               atol=1e-12)
    alignment.reset()  # a new session keeps a configured transform
    np.testing.assert_allclose(alignment.to_odom(phone_at_origin_facing_x), pose, atol=1e-12)
    with pytest.raises(ValueError, match="4x4"):
        WorldAlignment(fixed=np.eye(3))


def test_level_keeps_only_the_heading():
    tilted = rigid(rot_z(0.7) @ rot_x(0.05), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(level(tilted)[:3, :3], rot_z(0.7), atol=2e-3)
    np.testing.assert_allclose(level(tilted)[:3, 3], [1.0, 2.0, 3.0])


@pytest.fixture
def offset_phone():
    """A fake phone whose ARKit world is odometry turned 50 degrees and moved (4, -3, 0.2) m, on 127.0.0.1."""
    clock = WallClock()
    world = World(site=Site(0, 0, 24, 20), origin=GeoOrigin(39.0, -77.0), casualties=(Casualty("A", 10, 8, tag_id=7),))
    opencv_axes = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # camera looking along +x
    odom_pose = rigid(opencv_axes @ rot_x(math.radians(8)), [6.0, 8.0, 1.0])
    camera = SimCamera(name="phone", world=world, clock=clock, model=CameraModel(width=160, height=90, fps=15.0),
                       pose=lambda: (odom_pose, odom_pose), seed=1)
    world_from_odom = np.linalg.inv(rigid(rot_z(math.radians(50)), [4.0, -3.0, 0.2]))
    phone = SimPhone(camera, SimArkit(world=world, clock=clock, camera=camera, seed=2), world_from_odom=world_from_odom)
    sender = ArkitSender(phone.source)
    port = sender.start()
    yield clock, f"ws://127.0.0.1:{port}", odom_pose
    sender.stop()


def test_the_phone_pose_arrives_in_odometry_through_the_alignment(offset_phone):
    clock, url, odom_pose = offset_phone
    config = LinkConfig(url, stale_s=0.5, silence_s=2.0)
    aligned = ArkitLink(config, clock=clock, alignment=WorldAlignment(expected=lambda: odom_pose))
    raw = ArkitLink(config, clock=clock)
    try:
        cameras = [ArkitCamera(link) for link in (aligned, raw)]
        assert all(camera.connect() is None for camera in cameras)
        assert wait_for(lambda: aligned.counts.frames >= 5 and raw.counts.frames >= 5)
        for frame in cameras[0].read_new():
            np.testing.assert_allclose(frame.camera_to_world, odom_pose, atol=1e-9)
        unaligned = cameras[1].read_new()[-1].camera_to_world  # ARKit's own world is 5 m and 50 degrees off
        assert np.linalg.norm(unaligned[:3, 3] - odom_pose[:3, 3]) > 1.0
    finally:
        aligned.close()
        raw.close()


class StubLink:
    """Frames 1/15 s apart by the phone's clock, and an offset estimate the test lowers between two reads."""

    def __init__(self) -> None:
        self.offset, self.frames, self.clock = 100.0, [], SimClock()

    def attach(self, lifecycle) -> None:
        pass

    def send_control(self, message: dict) -> None:
        pass

    def add(self, n: int, zoom: float = 1.0) -> None:
        from types import SimpleNamespace
        header = SimpleNamespace(fx=100.0, fy=100.0, cx=8.0, cy=8.0, width=16, height=16, zoom=zoom, sequence=0)
        for _ in range(n):
            i = len(self.frames)
            self.frames.append(SimpleNamespace(index=i, phone_s=i / 15, header=header, image=np.zeros((16, 16, 3)),
                                               camera_to_world=np.eye(4)))

    def frames_after(self, index: int) -> list:
        return [f for f in self.frames if f.index >= index]

    @property
    def next_index(self) -> int:
        return len(self.frames)

    def stamp(self, frame) -> float:
        return frame.phone_s + self.offset


def test_a_lowered_clock_offset_never_stamps_a_frame_before_one_already_read():
    link = StubLink()
    camera = ArkitCamera(link)
    link.add(10)
    first = camera.read_new(consumer="face")
    link.add(10)
    link.offset -= 0.21  # a less delayed frame arrived: every stamp from now on is 0.21 s earlier
    second = camera.read_new(consumer="face")
    stamps = [f.stamp for f in first + second]
    assert np.all(np.diff(stamps) > 0)
    assert len(second) == 10 - 3 and camera.out_of_order == 3  # the three now stamped before 100.6 s
    assert len(camera.read_new(consumer="tags")) == 20  # another consumer has its own history


def test_frames_the_phone_took_before_applying_a_zoom_request_are_not_the_new_view():
    link = StubLink()
    camera = ArkitCamera(link)
    link.add(3)
    assert len(camera.read_new(consumer="face")) == 3
    camera.set_zoom(3.0)
    link.add(4, zoom=1.0)  # still the wide view: the request is on its way
    link.add(5, zoom=3.0)
    link.add(2, zoom=1.0)  # once applied, frames pass whatever zoom they report
    frames = camera.read_new(consumer="face")
    assert [f.zoom for f in frames] == [3.0] * 5 + [1.0] * 2 and camera.stale_zoom == 4


# -- the fakes --------------------------------------------------------------------------------------------------

def test_the_fake_spot_keeps_only_its_newest_commands():
    fake = FakeSpot(FakeSpotOptions(time_scale=4.0), commands_kept=5)
    port = fake.start()
    robot = SpotRobot(SpotConfig("127.0.0.1", port, str(fake.ca_path), "user", "password", lease_check_s=0.2,
                                 state_period_s=0.1, camera_fps=0.0), WallClock())
    try:
        assert robot.connect() is None
        handle = CommandHandle("velocities")

        def twelve_velocities() -> None:
            for i in range(12):
                try:
                    robot.send(RobotCommandBuilder.synchro_velocity_command(0.01 * i, 0.0, 0.0))
                except NotPoweredOnError:  # not powered: the fake records each command, then refuses it
                    pass
            handle.succeed()
        robot.submit(handle, twelve_velocities)
        assert wait_for(lambda: handle.status.done) and handle.status is CommandStatus.SUCCEEDED, handle.reason
        kept = [c.synchronized_command.mobility_command.se2_velocity_request.velocity.linear.x for c in fake.commands]
        assert kept == pytest.approx([0.07, 0.08, 0.09, 0.10, 0.11])
    finally:
        robot.close()
        fake.stop()


def test_a_walk_sent_right_after_a_cancelled_one_is_not_stopped_by_it():
    """The driver's monitor notices a cancelled walk up to a period late; the stop it sends then must not override
    a walk the mission started meanwhile (the loopback run's approach after an exploration walk)."""
    fake = FakeSpot(FakeSpotOptions(time_scale=4.0))
    port = fake.start()
    robot = SpotRobot(SpotConfig("127.0.0.1", port, str(fake.ca_path), "user", "password", lease_check_s=0.2,
                                 state_period_s=0.05, camera_fps=0.0), WallClock())
    base = SpotBase(robot)
    try:
        assert base.connect() is None
        for step in (base.power_on, base.stand):
            handle = step()
            assert wait_for(lambda: handle.status.done) and handle.status is CommandStatus.SUCCEEDED, handle.reason
        first = base.move_relative(SE2(3.0, 0.0, 0.0))
        assert wait_for(lambda: "command_id" in first.feedback)  # on its way
        gate, blocker = threading.Event(), CommandHandle("hold the I/O thread")
        robot.submit(blocker, lambda: gate.wait(WAIT_S))
        first.cancel()
        second = base.move_relative(SE2(0.5, 0.0, 0.0))  # queued behind the blocker
        assert wait_for(lambda: robot.mobility is None)  # the monitor saw the cancel: its stop is queued after
        gate.set()
        assert wait_for(lambda: second.status.done) and second.status is CommandStatus.SUCCEEDED, second.reason
    finally:
        robot.close()
        fake.stop()


def test_the_board_drives_the_simulated_gimbal_and_reports_where_it_went():
    """Rates sent by the real driver over the pty move the simulated gimbal; its stabilisation (a base turn the
    gimbal holds heading against) shows in the angles the driver reads back."""
    clock = SimClock()
    gimbal = SimGimbal(clock=clock, limits=GimbalLimits())
    board = SimpleBgcBoard(clock=clock, joints=gimbal).start()
    driver = SimpleBgcGimbal(SimpleBgcConfig(port=board.path, board_timeout_s=0.5, command_hold_s=0.5,
                                             silence_timeout_s=5.0), clock=clock)
    try:
        assert driver.connect() is None
        for _ in range(20):  # 1 s of mission time at 20 Hz, yaw left at 0.2 rad/s
            sent = board.received.get(cmd.CMD_CONTROL, 0)
            driver.command_rates(0.0, 0.0, 0.2)
            assert wait_for(lambda: board.received.get(cmd.CMD_CONTROL, 0) > sent)
            cycles = board.cycles
            assert wait_for(lambda: board.cycles > cycles)  # the frame was handled: the motors have the rate
            clock.advance(0.05)
            gimbal.step(0.05)
        assert gimbal.joint_angles().yaw == pytest.approx(0.2, abs=0.02)
        gimbal.stabilise_yaw(-0.5)  # the base turned 0.5 rad left: the joint turns back to hold heading
        target = gimbal.joint_angles().yaw
        assert wait_for(lambda: abs(driver.joint_angles().yaw - target) < 0.003), (driver.joint_angles(), target)
    finally:
        driver.close()
        board.close()


# -- bad input --------------------------------------------------------------------------------------------------

def test_a_fake_spot_on_a_busy_port_is_one_message_and_exit_2(tmp_path, monkeypatch, capsys):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:
        with pytest.raises(BackendError, match=f"fake Spot cannot start: fake spot cannot listen on 127.0.0.1:{port}"):
            loopback_run.start(load_scenario(str(DEMO)), spot_port=port)
        monkeypatch.setattr(loopback_run, "start", functools.partial(loopback_run.start, spot_port=port))
        report = tmp_path / "out.json"
        assert main(["run", str(DEMO), "--backend", "loopback", "--headless", "--report", str(report)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"error: loopback: the fake Spot cannot start: fake spot cannot listen on 127.0.0.1:{port}: "
                       "Failed to bind to address 127.0.0.1:" + str(port)], err
        assert not report.exists()  # refused before any output file was opened
    finally:
        busy.close()


@pytest.mark.parametrize("args, words", [
    (["--backend", "loopback", "--time-scale", "0"], "error: --time-scale must be positive, got 0"),
    (["--time-scale", "3"], "error: --time-scale: the sim backend runs as fast as the machine allows"),
])
def test_a_bad_time_scale_is_one_message_and_exit_2(args, words, capsys):
    assert main(["run", str(DEMO), "--headless", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(words), err
