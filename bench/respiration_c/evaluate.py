"""The respiration skill on frozen sets C and D, scored exactly as sets A and B (``offfamily.evaluate.figures``)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent))

from offfamily.evaluate import figures, row_of, rows_of  # noqa: E402
from respiration_c.manifest import COMPOSITION, SET_SEEDS, load, verified_frames  # noqa: E402

SETS = tuple(SET_SEEDS)


def run_clip(clip: dict[str, Any], method: str = "robust") -> dict[str, Any]:
    """One frozen clip of sets C/D, its digest checked as it streams; scored as sets A and B are."""
    return row_of(clip, verified_frames(clip), method)


def evaluate_set(name: str, *, method: str = "robust", jobs: int = 1) -> list[dict[str, Any]]:
    """Rows for every clip of frozen set ``name`` (C or D)."""
    return rows_of(run_clip, load(name), method=method, jobs=jobs)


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
