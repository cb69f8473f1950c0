"""The iPhone ARKit stream on loopback: the fake phone (backends/loopback) and the receiver (hardware/arkit).

Frames keep their timestamps, poses and joints through ARKit's conventions and back; a dropped stream is a
fault the health guard reads and a gap the capture window sees, then the receiver dials again; a malformed
header is counted and dropped; a recorded session played back gives the same frames.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("websockets")

from backends.loopback.arkit_sender import ArkitSender, SimPhone  # noqa: E402
from hardware.arkit.clock_sync import OffsetEstimator  # noqa: E402
from hardware.arkit.conventions import (joints_in_camera, point_from_arkit, point_to_arkit, pose_from_arkit,  # noqa: E402
                                        pose_to_arkit)
from hardware.arkit.devices import ArkitBodyTracker, ArkitCamera  # noqa: E402
from hardware.arkit.link import ArkitLink, LinkConfig  # noqa: E402
from hardware.arkit.protocol import ProtocolError, VersionError, encode_message, header_dict, parse_header, split_message  # noqa: E402
from hardware.arkit.recording import SessionRecorder, load_session  # noqa: E402
from hardware.clock import WallClock  # noqa: E402
from hardware.geodesy import GeoOrigin  # noqa: E402
from hardware.geometry import is_proper_rotation  # noqa: E402
from hardware.sim.cameras import CameraModel, SimArkit, SimCamera  # noqa: E402
from hardware.sim.world import Casualty, Site, World  # noqa: E402
from mission.behaviours.health import health_problem  # noqa: E402
from mission.behaviours.windows import CaptureFrames  # noqa: E402
from mission.skill_executor import SkillExecutor  # noqa: E402
from mission.cli import main  # noqa: E402
from mission.commands import arkit_play as arkit_play_command  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PHONE_EPOCH_S = 5000.0


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation about a unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def rigid(r: np.ndarray, t) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, t
    return m


unit = st.tuples(*[st.floats(-1, 1)] * 3).map(np.array).filter(lambda v: np.linalg.norm(v) > 0.1).map(
    lambda v: v / np.linalg.norm(v))
poses = st.builds(lambda a, ang, t: rigid(rotation(a, ang), t), unit, st.floats(-math.pi, math.pi),
                  st.tuples(*[st.floats(-50, 50)] * 3))
points = st.tuples(*[st.floats(-50, 50)] * 3).map(np.array)


# -- the conversion at the boundary ---------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(poses)
def test_the_arkit_to_opencv_conversion_is_a_proper_rotation_and_round_trips(pose):
    converted = pose_from_arkit(pose)
    assert is_proper_rotation(converted[:3, :3], atol=1e-9)
    np.testing.assert_allclose(converted[3], [0, 0, 0, 1])
    np.testing.assert_allclose(pose_to_arkit(converted), pose, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(poses, points)
def test_a_joint_in_world_lands_where_the_converted_camera_sees_it(pose, point):
    """The joint in the camera frame is the world joint seen through the converted pose, and maps back."""
    cam = joints_in_camera({"hips_joint": point}, pose)["hip"]
    opencv_pose = pose_from_arkit(pose)
    np.testing.assert_allclose(opencv_pose[:3, :3] @ cam + opencv_pose[:3, 3], point_from_arkit(point), atol=1e-7)
    np.testing.assert_allclose(point_to_arkit(point_from_arkit(point)), point, atol=1e-12)


def test_a_known_arkit_pose_becomes_the_known_opencv_pose():
    """A phone 1.5 m up, turned 90 degrees left (about ARKit's y): its camera looks along ARKit -x, our +y."""
    arkit = rigid(rotation(np.array([0.0, 1.0, 0.0]), math.pi / 2), [1.0, 1.5, -2.0])
    pose = pose_from_arkit(arkit)
    np.testing.assert_allclose(pose[:3, 3], [2.0, -1.0, 1.5], atol=1e-12)  # forward = -z, left = -x, up = y
    np.testing.assert_allclose(pose[:3, 2], [0.0, 1.0, 0.0], atol=1e-12)   # OpenCV z (optical axis): our left
    np.testing.assert_allclose(pose[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # OpenCV y: down
    # A hip 3 m along the view and 0.5 m below the lens is (0, 0.5, 3) in OpenCV axes (y down).
    hip = joints_in_camera({"hips_joint": np.array([-2.0, 1.0, -2.0]), "head_joint": np.array([-2.0, 1.5, -2.0])},
                           arkit)
    np.testing.assert_allclose(hip["hip"], [0.0, 0.5, 3.0], atol=1e-12)
    np.testing.assert_allclose(hip["face"], [0.0, 0.0, 3.0], atol=1e-12)
    assert "chest" not in hip  # no spine_5_joint sent: left out, never guessed


def test_the_offset_estimate_is_the_least_delayed_frame():
    rng = np.random.default_rng(3)
    est = OffsetEstimator(window=50)
    delays = 0.02 + rng.exponential(0.03, 200)
    delays[100], delays[170] = 0.001, 0.004  # two frames crossed the network almost at once
    for i, d in enumerate(delays):
        est.add(1000.0 + i / 30, 1000.0 + i / 30 - 995.0 + d)  # our clock runs 995 s behind the phone's
    # The newest 50 frames hold the 0.004 s one; the 0.001 s one has left the window (drift is followed).
    assert est.offset == pytest.approx(-995.0 + 0.004, abs=1e-9)
    assert est.to_local(1010.0) == pytest.approx(15.004, abs=1e-9)
    est.add(3.0, 10.0)  # the phone's clock went back: a new ARKit session, a new estimate
    assert est.offset == pytest.approx(7.0)


# -- the wire format --------------------------------------------------------------------------------------------

def good_header(**changes) -> dict:
    h = header_dict(sequence=4, timestamp=12.5, intrinsics=(500.0, 500.0, 320.0, 180.0), image_size=(640, 360),
                    camera_to_world=np.eye(4), tracking="normal", joints_world={"hips_joint": np.array([0, 0, -2.0])})
    for key, value in changes.items():
        target, name = (h["camera"], key[7:]) if key.startswith("camera_") else (h, key)
        target[name] = value
    return h


@pytest.mark.parametrize("header, words", [
    (good_header(version="1"), "version: expected an integer"),
    (good_header(timestamp=None), "timestamp: expected seconds"),
    (good_header(camera_intrinsics=[500, 500, 320]), "camera.intrinsics: expected 4 finite numbers"),
    (good_header(camera_intrinsics=[-5, 500, 320, 180]), "focal lengths must be positive"),
    (good_header(camera_image_size=[640.5, 360]), "camera.image_size"),
    (good_header(camera_transform=[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "not a rigid transform"),
    (good_header(camera_transform=[[1, 0, 0], [0, 1, 0]]), "camera.transform: expected 4 rows"),
    (good_header(tracking="great"), "tracking: expected one of normal, limited, not_available"),
    (good_header(body={"joints": {"hips_joint": [0, "x", 1]}}), "body.joints.hips_joint: expected 3 finite numbers"),
])
def test_a_malformed_header_is_refused_naming_the_field(header, words):
    raw, _ = split_message(encode_message(header, b"\xff\xd8jpeg"))
    with pytest.raises(ProtocolError, match=words.replace("(", r"\(").replace(".", r"\.")):
        parse_header(raw)


def test_framing_errors_and_unknown_versions_say_what_is_wrong():
    with pytest.raises(ProtocolError, match="text message"):
        split_message("hello")
    with pytest.raises(ProtocolError, match="runs past the end"):
        split_message(b"\x00\x00\x01\x00{}")
    with pytest.raises(ProtocolError, match="not JSON"):
        parse_header(b"{oops")
    with pytest.raises(VersionError, match="protocol version 2 is not spoken here"):
        parse_header(split_message(encode_message(good_header(version=2), b""))[0])


# -- the simulated phone on loopback --------------------------------------------------------------------------

class RecordingArkit:
    """The simulated ARKit, keeping each reading the fake phone sent (what the receiver must give back)."""

    def __init__(self, arkit: SimArkit) -> None:
        self.arkit, self.sent = arkit, []

    def read(self):
        reading = self.arkit.read()
        self.sent.append(reading)
        return reading


@pytest.fixture
def phone():
    """A simulated phone 4 m from a casualty, on the wall clock the receiver also reads, on 127.0.0.1."""
    clock = WallClock()
    world = World(site=Site(0, 0, 24, 20), origin=GeoOrigin(39.0, -77.0), casualties=(Casualty("A", 10, 8, tag_id=7),))
    opencv_axes = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # camera looking along +x
    tilt = rotation(np.array([1.0, 0.0, 0.0]), math.radians(8))  # a little pitch down, so the pose is general
    true_pose = rigid(opencv_axes @ tilt, [6.0, 8.0, 1.0])
    odom_pose = rigid(rotation(np.array([0.0, 0.0, 1.0]), 0.05), [0.3, -0.2, 0.0]) @ true_pose
    camera = SimCamera(name="phone", world=world, clock=clock, model=CameraModel(width=160, height=90, fps=15.0),
                       pose=lambda: (true_pose, odom_pose), seed=1)
    arkit = RecordingArkit(SimArkit(world=world, clock=clock, camera=camera, seed=2))
    sim = SimPhone(camera, arkit, phone_epoch_s=PHONE_EPOCH_S)
    sender = ArkitSender(sim.source, on_control=sim.control)
    port = sender.start()
    link = ArkitLink(LinkConfig(f"ws://127.0.0.1:{port}", stale_s=0.3, silence_s=1.0, backoff_initial_s=0.05,
                                backoff_max_s=0.2), clock=clock)
    devices = SimpleNamespace(camera=ArkitCamera(link, name="gimbal_camera", fps=15.0), arkit=ArkitBodyTracker(link),
                              sim_camera=camera, sim_arkit=arkit, sender=sender, link=link, clock=clock,
                              odom_pose=odom_pose)
    yield devices
    link.close()
    sender.stop()


def wait_for(condition, timeout_s: float = 5.0) -> bool:
    """Poll ``condition`` on the wall (the stream runs on it) until true or ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


def test_frames_arrive_with_the_simulators_timestamps_pose_intrinsics_and_joints(phone):
    assert phone.camera.connect() is None and phone.arkit.connect() is None
    assert phone.camera.lifecycle.state == phone.arkit.lifecycle.state == "connected"
    assert wait_for(lambda: phone.link.counts.frames >= 10)
    frames = phone.camera.read_new(consumer="t")  # one read: every frame stamped with the same offset estimate
    assert len(frames) >= 10
    # Poses: the odometry pose the simulator gave, through ARKit's conventions and back (JSON floats are exact).
    for frame in frames:
        np.testing.assert_allclose(frame.camera_to_world, phone.odom_pose, atol=1e-12)
        assert (frame.intrinsics.width, frame.intrinsics.height) == (160, 90)
        assert frame.intrinsics.fx == pytest.approx(phone.sim_camera.model.intrinsics(1.0).fx, abs=1e-12)
    # Timestamps: the phone's clock (5000 s ahead of the simulator's) back on ours, spaced as the camera's 15 Hz,
    # each the simulator's capture time plus the smallest loopback delay seen.
    stamps = np.array([f.stamp for f in frames])
    np.testing.assert_allclose(np.diff(stamps), 1 / 15, atol=1e-6)
    sim_times = np.array([f.header.timestamp - PHONE_EPOCH_S for f in phone.link.frames_after(0)][-len(frames):])
    assert np.all((stamps - sim_times >= 0.0) & (stamps - sim_times < 0.05)), stamps - sim_times
    assert np.all(np.diff([int(f.source.rsplit(":", 1)[1]) for f in frames]) == 1)  # phone sequence numbers
    # The image: the simulator's render, through JPEG at quality 90.
    assert frames[-1].image.shape == (90, 160, 3)
    # Joints: what the simulated ARKit measured, in the camera frame, to within float rounding.
    reading = phone.arkit.read()
    assert set(reading.joints_in_camera) == {"hip", "chest", "face"}
    sent = phone.sim_arkit.sent[-1]
    for name in ("hip", "chest", "face"):
        np.testing.assert_allclose(phone.link.latest().joints_in_camera[name], sent.joints_in_camera[name], atol=1e-9)
    assert 3.5 < reading.hip_in_camera[2] < 4.5  # the casualty is about 4 m along the optical axis


def test_a_dropped_stream_is_a_fault_and_a_gap_in_the_capture_window_then_frames_flow_again(phone):
    ctx = SimpleNamespace(clock=phone.clock, skills={"face": object()}, evidence={}, executor=SkillExecutor(block=False),
                          fault=lambda device, kind, reason: None, fault_cleared=lambda device, kind: None,
                          devices=SimpleNamespace(gimbal_camera=phone.camera,
                                                  named=lambda: {"gimbal_camera": phone.camera, "arkit": phone.arkit}))
    capture = CaptureFrames("Capture face", "face", ("gimbal_camera",), fps=15.0)
    capture.setup(context=ctx)
    assert phone.camera.connect() is None
    capture.initialise()

    def tick_until(condition, timeout_s: float = 5.0) -> bool:
        return wait_for(lambda: capture.update() is not None and condition(), timeout_s)

    assert tick_until(lambda: len(ctx.evidence["face"]) >= 5)
    assert health_problem(ctx) == ""
    before = len(ctx.evidence["face"])
    phone.sender.drop(hold_s=0.6)  # the phone's Wi-Fi goes; it refuses connections for 0.6 s
    assert tick_until(lambda: phone.camera.lifecycle.state == "fault")
    problem = health_problem(ctx)
    assert problem.startswith("gimbal_camera fault: ARKit stream ws://127.0.0.1:") and "closed the stream" in problem
    assert phone.arkit.lifecycle.state == "fault"  # both devices ride the one stream
    assert tick_until(lambda: phone.arkit.read().hip_in_camera is None)  # stale: a dropout, no joints
    assert phone.camera.capture() is None
    during = len(ctx.evidence["face"])
    assert during - before <= 2  # at most the frames already in flight when the phone dropped
    assert tick_until(lambda: phone.camera.lifecycle.state == "connected" and len(ctx.evidence["face"]) >= during + 5)
    assert health_problem(ctx) == "" and phone.arkit.lifecycle.state == "connected"
    assert phone.link.counts.losses >= 1 and phone.link.counts.connections >= 2
    stamps = np.array([f.stamp for f in ctx.evidence["face"]])
    gaps = np.diff(stamps)
    assert gaps.max() >= 0.5  # the window holds the outage as a gap of at least the refused time
    assert np.all(gaps > 0)  # and never a frame twice, or out of order
    assert phone.arkit.read().hip_in_camera is not None


def test_a_malformed_header_is_counted_and_dropped_and_a_wrong_version_faults_with_the_reason(phone):
    assert phone.camera.connect() is None
    assert wait_for(lambda: phone.link.counts.frames >= 3)
    phone.sender.inject(b"\x00\x00\x00\x07{broken" + b"\xff\xd8")
    assert wait_for(lambda: phone.link.counts.malformed == 1)
    assert "header is not JSON" in phone.link.counts.drop_reasons[-1]
    frames = phone.link.counts.frames
    assert wait_for(lambda: phone.link.counts.frames >= frames + 3)  # the stream goes on
    assert phone.camera.lifecycle.state == "connected"
    phone.sender.inject(encode_message(good_header(version=2), b"\xff\xd8"))
    assert wait_for(lambda: phone.camera.lifecycle.state == "fault")
    assert "protocol version 2 is not spoken here" in phone.camera.lifecycle.reason
    assert phone.link.counts.refused_version == 1
    assert wait_for(lambda: phone.camera.lifecycle.state == "connected")  # the phone may have been updated


def test_zoom_requests_reach_the_phone_and_frames_report_the_zoom_applied(phone):
    assert phone.camera.connect() is None
    phone.camera.set_zoom(3.0)
    assert wait_for(lambda: phone.link.latest() is not None and phone.link.latest().header.zoom == 3.0)
    frame = phone.camera.capture()
    assert frame is not None and frame.zoom == 3.0
    assert frame.intrinsics.fx == pytest.approx(phone.sim_camera.model.intrinsics(3.0).fx)


# -- recording and replay ---------------------------------------------------------------------------------------

def arkit_play(*argv: str) -> int:
    """``triage arkit-play ARGV`` through its own parser and handler (``main`` would import every subcommand)."""
    parser = argparse.ArgumentParser(prog="triage")
    arkit_play_command.register(parser.add_subparsers())
    args = parser.parse_args(["arkit-play", *argv])
    return args.handler(args)


def test_a_recorded_session_played_back_gives_the_same_frames(phone, tmp_path, capsys):
    session = tmp_path / "session_01"
    phone.link.set_recorder(SessionRecorder(session))
    assert phone.camera.connect() is None
    assert wait_for(lambda: phone.link.counts.frames >= 12)
    phone.link.set_recorder(None)
    recorded = load_session(session)
    assert len(recorded) >= 10
    exit_code: list[int] = []
    play = threading.Thread(target=lambda: exit_code.append(
        arkit_play(str(session), "--port", "0", "--once")), daemon=True)
    play.start()  # the command as a user runs it, in this process (its banner says the port)
    out: list[str] = []
    assert wait_for(lambda: out.append(capsys.readouterr().out) or " on ws://" in "".join(out), 20.0), out
    printed = "".join(out)
    banner = printed.splitlines()[0]
    assert banner.startswith(f"streaming {session} ({len(recorded)} frames"), banner
    # The player closes the stream after the last frame; a slow back-off keeps us from dialling it again before
    # --once has it stop (a second client would be sent the session again).
    link = ArkitLink(LinkConfig(banner.rsplit(" on ", 1)[1].strip(), backoff_initial_s=2.0), clock=WallClock())
    camera = ArkitCamera(link, fps=15.0)
    got = []
    try:
        assert camera.connect() is None
        assert wait_for(lambda: len(got.__iadd__(camera.read_new(consumer="t")) or got) >= len(recorded), 10.0)
        play.join(timeout=10.0)
        assert exit_code == [0]
        assert f"sent {len(recorded)} frames to 1 client(s)" in printed + capsys.readouterr().out
    finally:
        link.close()
    assert [int(f.source.rsplit(":", 1)[1]) for f in got] == [r.header["sequence"] for r in recorded]
    import cv2
    for frame, rec in zip(got, recorded):
        np.testing.assert_array_equal(frame.image, cv2.imdecode(np.frombuffer(rec.jpeg(), np.uint8), cv2.IMREAD_COLOR))
        np.testing.assert_allclose(frame.camera_to_world, phone.odom_pose, atol=1e-12)
    replayed = [f.header for f in link.frames_after(0)]
    assert [h.joints_world.keys() for h in replayed] == [r.header["body"]["joints"].keys() for r in recorded]
    for header, rec in zip(replayed, recorded):
        assert header.timestamp == rec.timestamp  # the phone's clock, as recorded
        for name, point in rec.header["body"]["joints"].items():
            np.testing.assert_array_equal(header.joints_world[name], point)


def test_arkit_play_refuses_a_directory_that_is_not_a_session(tmp_path, capsys):
    assert arkit_play(str(tmp_path / "nope")) == 2
    assert capsys.readouterr().err.strip() == f"error: {tmp_path / 'nope'}: not a directory"
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "headers.jsonl").write_text('{"arrival": 1, "jpeg": "frames/000001.jpg", "header": {}}\n')
    assert arkit_play(str(tmp_path / "s")) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {tmp_path / 's' / 'headers.jsonl'}:1: header: version: expected an integer"), err


# -- the backend a robot file names ------------------------------------------------------------------------------

def robot_file(tmp_path: Path, port: int) -> str:
    text = (f"name: phone-robot\nmission: {REPO / 'robots' / 'demo_mission.yaml'}\n"
            f"backends:\n  sim: {{world: {REPO / 'scenarios' / 'demo.yaml'}}}\ndevices:\n"
            + "".join(f"  {d}: {{backend: sim}}\n" for d in ("base", "arm", "gimbal", "hand_camera", "speaker"))
            + f"  gimbal_camera: {{backend: arkit, host: 127.0.0.1, port: {port}, stale_s: 0.5, rate_hz: 15}}\n"
            + f"  arkit: {{backend: arkit, host: 127.0.0.1, port: {port}, stale_s: 0.5}}\n")
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    return str(path)


def test_field_dry_run_connects_both_phone_devices_over_one_stream_and_records(phone, tmp_path, capsys):
    path = robot_file(tmp_path, phone.sender.port)
    assert main(["field", path, "--dry-run", "--record", str(tmp_path / "rec")]) == 0
    out = capsys.readouterr().out
    rows = {line.split("│")[1].strip(): line for line in out.splitlines() if line.startswith("│")}
    assert "arkit" in rows["gimbal_camera"] and "connected" in rows["gimbal_camera"]
    assert "connected" in rows["arkit"]
    assert phone.sender.connections == 1  # one connection for both devices
    assert (tmp_path / "rec" / "headers.jsonl").exists()
    assert main(["field", path, "--dry-run", "--record", str(tmp_path / "rec")]) == 2
    assert "already exists: record each session into a new directory" in capsys.readouterr().err


def test_field_dry_run_names_a_phone_that_does_not_answer(tmp_path, capsys):
    sender = ArkitSender(lambda: iter(()))  # a free port, then closed: nothing listens there any more
    port = sender.start()
    sender.stop()
    assert main(["field", robot_file(tmp_path, port), "--dry-run"]) == 1
    out = " ".join(capsys.readouterr().out.split())  # the table wraps the reason over lines
    assert f"ARKit stream ws://127.0.0.1:{port}: cannot connect" in out and "ConnectionRefusedError" in out


def test_the_missions_connect_step_dials_the_phone(phone):
    """The mission's Connect behaviour opens a driver's link (``connect()``), not only its lifecycle."""
    from py_trees.common import Status

    from mission.behaviours.device import Connect

    ctx = SimpleNamespace(clock=phone.clock, devices=SimpleNamespace(all=lambda: [phone.camera, phone.arkit]))
    step = Connect("Connect")
    step.setup(context=ctx)
    assert step.update() is Status.SUCCESS
    assert phone.camera.lifecycle.state == phone.arkit.lifecycle.state == "connected"
    assert phone.link.counts.connections == 1 and wait_for(lambda: phone.link.counts.frames > 0)
