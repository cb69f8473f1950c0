"""Run the respiration skill over the dev clips and print one row per family (``respiration_eval.py --dev``).

"reported within ±3" is the share of the rates the skill reports that are right: the figure a confident
wrong answer lowers. A rate reported on ``nosignal`` (nothing breathes) counts as reported and wrong.
"""

from __future__ import annotations

from multiprocessing import get_context

import numpy as np

from respiration_dev.clips import FAMILIES, RATE_FAMILIES, DevClip, DevScene, dev_set
from respiration_points import clip_points, mean_points
from skills.physiology.respiration import estimate_respiration, respiratory_distress


def run_clip(clip: DevClip) -> dict:
    """Render one clip, estimate, and return the row (truth beside the answer)."""
    scene = DevScene(clip)
    stamps = scene.stamps()
    frames = [scene.frame(float(t)) for t in stamps]
    result = estimate_respiration(frames, stamps)
    distress, _ = respiratory_distress(result)
    return {"clip": clip, "truth": scene.truth(stamps), "rr": result.rr_bpm, "arrhythmic": result.arrhythmic,
            "apnoea": result.apnoea, "distress": distress, "confidence": result.confidence,
            "reason": result.reason}


def evaluate(clips: list[DevClip], jobs: int = 1) -> list[dict]:
    """Rows for every clip, ``jobs`` processes."""
    if jobs <= 1:
        return [run_clip(c) for c in clips]
    with get_context("fork").Pool(jobs) as pool:
        return pool.map(run_clip, clips, chunksize=1)


def _right(row: dict) -> bool:
    rate = row["truth"]["rate"]
    return row["rr"] is not None and rate is not None and abs(row["rr"] - rate) <= 3.0


def _points(row: dict) -> float:
    """The scorer's points for the rate and distress (a nosignal clip's truth is None: any answer is wrong)."""
    return clip_points(row["rr"], row["truth"]["rate"], row["distress"], row["truth"]["distress"])


def report(rows: list[dict]) -> None:
    """Per family: within ±3 of all, answered, within ±3 of the answered; rhythm flags; distress; points."""
    print(f"{'dev family':11s} {'n':>3s} {'within±3':>9s} {'answered':>9s} {'acc.|ans':>9s} {'flagged':>8s} "
          f"{'apnoea':>7s} {'distress ok':>12s} {'distress bad':>13s} {'points/clip':>12s}")
    for family in FAMILIES + ("all",):
        sel = [r for r in rows if family in ("all", r["clip"].family)]
        if not sel:
            continue
        answered = [r for r in sel if r["rr"] is not None]
        acc = f"{100 * np.mean([_right(r) for r in answered]):.0f}%" if answered else "-"
        flagged = np.mean([r["arrhythmic"] is True for r in sel])
        apnoea = np.mean([r["apnoea"] is True for r in sel])
        ok = np.mean([r["distress"] is not None and r["distress"] == r["truth"]["distress"] for r in sel])
        bad = np.mean([r["distress"] is not None and r["distress"] != r["truth"]["distress"] for r in sel])
        print(f"{family:11s} {len(sel):3d} {100 * np.mean([_right(r) for r in sel]):8.0f}% "
              f"{100 * len(answered) / len(sel):8.0f}% {acc:>9s} {100 * flagged:7.0f}% {100 * apnoea:6.0f}% "
              f"{100 * ok:11.0f}% {100 * bad:12.0f}% {mean_points(_points(r) for r in sel):>12s}")
    irregular = [r for r in rows if r["truth"]["arrhythmic"] is True]
    regular = [r for r in rows if r["truth"]["arrhythmic"] is not True]
    print(f"dev arrhythmia caught {100 * np.mean([r['arrhythmic'] is True for r in irregular]):.0f}%, "
          f"false flags {100 * np.mean([r['arrhythmic'] is True for r in regular]):.0f}%")


def print_misses(rows: list[dict]) -> None:
    """One line per dev clip with a wrong rate or a wrong flag."""
    for r in rows:
        c, truth = r["clip"], r["truth"]
        wrong_rate = r["rr"] is not None and not _right(r)
        wrong_flag = r["arrhythmic"] is not None and truth["arrhythmic"] is not None and \
            r["arrhythmic"] != truth["arrhythmic"] or (truth["arrhythmic"] is None and r["arrhythmic"])
        missed = r["rr"] is None and c.family in RATE_FAMILIES
        if wrong_rate or wrong_flag or missed:
            rate = truth["rate"]
            print(f"  {c.family:9s} seed={c.seed} {c.width}x{c.height} {c.fps:.0f}fps {c.duration_s:.0f}s "
                  f"truth={'-' if rate is None else f'{rate:.1f}'} rr={r['rr'] and round(r['rr'], 1)} "
                  f"arr={r['arrhythmic']} conf={r['confidence']:.2f} {r['reason'] or ''}")


def main_dev(per_family: int, jobs: int, misses: bool) -> None:
    """The ``--dev`` group of ``respiration_eval.py``."""
    rows = evaluate(dev_set(per_family), jobs)
    print("dev set (bench/respiration_dev: the generator the skill was developed against, so in-family)")
    report(rows)
    if misses:
        print_misses(rows)
