"""Peak memory and speed of the robust respiration estimator against a stacked-flow baseline.

The baseline is Algorithm 1 as written (``method="thesis"``): it keeps the flow-angle field of every frame
(T x H x W) for its per-pixel FFT, so its memory grows with length x resolution. The robust estimator folds
each frame into fixed-size spectral sums. Frames are rendered on the fly so the clip itself is never held.

    python bench/respiration_speed.py          # 30/60/120 s at 160 px, 30 s at 160/240/320 px
    python bench/respiration_speed.py --quick  # 30/60 s and 160/240 px only

Tables: peak traced memory (MB) per run, the robust/baseline ratio, growth against the first row; then
CPU time per second of video for the whole robust skill against bare Farneback flow on the same frames, on one
core (OpenCV and BLAS limited to one thread), each the fastest of three interleaved runs.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, as the issue asks: no BLAS thread pool in the CPU time

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from hardware.sim.chest_view import ChestView, ChestViewConfig  # noqa: E402
from skills.physiology.respiration import RespirationEstimator, RobustParams  # noqa: E402
from skills.physiology.respiration_common import FarnebackParams, prepare_gray  # noqa: E402
from skills.physiology.respiration_thesis import ThesisEstimator, ThesisParams  # noqa: E402

FPS = 15.0


def peak_mb(method: str, *, seconds: float, width: int) -> float:
    """Peak traced memory while one window streams through the estimator and its result is computed."""
    view = ChestView(ChestViewConfig(rate_bpm=18.0, width=width, height=width * 3 // 4, seed=77))
    estimator = (RespirationEstimator(RobustParams(analysis_width=width)) if method == "robust"
                 else ThesisEstimator(ThesisParams(analysis_width=width)))
    tracemalloc.start()
    tracemalloc.reset_peak()
    for i in range(int(seconds * FPS)):
        estimator.push(i / FPS, view.frame(i / FPS))
    estimator.result()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 1e6


def speed(seconds: float = 20.0, width: int = 160, repeats: int = 3) -> tuple[float, float]:
    """(robust skill, bare Farneback) seconds of CPU per second of video on pre-rendered frames.

    Each is the fastest of ``repeats`` interleaved runs: on a shared machine a run is only ever slowed down
    (cache and core contention), so the minimum is the closest to the code's own cost.
    """
    view = ChestView(ChestViewConfig(rate_bpm=18.0, width=width, height=width * 3 // 4, seed=78))
    stamps = np.arange(int(seconds * FPS)) / FPS
    frames = [view.frame(float(t)) for t in stamps]
    flow = FarnebackParams()
    bare, robust = float("inf"), float("inf")
    for _ in range(repeats):
        start = time.process_time()
        grays = [prepare_gray(f, width=width) for f in frames]
        for a, b in zip(grays, grays[1:]):
            flow.flow(a, b)
        bare = min(bare, time.process_time() - start)
        start = time.process_time()
        estimator = RespirationEstimator(RobustParams(analysis_width=width))
        for t, f in zip(stamps, frames):
            estimator.push(float(t), f)
        estimator.result()
        robust = min(robust, time.process_time() - start)
    return robust / seconds, bare / seconds


def main() -> None:
    """Print the memory table and the speed ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter windows and fewer resolutions")
    parser.add_argument("--speed-only", action="store_true", help="only the CPU-time ratio, not the memory table")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    lengths = (30.0, 60.0) if args.quick else (30.0, 60.0, 120.0)
    widths = (160, 240) if args.quick else (160, 240, 320)
    runs = [(s, 160) for s in lengths] + [(30.0, w) for w in widths[1:]]
    if args.speed_only:
        runs = []
    print(f"{'window':>7s} {'width':>6s} {'robust MB':>10s} {'stacked MB':>11s} {'robust/stacked':>15s} "
          f"{'robust growth':>14s} {'stacked growth':>15s}")
    first: tuple[float, float] | None = None
    for seconds, width in runs:
        robust, stacked = peak_mb("robust", seconds=seconds, width=width), peak_mb("thesis", seconds=seconds, width=width)
        first = first or (robust, stacked)
        print(f"{seconds:6.0f}s {width:6d} {robust:10.1f} {stacked:11.1f} {robust / stacked:15.3f} "
              f"{robust / first[0]:13.2f}x {stacked / first[1]:14.2f}x")
    robust_s, bare_s = speed()
    print()
    print(f"CPU per second of video at 160 px (15 fps): robust skill {robust_s * 1e3:.0f} ms, bare Farneback "
          f"{bare_s * 1e3:.0f} ms, ratio {robust_s / bare_s:.2f}x")


if __name__ == "__main__":
    main()
