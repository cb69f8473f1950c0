"""Evaluate both respiration methods on a varied set of rendered chest clips (never the test clips).

Groups: still casualties (rates 6-40 BPM, 15/24/30 fps, 12-30 s, varied depth, zoom, shake, noise, JPEG,
jittered stamps), large body motion (a rocking bout or a sudden shift), irregular breathing and apnoea.
A null rate counts as a miss in "within ±3"; "answered" and "acc. when answered" show the abstentions.
"points/clip" is the DTC scorer's mean points per clip for the rate and respiratory_distress, every set
(bench/respiration_points.py: +1/-1 a rate right/wrong, +4/-4 distress right/wrong, 0 left out).

    python bench/respiration_eval.py            # the full set (a few minutes on one core)
    python bench/respiration_eval.py --n 0.3    # a smaller share of every group
    python bench/respiration_eval.py --offfamily A,B   # also the frozen out-of-family sets, side by side
    python bench/respiration_eval.py --n 0 --offfamily A,B --jobs 2   # only the out-of-family sets
    python bench/respiration_eval.py --n 0 --offfamily A,B,C,D --jobs 2   # with sets C, D (bench/respiration_c)
    python bench/respiration_eval.py --n 0 --dev 8 --jobs 2   # the dev generator (bench/respiration_dev)

The out-of-family sets (``bench/offfamily``) are drawn by a generator written apart from the renderer the
skill was tuned on; set A printed the figures before the skill changed, set B was never looked at while tuning.
Sets C and D (``bench/respiration_c``) come from a third generator, written without reading the skill or the
other generators: C printed main's figures before the next skill change, D is kept for the figures after.
The dev set (``bench/respiration_dev``) is a third generator the rigid-motion separation and the breath count
were developed against: in-family to the skill now, printed so a change can be checked without sets A and B.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from hardware.sim.chest_view import ChestView, ChestViewConfig, render_clip  # noqa: E402
from skills.physiology.respiration import estimate_respiration, respiratory_distress  # noqa: E402
from respiration_points import clip_points, mean_points  # noqa: E402

SEED_BASE = 900_000  # the tests use seeds below 1000


@dataclass(frozen=True)
class Clip:
    """One bench clip: what to render and at which frame rate and length."""

    group: str
    config: ChestViewConfig
    fps: float
    duration_s: float


def _common(rng: np.random.Generator, seed: int) -> dict:
    return dict(depth=float(rng.uniform(0.008, 0.03)), camera_shake=float(rng.uniform(0.0, 0.3)),
                zoom=float(rng.uniform(0.8, 1.5)), noise=float(rng.uniform(0.5, 4.0)),
                jpeg_quality=int(rng.choice([60, 75, 85, 95])), seed=seed)


def bench_set(scale: float = 1.0) -> list[Clip]:
    """The evaluation clips; ``scale`` shrinks every group for a quick look."""
    rng = np.random.default_rng(20240607)
    clips: list[Clip] = []
    counts = {"still": 40, "motion": 24, "irregular": 20, "apnoea": 8}
    for group, n in counts.items():
        for i in range(max(2, int(round(n * scale)))):
            seed = SEED_BASE + 1000 * len(clips) + i
            fps = float(rng.choice([15.0, 24.0, 30.0]))
            kw = _common(rng, seed)
            if group == "still":
                cfg = ChestViewConfig(rate_bpm=float(rng.uniform(6.0, 40.0)), **kw)
                duration = float(rng.uniform(12.0, 30.0))
            elif group == "motion":
                rocking = bool(rng.uniform() < 0.6)
                duration = float(rng.uniform(20.0, 30.0))
                cfg = ChestViewConfig(rate_bpm=float(rng.uniform(8.0, 35.0)),
                                      body_motion="rocking" if rocking else "shift",
                                      motion_amplitude=float(rng.uniform(0.04, 0.1)),
                                      motion_rate_bpm=float(rng.uniform(20.0, 50.0)),
                                      motion_start_s=float(rng.uniform(2.0, duration - 10.0)),
                                      motion_duration_s=float(rng.uniform(3.0, 7.0)), **kw)
            elif group == "irregular":
                duration = float(rng.uniform(20.0, 30.0))
                cfg = ChestViewConfig(rate_bpm=float(rng.uniform(12.0, 24.0)), pattern="irregular",
                                      irregularity=float(rng.uniform(0.3, 0.5)), **kw)
            else:
                duration = float(rng.uniform(20.0, 30.0))
                cfg = ChestViewConfig(rate_bpm=float(rng.uniform(12.0, 24.0)), pattern="apnoea",
                                      apnoea_every_s=float(rng.uniform(8.0, 14.0)),
                                      apnoea_pause_s=float(rng.uniform(7.0, 12.0)), **kw)
            clips.append(Clip(group, cfg, fps, duration))
    return clips


def evaluate(clips: list[Clip], methods: tuple[str, ...]) -> dict[str, list[dict]]:
    """Render every clip once and run every method on it; one row per (clip, method)."""
    rows: dict[str, list[dict]] = {m: [] for m in methods}
    for clip in clips:
        frames, stamps = render_clip(clip.config, clip.fps, clip.duration_s, jitter_s=0.15 / clip.fps)
        truth = ChestView(clip.config).mean_rate_bpm(float(stamps[0]), float(stamps[-1]))
        for method in methods:
            start = time.perf_counter()
            result = estimate_respiration(frames, stamps, method=method)
            distress, _ = respiratory_distress(result)
            rows[method].append({"clip": clip, "reason": result.reason, "group": clip.group, "truth": truth,
                                 "rr": result.rr_bpm,
                                 "arrhythmic": result.arrhythmic, "apnoea": result.apnoea, "distress": distress,
                                 "confidence": result.confidence, "seconds": time.perf_counter() - start})
    return rows


def _rate_stats(rows: list[dict]) -> tuple[str, str, str, str]:
    if not rows:
        return "-", "-", "-", "-"
    answered = [r for r in rows if r["rr"] is not None]
    within = [abs(r["rr"] - r["truth"]) <= 3.0 for r in answered]
    mae = float(np.mean([abs(r["rr"] - r["truth"]) for r in answered])) if answered else float("nan")
    acc = f"{100 * np.mean(within):.0f}%" if answered else "-"
    return (f"{100 * sum(within) / len(rows):.0f}%", f"{mae:.2f}", f"{100 * len(answered) / len(rows):.0f}%", acc)


def _truth_distress(row: dict) -> int:
    """Distress as the scorer's truth: an irregular or apnoeic rhythm, or a rate outside 10-30 BPM."""
    return 1 if row["group"] in ("irregular", "apnoea") or not 10.0 <= row["truth"] <= 30.0 else 0


def _points(row: dict) -> float:
    return clip_points(row["rr"], row["truth"], row["distress"], _truth_distress(row))


def report(rows: dict[str, list[dict]]) -> None:
    """Print the table: rates and the scorer's points per group, arrhythmia and distress flags."""
    print(f"{'method':8s} {'group':10s} {'n':>3s} {'within±3':>9s} {'MAE':>6s} {'answered':>9s} "
          f"{'acc.|ans':>9s} {'points/clip':>12s}")
    for method, method_rows in rows.items():
        for group in ("still", "motion", "irregular", "apnoea", "all"):
            sel = [r for r in method_rows if group in ("all", r["group"])]
            w, mae, ans, acc = _rate_stats(sel)
            points = mean_points(_points(r) for r in sel)
            print(f"{method:8s} {group:10s} {len(sel):3d} {w:>9s} {mae:>6s} {ans:>9s} {acc:>9s} {points:>12s}")
    print()
    print(f"{'method':8s} {'arrhythmia caught':>18s} {'false flags':>12s} {'apnoea caught':>14s} "
          f"{'distress right':>15s} {'distress wrong':>15s} {'s/clip':>7s}")
    for method, method_rows in rows.items():
        irregular = [r for r in method_rows if r["group"] == "irregular"]
        regular = [r for r in method_rows if r["group"] in ("still", "motion")]
        apnoea = [r for r in method_rows if r["group"] == "apnoea"]
        caught = np.mean([r["arrhythmic"] is True for r in irregular])
        false = np.mean([r["arrhythmic"] is True for r in regular])
        apn = np.mean([bool(r["apnoea"]) or r["arrhythmic"] is True for r in apnoea])
        truth_distress = [(r, _truth_distress(r)) for r in method_rows]
        right = np.mean([r["distress"] == d for r, d in truth_distress])
        wrong = np.mean([r["distress"] is not None and r["distress"] != d for r, d in truth_distress])
        secs = np.mean([r["seconds"] for r in method_rows])
        print(f"{method:8s} {100 * caught:17.0f}% {100 * false:11.0f}% {100 * apn:13.0f}% {100 * right:14.0f}% "
              f"{100 * wrong:14.0f}% {secs:7.2f}")


def print_misses(rows: dict[str, list[dict]]) -> None:
    """One line per clip with a wrong or missing rate (still/motion), or a wrong rhythm flag."""
    for method, method_rows in rows.items():
        for r in method_rows:
            regular = r["group"] in ("still", "motion")
            rate_bad = regular and (r["rr"] is None or abs(r["rr"] - r["truth"]) > 3.0)
            flag_bad = (r["arrhythmic"] is True) if regular else not (r["arrhythmic"] or r["apnoea"])
            if rate_bad or flag_bad:
                c = r["clip"]
                print(f"{method:7s} {r['group']:9s} seed={c.config.seed} fps={c.fps:.0f} "
                      f"dur={c.duration_s:.1f} truth={r['truth']:.1f} rr={r['rr']} arrhythmic={r['arrhythmic']} "
                      f"conf={r['confidence']:.2f} reason={r['reason']}")


def main() -> None:
    """Render the set, run both methods, print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=float, default=1.0, help="share of each group to run (default 1.0)")
    parser.add_argument("--methods", default="robust,thesis")
    parser.add_argument("--misses", action="store_true", help="also list every clip a method got wrong")
    parser.add_argument("--offfamily", default="", help="frozen out-of-family sets to evaluate, e.g. A,B,C,D")
    parser.add_argument("--jobs", type=int, default=1, help="processes for the out-of-family sets (default 1)")
    parser.add_argument("--dev", type=int, default=0, help="clips per family of the dev generator (default 0)")
    args = parser.parse_args()
    if args.n > 0:
        rows = evaluate(bench_set(args.n), tuple(args.methods.split(",")))
        report(rows)
        if args.misses:
            print_misses(rows)
    if args.dev > 0:
        from respiration_dev.evaluate import main_dev

        print()
        main_dev(args.dev, args.jobs, args.misses)
    if args.offfamily:
        from offfamily.evaluate import evaluate_set, print_misses as offfamily_misses
        from offfamily.manifest import DriftError
        from respiration_c.evaluate import SETS as C_SETS, evaluate_set as evaluate_c, report as offfamily_report
        from respiration_c.manifest import DriftError as DriftErrorC

        from offfamily.manifest import SET_SEEDS as AB_SETS

        unknown = [n for n in args.offfamily.split(",") if n not in AB_SETS and n not in C_SETS]
        if unknown:
            raise SystemExit(f"respiration_eval: no out-of-family set {', '.join(unknown)}; the sets are "
                             f"{', '.join([*AB_SETS, *C_SETS])}")
        try:
            results = {name: (evaluate_c if name in C_SETS else evaluate_set)(name, jobs=args.jobs)
                       for name in args.offfamily.split(",")}
        except (DriftError, DriftErrorC) as exc:
            raise SystemExit(f"respiration_eval: {exc}") from None
        print()
        offfamily_report(results)
        if args.misses:
            offfamily_misses(results)


if __name__ == "__main__":
    main()
