"""Whether a change to the classical detector left its output unchanged: the same detections on the dev set.

A speed change must not move a detection. This renders the 80 frozen dev scenes (``bench/detection_dev.py``)
and the speed bench's 16 frames (own renderer and out-of-family), runs ``ClassicalPeopleDetector.detect`` on
each and writes every detection (position, score, pixel count, box, posture), the frame's rejection tally and
every judged piece (verdict, log-odds, features) to a JSON file; ``--against`` compares with one written before
the change: detections to 1e-6 m and 1e-9 in score, and pieces exactly (a change that moves a feature by one
rounding step is reported, though it would take a feature on a tree's threshold to move a detection).
Rendered frames are cached (``--cache``) so a rerun costs only the detector.
Run: ``python bench/detection_same.py --write before.json`` then, after the change,
``python bench/detection_same.py --against before.json``.
"""

from __future__ import annotations

import frozen_cpu  # noqa: F401  (first: the CPU code paths the frozen sets were checksummed with)

import argparse  # noqa: E402
import json  # noqa: E402
import pickle  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection_dev import read_dev  # noqa: E402
from detection_eval import random_scene  # noqa: E402
from hardware.sim.lidar import SimLidar  # noqa: E402
from hardware.sim.ood_lidar.frozen import range_checksum  # noqa: E402
from hardware.sim.ood_lidar.scenes import SceneSpec, render_scene  # noqa: E402
from hardware.sim.ood_lidar.variety import render_varied  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402

POSITION_TOL_M = 1e-6
SCORE_TOL = 1e-9


def frames() -> list[tuple[str, object]]:
    """(name, frame) for the dev set and the speed bench's frames."""
    out = []
    for spec, expected in read_dev():
        frame = render_varied(spec).frame
        if range_checksum(frame.range_m) != expected:
            raise SystemExit(f"dev scene seed {spec.seed} drifted from its frozen checksum")
        out.append((f"dev {spec.seed} {'night' if spec.night else 'day'}", frame))
    rng = np.random.default_rng(11)
    out += [(f"own {i}", SimLidar(w, seed=i).scan(p, float(i))) for i, (w, p) in enumerate(random_scene(rng, False) for _ in range(8))]
    out += [(f"ood {i}", render_scene(SceneSpec(seed=100_000 + 2 * i + (i % 2), night=bool(i % 2))).frame) for i in range(8)]
    return out


def detections(named: list[tuple[str, object]]) -> dict[str, dict]:
    """Every frame's detections and rejection tally, as JSON-ready values (full precision)."""
    detector = ClassicalPeopleDetector()
    out = {}
    for name, frame in named:
        d = detector.detect(frame)
        found = detector.candidates(frame)
        pieces = [] if isinstance(found, str) else [
            [c.object_id, c.whole, int(c.pixels.size), c.verdict, None if not np.isfinite(c.log_odds) else c.log_odds,
             None if c.features is None else [None if np.isnan(v) else float(v) for v in c.features.vector()]]
            for c in found[0]]
        out[name] = {"reason": d.reason, "rejected": d.diagnostics.get("rejected"), "clusters": d.diagnostics.get("clusters"),
                     "people": [{"position": list(p.position), "score": p.score, "points": p.points, "bbox": list(p.bbox),
                                 "posture": p.posture, "mask": int(np.flatnonzero(p.mask.reshape(-1)).sum())} for p in d.people],
                     "pieces": pieces}
    return out


def piece_differences(before: dict, after: dict) -> int:
    """How many judged pieces differ at all (verdict, log-odds or any feature) between two outputs."""
    n = 0
    for name, a in before.items():
        b = after.get(name, {}).get("pieces", [])
        n += sum(p != q for p, q in zip(a["pieces"], b)) + abs(len(a["pieces"]) - len(b))
    return n


def differences(before: dict, after: dict) -> list[str]:
    """What differs between two outputs of ``detections`` (empty when they agree within the tolerances)."""
    out = []
    for name in before:
        a, b = before[name], after.get(name)
        if b is None:
            out.append(f"{name}: missing")
            continue
        if (a["reason"], a["rejected"], a["clusters"]) != (b["reason"], b["rejected"], b["clusters"]):
            out.append(f"{name}: reason/rejected/clusters {a['reason'], a['rejected'], a['clusters']} -> "
                       f"{b['reason'], b['rejected'], b['clusters']}")
        if len(a["people"]) != len(b["people"]):
            out.append(f"{name}: {len(a['people'])} people -> {len(b['people'])}")
            continue
        for p, q in zip(a["people"], b["people"]):
            if max(abs(x - y) for x, y in zip(p["position"], q["position"])) > POSITION_TOL_M or \
                    abs(p["score"] - q["score"]) > SCORE_TOL or \
                    (p["points"], p["bbox"], p["posture"], p["mask"]) != (q["points"], q["bbox"], q["posture"], q["mask"]):
                out.append(f"{name}: {p} -> {q}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=Path, help="write the detections here")
    parser.add_argument("--against", type=Path, help="compare with detections written before")
    parser.add_argument("--cache", type=Path, default=Path("/tmp/detection_same_frames.pkl"), help="rendered frames cache")
    args = parser.parse_args(argv)
    if args.cache.exists():
        named = pickle.loads(args.cache.read_bytes())
    else:
        named = frames()
        args.cache.write_bytes(pickle.dumps(named))
    got = detections(named)
    if args.write:
        args.write.write_text(json.dumps(got, indent=0) + "\n")
    n = sum(len(v["people"]) for v in got.values())
    print(f"{len(got)} frames, {n} detections")
    if args.against:
        before = json.loads(args.against.read_text())
        diff = differences(before, got)
        print("\n".join(diff[:40]) if diff else "detections identical within tolerances "
              f"(positions {POSITION_TOL_M:g} m, scores {SCORE_TOL:g})")
        pieces = sum(len(v["pieces"]) for v in before.values())
        print(f"judged pieces differing in any feature or log-odds: {piece_differences(before, got)} of {pieces}")
        return 1 if diff else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
