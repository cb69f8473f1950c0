"""A simulated camera frame whose image is rendered the first time someone reads it.

Most scene frames a simulated camera exposes are never looked at: the multi-view window keeps frames for
their poses (the simulated keypoint model reads the true skeletons, not pixels), and frames of the settling
time are dropped. Rendering is a pure function of what the camera knew when the frame was exposed (pose,
intrinsics, seed), so rendering later, on whichever thread first reads ``image``, gives the same bytes.
"""

from __future__ import annotations

import threading
from typing import Any, Callable

import numpy as np

from hardware.frames import CameraFrame, Intrinsics


class LazyCameraFrame(CameraFrame):
    """A :class:`CameraFrame` with ``image`` rendered on first access by ``render`` (then kept)."""

    def __init__(self, stamp: float, image: np.ndarray | None = None, intrinsics: Intrinsics | None = None,
                 camera_to_world: np.ndarray | None = None, zoom: float = 1.0, source: str = "", *,
                 render: Callable[[], np.ndarray] | None = None) -> None:
        if (image is None) == (render is None):
            raise ValueError("LazyCameraFrame needs exactly one of image and render")
        if intrinsics is None or camera_to_world is None:
            raise ValueError("LazyCameraFrame needs intrinsics and camera_to_world")
        for name, value in (("stamp", stamp), ("intrinsics", intrinsics), ("camera_to_world", camera_to_world),
                            ("zoom", zoom), ("source", source), ("_image", image), ("_render", render),
                            ("_lock", threading.Lock())):
            object.__setattr__(self, name, value)

    @property
    def image(self) -> np.ndarray:  # type: ignore[override]
        """The rendered H x W x 3 uint8 BGR image (rendered once, by the first reader)."""
        if self._image is None:
            with self._lock:  # a tag worker and a skill may read the same frame; render it once
                if self._image is None:
                    object.__setattr__(self, "_image", self._render())
                    object.__setattr__(self, "_render", None)
        return self._image

    @property
    def rendered(self) -> bool:
        """Whether the image exists yet (for tests and benches: reading ``image`` renders it)."""
        return self._image is not None

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickles as the plain frame it stands for (the render closure stays behind)."""
        return (CameraFrame, (self.stamp, self.image, self.intrinsics, self.camera_to_world, self.zoom, self.source))
