"""Time skeleton triangulation (17 joints) for 8, 16 and 24 views and print a table with ratios.

The baseline, measured in the same process on the same inputs, is a plain DLT of every joint from all of
its views (no robustness). The rows are the default consensus estimator, the same without mirror
lending, the thesis' RANSAC (48 iterations), and the whole pipeline (``assess_amputations``: the default
triangulation, each joint's covariance and the per-limb likelihood decision; target 20 ms at 24 views). Inputs are a supine casualty seen from a 2.5 m circle at
1.0 m height by the simulated keypoint model with 20 % confident wrong-limb predictions. The process is
pinned to one core where the OS allows it.

    /work/venv/bin/python bench/amputation_speed.py --repeats 30
    /work/venv/bin/python bench/amputation_speed.py --repeats 30 --clock cpu   # when others load the machine
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

# ``python bench/amputation_speed.py`` puts bench/ on the path, where a script named like a package
# (bench/mission.py) would shadow it: drop this directory so the project's packages are found.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from hardware.geometry import look_at  # noqa: E402
from hardware.frames import CameraFrame, Intrinsics  # noqa: E402
from hardware.sim.body import skeleton  # noqa: E402
from hardware.sim.keypoint_model import SimKeypointModel  # noqa: E402
from hardware.sim.world import Casualty  # noqa: E402
from skills.physiology.amputation import assess_amputations  # noqa: E402
from skills.physiology.keypoints import COCO_LIMB_MIRROR  # noqa: E402
from skills.physiology.triangulation import Camera, RansacConfig, triangulate_dlt, triangulate_skeleton  # noqa: E402

INTRINSICS = Intrinsics(fx=520.0, fy=520.0, cx=320.0, cy=240.0, width=640, height=480)


def views(n: int) -> tuple[list[Camera], np.ndarray]:
    """n calibrated views of a supine casualty and the simulated detector's keypoints (n x 17 x 3)."""
    casualty = Casualty("c", 4.0, -2.0, heading=0.7, posture="supine")
    hip = skeleton(casualty).hip_centre
    model = SimKeypointModel([casualty], seed=3, outlier_rate=0.2)
    image = np.zeros((INTRINSICS.height, INTRINSICS.width, 3), dtype=np.uint8)
    cams, kps = [], []
    for i, a in enumerate(np.linspace(0.0, 2 * np.pi, n, endpoint=False)):
        pose = look_at(hip + np.array([2.5 * np.cos(a), 2.5 * np.sin(a), 1.0]), hip)
        people = model.detect(CameraFrame(0.5 * i, image, INTRINSICS, pose))
        cams.append(Camera.from_pose(INTRINSICS.matrix(), pose))
        kps.append(people[0].keypoints if people else np.zeros((17, 3)))
    return cams, np.array(kps)


def plain_dlt(cams: list[Camera], kps: np.ndarray) -> np.ndarray:
    """The baseline: every joint by one DLT over all views."""
    projections = np.stack([c.projection for c in cams])
    return np.array([triangulate_dlt(projections, kps[:, j, :2]) for j in range(kps.shape[1])])


def median_ms(fn: Callable[[], object], repeats: int, clock: Callable[[], float] = time.perf_counter) -> float:
    """Median time of ``fn`` in milliseconds by ``clock``, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        start = clock()
        fn()
        times.append(clock() - start)
    return 1000.0 * float(np.median(times))


def main() -> None:
    """Measure and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="wall time (default), or this process's CPU time: on a machine others load, wall time "
                        "counts the waits for the core and CPU time does not")
    args = parser.parse_args()
    clock = time.perf_counter if args.clock == "wall" else time.process_time
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    methods: dict[str, Callable[[list[Camera], np.ndarray], object]] = {
        "plain DLT (baseline)": plain_dlt,
        "consensus + mirror (default)": lambda c, k: triangulate_skeleton(c, k, mirror=COCO_LIMB_MIRROR),
        "consensus, no mirror": lambda c, k: triangulate_skeleton(c, k),
        "thesis RANSAC": lambda c, k: triangulate_skeleton(c, k, config=RansacConfig(method="thesis")),
        "whole pipeline (decision)": lambda c, k: assess_amputations(c, k),
    }
    counts = (8, 16, 24)
    inputs = {n: views(n) for n in counts}
    print(f"amputation_speed: 17 joints, median {args.clock} time of {args.repeats} runs, one core")
    print(f"{'method':<30}" + "".join(f"{f'{n} views ms':>14}{'x base':>8}" for n in counts))
    baseline: dict[int, float] = {}
    for name, fn in methods.items():
        row = f"{name:<30}"
        for n in counts:
            cams, kps = inputs[n]
            ms = median_ms(lambda: fn(cams, kps), args.repeats, clock)
            baseline.setdefault(n, ms)
            row += f"{ms:>14.2f}{ms / baseline[n]:>8.1f}"
        print(row)


if __name__ == "__main__":
    main()
