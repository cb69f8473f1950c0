"""One WebSocket connection to the phone, shared by the ARKit camera and body tracker.

An I/O thread runs an asyncio ``websockets`` client that dials the phone, reads one binary message per frame,
validates and converts it once (:mod:`hardware.arkit.protocol`, :mod:`hardware.arkit.conventions`), decodes
the JPEG, and keeps the newest frames. Malformed messages are counted and dropped with their reason. A lost
stream (closed, refused, silent for ``silence_s``, or a protocol version this receiver does not speak) faults
every attached lifecycle with the reason, and the thread dials again with exponential back-off; a new
connection clears the fault. Timestamps come from the phone's clock and are put on the injected clock by an
offset estimate (:class:`~hardware.arkit.clock_sync.OffsetEstimator`), and poses are put in odometry by a
world alignment (:class:`~hardware.arkit.alignment.WorldAlignment`; the identity unless one is given).
"""

from __future__ import annotations

import asyncio
import json
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np

from hardware.arkit.alignment import WorldAlignment
from hardware.arkit.clock_sync import OffsetEstimator
from hardware.arkit.conventions import joints_in_camera, pose_from_arkit
from hardware.arkit.protocol import (JPEG_MAGIC, MAX_MESSAGE_BYTES, VERSION, FrameHeader, ProtocolError, VersionError,
                                     parse_header, split_message)
from hardware.clock import Clock
from hardware.lifecycle import DeviceLifecycle

try:
    import websockets
    from websockets.asyncio.client import ClientConnection, connect
except ImportError as exc:  # an optional extra: the simulator needs no phone
    raise ImportError(f"the ARKit stream needs websockets ({exc}): pip install 'triage-mission[arkit]'") from exc


class Recorder(Protocol):
    """Something that keeps every valid frame as it arrived (:class:`hardware.arkit.recording.SessionRecorder`)."""

    def write(self, raw_header: bytes, jpeg: bytes, arrival: float) -> None:
        """One frame: its header bytes, its JPEG, when it arrived on the injected clock."""
        ...

    def close(self) -> None:
        """Finish the recording."""
        ...


@dataclass(frozen=True)
class LinkConfig:
    """Where the phone is and how patient to be with it (seconds; the back-off and timeouts are wall time).

    ``stale_s``: a frame older than this (its phone timestamp on our clock) is a dropout. ``silence_s``: an open
    connection with no message for this long is a lost stream.
    """

    url: str
    stale_s: float = 0.5
    silence_s: float = 2.0
    open_timeout_s: float = 2.0
    backoff_initial_s: float = 0.1
    backoff_max_s: float = 2.0
    keep_frames: int = 64

    def __post_init__(self) -> None:
        if not self.url.startswith(("ws://", "wss://")):
            raise ValueError(f"ARKit stream {self.url!r}: expected a ws:// or wss:// address")
        for key in ("stale_s", "silence_s", "open_timeout_s", "backoff_initial_s", "backoff_max_s"):
            if not getattr(self, key) > 0:
                raise ValueError(f"ARKit stream {self.url}: {key} must be positive, got {getattr(self, key)}")
        if self.backoff_max_s < self.backoff_initial_s:
            raise ValueError(f"ARKit stream {self.url}: backoff_max_s is shorter than backoff_initial_s")


@dataclass(frozen=True)
class StreamFrame:
    """One received frame, converted: the image, the OpenCV-axes pose, the mission's joints in the camera frame."""

    index: int
    header: FrameHeader
    arrival: float
    image: np.ndarray
    camera_to_world: np.ndarray
    joints_in_camera: dict[str, np.ndarray]


@dataclass
class StreamCounts:
    """What the link has seen: messages, good frames, what it dropped and why, connections and losses."""

    messages: int = 0
    frames: int = 0
    malformed: int = 0
    refused_version: int = 0
    connections: int = 0
    losses: int = 0
    stale_reads: int = 0
    drop_reasons: deque[str] = field(default_factory=lambda: deque(maxlen=16))


class _Lost(Exception):
    """The stream is unusable for a reason the operator should read; close it and dial again."""


class ArkitLink:
    """The connection; devices ``attach`` their lifecycles, ``start`` it, and read the newest frames."""

    def __init__(self, config: LinkConfig, *, clock: Clock, alignment: WorldAlignment | None = None) -> None:
        self.config = config
        self.clock = clock
        self.counts = StreamCounts()
        self.offset = OffsetEstimator()
        self.alignment = alignment or WorldAlignment()
        self._last_phone_s = float("-inf")
        self._lifecycles: list[DeviceLifecycle] = []
        self._frames: deque[StreamFrame] = deque(maxlen=config.keep_frames)
        self._next_index = 0
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task | None = None
        self._ws: ClientConnection | None = None
        self._first_outcome = threading.Event()
        self._connected = False
        self._last_error = ""
        self._recorder: Recorder | None = None
        self._record_lock = threading.Lock()  # a recording is swapped or closed between two frames, never in one
        self.recording_error = ""
        self._closing = False

    # -- devices' side ------------------------------------------------------------------------------------

    def attach(self, lifecycle: DeviceLifecycle) -> None:
        """Drive ``lifecycle`` from the stream: connected while frames can flow, fault with a reason when lost."""
        with self._lock:
            self._lifecycles.append(lifecycle)

    def start(self) -> str | None:
        """Dial the phone (once; later calls wait for the same outcome); None when connected, else why not.

        When the first attempt fails the thread keeps dialling with back-off, and a later connection moves the
        attached lifecycles to connected.
        """
        with self._lock:
            if self._thread is None:
                self._closing = False
                self._first_outcome.clear()
                self._thread = threading.Thread(target=self._run_loop, name="arkit-link", daemon=True)
                self._thread.start()
        # Waiting for the first dial on the wall clock: connect() is a blocking setup call by contract.
        self._first_outcome.wait(self.config.open_timeout_s + 1.0)
        with self._lock:
            if self._connected:
                return None
            return self._last_error or f"ARKit stream {self.config.url}: no answer in {self.config.open_timeout_s:g} s"

    def close(self) -> None:
        """Stop the thread, close the connection and the recorder, and disconnect every attached lifecycle."""
        with self._lock:
            self._closing = True
            loop, task, thread = self._loop, self._task, self._thread
        if loop is not None and task is not None:
            loop.call_soon_threadsafe(task.cancel)
        if thread is not None:
            thread.join(timeout=self.config.open_timeout_s + 2.0)
        with self._lock:
            self._thread = None
            self._connected = False
            for life in self._lifecycles:
                life.go("disconnect", "closed")
        self.set_recorder(None)

    def set_recorder(self, recorder: Recorder | None) -> None:
        """Write every valid frame from now on to ``recorder`` (None stops recording and closes the last one)."""
        with self._record_lock:
            previous, self._recorder = self._recorder, recorder
            if previous is not None and previous is not recorder:
                previous.close()

    def frames_after(self, index: int) -> list[StreamFrame]:
        """Kept frames whose index is at least ``index``, oldest first."""
        with self._lock:
            return [f for f in self._frames if f.index >= index]

    @property
    def next_index(self) -> int:
        """The index the next frame will get (a cursor that skips every frame received so far)."""
        with self._lock:
            return self._next_index

    def latest(self) -> StreamFrame | None:
        """The newest frame, or None before the first."""
        with self._lock:
            return self._frames[-1] if self._frames else None

    def stamp(self, frame: StreamFrame) -> float:
        """When ``frame`` was captured, on the injected clock (phone timestamp plus the current offset)."""
        with self._lock:
            offset = self.offset.offset
        return frame.header.timestamp + (offset if offset is not None else frame.arrival - frame.header.timestamp)

    def is_stale(self, frame: StreamFrame | None) -> bool:
        """Whether ``frame`` is missing or older than ``stale_s``: a dropout for the reader (and counted)."""
        stale = frame is None or self.clock.now() - self.stamp(frame) > self.config.stale_s
        if stale:
            with self._lock:
                self.counts.stale_reads += 1
        return stale

    def send_control(self, message: dict) -> None:
        """Send a control message (``{"type": "zoom", "zoom": 2.0}``) to the phone if connected; else drop it."""
        with self._lock:
            loop, ws = self._loop, self._ws
        if loop is None or ws is None:
            return
        text = json.dumps({"version": VERSION, **message})
        asyncio.run_coroutine_threadsafe(self._send_quietly(ws, text), loop)

    @property
    def reason(self) -> str:
        """Why the stream is down ("" while connected)."""
        with self._lock:
            return "" if self._connected else self._last_error

    # -- the I/O thread -----------------------------------------------------------------------------------

    def _run_loop(self) -> None:
        loop = asyncio.new_event_loop()
        try:
            with self._lock:
                self._loop = loop
                self._task = loop.create_task(self._dial_forever())
                task = self._task
            loop.run_until_complete(asyncio.gather(task, return_exceptions=True))
        finally:
            with self._lock:
                self._loop, self._task, self._ws = None, None, None
            loop.close()

    async def _dial_forever(self) -> None:
        delay = self.config.backoff_initial_s
        while True:
            try:
                async with connect(self.config.url, open_timeout=self.config.open_timeout_s, proxy=None,
                                   compression=None, max_size=MAX_MESSAGE_BYTES, ping_interval=None) as ws:
                    self._on_connected(ws)
                    delay = self.config.backoff_initial_s
                    await self._receive(ws)
            except asyncio.CancelledError:
                return
            except _Lost as exc:
                self._on_lost(str(exc), delay)
            except websockets.ConnectionClosed as exc:
                why = f"{exc.rcvd.code} {exc.rcvd.reason}".strip() if exc.rcvd is not None else "no close frame"
                self._on_lost(f"the phone closed the stream ({why})", delay)
            except (OSError, TimeoutError, websockets.WebSocketException) as exc:
                self._on_lost(f"cannot connect ({type(exc).__name__}: {exc})", delay)
            except Exception as exc:  # anything else is still a lost stream with a reason, never a dead thread
                self._on_lost(f"stream failed ({type(exc).__name__}: {exc})", delay)
            # The back-off waits on the wall clock inside the I/O thread: it paces dialling a real socket.
            await asyncio.sleep(delay)
            delay = min(delay * 2.0, self.config.backoff_max_s)

    async def _receive(self, ws: ClientConnection) -> None:
        while True:
            try:
                # A read bounded by silence_s (wall time in the I/O thread): an open but silent stream is lost.
                data = await asyncio.wait_for(ws.recv(), timeout=self.config.silence_s)
            except TimeoutError:
                raise _Lost(f"no frame for {self.config.silence_s:g} s") from None
            refused = self._on_message(data)
            if refused:
                await ws.close(1002, "unsupported protocol version")
                raise _Lost(refused)

    @staticmethod
    async def _send_quietly(ws: ClientConnection, text: str) -> None:
        try:
            await ws.send(text)
        except websockets.ConnectionClosed:  # a control lost with its connection is re-sent by nobody: by design
            pass

    def _on_connected(self, ws: ClientConnection) -> None:
        with self._lock:
            self._ws = ws
            self._connected = True
            self._last_error = ""
            self.counts.connections += 1
            self.offset.reset()
            for life in self._lifecycles:
                life.go("clear_fault" if life.state == "fault" else "connect")
        self._first_outcome.set()

    def _on_lost(self, what: str, retry_s: float) -> None:
        reason = f"ARKit stream {self.config.url}: {what}; dialling again in {retry_s:.1f} s"
        with self._lock:
            was_connected, self._connected, self._ws = self._connected, False, None
            self._last_error = reason
            if was_connected:
                self.counts.losses += 1
            if not self._closing:
                for life in self._lifecycles:
                    if life.live:
                        life.go("raise_fault", reason)
                    elif life.state == "fault":
                        life.reason = reason
        self._first_outcome.set()

    def _on_message(self, data: bytes | str) -> str | None:
        """Keep one message's frame, or count and drop it; the reason to close the stream if it must be closed."""
        arrival = self.clock.now()
        try:
            raw, jpeg = split_message(data)
            header = parse_header(raw)
            image = _decode_jpeg(jpeg, header)
        except VersionError as exc:
            with self._lock:
                self.counts.messages += 1
                self.counts.refused_version += 1
                self.counts.drop_reasons.append(str(exc))
            return f"refused: {exc}"
        except ProtocolError as exc:
            with self._lock:
                self.counts.messages += 1
                self.counts.malformed += 1
                self.counts.drop_reasons.append(str(exc))
            return None
        if header.timestamp < self._last_phone_s:  # the phone's clock went back: a new ARKit session, a new world
            self.alignment.reset()
        self._last_phone_s = header.timestamp
        pose = self.alignment.to_odom(pose_from_arkit(header.camera_to_world), tracking=header.tracking,
                                      stamp=header.timestamp)
        joints = {} if header.tracking == "not_available" else joints_in_camera(header.joints_world,
                                                                               header.camera_to_world)
        self._record(raw, jpeg, arrival)
        with self._lock:
            self.counts.messages += 1
            self.counts.frames += 1
            self.offset.add(header.timestamp, arrival)
            self._frames.append(StreamFrame(self._next_index, header, arrival, image, pose, joints))
            self._next_index += 1
        return None

    def _record(self, raw: bytes, jpeg: bytes, arrival: float) -> None:
        with self._record_lock:
            if self._recorder is None:
                return
            try:
                self._recorder.write(raw, jpeg, arrival)
            except OSError as exc:  # a full disk ends the recording, never the stream
                self.recording_error = f"recording stopped: {exc}"
                self._recorder = None


def _decode_jpeg(jpeg: bytes, header: FrameHeader) -> np.ndarray:
    if not jpeg.startswith(JPEG_MAGIC):
        raise ProtocolError(f"the {len(jpeg)} bytes after the header are not a JPEG")
    image = cv2.imdecode(np.frombuffer(jpeg, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ProtocolError(f"the JPEG ({len(jpeg)} bytes) does not decode")
    if image.shape[:2] != (header.height, header.width):
        raise ProtocolError(f"the JPEG is {image.shape[1]}x{image.shape[0]}, the header says "
                            f"{header.width}x{header.height}")
    return image
