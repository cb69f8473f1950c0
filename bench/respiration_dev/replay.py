"""Flow once, tune many times: the dev clips' per-pair cell velocities cached on disk and replayed.

Why: rendering a dev clip and its dense flow are ~90 % of an evaluation, while the decisions being developed
(separation, confidence, rhythm gates) all act after the flow. A cached clip is the frame checks and, per
frame pair, the stamps, the cell velocities and the large-motion score: exactly what
``RespirationEstimator._fold`` consumes, so a replay gives the result the live estimator would (for the same
analysis width, grid, Farneback and large-motion settings, which the cache key holds).

    python bench/respiration_dev/replay.py --cache /tmp/resp_dev_cache --dev 8 --jobs 2 [--misses]
"""

from __future__ import annotations

import argparse
import bisect
import copy
import pickle
import sys
from multiprocessing import get_context
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # this checkout, not an installed copy
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from respiration_dev.clips import DevClip, DevScene, dev_set  # noqa: E402
from respiration_dev.evaluate import print_misses, report  # noqa: E402
from skills.physiology.respiration import RespirationEstimator, RobustParams, respiratory_distress  # noqa: E402
from skills.physiology.respiration_common import RespirationResult  # noqa: E402


class _Recorder(RespirationEstimator):
    """The live estimator, also keeping what each frame pair folds into the state."""

    def __init__(self, params: RobustParams | None = None) -> None:
        super().__init__(params)
        self.events: list[tuple[float, float, np.ndarray, float]] = []

    def _fold(self, stamp: float, prev_stamp: float, cells: np.ndarray, score: float) -> None:
        self.events.append((stamp, prev_stamp, cells.astype(np.float32), score))
        super()._fold(stamp, prev_stamp, cells, score)


def _key(params: RobustParams) -> str:
    """The settings the cached flow depends on."""
    return repr((params.analysis_width, params.cells_across, params.farneback, params.motion))


def record(clip: DevClip, cache: Path) -> Path:
    """Render ``clip``, run the live estimator and cache what it folded (skipped when cached already)."""
    path = cache / f"{clip.family}_{clip.seed}_{clip.width}x{clip.height}_{clip.fps:g}_{clip.duration_s:.2f}.pkl"
    if path.exists():
        return path
    scene = DevScene(clip)
    stamps = scene.stamps()
    estimator = _Recorder()
    for t in stamps:
        estimator.push(float(t), scene.frame(float(t)))
    state = {"key": _key(estimator.params), "truth": scene.truth(stamps), "checks": estimator.checks,
             "shape": None if estimator._prev is None else estimator._prev.shape, "t0": estimator._t0,
             "events": estimator.events, "live": estimator.result()}
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(state))
    tmp.replace(path)
    return path


def replay(path: Path, params: RobustParams | None = None) -> tuple[RespirationResult, dict]:
    """The estimator's result on a cached clip with ``params`` (post-flow settings only), and the truth."""
    state = pickle.loads(path.read_bytes())
    estimator = RespirationEstimator(params)
    if _key(estimator.params) != state["key"]:
        raise SystemExit(f"replay: {path} was cached with other flow settings; delete the cache")
    estimator.checks = copy.deepcopy(state["checks"])
    if state["shape"] is not None:
        estimator._start(np.zeros(state["shape"], np.uint8), state["t0"])
        for stamp, prev_stamp, cells, score in state["events"]:
            bisect.insort(estimator._detector.scores, score)
            estimator._fold(stamp, prev_stamp, cells.astype(np.float64), score)
    return estimator.result(), state["truth"]


def row(clip: DevClip, result: RespirationResult, truth: dict) -> dict:
    """The evaluation row of ``respiration_dev.evaluate``."""
    distress, _ = respiratory_distress(result)
    return {"clip": clip, "truth": truth, "rr": result.rr_bpm, "arrhythmic": result.arrhythmic,
            "apnoea": result.apnoea, "distress": distress, "confidence": result.confidence, "reason": result.reason,
            "diagnostics": result.diagnostics}


def _record_one(args: tuple[DevClip, Path]) -> Path:
    return record(*args)


def main() -> None:
    """Cache the dev set (rendering what is missing) and print its table from replays."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, required=True, help="directory of cached clips")
    parser.add_argument("--dev", type=int, default=8, help="clips per family")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--misses", action="store_true")
    args = parser.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    clips = dev_set(args.dev)
    with get_context("fork").Pool(max(1, args.jobs)) as pool:
        paths = pool.map(_record_one, [(c, args.cache) for c in clips], chunksize=1)
    rows = [row(c, *replay(p)) for c, p in zip(clips, paths)]
    report(rows)
    if args.misses:
        print_misses(rows)


if __name__ == "__main__":
    main()
