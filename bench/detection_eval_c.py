"""People detection on frozen set C: a generator written apart from every renderer the detector knows.

Set C (``bench/lidar_c``, manifest ``bench/data/detection_set_c.json``): 120 scenes, 60 day and 60 night,
each with its own sensor (32-128 beams, 512-2048 columns, 22-90 deg FOV, uniform or gradient spacing,
0.4-2.0 m mount, tilt, noise, dropouts, mixed pixels), 1-4 people at 2-15 m in eight postures and 3-7
look-alikes plus clutter. It was frozen before the detector was ever run on it and is never tuned on.
Scoring (the rules of ``bench/detection_eval.py``): a detection matches the nearest unmatched visible
person within 0.6 m horizontally of the pelvis centre; a person the sensor barely saw (fewer than 12
returns) is hidden and not scored, nor is a detection near one; every other detection is a false alarm,
charged to the nearest object's family (within 1.5 m of its surface, else "other"; "person" when it is
on a person's body but off the pelvis). Run: ``python bench/detection_eval_c.py [--sets C,D] [--detector-trees PATH]
[--png DIR] [--limit N] [--list]``; ``--freeze`` writes the manifest of each set named by ``--sets`` (refused
if one exists).

Set D (manifest ``bench/data/detection_set_d.json``): 120 more scenes of the same families and ranges
(seeds 2800000-2800119, odd seeds at night), drawn by generator version 2, which rests every object and
person on the terrain under it (set C's version 1 floats long things above, or sinks them into, a slope).
D was frozen before any changed detector was run on it: it holds the figures after a detector change, so
it is scored only when asked (``--sets C,D``: one table, both sets' columns side by side), never tuned on.
"""

from __future__ import annotations

import frozen_cpu  # noqa: F401  (first: the CPU code paths the frozen sets were checksummed with)

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.detection_eval import finish_rates, match_people, tally_near_and_far  # noqa: E402
from bench.lidar_c.frozen import MANIFESTS, FrozenSetDrift, freeze, read_manifest, write_manifest  # noqa: E402
from bench.lidar_c.scenes import Scene, SceneSpec, horizontal_gap  # noqa: E402
from skills.navigation.body_classifier import BoostedTrees  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402

SEEDS_C = 2_700_000  # set C: seeds 2700000-2700119, odd seeds at night


SEEDS_D = 2_800_000  # set D: seeds 2800000-2800119, odd seeds at night, generator version 2


def set_c_specs() -> list[SceneSpec]:
    return [SceneSpec(seed=SEEDS_C + i, night=bool(i % 2)) for i in range(120)]


def set_d_specs() -> list[SceneSpec]:
    """Set D: C's families and ranges, new seeds, every object resting on the terrain (version 2)."""
    return [SceneSpec(seed=SEEDS_D + i, night=bool(i % 2), version=2) for i in range(120)]


def _hdist(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def score_scene(scene: Scene, found: list) -> dict:
    """Hits, misses and false alarms of one scene (see the module docstring)."""
    out, false = match_people([p for p in scene.people if not p.hidden], [p for p in scene.people if p.hidden], found)
    for d in false:
        pt = np.array([[d.position_world[0], d.position_world[1], 0.0]])
        near = min(((horizontal_gap(pt, o.samples), o) for o in scene.clutter), key=lambda t: t[0], default=(np.inf, None))
        on_person = min((_hdist(d.position_world, p.position) for p in scene.people), default=np.inf) <= 1.2
        if on_person and (near[1] is None or near[0] > 0.3):
            out["false"].append("person")
        elif near[1] is None or near[0] > 1.5:
            out["false"].append("other")
        else:
            o = near[1]
            out["false"].append(o.kind if o.family == "clutter" else o.family)
    return out


def evaluate(detector: ClassicalPeopleDetector, entries, png: Path | None = None, listing: bool = False,
             name: str = "C") -> tuple[dict[str, dict], float]:
    """Per light (and both): recall, precision, errors, ms per frame, and where it fails; and ms to draw,
    render and check one scene against its checksum."""
    rows: dict[str, dict] = {}
    render_ms = []
    for entry in entries:
        t0 = time.perf_counter()
        scene = entry.scene()
        frame = scene.frame
        render_ms.append(1000.0 * (time.perf_counter() - t0))
        t0, c0 = time.perf_counter(), time.thread_time()
        found = list(detector.detect(frame))
        ms, cpu_ms = 1000.0 * (time.perf_counter() - t0), 1000.0 * (time.thread_time() - c0)
        r = score_scene(scene, found)
        if listing:
            s = scene.sensor
            for p in r["missed"]:
                print(f"{name} miss  seed {scene.spec.seed} {p.posture:<15} {p.range_m:5.1f} m  {p.returns:4d} returns  near {p.neighbour}  "
                      f"sensor {s.beams}x{s.columns} fov {s.fov_deg:.0f}")
            for f in r["false"]:
                print(f"{name} false seed {scene.spec.seed} {f}")
        if png is not None:
            save_png(scene, found, png / f"{name.lower()}_{scene.spec.seed}.png")
        for key in ("night" if scene.spec.night else "day", "both"):
            m = rows.setdefault(key, {"tp": 0, "fn": 0, "fp": 0, "ignored": 0, "hidden": 0, "errors": [], "ms": [], "fp_by": {},
                                      "fn_by": {}, "near": [0, 0], "far": [0, 0], "scenes": 0, "missed_seeds": [], "fp_seeds": [],
                                      "cpu_ms": [], "pixels": []})
            m["scenes"] += 1
            for k in ("tp", "fn", "fp", "ignored", "hidden"):
                m[k] += r[k]
            m["errors"] += r["errors"]
            m["ms"].append(ms)
            m["cpu_ms"].append(cpu_ms)
            m["pixels"].append(frame.range_m.size)
            for f in r["false"]:
                m["fp_by"][f] = m["fp_by"].get(f, 0) + 1
            for p in r["missed"]:
                m["fn_by"][p.posture] = m["fn_by"].get(p.posture, 0) + 1
            if r["missed"]:
                m["missed_seeds"].append(scene.spec.seed)
            if r["false"]:
                m["fp_seeds"].append(scene.spec.seed)
            tally_near_and_far(m, r)
    for m in rows.values():
        finish_rates(m)
        m["cpu_ms_median"] = float(np.median(m["cpu_ms"]))
        m["cpu_ms_per_128x1024"] = float(np.median(np.array(m["cpu_ms"]) * 131072 / np.array(m["pixels"])))
    return rows, float(np.median(render_ms)) if render_ms else float("nan")


def table(sets: dict[str, dict[str, dict]]) -> list[str]:
    """One table: per set its day, night and both columns, side by side, the same rows for every set."""
    cols = [(n, c) for n, rows in sets.items() for c in ("day", "night", "both") if c in rows]
    lines = [f"{'':<22}" + "".join(f"{'set ' + n:>12}" for n, _ in cols), f"{'':<22}" + "".join(f"{c:>12}" for _, c in cols)]

    def line(label, fmt):
        return f"{label:<22}" + "".join(f"{fmt(sets[n][c]):>12}" for n, c in cols)

    lines += [line("scenes", lambda m: str(m["scenes"])), line("recall", lambda m: f"{m['recall']:.3f}"),
              line("precision", lambda m: f"{m['precision']:.3f}"), line("TP / FN / FP", lambda m: f"{m['tp']}/{m['fn']}/{m['fp']}"),
              line("median error m", lambda m: f"{m['median_err_m']:.3f}"), line("ms/frame (median)", lambda m: f"{m['ms_median']:.1f}"),
              line("CPU ms/frame", lambda m: f"{m['cpu_ms_median']:.1f}"),
              line("CPU ms per 128x1024", lambda m: f"{m['cpu_ms_per_128x1024']:.1f}"),
              line("near obstacle found", lambda m: f"{m['near'][0]}/{m['near'][1]}"),
              line("10-15 m found", lambda m: f"{m['far'][0]}/{m['far'][1]}"), line("hidden (not scored)", lambda m: str(m["hidden"]))]
    for n, c in cols:
        m = sets[n][c]
        lines.append(f"{n} {c}: misses by posture {dict(sorted(m['fn_by'].items()))}; false alarms by look-alike {dict(sorted(m['fp_by'].items()))}")
    return lines


def save_png(scene: Scene, found: list, path: Path) -> None:
    """Range image (near bright), people's returns tinted green, pelvis truth as a red cross, detections blue."""
    from PIL import Image

    r = scene.frame.range_m
    owner = scene.rendered.owner
    g = np.where(r > 0, 255 * (1 - np.clip(r / 25.0, 0, 1)) ** 0.7, 0).astype(np.uint8)
    rgb = np.stack([g, g, g], axis=-1)
    person = (owner >= 0) & (owner < len(scene.people))
    rgb[person] = (rgb[person] * np.array([0.3, 1.0, 0.3])).astype(np.uint8)
    h, w = r.shape
    inv = np.linalg.inv(scene.pose)
    el, az = scene.sensor.elevations(), scene.sensor.azimuths()

    def mark(pw, colour):
        ps = inv[:3, :3] @ np.asarray(pw, dtype=float) + inv[:3, 3]
        e, a = math.atan2(ps[2], math.hypot(ps[0], ps[1])), math.atan2(ps[1], ps[0])
        row, col = int(np.argmin(np.abs(el - e))), int(np.argmin(np.abs(((az - a + np.pi) % (2 * np.pi)) - np.pi)))
        for dr in range(-2, 3):
            for dc in (-2, -1, 0, 1, 2):
                if dr == 0 or dc == 0:
                    rgb[min(max(row + dr, 0), h - 1), (col + dc) % w] = colour

    for p in scene.people:
        mark(p.position, (255, 0, 0))
    for d in found:
        mark(d.position_world, (60, 120, 255))
    scale = max(1, int(round(w / h / 4)))
    Image.fromarray(np.repeat(rgb, scale, axis=0)).save(path)


SETS = {"C": ("before: frozen before the detector was run on it; never tuned on", set_c_specs),
        "D": ("after: generator version 2 (objects rest on the terrain); frozen before any changed detector was run on it; "
              "never tuned on", set_d_specs)}


def parse_sets(text: str) -> list[str]:
    """``C``, ``D`` or ``C,D``: the sets to score (or freeze), in that order, each once."""
    names = [t.strip().upper() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in SETS]
    if not names or bad or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"--sets takes a comma-separated list of {', '.join(SETS)}, each once; got {text!r}")
    return names


def main(argv: list[str] | None = None) -> int:
    """Print the sets' table; exit 2 if a frozen set drifted or its manifest is missing."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", type=parse_sets, default=["C"], help="sets to score, side by side: C (default), D or C,D")
    parser.add_argument("--detector-trees", type=Path, default=None, help="a body_trees.json to load instead of the default")
    parser.add_argument("--png", type=Path, default=None, help="directory to save each scene's range image with truth and detections")
    parser.add_argument("--limit", type=int, default=None, help="score only the first N scenes of each set (a quick look; not the figures)")
    parser.add_argument("--list", action="store_true", help="print every miss and false alarm, scene by scene")
    parser.add_argument("--freeze", action="store_true", help="write the manifest of each set in --sets (refused if one exists)")
    args = parser.parse_args(argv)
    if args.freeze:
        exists = [n for n in args.sets if MANIFESTS[n].exists()]
        for n in exists:
            print(f"set {n}: {MANIFESTS[n]} exists: a frozen set is never re-frozen", file=sys.stderr)
        if exists:
            return 2
        for n in args.sets:
            note, specs = SETS[n]
            MANIFESTS[n].parent.mkdir(parents=True, exist_ok=True)
            write_manifest(MANIFESTS[n], [freeze(n, note, specs())])
            print(f"wrote {MANIFESTS[n]}")
        return 0
    if args.limit is not None and args.limit < 1:
        parser.error(f"--limit must be at least 1, got {args.limit}")
    classifier = None
    if args.detector_trees is not None:
        if not args.detector_trees.is_file():
            parser.error(f"--detector-trees: no such file {args.detector_trees}")
        try:
            classifier = BoostedTrees.load(args.detector_trees)
        except Exception as exc:  # a malformed file: say which and why, not a traceback
            parser.error(f"--detector-trees: cannot load {args.detector_trees}: {exc}")
    if args.png is not None:
        args.png.mkdir(parents=True, exist_ok=True)
    frozen = {}
    for n in args.sets:
        try:
            frozen[n] = read_manifest(MANIFESTS[n])[n]
        except (FileNotFoundError, ValueError, KeyError) as exc:
            print(f"set {n}: {exc}", file=sys.stderr)
            return 2
    detector = ClassicalPeopleDetector(classifier=classifier)
    results, render_ms = {}, {}
    for n, fs in frozen.items():
        entries = fs.entries[: args.limit] if args.limit else fs.entries
        try:
            results[n], render_ms[n] = evaluate(detector, entries, args.png, args.list, name=n)
        except FrozenSetDrift as exc:
            print(f"set {n}: {exc}", file=sys.stderr)
            return 2
    trees = args.detector_trees or "default body_trees.json"
    names = ", ".join(f"{n} ({MANIFESTS[n].name}, generator version {fs.entries[0].spec.version})" for n, fs in frozen.items())
    print(f"frozen sets {names}; people at 2-15 m, look-alikes in every scene; trees: {trees}")
    print("\n".join(table(results)))
    print("render ms/scene (median, incl. build): " + ", ".join(f"{n} {ms:.0f}" for n, ms in render_ms.items()))
    for n, rows in results.items():
        ok = all(rows[c]["recall"] >= 0.95 and rows[c]["precision"] >= 0.95 and rows[c]["median_err_m"] <= 0.3
                 for c in ("day", "night") if c in rows)
        print(f"set {n} targets (recall >= 0.95, precision >= 0.95, median error <= 0.3 m, day and night):", "met" if ok else "MISSED")
    return 0


if __name__ == "__main__":
    sys.exit(main())
