"""Respiration figures on the frozen out-of-family sets, set by set, printed side by side.

Rates: a null rate counts as a miss in "within ±3"; "answered" and "acc.|ans" show the abstentions. The
irregular family's rate is compared with its mean breath count. Flags: arrhythmia caught on the irregular
family, false flags on every family that breathes regularly or not at all; apnoea caught (an apnoea flag or
an arrhythmic one) on the apnoea family; the no-signal family must give no rate and no flag.
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent))

from offfamily.manifest import COMPOSITION, load, verified_frames  # noqa: E402
from respiration_points import clip_points, mean_points  # noqa: E402
from skills.physiology.respiration import make_estimator, respiratory_distress  # noqa: E402

RATE_FAMILIES = ("still", "rocking", "shift")
REGULAR = ("still", "rocking", "shift", "nosignal")


def row_of(clip: dict[str, Any], frames: Iterable[tuple[float, np.ndarray]], method: str = "robust") -> dict[str, Any]:
    """Stream a clip's (stamp, frame) pairs through the estimator; one result row, whichever generator drew it."""
    estimator = make_estimator(method)
    for stamp, frame in frames:
        estimator.push(stamp, frame)
    result = estimator.result()
    distress, _ = respiratory_distress(result)
    truth = clip["truth"]
    return {"family": clip["family"], "seed": clip["seed"], "truth": truth["rate_bpm"], "rr": result.rr_bpm,
            "arrhythmic": result.arrhythmic, "apnoea": result.apnoea, "confidence": result.confidence,
            "reason": result.reason, "distress": distress, "spans": result.removed_spans_s,
            "apnoea_spans": result.diagnostics.get("apnoea_spans_s"),
            "truth_arrhythmic": truth["arrhythmic"], "truth_apnoea": bool(truth["apnoea_spans_s"])}


def run_clip(clip: dict[str, Any], method: str = "robust") -> dict[str, Any]:
    """One frozen clip of sets A/B, its digest checked as it streams."""
    return row_of(clip, verified_frames(clip), method)


def rows_of(run: Callable[[dict[str, Any], str], dict[str, Any]], clips: list[dict[str, Any]], *,
            method: str = "robust", jobs: int = 1) -> list[dict[str, Any]]:
    """``run`` over every clip, in ``jobs`` processes (one clip at a time each: clips differ a lot in cost)."""
    if jobs <= 1:
        return [run(c, method) for c in clips]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(run, clips, [method] * len(clips), chunksize=1))


def evaluate_set(name: str, *, method: str = "robust", jobs: int = 1) -> list[dict[str, Any]]:
    """Rows for every clip of frozen set ``name``."""
    return rows_of(run_clip, load(name), method=method, jobs=jobs)


def _within(rows: list[dict[str, Any]]) -> list[bool]:
    return [r["rr"] is not None and r["truth"] is not None and abs(r["rr"] - r["truth"]) <= 3.0 for r in rows]


def figures(rows: list[dict[str, Any]]) -> dict[str, str]:
    """Label -> figure (as printed) for one set."""
    out: dict[str, str] = {}
    pct = lambda v: "-" if v is None else f"{100 * v:.0f}%"  # noqa: E731
    for family in (*RATE_FAMILIES, "irregular"):
        sel = [r for r in rows if r["family"] == family]
        answered = [r for r in sel if r["rr"] is not None]
        errors = [abs(r["rr"] - r["truth"]) for r in answered]
        out[f"{family} within±3"] = pct(np.mean(_within(sel)) if sel else None)
        out[f"{family} MAE"] = f"{np.mean(errors):.2f}" if errors else "-"
        out[f"{family} answered"] = pct(len(answered) / len(sel) if sel else None)
    motion = [r for r in rows if r["family"] in ("rocking", "shift")]
    out["body motion within±3"] = pct(np.mean(_within(motion)) if motion else None)
    irregular = [r for r in rows if r["family"] == "irregular"]
    regular = [r for r in rows if r["family"] in REGULAR]
    apnoea = [r for r in rows if r["family"] == "apnoea"]
    nosignal = [r for r in rows if r["family"] == "nosignal"]
    out["arrhythmia caught"] = pct(np.mean([r["arrhythmic"] is True for r in irregular]) if irregular else None)
    out["false arrhythmia flags"] = pct(np.mean([r["arrhythmic"] is True for r in regular]) if regular else None)
    out["apnoea caught"] = pct(np.mean([bool(r["apnoea"]) or r["arrhythmic"] is True for r in apnoea])
                               if apnoea else None)
    out["no-signal: no rate"] = pct(np.mean([r["rr"] is None for r in nosignal]) if nosignal else None)
    reported = [r for r in rows if r["rr"] is not None and r["truth"] is not None]
    out["reported rates within±3"] = pct(np.mean(_within(reported)) if reported else None)
    wrong_nosignal = sum(r["rr"] is not None for r in nosignal)
    out["rates on no-signal clips"] = str(wrong_nosignal)
    truth_distress = [(r, _truth_distress(r)) for r in rows if r["truth"] is not None]
    out["distress right"] = pct(np.mean([r["distress"] == d for r, d in truth_distress]))
    out["distress wrong"] = pct(np.mean([r["distress"] is not None and r["distress"] != d
                                         for r, d in truth_distress]))
    for family in (*COMPOSITION, "all"):
        sel = [r for r in rows if family in ("all", r["family"])]
        out[f"{family} points/clip"] = mean_points(_points(r) for r in sel)
    return out


def _truth_distress(row: dict[str, Any]) -> int | None:
    """Distress as the distress columns judge it; None where nothing breathes (the right answer is none)."""
    if row["truth"] is None:
        return None
    return 1 if row["truth_arrhythmic"] or row["truth_apnoea"] or not 10.0 <= row["truth"] <= 30.0 else 0


def _points(row: dict[str, Any]) -> float:
    """The scorer's points for the rate and distress; on a no-signal clip any reported value is wrong."""
    return clip_points(row["rr"], row["truth"], row["distress"], _truth_distress(row))


def report(results: dict[str, list[dict[str, Any]]]) -> None:
    """Print the sets' figures side by side."""
    tables = {name: figures(rows) for name, rows in results.items()}
    labels = list(next(iter(tables.values())))
    sizes = ", ".join(f"{k} {v}" for k, v in COMPOSITION.items())
    print(f"out-of-family chest clips (per set: {sizes})")
    print(f"{'figure':28s}" + "".join(f"{'set ' + name:>10s}" for name in tables))
    for label in labels:
        print(f"{label:28s}" + "".join(f"{tables[name][label]:>10s}" for name in tables))


def print_misses(results: dict[str, list[dict[str, Any]]]) -> None:
    """One line per clip with a wrong or missing rate or a wrong flag."""
    for name, rows in results.items():
        for r in rows:
            rate_bad = r["family"] in RATE_FAMILIES and not _within([r])[0]
            rate_bad |= r["rr"] is not None and (r["truth"] is None or abs(r["rr"] - r["truth"]) > 3.0)
            flag_bad = (r["arrhythmic"] is True) if r["family"] in REGULAR else (
                r["arrhythmic"] is not True if r["family"] == "irregular" else not (r["apnoea"] or r["arrhythmic"]))
            if rate_bad or flag_bad:
                truth = "none" if r["truth"] is None else f"{r['truth']:.1f}"
                rr = "none" if r["rr"] is None else f"{r['rr']:.1f}"
                print(f"set {name} {r['family']:9s} seed={r['seed']} truth={truth} rr={rr} "
                      f"arrhythmic={r['arrhythmic']} apnoea={r['apnoea']} conf={r['confidence']:.2f} "
                      f"reason={r['reason']}")
