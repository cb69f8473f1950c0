"""Per-call cost of the simulator's renderers and models, new code path against the frozen one it replaced.

    python bench/render_speed.py [--repeat N]

The reference code paths are the renderers as they were before they were made faster
(``tests/support/sim_reference``, which ``tests/test_sim_render_equality.py`` proves byte-equal to the new
ones). Both run in this process on the same inputs, interleaved, so the ratio holds on a loaded machine;
times are CPU time of this thread (``time.thread_time``), milliseconds per call.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

import numpy as np  # noqa: E402

from backends.sim import load_scenario  # noqa: E402
from hardware.clock import SimClock  # noqa: E402
from hardware.frames import CameraFrame  # noqa: E402
from hardware.sim.cameras import CameraModel, SimArkit, SimCamera  # noqa: E402
from hardware.sim.chest_view import ChestView, ChestViewConfig  # noqa: E402
from hardware.sim.face_view import FaceView, FaceViewConfig  # noqa: E402
from hardware.sim.keypoint_model import SimKeypointModel  # noqa: E402
from tests.support.sim_reference import cameras as ref_cameras  # noqa: E402
from tests.support.sim_reference import chest_view as ref_chest  # noqa: E402
from tests.support.sim_reference import face_view as ref_face  # noqa: E402
from tests.support.sim_reference import keypoint_model as ref_keypoints  # noqa: E402
from tests.test_sim_render_equality import _camera_poses  # noqa: E402


def _cpu_ms(calls: list[Callable[[], object]]) -> float:
    start = time.thread_time()
    for call in calls:
        call()
    return (time.thread_time() - start) / len(calls) * 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="interleaved rounds of old and new (default 3)")
    args = parser.parse_args()
    scenario = load_scenario(str(ROOT / "scenarios" / "site_12.yaml"))
    world = scenario.world
    times = [i / 15.0 for i in range(60)]
    cases: list[tuple[str, Callable[[], list], Callable[[], list]]] = []

    chest_kw = {"seed": 5, "pattern": "irregular"}
    new_chest, old_chest = ChestView(ChestViewConfig(**chest_kw)), ref_chest.ChestView(ref_chest.ChestViewConfig(**chest_kw))
    cases.append(("chest view frame 160x120", lambda: [lambda t=t: new_chest.frame(t) for t in times],
                  lambda: [lambda t=t: old_chest.frame(t) for t in times]))
    new_face, old_face = FaceView(FaceViewConfig(seed=5)), ref_face.FaceView(ref_face.FaceViewConfig(seed=5))
    cases.append(("face view frame 128x128", lambda: [lambda t=t: new_face.frame(t) for t in times],
                  lambda: [lambda t=t: old_face.frame(t) for t in times]))

    poses = _camera_poses(world, 60, seed=5)
    k = CameraModel().intrinsics(1.5)
    frames = [CameraFrame(stamp=0.5 * i, image=np.zeros((1, 1, 3), np.uint8), intrinsics=k, camera_to_world=p)
              for i, p in enumerate(poses)]
    new_kp = SimKeypointModel(world.casualties, seed=12)
    old_kp = ref_keypoints.SimKeypointModel(world.casualties, seed=12)
    cases.append(("keypoint model, 12 bodies", lambda: [lambda f=f: new_kp.detect(f) for f in frames],
                  lambda: [lambda f=f: old_kp.detect(f) for f in frames]))

    clock, state = SimClock(), {"pose": poses[0]}
    camera = SimCamera(name="gimbal_camera", world=world, clock=clock, model=CameraModel(),
                       pose=lambda: (state["pose"], state["pose"]), seed=1)
    new_arkit = SimArkit(world=world, clock=clock, camera=camera, seed=3)
    old_arkit = ref_cameras.SimArkit(world=world, clock=clock, camera=camera, seed=3)

    def arkit_calls(arkit) -> list[Callable[[], object]]:
        def read(pose: np.ndarray) -> object:
            state["pose"] = pose
            return arkit.read()
        return [lambda p=p: read(p) for p in poses]

    cases.append(("ARKit read, 12 bodies", lambda: arkit_calls(new_arkit), lambda: arkit_calls(old_arkit)))

    def exposed(read: bool) -> list[Callable[[], object]]:
        """One second of scene frames, none read (the multi-view window keeps them for their poses); before: all rendered."""
        def second() -> None:
            clock.advance(1.0)
            for frame in camera.read_new(consumer="bench"):
                if read:
                    frame.image  # noqa: B018  (reading the pixels renders them)
        return [second for _ in range(4)]

    cases.append(("scene frames, 1 s at 15 fps, unread", lambda: exposed(False), lambda: exposed(True)))

    totals = {name: [0.0, 0.0] for name, _, _ in cases}
    for _ in range(args.repeat):
        for name, new, old in cases:
            totals[name][0] += _cpu_ms(new()) / args.repeat
            totals[name][1] += _cpu_ms(old()) / args.repeat
    print(f"{'call':<38}{'reference ms':>14}{'new ms':>10}{'new / reference':>17}")
    for name, (new_ms, old_ms) in totals.items():
        print(f"{name:<38}{old_ms:>14.3f}{new_ms:>10.3f}{new_ms / old_ms:>16.2f}x")
    print("reference: tests/support/sim_reference (the code before); CPU ms of this thread per call")
    return 0


if __name__ == "__main__":
    sys.exit(main())
