"""The respiration skill on frozen sets C and D, scored exactly as sets A and B (``offfamily.evaluate.figures``)."""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent))

from offfamily.evaluate import figures  # noqa: E402
from respiration_c.manifest import COMPOSITION, SET_SEEDS, load, verified_frames  # noqa: E402
from skills.physiology.respiration import make_estimator, respiratory_distress  # noqa: E402

SETS = tuple(SET_SEEDS)


def run_clip(clip: dict[str, Any], method: str = "robust") -> dict[str, Any]:
    """Stream one frozen clip through the estimator (checking its digest); one row as ``offfamily`` makes."""
    estimator = make_estimator(method)
    for stamp, frame in verified_frames(clip):
        estimator.push(stamp, frame)
    result = estimator.result()
    distress, _ = respiratory_distress(result)
    truth = clip["truth"]
    return {"family": clip["family"], "seed": clip["seed"], "truth": truth["rate_bpm"], "rr": result.rr_bpm,
            "arrhythmic": result.arrhythmic, "apnoea": result.apnoea, "confidence": result.confidence,
            "reason": result.reason, "distress": distress, "spans": result.removed_spans_s,
            "apnoea_spans": result.diagnostics.get("apnoea_spans_s"),
            "truth_arrhythmic": truth["arrhythmic"], "truth_apnoea": bool(truth["apnoea_spans_s"])}


def evaluate_set(name: str, *, method: str = "robust", jobs: int = 1) -> list[dict[str, Any]]:
    """Rows for every clip of frozen set ``name`` (C or D)."""
    clips = load(name)
    if jobs <= 1:
        return [run_clip(c, method) for c in clips]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(run_clip, clips, [method] * len(clips), chunksize=1))


def report(results: dict[str, list[dict[str, Any]]]) -> None:
    """Print every set's figures side by side, with each set's size per family."""
    tables = {name: figures(rows) for name, rows in results.items()}
    labels = list(next(iter(tables.values())))
    for name, rows in results.items():
        sizes = {f: sum(r["family"] == f for r in rows) for f in COMPOSITION}
        origin = "bench/respiration_c" if name in SETS else "bench/offfamily"
        print(f"set {name} ({origin}): " + ", ".join(f"{k} {v}" for k, v in sizes.items()))
    print(f"{'figure':28s}" + "".join(f"{'set ' + name:>10s}" for name in tables))
    for label in labels:
        print(f"{label:28s}" + "".join(f"{tables[name][label]:>10s}" for name in tables))
