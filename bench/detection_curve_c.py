"""Recall and precision on frozen sets C and D at several thresholds: whether one detector's curve lies above
another's operating point.

    python bench/detection_curve_c.py [THRESHOLDS]      (log-odds, comma-separated; default -0.5,0,0.25)

For comparing detectors only: the detector's threshold is chosen on its training cross-validation and its dev
set (bench/detection_fit.py, bench/detection_dev.py), never here. C and D are out-of-family sets: a threshold
read off this curve would be tuned on them.
"""

from __future__ import annotations

import frozen_cpu  # noqa: F401  (first: the CPU code paths the frozen sets were checksummed with)

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from bench.detection_eval_c import evaluate  # noqa: E402
from bench.lidar_c.frozen import MANIFESTS, read_manifest  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402


def main(argv: list[str]) -> int:
    try:
        thresholds = [float(x) for x in (argv[0] if argv else "-0.5,0,0.25").split(",")]
    except ValueError:
        print(f"thresholds must be comma-separated numbers, got {argv[0]!r}", file=sys.stderr)
        return 2
    sets = {n: read_manifest(MANIFESTS[n])[n].entries for n in ("C", "D")}
    print(f"{'threshold':>10}" + "".join(f"{n + ' recall':>12}{n + ' precision':>14}" for n in sets))
    for t in thresholds:
        detector = ClassicalPeopleDetector(min_log_odds=t, min_log_odds_unmeasured=t)
        row = f"{t:>10.2f}"
        for n, entries in sets.items():
            both = evaluate(detector, entries, name=n)[0]["both"]
            row += f"{both['recall']:>12.3f}{both['precision']:>14.3f}"
        print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
