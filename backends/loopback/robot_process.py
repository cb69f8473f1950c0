"""The fakes in a process of their own, as the robot and the phone are other machines.

The simulated robot, the fake Spot, the SimpleBGC board and the phone render camera frames, encode JPEGs and
serve gRPC while the mission ticks; in the mission's process they would share its one GIL, so on a two-core
machine each side gets a core this way. The process reports where the fakes listen (or why one could not
start, as one line), then publishes the simulated base's true and believed pose after every step, for the
simulator's LiDAR and people sensor, which stay with the mission. Both processes read one mission clock: the
mission's ``WallClock`` counts from the same ``time.monotonic()`` reading as the fakes'.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from dataclasses import dataclass
from typing import Any

from hardware.geometry import SE2

from backends.loopback.world_bridge import Endpoints, LoopbackError

START_TIMEOUT_S = 120.0  # wall seconds for the process to import the SDKs and start serving (slow when loaded)
STOP_TIMEOUT_S = 10.0
POSE_SLOTS = 6  # true x, y, yaw; believed (odometry) x, y, yaw


@dataclass(frozen=True)
class Started:
    """What the fakes' process reports once serving: where the fakes listen and its clock's start."""

    endpoints: Endpoints
    clock_start: float


def serve(scenario: Any, time_scale: float, spot_port: int, phone_port: int, conn: Any, poses: Any) -> None:
    """The process: build the scenario's robot, serve the fakes, publish poses, stop when told (or orphaned).

    Ctrl-C and a closed terminal reach the whole process group: the fakes ignore them, because the mission's
    safe stop (base stopped, arm stowed, gimbal homed) still needs them; the mission tells them when to stop.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    os.environ.setdefault("GRPC_VERBOSITY", "NONE")  # a refused port is reported once, by the parent
    world = None
    try:
        from backends.loopback.world_bridge import LoopbackWorld
        from hardware.clock import WallClock
        from hardware.sim.robot import SimRobot

        clock = WallClock(time_scale=time_scale)
        robot = SimRobot(world=scenario.world, clock=clock, config=scenario.robot, seed=scenario.seed,
                         occluded_tags=scenario.occluded_tags, faults=scenario.faults)

        def publish() -> None:
            t, o = robot.base.true_pose, robot.base.odom_pose()
            with poses.get_lock():
                poses[:] = [t.x, t.y, t.yaw, o.x, o.y, o.yaw]
        world = LoopbackWorld(robot, clock, spot_port=spot_port, phone_port=phone_port, on_step=publish)
        endpoints = world.start()
        publish()
        reply: tuple[str, Any] = ("ok", Started(endpoints, clock.start))
    except LoopbackError as exc:
        reply = ("error", str(exc))
    except Exception as exc:  # anything else the fakes raise at start is still one line for the operator
        reply = ("error", f"the fakes cannot start: {type(exc).__name__}: {exc}")
    try:
        conn.send(reply)
        if reply[0] == "ok":
            conn.recv()  # "stop", or EOF when the mission's process is gone
    except (EOFError, OSError):  # the mission gave up waiting, or ended: nobody to serve
        pass
    finally:
        if world is not None:
            world.close()


class SharedPoses:
    """The simulated base's pose as the fakes' process last published it."""

    def __init__(self, array: Any) -> None:
        self.array = array

    def _read(self, offset: int) -> SE2:
        with self.array.get_lock():
            x, y, yaw = self.array[offset:offset + 3]
        return SE2(x, y, yaw)

    def true_pose(self) -> SE2:
        """Where the simulated body really is (what the simulated LiDAR renders from)."""
        return self._read(0)

    def odom_pose(self) -> SE2:
        """Where its odometry says it is (what the simulated LiDAR labels its scans with)."""
        return self._read(3)


class RobotProcess:
    """The fakes' process, seen from the mission: ``start()`` waits until they serve; ``close()`` stops them."""

    def __init__(self, scenario: Any, *, time_scale: float, spot_port: int = 0, phone_port: int = 0) -> None:
        self.scenario, self.time_scale = scenario, time_scale
        self.spot_port, self.phone_port = spot_port, phone_port
        self._context = multiprocessing.get_context("spawn")  # no fork of a process that runs gRPC threads
        start = scenario.robot.start
        self.poses = SharedPoses(self._context.Array("d", [start.x, start.y, start.yaw] * 2))
        self._conn: Any = None
        self._process: Any = None

    def start(self) -> Started:
        """Start the process and wait for its fakes; LoopbackError with its one-line reason if they cannot."""
        self.launch()
        return self.wait()

    def launch(self) -> None:
        """Start the process; it imports and serves while the caller goes on (``wait`` for it)."""
        self._conn, child = self._context.Pipe()
        self._process = self._context.Process(
            target=serve, name="loopback-fakes", daemon=True,
            args=(self.scenario, self.time_scale, self.spot_port, self.phone_port, child, self.poses.array))
        self._process.start()
        child.close()

    def wait(self) -> Started:
        """Wait until the launched process serves its fakes; LoopbackError with its reason if it cannot."""
        try:
            if not self._conn.poll(START_TIMEOUT_S):
                raise LoopbackError(f"the fakes did not start within {START_TIMEOUT_S:g} s")
            status, detail = self._conn.recv()
        except (EOFError, OSError):
            self._process.join(STOP_TIMEOUT_S)
            self.close()
            raise LoopbackError(f"the fakes' process ended while starting (exit code {self._process.exitcode})") \
                from None
        except LoopbackError:
            self.close()
            raise
        if status != "ok":
            self.close()
            raise LoopbackError(detail)
        return detail

    def close(self) -> None:
        """Tell the fakes to stop (drivers closed first, by the caller), and end the process."""
        if self._conn is not None:
            try:
                self._conn.send("stop")
            except (OSError, ValueError):
                pass
            self._conn.close()
            self._conn = None
        if self._process is not None:
            self._process.join(STOP_TIMEOUT_S)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(STOP_TIMEOUT_S)
            self._process = None
