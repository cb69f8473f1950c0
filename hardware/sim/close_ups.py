"""Close-up renderers per casualty: what a zoomed camera films of the face and of the chest.

Each renderer is a pure function of the time since the camera began filming that close-up, seeded per
casualty, so a window's frames do not depend on when the camera happened to be read, and a scripted body
motion ("shift") happens while the chest is being filmed.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from hardware.sim.chest_view import ChestView, ChestViewConfig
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
        v = casualty.vitals
        chest = ChestView(ChestViewConfig(rate_bpm=v.respiration_rate_bpm, pattern=v.breathing, body_motion=v.body_motion,
                                          seed=seed * 1000 + index))
        out[(casualty.name, "chest")] = chest.frame
    return out
