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
    """A :class:`CameraFrame` with ``image`` rendered on first access by ``render`` (then kept).

    ``render_ahead`` marks a frame taken for its pixels (a close-up), which a skill process may render before
    anyone reads it; a scene frame is often kept only for its pose, and rendering it ahead would be waste.
    """

    def __init__(self, stamp: float, image: np.ndarray | None = None, intrinsics: Intrinsics | None = None,
                 camera_to_world: np.ndarray | None = None, zoom: float = 1.0, source: str = "", *,
                 render: Callable[[], np.ndarray] | None = None, render_ahead: bool = False) -> None:
        if (image is None) == (render is None):
            raise ValueError("LazyCameraFrame needs exactly one of image and render")
        if intrinsics is None or camera_to_world is None:
            raise ValueError("LazyCameraFrame needs intrinsics and camera_to_world")
        for name, value in (("stamp", stamp), ("intrinsics", intrinsics), ("camera_to_world", camera_to_world),
                            ("zoom", zoom), ("source", source), ("_image", image), ("_render", render),
                            ("render_ahead", render_ahead), ("_lock", threading.Lock())):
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
    def recipe(self) -> Callable[[], np.ndarray] | None:
        """What renders the image (None once it is rendered): a value that can travel to a skill process."""
        return self._render

    def provide(self, image: np.ndarray) -> None:
        """Keep ``image``, rendered elsewhere from this frame's recipe (a skill process rendering ahead of the
        window's end); a frame already rendered keeps its own (the same bytes)."""
        with self._lock:
            if self._image is None:
                object.__setattr__(self, "_image", image)
                object.__setattr__(self, "_render", None)

    @property
    def rendered(self) -> bool:
        """Whether the image exists yet (for tests and benches: reading ``image`` renders it)."""
        return self._image is not None

    def reduce_for_transport(self) -> tuple[Any, ...] | None:
        """How the frame travels to a skill process unrendered: as its recipe, rendered there if read (None
        when it is rendered already: it then travels as the plain frame, image and all)."""
        render = self._render
        if render is None:
            return None
        return (_unrendered, (self.stamp, self.intrinsics, self.camera_to_world, self.zoom, self.source, render,
                              self.render_ahead))

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickles as the plain frame it stands for (the render closure stays behind)."""
        return (CameraFrame, (self.stamp, self.image, self.intrinsics, self.camera_to_world, self.zoom, self.source))


def _unrendered(stamp: float, intrinsics: Intrinsics, camera_to_world: np.ndarray, zoom: float, source: str,
                render: Callable[[], np.ndarray], render_ahead: bool = False) -> LazyCameraFrame:
    """A frame rebuilt from its recipe (the other end of :meth:`LazyCameraFrame.reduce_for_transport`)."""
    return LazyCameraFrame(stamp, None, intrinsics, camera_to_world, zoom, source, render=render,
                           render_ahead=render_ahead)
