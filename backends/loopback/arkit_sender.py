"""A fake iPhone: a WebSocket server that streams frames in the ARKit protocol (``docs/arkit_stream.md``).

It streams either a recorded session at its recorded rate (``triage arkit-play``) or the simulator's gimbal
camera and body joints, converted INTO ARKit's conventions (y-up world, camera along -z, joints in world by
ARKit joint name), so the receiver's conversion back is what a test exercises. Each client that connects gets
its own stream from the start. The server runs an asyncio loop on its own thread and paces frames on the wall
clock, as the phone does; ``drop`` and ``inject`` let a test cut the stream or send a broken message.
"""

from __future__ import annotations

import asyncio
import json
import threading
from typing import AsyncIterator, Callable

import cv2
import numpy as np

from hardware.arkit.alignment import level_pose
from hardware.arkit.conventions import JOINTS, point_to_arkit, pose_to_arkit
from hardware.arkit.protocol import encode_message, header_dict
from hardware.arkit.recording import RecordedFrame, iter_messages
from hardware.clock import Clock
from hardware.frames import CameraFrame
from hardware.interfaces import Arkit, ArkitReading, Camera

try:
    import websockets
    from websockets.asyncio.server import Server, ServerConnection, serve
except ImportError as exc:
    raise ImportError(f"the ARKit sender needs websockets ({exc}): pip install 'triage-mission[arkit]'") from exc

Source = Callable[[], AsyncIterator[bytes]]
"""A new stream of frame messages for each client."""
Control = Callable[[dict], None]
"""What the phone does with a control message from the robot (``{"type": "zoom", "zoom": 2.0}``)."""


class ArkitSender:
    """The server: ``start()`` listens (127.0.0.1, port 0 unless told) and returns the port; ``stop()`` ends it."""

    def __init__(self, source: Source, *, host: str = "127.0.0.1", port: int = 0,
                 on_control: Control | None = None) -> None:
        self.source, self.host, self.requested_port = source, host, port
        self.on_control = on_control
        self.port = 0
        self.sent = 0
        self.connections = 0
        self.completed = threading.Event()  # set when a client has been sent a whole (finite) stream
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: Server | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._clients: dict[ServerConnection, asyncio.Queue[bytes]] = {}
        self._refuse_until = 0.0
        self._error: BaseException | None = None
        self.error = ""  # why the last stream ended early, if it did

    def start(self) -> int:
        """Listen and return the port; OSError (port in use, bad host) from the calling thread."""
        self._thread = threading.Thread(target=self._run, name="arkit-sender", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise OSError(f"ARKit sender cannot listen on {self.host}:{self.requested_port}: {self._error}")
        return self.port

    def stop(self) -> None:
        """Close every connection and stop listening."""
        loop = self._loop
        if loop is not None and self._server is not None:
            loop.call_soon_threadsafe(self._server.close)
        if self._thread is not None:
            self._thread.join(timeout=10.0)

    def drop(self, hold_s: float = 0.0) -> None:
        """Close every connection (as a phone losing Wi-Fi does) and refuse new ones for ``hold_s`` seconds."""
        loop = self._loop
        if loop is None:
            return

        def cut() -> None:
            self._refuse_until = loop.time() + hold_s
            for ws in list(self._clients):
                loop.create_task(ws.close(1001, "phone dropped the stream"))
        loop.call_soon_threadsafe(cut)

    def inject(self, data: bytes | str) -> None:
        """Send ``data`` as the next message to every connected client (a test's broken frame)."""
        loop = self._loop
        if loop is not None:
            loop.call_soon_threadsafe(lambda: [q.put_nowait(data) for q in self._clients.values()])

    @property
    def clients(self) -> int:
        """How many clients are connected now."""
        return len(self._clients)

    def _run(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as exc:  # reported to start(); the thread ends
            self._error = exc
            self._ready.set()

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        try:
            server = await serve(self._handle, self.host, self.requested_port, compression=None,
                                 max_size=1 << 16, ping_interval=None)
        except OSError as exc:
            self._error = exc
            self._ready.set()
            return
        self._server = server
        self.port = server.sockets[0].getsockname()[1]
        self._ready.set()
        await server.wait_closed()

    async def _handle(self, ws: ServerConnection) -> None:
        loop = asyncio.get_running_loop()
        if loop.time() < self._refuse_until:
            await ws.close(1013, "phone busy, try again later")
            return
        self.connections += 1
        queue: asyncio.Queue[bytes] = asyncio.Queue()
        self._clients[ws] = queue
        reader = loop.create_task(self._read_controls(ws))
        try:
            async for message in self.source():
                while not queue.empty():
                    await ws.send(queue.get_nowait())
                await ws.send(message)
                self.sent += 1
            self.completed.set()
            await ws.close(1000, "end of recording")
        except websockets.ConnectionClosed:
            pass
        except (OSError, ValueError) as exc:  # a recording's JPEG gone mid-replay: tell the client, keep serving
            self.error = f"{type(exc).__name__}: {exc}"
            await ws.close(1011, "the phone cannot read its frames"[:120])
        finally:
            reader.cancel()
            self._clients.pop(ws, None)

    async def _read_controls(self, ws: ServerConnection) -> None:
        try:
            async for text in ws:
                try:
                    message = json.loads(text)
                except (TypeError, ValueError):
                    continue  # the phone ignores what it cannot read, as the protocol says
                if isinstance(message, dict) and self.on_control is not None:
                    self.on_control(message)
        except websockets.ConnectionClosed:
            pass


def recording_source(frames: list[RecordedFrame], *, speed: float = 1.0) -> Source:
    """A recorded session, each frame sent when its phone timestamp falls due (scaled by ``speed``)."""
    if not speed > 0:
        raise ValueError(f"replay speed must be positive, got {speed}")

    async def stream() -> AsyncIterator[bytes]:
        loop = asyncio.get_running_loop()
        start, first = loop.time(), None
        for stamp, header, jpeg in iter_messages(frames):
            first = stamp if first is None else first
            # Paced on the wall clock, as the phone filmed it: this is a fake phone, not mission code.
            delay = start + (stamp - first) / speed - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            yield encode_message(header, jpeg)
    return stream


class SimPhone:
    """The simulator's camera and body tracking as the phone would send them, in ARKit's conventions.

    ``phone_epoch_s`` is the phone clock's reading at simulated time 0 (a phone's uptime is unrelated to the
    mission's clock, and the receiver must estimate the offset). ``poll_s`` is how often (wall seconds) the
    camera is asked for new frames.

    ARKit's world is not the robot's odometry: ``world_from_odom`` (4x4, project axes) places odometry in the
    phone's world; ``session_at_first_frame`` makes the phone's world begin where its camera is at the first
    frame, level, facing the camera's heading, as an ARKit session does. By default the phone's world is odometry.

    ``backlog`` is how many exposed frames one poll may render and send: a phone that fell behind (rendering is
    slow on a loaded machine) sends only the newest ``backlog`` frames and drops the rest, as a phone app does,
    rather than streaming ever older frames. ``wide_fps`` (mission frames per second on ``clock``) caps the rate
    of wide views (zoom 1): each is a full scene render, which only the tag reader and the 1 Hz multi-view window
    use, while a capture window zooms in and gets every frame. None streams every frame at every zoom.
    """

    def __init__(self, camera: Camera, arkit: Arkit, *, phone_epoch_s: float = 5000.0, poll_s: float = 0.01,
                 jpeg_quality: int = 90, world_from_odom: np.ndarray | None = None,
                 session_at_first_frame: bool = False, backlog: int = 64, wide_fps: float | None = None,
                 clock: Clock | None = None) -> None:
        self.camera, self.arkit = camera, arkit
        self.phone_epoch_s, self.poll_s, self.jpeg_quality = phone_epoch_s, poll_s, jpeg_quality
        self.world_from_odom = None if world_from_odom is None else np.asarray(world_from_odom, dtype=float)
        self.session_at_first_frame = session_at_first_frame and world_from_odom is None
        if backlog < 1:
            raise ValueError(f"the phone's backlog must be at least one frame, got {backlog}")
        self.backlog = backlog
        if wide_fps is not None and (clock is None or not wide_fps > 0):
            raise ValueError("a phone that caps its wide views needs a positive wide_fps and the clock to pace them")
        self.wide_fps, self.clock = wide_fps, clock
        self.zoom = 1.0
        self._streams = 0

    def _world(self, camera_to_odom: np.ndarray) -> np.ndarray:
        """odometry -> the phone's world, fixed by the first frame when the session starts there."""
        if self.world_from_odom is None:
            if not self.session_at_first_frame:
                return np.eye(4)
            self.world_from_odom = np.linalg.inv(level_pose(camera_to_odom))
        return self.world_from_odom

    def message(self, frame: CameraFrame, reading: ArkitReading, sequence: int) -> bytes:
        """One frame message: image as JPEG, pose and joints converted into ARKit's conventions."""
        ok, jpeg = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise ValueError(f"frame {sequence} does not encode as JPEG")
        pose = self._world(frame.camera_to_world) @ frame.camera_to_world
        joints = {}
        for name, point in reading.joints_in_camera.items():
            world = pose[:3, :3] @ point + pose[:3, 3]
            joints[JOINTS[name][0]] = point_to_arkit(world)
        k = frame.intrinsics
        header = header_dict(sequence=sequence, timestamp=frame.stamp + self.phone_epoch_s,
                             intrinsics=(k.fx, k.fy, k.cx, k.cy), image_size=(k.width, k.height),
                             camera_to_world=pose_to_arkit(pose), tracking="normal", joints_world=joints,
                             zoom=frame.zoom)
        return encode_message(header, jpeg.tobytes())

    def control(self, message: dict) -> None:
        """Apply the robot's control messages: a zoom request sets the simulated camera's zoom."""
        if message.get("type") == "zoom" and isinstance(message.get("zoom"), (int, float)):
            self.zoom = float(message["zoom"])
            self.camera.set_zoom(self.zoom)

    def source(self) -> AsyncIterator[bytes]:
        """A stream of every frame the camera exposes from now on, each with the body joints of that moment."""
        self._streams += 1
        consumer = f"phone-{self._streams}"

        async def stream() -> AsyncIterator[bytes]:
            self.camera.read_new(max_frames=0, consumer=consumer)
            sequence = 0
            wide_due = float("-inf")
            while True:
                if self.wide_fps is not None and self.zoom <= 1.0 and self.clock is not None:
                    now = self.clock.now()
                    if now < wide_due:  # a wide view is not due yet: skip what was exposed, render nothing
                        self.camera.read_new(max_frames=0, consumer=consumer)
                        await asyncio.sleep(self.poll_s)
                        continue
                    wide_due = now + 1.0 / self.wide_fps
                for frame in self.camera.read_new(max_frames=self.backlog, consumer=consumer):
                    yield self.message(frame, self.arkit.read(), sequence)
                    sequence += 1
                await asyncio.sleep(self.poll_s)
        return stream()
