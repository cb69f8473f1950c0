"""Close-up renderers per casualty: what a zoomed camera films of the face and of the chest.

Each renderer is a pure function of mission time, seeded per casualty, so a window's frames do not
depend on when the camera happened to be read.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from hardware.sim.face_view import FaceView, FaceViewConfig
from hardware.sim.world import World

CloseUp = Callable[[float], np.ndarray]


def close_up_renderers(world: World, seed: int) -> dict[tuple[str, str], CloseUp]:
    """(casualty name, view) -> renderer, for every casualty in the world."""
    out: dict[tuple[str, str], CloseUp] = {}
    for index, casualty in enumerate(world.casualties):
        face = FaceView(FaceViewConfig(heart_rate_bpm=casualty.vitals.heart_rate_bpm, skin_tone=casualty.skin_tone,
                                       seed=seed * 1000 + index))
        out[(casualty.name, "face")] = face.frame
    return out
