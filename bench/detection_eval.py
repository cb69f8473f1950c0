"""Detection quality: recall, precision and localisation error, day and night, on three sets of scenes.

Out-of-family sets A and B (``hardware.sim.ood_lidar``, a generator written apart from the renderer the
detector was developed on, with look-alikes in every scene) are frozen in ``bench/data/detection_ood_sets.json``:
set A was measured before the detector was changed for them, set B is for the figures after; neither is
fitted on (``bench/detection_fit.py`` draws its own training scenes, with seeds apart from both). But the
body classifier IS fitted on a training draw of that generator, so A and B are held-out draws of the family it
learnt, not out-of-family figures: those come from set C (``bench/detection_eval_c.py``, a generator written
apart from both renderers and never fitted on). A
detection matches the nearest unmatched visible person within 0.6 m horizontally (error: distance to the
pelvis centre); one near a person the sensor barely saw (hidden) is neither a hit nor a false alarm; any
other is a false alarm, charged to the nearest look-alike's family. Tables for A and B print side by side.

The project's own bench follows: each scene puts 1-4 casualties (random posture, heading, stature) at 2-15 m from a sensor 0.5-1.0 m above
the ground, and 2-6 obstacles (boxes of many sizes, low walls, long walls, materials) placed so they do not
hide a casualty from the sensor. A detection matches the nearest unmatched casualty within 0.6 m
horizontally; the error is the horizontal distance to the casualty's hip centre (its scenario position).
Run: ``python bench/detection_eval.py [--scenes 60] [--seed 7] [--sets A,B,own]``; ``--freeze`` writes the
manifest (only when none exists: a frozen set is never re-frozen to fit a detector).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hardware.sim.body import capsules, skeleton  # noqa: E402
from hardware.sim.lidar import SimLidar  # noqa: E402
from hardware.geodesy import GeoOrigin  # noqa: E402
from hardware.sim.ood_lidar.frozen import FrozenSet, FrozenSetDrift, freeze, read_manifest, write_manifest  # noqa: E402
from hardware.sim.ood_lidar.scenes import OodScene, SceneSpec  # noqa: E402
from hardware.sim.world import POSTURES, Box, Casualty, Site, World  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector, PeopleDetector  # noqa: E402

MATCH_M = 0.6
MANIFEST = Path(__file__).resolve().parent / "data" / "detection_ood_sets.json"
FROZEN_SCENES = 40  # per lighting condition and set
MATERIALS = ("concrete", "wood", "metal", "brick", "plastic")


def _blocks(box: Box, target: np.ndarray, sensor: np.ndarray) -> bool:
    """Whether the box footprint (grown 0.5 m) comes near the sight line from sensor to target."""
    for t in np.linspace(0.05, 1.0, 40):
        p = sensor + t * (target - sensor)
        if box.contains(float(p[0]), float(p[1]), margin=0.5):
            return True
    return False


def random_scene(rng: np.random.Generator, night: bool) -> tuple[World, np.ndarray]:
    """One scene and its sensor pose (4x4), casualties 2-15 m away and obstacles clear of their sight lines."""
    sensor = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0.5, 1.0)])
    casualties: list[Casualty] = []
    for i in range(int(rng.integers(1, 5))):
        for _ in range(50):
            d, az = rng.uniform(2.0, 15.0), rng.uniform(-math.pi, math.pi)
            x, y = sensor[0] + d * math.cos(az), sensor[1] + d * math.sin(az)
            if all(math.hypot(x - c.x, y - c.y) > 2.5 for c in casualties):
                casualties.append(Casualty(name=f"c{i}-{rng.integers(1_000_000)}", x=x, y=y, heading=rng.uniform(-math.pi, math.pi),
                                           posture=str(rng.choice(POSTURES)), height_m=rng.uniform(1.55, 1.95)))
                break
    obstacles: list[Box] = []
    for _ in range(int(rng.integers(2, 7))):
        kind = rng.choice(["box", "low_wall", "wall", "slab"])
        if kind == "box":
            sx, sy, h = rng.uniform(0.4, 1.5), rng.uniform(0.4, 1.5), rng.uniform(0.3, 1.6)
        elif kind == "low_wall":
            sx, sy, h = rng.uniform(1.0, 4.0), rng.uniform(0.15, 0.4), rng.uniform(0.3, 1.2)
        elif kind == "wall":
            sx, sy, h = rng.uniform(3.0, 8.0), rng.uniform(0.15, 0.4), rng.uniform(2.0, 3.0)
        else:
            sx, sy, h = rng.uniform(1.2, 2.2), rng.uniform(0.3, 0.8), rng.uniform(0.15, 0.35)
        for _ in range(50):
            d, az = rng.uniform(2.5, 16.0), rng.uniform(-math.pi, math.pi)
            box = Box(x=sensor[0] + d * math.cos(az), y=sensor[1] + d * math.sin(az), size_x=sx, size_y=sy, height=h,
                      yaw=rng.uniform(-math.pi, math.pi), material=str(rng.choice(MATERIALS)))
            clear = not box.contains(float(sensor[0]), float(sensor[1]), margin=1.0)
            clear = clear and all(not box.contains(c.x, c.y, margin=1.5) and not _blocks(box, np.array([c.x, c.y]), sensor[:2])
                                  for c in casualties)
            if clear:
                obstacles.append(box)
                break
    world = World(site=Site(-30, -30, 30, 30), origin=GeoOrigin(0.0, 0.0), obstacles=tuple(obstacles),
                  casualties=tuple(casualties), night=night)
    pose = np.eye(4)
    yaw = rng.uniform(-math.pi, math.pi)
    pose[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    pose[:3, 3] = sensor
    return world, pose


def truth_points(casualty: Casualty) -> tuple[np.ndarray, np.ndarray]:
    """Hip centre and capsule centroid (length-weighted segment midpoints) of a casualty, site frame."""
    body = skeleton(casualty)
    parts = capsules(body)
    mids = np.array([(p.start + p.end) / 2 for p in parts])
    weights = np.array([np.linalg.norm(p.end - p.start) * p.radius**2 + 1e-6 for p in parts])
    return body.hip_centre, (mids * weights[:, None]).sum(0) / weights.sum()


def evaluate(detector: PeopleDetector, scenes: int, seed: int, night: bool) -> dict:
    """Recall, precision and errors of ``detector`` over ``scenes`` random scenes."""
    rng = np.random.default_rng(seed)
    tp = fp = fn = 0
    err_hip, err_centroid, err_3d = [], [], []
    by_posture: dict[str, list[int]] = {p: [0, 0] for p in POSTURES}
    for i in range(scenes):
        world, pose = random_scene(rng, night)
        frame = SimLidar(world, seed=seed * 1000 + i).scan(pose, stamp=float(i))
        found = list(detector.detect(frame))
        truths = [truth_points(c) for c in world.casualties]
        used = set()
        for c, (hip, centroid) in zip(world.casualties, truths):
            by_posture[c.posture][1] += 1
            dists = [math.hypot(d.position_world[0] - hip[0], d.position_world[1] - hip[1]) if j not in used else np.inf
                     for j, d in enumerate(found)]
            j = int(np.argmin(dists)) if dists else -1
            if j >= 0 and dists[j] <= MATCH_M:
                used.add(j)
                tp += 1
                by_posture[c.posture][0] += 1
                err_hip.append(dists[j])
                err_centroid.append(math.hypot(found[j].position_world[0] - centroid[0], found[j].position_world[1] - centroid[1]))
                err_3d.append(float(np.linalg.norm(np.asarray(found[j].position_world) - hip)))
            else:
                fn += 1
        fp += len(found) - len(used)
    return {"recall": tp / max(tp + fn, 1), "precision": tp / max(tp + fp, 1), "tp": tp, "fp": fp, "fn": fn,
            "median_err_hip_m": float(np.median(err_hip)) if err_hip else float("nan"),
            "p90_err_hip_m": float(np.percentile(err_hip, 90)) if err_hip else float("nan"),
            "median_err_centroid_m": float(np.median(err_centroid)) if err_centroid else float("nan"),
            "median_err_3d_hip_m": float(np.median(err_3d)) if err_3d else float("nan"),
            "by_posture": {p: f"{a}/{b}" for p, (a, b) in by_posture.items()}}


def match_people(visible: list, hidden: list, found: list) -> tuple[dict, list]:
    """Nearest person first, each takes the nearest unmatched detection within ``MATCH_M`` (horizontal, to
    ``position``): the counts, each hit's error, the people hit and missed, and the detections left over as
    false alarms (one near a hidden person is ignored). The caller says which look-alike each false alarm hit."""
    used: set[int] = set()
    out: dict = {"tp": 0, "fn": 0, "fp": 0, "ignored": 0, "errors": [], "missed": [], "false": [], "hidden": len(hidden),
                 "hits": []}
    for p in sorted(visible, key=lambda q: q.range_m):
        dists = [math.hypot(d.position_world[0] - p.position[0], d.position_world[1] - p.position[1]) if j not in used else np.inf
                 for j, d in enumerate(found)]
        j = int(np.argmin(dists)) if dists else -1
        if j >= 0 and dists[j] <= MATCH_M:
            used.add(j)
            out["tp"] += 1
            out["errors"].append(dists[j])
            out["hits"].append(p)
        else:
            out["fn"] += 1
            out["missed"].append(p)
    false = []
    for j, d in enumerate(found):
        if j in used:
            continue
        if any(math.hypot(d.position_world[0] - p.position[0], d.position_world[1] - p.position[1]) <= MATCH_M for p in hidden):
            out["ignored"] += 1
            continue
        out["fp"] += 1
        false.append(d)
    return out, false


def score_ood_scene(scene: OodScene, found: list) -> dict:
    """Hits, misses, false alarms and errors of one out-of-family scene (see the module docstring)."""
    out, false = match_people([p for p in scene.people if not p.hidden], [p for p in scene.people if p.hidden], found)
    for d in false:
        near = min(scene.clutter, key=lambda c: math.hypot(d.position_world[0] - c.position[0], d.position_world[1] - c.position[1]),
                   default=None)
        far = near is None or math.hypot(d.position_world[0] - near.position[0], d.position_world[1] - near.position[1]) > 1.5
        out["false"].append("other" if far else f"{near.family}:{near.kind}")
    return out


def tally_near_and_far(row: dict, scored: dict) -> None:
    """Into ``row``: of one scene's scored people, those near an obstacle and those at 10-15 m, found / all."""
    for p, hit in [(q, True) for q in scored["hits"]] + [(q, False) for q in scored["missed"]]:
        if p.neighbour is not None:
            row["near"][0] += hit
            row["near"][1] += 1
        if p.range_m >= 10.0:
            row["far"][0] += hit
            row["far"][1] += 1


def finish_rates(row: dict) -> None:
    """A row's recall, precision, median error and median ms per frame, from its counts."""
    row["recall"] = row["tp"] / max(row["tp"] + row["fn"], 1)
    row["precision"] = row["tp"] / max(row["tp"] + row["fp"], 1)
    row["median_err_m"] = float(np.median(row["errors"])) if row["errors"] else float("nan")
    row["ms_median"] = float(np.median(row["ms"]))


def tally_scene(rows: dict[str, dict], night: bool, r: dict, ms: float) -> None:
    """Add one scored scene (``score_ood_scene``) and its detection time to its light's row and to both."""
    for key in ("night" if night else "day", "both"):
        m = rows.setdefault(key, {"tp": 0, "fn": 0, "fp": 0, "ignored": 0, "hidden": 0, "errors": [], "ms": [],
                                  "fp_by": {}, "fn_by": {}, "near": [0, 0], "far": [0, 0], "scenes": 0})
        m["scenes"] += 1
        for k in ("tp", "fn", "fp", "ignored", "hidden"):
            m[k] += r[k]
        m["errors"] += r["errors"]
        m["ms"].append(ms)
        for f in r["false"]:
            fam = f.split(":")[0]
            m["fp_by"][fam] = m["fp_by"].get(fam, 0) + 1
        for p in r["missed"]:
            m["fn_by"][p.posture] = m["fn_by"].get(p.posture, 0) + 1
        tally_near_and_far(m, r)


def evaluate_ood(detector: PeopleDetector, frozen: FrozenSet) -> dict[str, dict]:
    """Per lighting condition (and both): recall, precision, errors, ms per frame and where it fails."""
    rows: dict[str, dict] = {}
    for scene in frozen.scenes():
        t0 = time.perf_counter()
        found = list(detector.detect(scene.frame))
        ms = 1000.0 * (time.perf_counter() - t0)
        r = score_ood_scene(scene, found)
        tally_scene(rows, scene.spec.night, r, ms)
    for m in rows.values():
        finish_rates(m)
    return rows


def _ood_table(results: dict[str, dict[str, dict]]) -> list[str]:
    """Sets side by side: one line per figure, one column per (set, light)."""
    cols = [(name, light) for name in results for light in ("day", "night", "both")]
    head = f"{'':<22}" + "".join(f"{name + ' ' + light:>13}" for name, light in cols)
    lines = [head]

    def line(label: str, fmt) -> str:
        return f"{label:<22}" + "".join(f"{fmt(results[n][l]):>13}" for n, l in cols)

    lines.append(line("scenes", lambda m: str(m["scenes"])))
    lines.append(line("recall", lambda m: f"{m['recall']:.3f}"))
    lines.append(line("precision", lambda m: f"{m['precision']:.3f}"))
    lines.append(line("TP / FN / FP", lambda m: f"{m['tp']}/{m['fn']}/{m['fp']}"))
    lines.append(line("median error m", lambda m: f"{m['median_err_m']:.3f}"))
    lines.append(line("ms/frame (median)", lambda m: f"{m['ms_median']:.1f}"))
    lines.append(line("near obstacle found", lambda m: f"{m['near'][0]}/{m['near'][1]}"))
    lines.append(line("10-15 m found", lambda m: f"{m['far'][0]}/{m['far'][1]}"))
    lines.append(line("hidden (not scored)", lambda m: f"{m['hidden']}"))
    for name in results:
        for light in ("day", "night"):
            m = results[name][light]
            lines.append(f"set {name} {light}: false alarms by look-alike {dict(sorted(m['fp_by'].items())) or '{}'}; "
                         f"misses by posture {dict(sorted(m['fn_by'].items())) or '{}'}")
    return lines


def frozen_specs(name: str) -> list[SceneSpec]:
    """The scene specs of frozen set ``name`` (A: seeds 100000+, B: seeds 200000+), day and night."""
    base = {"A": 100_000, "B": 200_000}[name]
    return [SceneSpec(seed=base + 2 * i + night, night=bool(night)) for night in (0, 1) for i in range(FROZEN_SCENES)]


def main(argv: list[str] | None = None) -> int:
    """Print the tables; exit 1 if a target is missed, 2 if a frozen set drifted."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=60, help="scenes per lighting condition (the project's own bench)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--sets", default="A,B,own", help="comma-separated: A, B (frozen out-of-family), own")
    parser.add_argument("--freeze", action="store_true", help="write the frozen-set manifest (refused if one exists)")
    args = parser.parse_args(argv)
    if args.freeze:
        if MANIFEST.exists():
            print(f"{MANIFEST} exists: frozen sets are never re-frozen", file=sys.stderr)
            return 2
        MANIFEST.parent.mkdir(parents=True, exist_ok=True)
        write_manifest(MANIFEST, [freeze("A", "before: measured with the detector as it was; never fitted on", frozen_specs("A")),
                                  freeze("B", "after: never looked at while tuning", frozen_specs("B"))])
        print(f"wrote {MANIFEST}")
        return 0
    wanted = [s.strip() for s in args.sets.split(",") if s.strip()]
    unknown = [s for s in wanted if s not in ("A", "B", "own")]
    if unknown:
        parser.error(f"--sets: unknown set(s) {unknown}; choose from A, B, own")
    detector = ClassicalPeopleDetector()
    ok = True
    ood = [s for s in wanted if s in ("A", "B")]
    if ood:
        try:
            manifest = read_manifest(MANIFEST)
            results = {name: evaluate_ood(detector, manifest[name]) for name in ood}
        except (FrozenSetDrift, KeyError) as exc:
            print(f"frozen sets: {exc}", file=sys.stderr)
            return 2
        print(f"out-of-family frozen sets (hardware.sim.ood_lidar), people at 2-15 m, look-alikes in every scene")
        print("\n".join(_ood_table(results)))
        for name in ood:
            for light in ("day", "night"):
                m = results[name][light]
                ok &= m["recall"] >= 0.95 and m["precision"] >= 0.95 and m["median_err_m"] <= 0.3
        print()
    if "own" in wanted:
        rows = [("day", evaluate(detector, args.scenes, args.seed, night=False)),
                ("night", evaluate(detector, args.scenes, args.seed + 1, night=True))]
        print(f"project's own renderer (hardware.sim.lidar), {args.scenes} scenes per condition, people at 2-15 m, seed {args.seed}")
        print(f"{'light':<6} {'recall':>7} {'precision':>9} {'TP':>4} {'FP':>3} {'FN':>3} {'med err hip':>11} {'p90 err hip':>11} "
              f"{'med err centroid':>16} {'med err 3D':>10}  per posture (found/total)")
        for name, m in rows:
            print(f"{name:<6} {m['recall']:>7.3f} {m['precision']:>9.3f} {m['tp']:>4} {m['fp']:>3} {m['fn']:>3} "
                  f"{m['median_err_hip_m']:>11.3f} {m['p90_err_hip_m']:>11.3f} {m['median_err_centroid_m']:>16.3f} "
                  f"{m['median_err_3d_hip_m']:>10.3f}  {m['by_posture']}")
            ok &= m["recall"] >= 0.95 and m["precision"] >= 0.95 and m["median_err_hip_m"] <= 0.3
    print("targets (recall >= 0.95, precision >= 0.95, median error <= 0.3 m, per set and light):", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
