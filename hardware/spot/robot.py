"""One Spot: the connection, its keep-alives, the robot-state monitor, and the devices the mission uses.

Nothing the mission calls blocks: commands go to one I/O thread that talks to the robot, and a monitor thread
polls robot state and every running command's feedback, moving the handles and the lifecycles. Both threads
pace themselves on the wall clock (the robot's time, not the mission's); everything the mission reads is
stamped on the injected clock.

Base and arm share the robot's one synchronised command: while the arm holds a gaze, a walk is sent with the
gaze in the same ``RobotCommand``, and a gaze asked for during a walk is sent together with that walk, so base
and arm move together (the thesis' polygon walk).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from bosdyn.client import frame_helpers
from bosdyn.client.robot_command import RobotCommandBuilder

from hardware.clock import Clock
from hardware.command import CommandHandle, CommandStatus
from hardware.geometry import SE2
from hardware.lifecycle import DeviceLifecycle
from hardware.spot.connection import SpotConfig, SpotConnection
from hardware.spot.errors import LEASE_ERRORS, SpotError, explain
from hardware.spot.feedback import DONE, FAILED, behaviour_fault_reason, estop_reason, interpret
from hardware.spot.keepalive import EstopHold, LeaseHold

VELOCITY_HOLD_S = 0.6  # a velocity command lapses this long after it was sent, unless renewed
VELOCITY_RENEW_S = 0.25
SENT_KEPT = 64


@dataclass
class Tracked:
    """A command in flight: the handle the mission holds and the robot command that carries it."""

    handle: CommandHandle
    command_id: int
    kind: str
    on_done: Callable[[], None] | None = None


@dataclass
class Mobility:
    """The mobility part of the current synchronised command, kept so a gaze can be sent with it."""

    kind: str  # "walk" or "velocity"
    build: Callable[[Any], Any]  # build_on_command -> RobotCommand
    end_time_s: float  # wall (local) seconds, the SDK converts to robot time
    handle: CommandHandle


def body_pose(state) -> SE2:
    """The body's pose in odometry from a robot state's frame tree snapshot."""
    odom_t_body = frame_helpers.get_a_tform_b(state.kinematic_state.transforms_snapshot,
                                              frame_helpers.ODOM_FRAME_NAME, frame_helpers.BODY_FRAME_NAME)
    return SE2(odom_t_body.x, odom_t_body.y, odom_t_body.rot.to_yaw())


class SpotRobot:
    """The robot behind ``SpotBase``, ``SpotArm`` and ``SpotHandCamera``; ``connect()`` opens it once."""

    def __init__(self, config: SpotConfig, clock: Clock) -> None:
        self.config = config
        self.clock = clock
        self.connection = SpotConnection(config)
        self.lease = LeaseHold(self.connection, self._lease_lost)
        self.estop = EstopHold(self.connection, name=f"{config.client_name} e-stop")
        self.lock = threading.RLock()
        self.lifecycles: dict[str, DeviceLifecycle] = {}
        self.connected = False
        self._io = ThreadPoolExecutor(max_workers=1, thread_name_prefix="spot-io")
        self._stop = threading.Event()
        self._monitor: threading.Thread | None = None
        self._tracked: list[Tracked] = []
        # Odd while a command superseding tracked ones is in flight, bumped before and after it (a seqlock).
        self._resend_seq = 0
        self._pose = SE2()
        self._pose_stamp = -math.inf
        self._last_state = -math.inf  # injected clock, when robot state last arrived
        self._faults: dict[str, str] = {}  # cause ("comms", "behaviour", "lease") -> reason
        self.mobility: Mobility | None = None
        self.gaze: tuple[np.ndarray, CommandHandle] | None = None
        self.sent: deque[Any] = deque(maxlen=SENT_KEPT)  # the newest RobotCommands sent, for the operator's log

    def lifecycle(self, name: str) -> DeviceLifecycle:
        """The lifecycle of one device on this robot (base, arm, hand_camera)."""
        with self.lock:
            return self.lifecycles.setdefault(name, DeviceLifecycle(name))

    # --- connecting -------------------------------------------------------------------------------------
    def connect(self) -> str | None:
        """Authenticate, sync time, register the e-stop endpoint, take the lease, start the monitor.

        None on success, else the failed step and why (the lifecycles stay disconnected).
        """
        with self.lock:
            if self.connected:
                return None
            try:  # each step once: spot-check may have taken some of them one by one already
                if self.connection.robot is None:
                    self.connection.authenticate()
                if not self.connection.synced:
                    self.connection.sync_time()
                if not self.estop.registered:
                    self.estop.register()
                if not self.lease.held:
                    self.lease.acquire()
                self.connection.step("robot state", self._read_state)
            except SpotError as exc:
                return str(exc)
            self.connected = True
        self._monitor = threading.Thread(target=self._monitor_loop, name="spot-monitor", daemon=True)
        self._monitor.start()
        return None

    def connect_device(self, name: str) -> str | None:
        """Connect the robot if needed, then move one device's lifecycle to connected."""
        refused = self.connect()
        if refused:
            return refused
        with self.lock:
            life = self.lifecycle(name)
            return None if life.state != "disconnected" else life.go("connect")

    def drain(self) -> None:
        """Wait until every command handed to the I/O thread so far has been sent (or refused)."""
        if not self._stop.is_set():
            self._io.submit(lambda: None).result()

    def close(self) -> None:
        """Stop the threads, hand back the lease, stop checking in, close the channels."""
        self._stop.set()
        if self._monitor is not None:
            self._monitor.join(timeout=2.0)
        self._io.shutdown(wait=True, cancel_futures=True)
        self.lease.release()
        self.estop.release()
        self.connection.close()
        with self.lock:
            for life in self.lifecycles.values():
                life.go("disconnect")
            self.connected = False

    # --- what the devices read --------------------------------------------------------------------------
    def odom_pose(self) -> SE2:
        """The newest body pose in odometry (from the monitor)."""
        with self.lock:
            return self._pose

    def submit(self, handle: CommandHandle, job: Callable[[], None]) -> CommandHandle:
        """Run ``job`` on the I/O thread; an exception fails ``handle`` with its reason."""
        def run() -> None:
            if handle.status.done:
                return
            try:
                job()
            except Exception as exc:  # the SDK's and the robot's refusals end the command, with the reason
                if isinstance(exc, LEASE_ERRORS):
                    self._lease_lost(f"lease revoked: {explain(exc, self.config.where)}")
                handle.fail(f"{handle.name}: {explain(exc, self.config.where)}")
        if self._stop.is_set():
            handle.fail("spot connection closed")
            return handle
        self._io.submit(run)
        return handle

    # --- sending commands (I/O thread only) -------------------------------------------------------------
    def send(self, command: Any, end_time_s: float | None = None) -> int:
        """Send one RobotCommand (with an end time in local wall seconds); its robot command id."""
        client = self.connection.command
        self.sent.append(command)
        return client.robot_command(command, end_time_secs=end_time_s,
                                    timesync_endpoint=self.connection.robot.time_sync.endpoint,
                                    timeout=self.config.rpc_timeout_s)

    def gaze_command(self) -> Any | None:
        """The held gaze as an arm command, or None."""
        if self.gaze is None or self.gaze[1].status.done:
            return None
        x, y, z = (float(v) for v in self.gaze[0])
        return RobotCommandBuilder.arm_gaze_command(x, y, z, frame_helpers.ODOM_FRAME_NAME)

    def send_synchro(self) -> int:
        """Send the current mobility and the held gaze in ONE synchronised command; re-point their handles."""
        gaze = self.gaze_command()
        mobility = self.mobility if self.mobility is not None and not self.mobility.handle.status.done else None
        if mobility is not None:
            return self._send_superseding(mobility.build(gaze), mobility.end_time_s, mobility.handle, gaze is not None)
        if gaze is not None:
            return self._send_superseding(gaze, None, None, True)
        return 0

    def _send_superseding(self, command: Any, end_time_s: float | None, mobility: CommandHandle | None,
                          carries_gaze: bool) -> int:
        """Send a command that takes over the tracked walk and/or gaze on the robot, and re-point their entries.

        The robot reports the old command id overridden as soon as it accepts the new one, before this thread
        re-points the entries; the sequence number tells the monitor to read no verdict from the old id meanwhile.
        """
        with self.lock:
            gaze = self.gaze[1] if carries_gaze and self.gaze is not None else None
            self._resend_seq += 1
        try:
            command_id = self.send(command, end_time_s)
            with self.lock:
                for entry in self._tracked:
                    if entry.handle is mobility or entry.handle is gaze:
                        entry.command_id = command_id
        finally:
            with self.lock:
                self._resend_seq += 1
        return command_id

    def track(self, handle: CommandHandle, command_id: int, kind: str,
              on_done: Callable[[], None] | None = None) -> None:
        """Poll this command's feedback until ``handle`` ends."""
        with self.lock:
            self._tracked.append(Tracked(handle, command_id, kind, on_done))

    def latest_state(self) -> Any:
        """A fresh robot state (I/O thread): the pose a relative move starts from."""
        state = self.connection.state.get_robot_state(timeout=self.config.rpc_timeout_s)
        with self.lock:
            self._pose, self._pose_stamp = body_pose(state), self.clock.now()
        return state

    # --- faults -----------------------------------------------------------------------------------------
    def _fail_motion(self, reason: str) -> None:
        with self.lock:
            for entry in self._tracked:
                entry.handle.fail(reason)
            if self.mobility is not None:
                self.mobility.handle.fail(reason)
            if self.gaze is not None:
                self.gaze[1].fail(reason)

    def _lease_lost(self, reason: str) -> None:
        self._set_fault("lease", reason, ("base", "arm"))

    def _set_fault(self, cause: str, reason: str, devices: tuple[str, ...]) -> None:
        """Fault ``devices`` for ``cause`` (lease, behaviour, comms) and end their motion with ``reason``."""
        with self.lock:
            if self._faults.get(cause) == reason:
                return
            self._faults[cause] = reason
            for name in devices:
                life = self.lifecycle(name)
                if life.state not in ("fault", "estopped", "disconnected"):
                    life.go("raise_fault", reason)
            self._fail_motion(reason)

    def _clear_fault(self, cause: str) -> None:
        with self.lock:
            if self._faults.pop(cause, None) is None or self._faults:
                return
            for life in self.lifecycles.values():
                if life.state == "fault":
                    life.go("clear_fault")

    def _apply_state(self, state: Any) -> None:
        """Move the lifecycles by what the robot says: e-stops and behaviour faults."""
        estopped = estop_reason(state)
        behaviour = behaviour_fault_reason(state)
        with self.lock:
            self._pose, self._pose_stamp = body_pose(state), self.clock.now()
            self._last_state = self._pose_stamp
            if estopped:
                moved = False
                for name in ("base", "arm"):
                    life = self.lifecycle(name)
                    if life.state != "estopped" and life.state != "disconnected":
                        life.go("estop", estopped)
                        moved = True
                if moved:
                    self._fail_motion(estopped)
            else:
                for name in ("base", "arm"):
                    life = self.lifecycle(name)
                    if life.state == "estopped":
                        life.go("release_estop")
                        if self._faults:
                            life.go("raise_fault", next(iter(self._faults.values())))
        if behaviour:
            self._set_fault("behaviour", behaviour, ("base", "arm"))
        else:
            self._clear_fault("behaviour")
        self._clear_fault("comms")

    def _read_state(self) -> None:
        state = self.connection.state.get_robot_state(timeout=self.config.rpc_timeout_s)
        self._apply_state(state)

    # --- the monitor thread -----------------------------------------------------------------------------
    def _monitor_loop(self) -> None:
        last_renewal = 0.0
        # Paced on the wall clock: the robot's state and feedback arrive in its time, not the mission's.
        while not self._stop.wait(self.config.state_period_s):
            try:
                self._read_state()
            except Exception as exc:  # no state: comms are failing; after comms_timeout_s they count as lost
                silent = self.clock.now() - self._last_state
                if silent > self.config.comms_timeout_s:
                    self._set_fault("comms", f"lost comms with spot at {self.config.where} for {silent:.1f} s: "
                                             f"{explain(exc, self.config.where)}", ("base", "arm", "hand_camera"))
                continue
            self._poll_feedback()
            # wall time on purpose: a held velocity lapses on the robot's (wall) clock, so it is renewed on it
            now = time.monotonic()
            if now - last_renewal >= VELOCITY_RENEW_S:
                last_renewal = now
                self._renew_velocity()

    def _poll_feedback(self) -> None:
        with self.lock:
            entries = list(self._tracked)
        client = self.connection.command
        for entry in entries:
            if entry.handle.status is CommandStatus.CANCELLED:
                self._cancelled(entry)
                continue
            if entry.handle.status.done:
                continue
            with self.lock:
                asked, seq = entry.command_id, self._resend_seq
            try:
                response = client.robot_command_feedback(asked, timeout=self.config.rpc_timeout_s)
            except Exception as exc:  # a feedback that cannot be read is tried again next period
                entry.handle.feedback = {**entry.handle.feedback, "feedback_error": explain(exc, self.config.where)}
                continue
            with self.lock:
                if entry.command_id != asked or seq % 2 or seq != self._resend_seq:
                    continue  # re-sent meanwhile (a gaze joined the walk): the old id's "overridden" is no verdict
                verdict, detail = interpret(entry.kind, response.feedback)
                pose = self._pose
                entry.handle.feedback = {"odom": (round(pose.x, 3), round(pose.y, 3), round(pose.yaw, 4)),
                                         "stamp": round(self._pose_stamp, 3), "status": detail or verdict,
                                         "command_id": entry.command_id}
                if verdict == DONE:
                    if entry.on_done is not None:
                        entry.on_done()
                    entry.handle.succeed()
                elif verdict == FAILED:
                    entry.handle.fail(detail)
        with self.lock:
            self._tracked = [e for e in self._tracked if not e.handle.status.done]

    def _cancelled(self, entry: Tracked) -> None:
        """The mission cancelled a command: a walk or velocity stops where it is (the gaze holds)."""
        with self.lock:
            if entry.kind in ("walk", "velocity") and self.mobility is not None and self.mobility.handle is entry.handle:
                self.mobility = None
                stop = CommandHandle("stop")
                self.submit(stop, lambda: self._stop_unless_replaced(stop))
            if entry.kind == "gaze" and self.gaze is not None and self.gaze[1] is entry.handle:
                self.gaze = None

    def _stop_unless_replaced(self, handle: CommandHandle) -> None:
        """Stand in place for a cancelled motion, unless a newer one was sent meanwhile (I/O thread).

        The monitor notices a cancel up to a period late; a walk the mission started since then is already queued
        before this stop, and standing after it would override the new walk on the robot.
        """
        with self.lock:
            replaced = self.mobility is not None
        if replaced:
            handle.succeed()
            return
        self.stand_in_place(handle)

    def stand_in_place(self, handle: CommandHandle) -> None:
        """Stop walking and stand where the body is, keeping a held gaze (I/O thread)."""
        gaze = self.gaze_command()
        self._send_superseding(RobotCommandBuilder.synchro_stand_command(build_on_command=gaze), None, None,
                               gaze is not None)
        handle.succeed()

    def _renew_velocity(self) -> None:
        mobility = self.mobility
        if mobility is None or mobility.kind != "velocity" or mobility.handle.status.done:
            return
        handle = mobility.handle

        def renew() -> None:
            # The robot's end time is wall time: a velocity lapses VELOCITY_HOLD_S after its last renewal.
            mobility.end_time_s = time.time() + VELOCITY_HOLD_S
            self.send_synchro()
        self.submit(handle, renew)
