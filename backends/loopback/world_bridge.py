"""One simulated world behind the three fakes: a Spot on gRPC, a SimpleBGC board on a pty, a phone on a WebSocket.

The scenario's ``SimRobot`` is the only truth. The fake Spot steps it on the shared (scaled wall) clock and
serves its base, arm and hand camera; the SimpleBGC board drives its gimbal's joints with the rates it is sent
and reports the angles they reach; the phone streams its gimbal camera and body tracking in ARKit's
conventions, from an ARKit world that begins where the phone's session started (not odometry). ``lock`` is
the world's one lock: the fake Spot holds it while it steps, and whoever else moves the world takes it too.
"""

from __future__ import annotations

import secrets
import threading
from dataclasses import dataclass
from typing import Any, Callable

from hardware.clock import WallClock
from hardware.interfaces import GimbalAngles
from hardware.sim.actuators import SimGimbal
from hardware.sim.robot import SimRobot


#: Wide (zoom 1) frames the fake phone renders per mission second: the tag reader and the 1 Hz multi-view window
#: need no more, and a scene render costs ~20 ms; zoomed in (a capture window) it streams every frame.
WIDE_FPS = 5.0


#: Frames the phone may still send when it fell behind (one poll's sleep plus a render outlast a frame at a time
#: scale of 4: with a backlog of one it would send every other frame), and how long it sleeps between polls.
BACKLOG_FRAMES = 3
POLL_S = 0.004


class LoopbackError(RuntimeError):
    """A fake could not start (a port in use, a certificate or a pseudo-terminal refused); the message says which."""


class LockedGimbal:
    """The simulated gimbal's joints as the board drives them, each call under the world's lock."""

    def __init__(self, gimbal: SimGimbal, lock: threading.RLock) -> None:
        self.gimbal, self.lock = gimbal, lock

    def command_rates(self, roll_rate: float, pitch_rate: float, yaw_rate: float) -> None:
        """Hold these joint rates (rad/s, mission convention)."""
        with self.lock:
            self.gimbal.command_rates(roll_rate, pitch_rate, yaw_rate)

    def joint_angles(self) -> GimbalAngles:
        """Where the joints are now."""
        with self.lock:
            return self.gimbal.joint_angles()


@dataclass(frozen=True)
class Endpoints:
    """Where the drivers find the fakes, and the credentials the fake Spot accepts."""

    spot_port: int
    spot_ca: str
    username: str
    password: str
    gimbal_serial: str
    phone_url: str


class LoopbackWorld:
    """The fakes over one ``SimRobot``; ``start()`` serves them all on loopback, ``close()`` stops them."""

    def __init__(self, robot: SimRobot, clock: WallClock, *, spot_port: int = 0, phone_port: int = 0,
                 on_step: Callable[[], None] | None = None) -> None:
        self.robot, self.clock = robot, clock
        self.on_step = on_step
        self.lock = threading.RLock()
        self.spot_port, self.phone_port = spot_port, phone_port
        self.spot: Any = None
        self.board: Any = None
        self.phone: Any = None
        self.sender: Any = None
        self.endpoints: Endpoints | None = None

    def start(self) -> Endpoints:
        """Start the fake Spot, board and phone; LoopbackError naming the one that failed (the others stopped)."""
        try:
            return self._start()
        except LoopbackError:
            self.close()
            raise

    def _start(self) -> Endpoints:
        try:
            from backends.loopback.arkit_sender import ArkitSender, SimPhone
            from backends.loopback.simplebgc_board import SimpleBgcBoard
            from backends.loopback.spot_robot import FakeSpot, FakeSpotOptions
        except ImportError as exc:
            raise LoopbackError(f"the loopback backend needs the drivers' extras ({exc}): "
                                "pip install 'triage-mission[loopback]'") from None
        password = secrets.token_hex(8)
        try:
            self.spot = FakeSpot(FakeSpotOptions(username="loopback", password=password), robot=self.robot,
                                 lock=self.lock, on_step=self.on_step)
            port = self.spot.start(self.spot_port)
        except (OSError, ValueError) as exc:  # a port in use, a certificate the TLS stack refuses
            raise LoopbackError(f"the fake Spot cannot start: {exc}") from None
        try:
            self.board = SimpleBgcBoard(clock=self.clock, joints=LockedGimbal(self.robot.gimbal, self.lock)).start()
        except OSError as exc:  # no pseudo-terminals left
            raise LoopbackError(f"the fake SimpleBGC board cannot open a pseudo-terminal: {exc}") from None
        self.phone = SimPhone(self.robot.gimbal_camera, self.robot.arkit, session_at_first_frame=True, backlog=BACKLOG_FRAMES, poll_s=POLL_S,
                              wide_fps=WIDE_FPS, clock=self.clock)
        self.sender = ArkitSender(self.phone.source, port=self.phone_port, on_control=self.phone.control)
        try:
            phone_port = self.sender.start()
        except OSError as exc:
            raise LoopbackError(f"the fake phone cannot start: {exc}") from None
        self.endpoints = Endpoints(spot_port=port, spot_ca=str(self.spot.ca_path), username="loopback",
                                   password=password, gimbal_serial=self.board.path,
                                   phone_url=f"ws://127.0.0.1:{phone_port}")
        return self.endpoints

    def close(self) -> None:
        """Stop every fake that started."""
        if self.sender is not None:
            self.sender.stop()
            self.sender = None
        if self.board is not None:
            self.board.close()
            self.board = None
        if self.spot is not None:
            self.spot.stop()
            self.spot = None
