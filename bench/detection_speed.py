"""Classical people detection speed per 128 x 1024 panorama on one core, against numpy baselines.

Baselines run in the same process on the same frames (this machine is shared and noisy): one plain
numpy pass over the frame (norm of every point, the least any detector must do) and a 3x3 median filter
of the range image (scipy.ndimage), a typical cheap image operation. Detection is timed on the project's
own renderer and on the out-of-family generator's scenes (frozen set A: look-alikes in every scene, so
more pieces to judge). The target (30 ms) is for an idle core; on a loaded machine the wall-clock
milliseconds inflate, so the table also gives the thread's CPU milliseconds (``time.thread_time``: what the
step costs its own core, whoever else runs) and the target is judged on those. The ratio column is the
figure to compare between runs. Run: ``python bench/detection_speed.py``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy import ndimage  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection_eval import random_scene  # noqa: E402
from hardware.sim.ood_lidar.scenes import SceneSpec, render_scene  # noqa: E402
from hardware.sim.lidar import SimLidar  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402

TARGET_MS = 30.0


def best_ms(fn, frames, repeats: int = 5) -> tuple[float, float]:
    """Median over frames of the best of ``repeats`` runs, in wall-clock and in thread-CPU milliseconds."""
    wall, cpu = [], []
    for f in frames:
        runs, cpu_runs = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.thread_time()
            fn(f)
            runs.append(time.perf_counter() - t0)
            cpu_runs.append(time.thread_time() - c0)
        wall.append(min(runs))
        cpu.append(min(cpu_runs))
    return 1000.0 * float(np.median(wall)), 1000.0 * float(np.median(cpu))


def main() -> int:
    rng = np.random.default_rng(11)
    frames = [SimLidar(w, seed=i).scan(p, float(i)) for i, (w, p) in enumerate(random_scene(rng, False) for _ in range(8))]
    ood = [render_scene(SceneSpec(seed=100_000 + 2 * i + (i % 2), night=bool(i % 2))).frame for i in range(8)]
    detector = ClassicalPeopleDetector()
    rows = [
        ("numpy pass (|xyz| per pixel)", best_ms(lambda f: np.linalg.norm(f.xyz, axis=2), frames)),
        ("3x3 median of range (scipy)", best_ms(lambda f: ndimage.median_filter(f.range_m, size=3), frames)),
        ("classical detection, own renderer", best_ms(detector.detect, frames)),
        ("classical detection, out-of-family", best_ms(detector.detect, ood)),
        ("simulated OS1-128 scan", best_ms(lambda f: SimLidar(random_scene(np.random.default_rng(1), False)[0], seed=0).scan(f.sensor_to_world, 0.0), frames[:3], 2)),
    ]
    base = rows[0][1][1]
    print(f"128 x 1024 panoramas, {len(frames)} + {len(ood)} scenes, one thread; median of per-frame best-of-5")
    print(f"{'step':<36} {'ms/frame':>9} {'CPU ms':>7} {'x numpy pass (CPU)':>19}")
    for name, (ms, cpu) in rows:
        print(f"{name:<36} {ms:>9.2f} {cpu:>7.2f} {cpu / base:>19.1f}")
    worst = max(rows[2][1][1], rows[3][1][1])
    ok = worst < TARGET_MS
    print(f"classical detection target < {TARGET_MS:.0f} CPU ms:", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
