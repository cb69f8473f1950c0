"""A fake SimpleBGC controller behind a raw pseudo-terminal: the real gimbal driver opens ``board.path``.

It speaks the same version-2 frames (:mod:`hardware.simplebgc.framing`): it answers CMD_BOARD_INFO and
CMD_GET_ANGLES_EXT, confirms CMD_CONTROL_CONFIG, CMD_MOTORS_ON and CMD_MOTORS_OFF, and integrates CMD_CONTROL
speed commands into joint angles on the injected clock, up to a hard yaw stop. It applies its control timeout
as the real board does: once no CMD_CONTROL has come for ``timeout_ms`` (set by CMD_CONTROL_CONFIG), the
joints stop. Angles are kept in the board's convention (pitch down, yaw right, degrees); ``joint_angles()``
gives them in the mission's. Given ``joints`` (the loopback world's simulated gimbal), the board drives those
motors instead of integrating rates itself: it holds them at the commanded rates until its control timeout and
reports the angles they reach, stabilisation, limits and stalls included.

Tests can make it fall silent (``silent = True``), send corrupt answers (``corrupt_next``), or vanish
(``vanish()`` closes the master side, as an unplugged USB adapter does).
"""

from __future__ import annotations

import math
import os
import select
import threading
import tty
from dataclasses import dataclass
from typing import Protocol

from hardware.clock import Clock
from hardware.interfaces import GimbalAngles
from hardware.simplebgc import commands as cmd
from hardware.simplebgc.framing import Frame, FrameParser, encode_frame

#: What the fake reports: board 3.0, firmware 2.73b0, a 3-axis board with encoders.
DEFAULT_INFO = cmd.BoardInfo(board_version=30, firmware_version=2730, features=0b101)
POLL_S = 0.005  # how long the fake's thread waits for bytes (wall time) before looking again
ERR_WRONG_PARAMS = 3  # the fake's CMD_ERROR code for a payload it cannot read


@dataclass
class _Corruption:
    kind: str  # "header" or "crc"
    angles_deg: tuple[float, float, float]
    then_silent: bool


class Joints(Protocol):
    """Motors the board drives (mission convention: radians, pitch down, yaw left), as ``SimGimbal`` is."""

    def command_rates(self, roll_rate: float, pitch_rate: float, yaw_rate: float) -> None:
        """Hold these joint rates (rad/s)."""
        ...

    def joint_angles(self) -> GimbalAngles:
        """Where the joints are now."""
        ...


class SimpleBgcBoard:
    """A SimpleBGC board on a pseudo-terminal; ``start()`` runs it, ``close()`` removes it."""

    def __init__(self, *, clock: Clock, info: cmd.BoardInfo = DEFAULT_INFO, yaw_stop_deg: float = 180.0,
                 max_speed_dps: float = 400.0, joints: Joints | None = None) -> None:
        self.clock = clock
        self.joints = joints
        self._driving = False  # the joints were last given a nonzero rate
        self.info = info
        self.yaw_stop_deg = yaw_stop_deg
        self.max_speed_dps = max_speed_dps
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self.silent = False
        self.motors_on = False
        self.timeout_s: float | None = None  # None until CMD_CONTROL_CONFIG sets one
        self.no_confirm = False
        self.received: dict[int, int] = {}  # command id -> how many valid frames of it arrived
        self.cycles = 0
        self.parser = FrameParser()
        self._angles = [0.0, 0.0, 0.0]  # board convention, degrees
        self._rates = [0.0, 0.0, 0.0]  # degrees per second
        self._t = clock.now()
        self._control_at = clock.now()
        self._corrupt: list[_Corruption] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._open = True

    # -- control from the test or the loopback backend --------------------------------------------------------

    def start(self) -> "SimpleBgcBoard":
        """Start answering on the pseudo-terminal."""
        self._thread = threading.Thread(target=self._serve, name="simplebgc-board", daemon=True)
        self._thread.start()
        return self

    def angles_deg(self) -> tuple[float, float, float]:
        """Joint angles now (roll, pitch down, yaw right), degrees."""
        with self._lock:
            self._integrate(self.clock.now())
            return tuple(self._angles)  # type: ignore[return-value]

    def joint_angles(self) -> GimbalAngles:
        """Joint angles now in the mission's convention (radians, yaw left)."""
        roll, pitch, yaw = self.angles_deg()
        return GimbalAngles(math.radians(roll), math.radians(pitch), -math.radians(yaw))

    def set_angles_deg(self, roll: float, pitch: float, yaw: float) -> None:
        """Put the joints somewhere (a test's starting pose)."""
        with self._lock:
            self._integrate(self.clock.now())
            self._angles = [roll, pitch, yaw]

    def corrupt_next(self, kind: str, angles_deg: tuple[float, float, float], then_silent: bool = False) -> None:
        """Answer the next angle request with these angles and a broken header checksum or CRC.

        ``then_silent`` makes it the board's last answer, so a driver that applied it would keep showing it.
        """
        if kind not in ("header", "crc"):
            raise ValueError(f"corrupt_next: kind must be 'header' or 'crc', got {kind!r}")
        with self._lock:
            self._corrupt.append(_Corruption(kind, angles_deg, then_silent))

    @property
    def corrupt_pending(self) -> int:
        """Corrupt answers queued and not yet sent."""
        with self._lock:
            return len(self._corrupt)

    def vanish(self) -> None:
        """Close the master side: the driver's port fails as if the adapter were unplugged."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        if self._open:
            os.close(self.master)
            self._open = False

    def close(self) -> None:
        """Stop and release both ends of the pseudo-terminal."""
        self.vanish()
        os.close(self.slave)

    # -- the board ----------------------------------------------------------------------------------------

    def _serve(self) -> None:
        while not self._stop.is_set():
            if self.joints is not None:  # the board keeps its motors driven between frames, as a real one does
                with self._lock:
                    self._integrate(self.clock.now())
            # The fake's own wall-clock wait for bytes; the joints move on the injected clock.
            ready, _, _ = select.select([self.master], [], [], POLL_S)
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    return
                for frame in self.parser.feed(data):
                    self._handle(frame)
            self.cycles += 1

    def _handle(self, frame: Frame) -> None:
        now = self.clock.now()
        with self._lock:
            self.received[frame.command_id] = self.received.get(frame.command_id, 0) + 1
            if self.silent:
                return
            answer = self._answer(frame, now)
        for command_id, payload, corruption in answer:
            self._send(command_id, payload, corruption)

    def _answer(self, frame: Frame, now: float) -> list[tuple[int, bytes, str | None]]:
        c, p = frame.command_id, frame.payload
        try:
            if c == cmd.CMD_BOARD_INFO:
                return [(cmd.CMD_BOARD_INFO, cmd.encode_board_info(self.info), None)]
            if c == cmd.CMD_GET_ANGLES_EXT:
                self._integrate(now)
                angles, kind = tuple(self._angles), None
                if self._corrupt:
                    bad = self._corrupt.pop(0)
                    angles, kind = bad.angles_deg, bad.kind
                    self.silent = self.silent or bad.then_silent
                return [(cmd.CMD_GET_ANGLES_EXT, self._angles_payload(angles), kind)]  # type: ignore[arg-type]
            if c == cmd.CMD_CONTROL_CONFIG:
                timeout_ms, flags = cmd.decode_control_config(p)
                self.timeout_s = timeout_ms / 1000.0
                self.no_confirm = bool(flags & cmd.CONTROL_CONFIG_FLAG_NO_CONFIRM)
                return [(cmd.CMD_CONFIRM, bytes([c]), None)]
            if c in (cmd.CMD_MOTORS_ON, cmd.CMD_MOTORS_OFF):
                self._integrate(now)
                self.motors_on = c == cmd.CMD_MOTORS_ON
                self._rates = [0.0, 0.0, 0.0]
                return [(cmd.CMD_CONFIRM, bytes([c]), None)]
            if c == cmd.CMD_CONTROL:
                self._control(cmd.decode_control(p), now)
                return [] if self.no_confirm else [(cmd.CMD_CONFIRM, bytes([c]), None)]
        except cmd.CommandError:
            return [(cmd.CMD_ERROR, bytes([ERR_WRONG_PARAMS, c, 0, 0, 0]), None)]
        return [(cmd.CMD_ERROR, bytes([ERR_WRONG_PARAMS, c, 0, 0, 0]), None)]

    def _control(self, control: cmd.Control, now: float) -> None:
        self._integrate(now)
        self._control_at = now
        for axis, (mode, speed) in enumerate(zip(control.modes, control.speeds)):
            mode &= 0x0F
            if mode == cmd.MODE_SPEED and self.motors_on:
                rate = speed * cmd.SPEED_UNIT_DPS
                self._rates[axis] = min(max(rate, -self.max_speed_dps), self.max_speed_dps)
            elif mode != cmd.MODE_NO_CONTROL or not self.motors_on:
                self._rates[axis] = 0.0  # the fake moves in speed mode only; anything else holds still
        if self.joints is not None:  # the motors take the new rates at once
            self._drive(now)

    def _integrate(self, now: float) -> None:
        """Advance the joints to ``now``; rates lapse at the control timeout, yaw stops at its hard stop."""
        if self.joints is not None:
            self._drive(now)
            return
        start, self._t = self._t, max(now, self._t)
        end = self._t
        if self.timeout_s is not None and any(self._rates):
            lapse = self._control_at + self.timeout_s
            if lapse < end:
                self._move(max(0.0, lapse - start))
                self._rates = [0.0, 0.0, 0.0]
                return
        self._move(end - start)

    def _drive(self, now: float) -> None:
        """Hold ``joints`` at the commanded rates until the control timeout lapses; read back their angles."""
        if self.timeout_s is not None and any(self._rates) and now > self._control_at + self.timeout_s:
            self._rates = [0.0, 0.0, 0.0]
        moving = any(self._rates)
        if moving or self._driving:
            roll, pitch, yaw = (math.radians(r) for r in self._rates)
            self.joints.command_rates(roll, pitch, -yaw)  # type: ignore[union-attr]
        self._driving = moving
        a = self.joints.joint_angles()  # type: ignore[union-attr]
        self._angles = [math.degrees(a.roll), math.degrees(a.pitch), -math.degrees(a.yaw)]

    def _move(self, dt: float) -> None:
        for axis in range(3):
            self._angles[axis] += self._rates[axis] * dt
        stop = self.yaw_stop_deg
        self._angles[2] = min(max(self._angles[2], -stop), stop)

    def _angles_payload(self, angles_deg: tuple[float, float, float]) -> bytes:
        units = [round(a / cmd.ANGLE_UNIT_DEG) for a in angles_deg]
        return cmd.encode_angles_ext(tuple(cmd.AxisAngles(imu=max(min(u, 32767), -32768), target=0, joint=u)
                                           for u in units))  # type: ignore[arg-type]

    def _send(self, command_id: int, payload: bytes, corruption: str | None) -> None:
        frame = bytearray(encode_frame(command_id, payload))
        if corruption == "header":
            frame[3] ^= 0xFF
        elif corruption == "crc":
            frame[-1] ^= 0xFF
        try:
            os.write(self.master, bytes(frame))
        except OSError:
            self._stop.set()
