"""Close-up renderers per casualty: what a zoomed camera films of the face and of the chest.

Each renderer is a pure function of the time since the camera began filming that close-up, seeded per
casualty, so a window's frames do not depend on when the camera happened to be read, and a scripted body
motion ("shift") happens while the chest is being filmed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from hardware.sim.chest_view import ChestView, ChestViewConfig
from hardware.sim.face_view import FaceView, FaceViewConfig
from hardware.sim.world import World

CloseUp = Callable[[float], np.ndarray]


@dataclass(frozen=True)
class SizedCloseUp:
    """A close-up renderer that knows the size of its images before rendering one.

    The camera needs a frame's intrinsics when it exposes it, but the pixels only when someone reads them;
    knowing the size lets it defer the render (a window's settling frames are dropped unread, and the skill
    that reads the rest renders them on its own thread).
    """

    render: CloseUp
    size: tuple[int, int]  # (width, height)

    def __call__(self, t: float) -> np.ndarray:
        return self.render(t)


def close_up_renderers(world: World, seed: int) -> dict[tuple[str, str], CloseUp]:
    """(casualty name, view) -> renderer, for every casualty in the world."""
    out: dict[tuple[str, str], CloseUp] = {}
    for index, casualty in enumerate(world.casualties):
        face = FaceView(FaceViewConfig(heart_rate_bpm=casualty.vitals.heart_rate_bpm, skin_tone=casualty.skin_tone,
                                       seed=seed * 1000 + index))
        out[(casualty.name, "face")] = SizedCloseUp(face.frame, (face.config.width, face.config.height))
        v = casualty.vitals
        chest = ChestView(ChestViewConfig(rate_bpm=v.respiration_rate_bpm, pattern=v.breathing, body_motion=v.body_motion,
                                          seed=seed * 1000 + index))
        out[(casualty.name, "chest")] = SizedCloseUp(chest.frame, (chest.config.width, chest.config.height))
    return out
