"""The phone as two of the mission's devices over one stream: the gimbal camera and ARKit body tracking.

Both read the same :class:`~hardware.arkit.link.ArkitLink`; each has its own lifecycle, which the link drives
(connected while the stream flows, fault with the reason when it is lost). A frame older than the link's
``stale_s`` is a dropout: ``capture()`` gives None and ``read()`` gives no joints, as the simulated devices do.
"""

from __future__ import annotations

import numpy as np

from hardware.arkit.link import ArkitLink, StreamFrame
from hardware.frames import CameraFrame, Intrinsics
from hardware.interfaces import ArkitReading
from hardware.lifecycle import DeviceLifecycle


class ArkitCamera:
    """The phone's camera: each received JPEG as a ``CameraFrame`` with intrinsics and OpenCV-axes pose."""

    def __init__(self, link: ArkitLink, *, name: str = "gimbal_camera", fps: float = 30.0) -> None:
        self.name = name
        self.lifecycle = DeviceLifecycle(name)
        self.link = link
        self.fps = float(fps)
        self.zoom = 1.0
        self._cursors: dict[str, int] = {}
        self._last_stamps: dict[str, float] = {}
        self.out_of_order = 0  # frames dropped because the offset estimate would have stamped them out of order
        self._zoom_before: float | None = None  # the zoom before a request the phone has not applied yet
        self.stale_zoom = 0  # frames dropped because they still showed the zoom before a request
        link.attach(self.lifecycle)

    def connect(self) -> str | None:
        """Dial the phone (shared with the ARKit device); None when connected, else why not."""
        return self.link.start()

    def close(self) -> None:
        """Close the shared stream."""
        self.link.close()

    def read_new(self, max_frames: int = 64, consumer: str = "") -> list[CameraFrame]:
        """Frames received since ``consumer`` last read (the newest ``max_frames``), oldest first.

        Stamps come from the clock-offset estimate of the moment of reading; when a less delayed frame lowered
        the estimate since the last read, a frame could be stamped before one ``consumer`` already has: such a
        frame is dropped (and counted in ``out_of_order``), so each consumer's stamps only increase.
        """
        start = self._cursors.get(consumer, 0)
        frames = self.link.frames_after(start)
        self._cursors[consumer] = frames[-1].index + 1 if frames else max(start, self.link.next_index)
        if max_frames <= 0:
            return []
        out = []
        last = self._last_stamps.get(consumer, float("-inf"))
        for frame in (self._frame(f) for f in frames[-max_frames:]):
            if self._zoom_before is not None:
                if abs(frame.zoom - self._zoom_before) < 1e-9:
                    self.stale_zoom += 1
                    continue
                self._zoom_before = None  # the phone applied the request
            if frame.stamp <= last:
                self.out_of_order += 1
                continue
            out.append(frame)
            last = frame.stamp
        self._last_stamps[consumer] = last
        return out

    def capture(self) -> CameraFrame | None:
        """The newest frame, or None when there is none or it is stale (a dropout)."""
        frame = self.link.latest()
        if frame is None or self.link.is_stale(frame):
            return None
        return self._frame(frame)

    def set_zoom(self, zoom: float) -> None:
        """Ask the phone for this zoom factor; frames report the zoom (and intrinsics) the phone applied.

        Until a frame arrives at a zoom other than the one before the request, the phone has not applied it: such
        frames show the old view and are dropped (``stale_zoom``), so a window never mixes the two views.
        """
        zoom = max(float(zoom), 1.0)
        if zoom != self.zoom:
            self._zoom_before = self.zoom if self._zoom_before is None else self._zoom_before
        self.zoom = zoom
        self.link.send_control({"type": "zoom", "zoom": self.zoom})

    def _frame(self, frame: StreamFrame) -> CameraFrame:
        h = frame.header
        return CameraFrame(stamp=self.link.stamp(frame), image=frame.image,
                           intrinsics=Intrinsics(h.fx, h.fy, h.cx, h.cy, h.width, h.height),
                           camera_to_world=frame.camera_to_world, zoom=h.zoom, source=f"{self.name}:arkit:{h.sequence}")


class ArkitBodyTracker:
    """ARKit's body anchor: the hip, chest and face joints in the camera frame of the newest fresh frame."""

    def __init__(self, link: ArkitLink, *, name: str = "arkit") -> None:
        self.name = name
        self.lifecycle = DeviceLifecycle(name)
        self.link = link
        link.attach(self.lifecycle)

    def connect(self) -> str | None:
        """Dial the phone (shared with the camera); None when connected, else why not."""
        return self.link.start()

    def close(self) -> None:
        """Close the shared stream."""
        self.link.close()

    def read(self) -> ArkitReading:
        """The newest reading; no joints when no body is tracked or the newest frame is stale (a dropout)."""
        frame = self.link.latest()
        if frame is None or self.link.is_stale(frame):
            pose = frame.camera_to_world if frame is not None else np.eye(4)
            return ArkitReading(stamp=self.link.clock.now(), joints_in_camera={}, camera_to_world=pose)
        return ArkitReading(stamp=self.link.stamp(frame), joints_in_camera=dict(frame.joints_in_camera),
                            camera_to_world=frame.camera_to_world)
