"""People detection on "dev-near": every person 0.05-0.5 m from an obstacle of any kind (``ood_lidar.near_obstacle``).

On frozen sets never tuned on, people near an obstacle are found 65 of 90 (C) and 74 of 97 (D), the misses mostly
curled, side-lying and sitting against something; the dev set has few such people. This draw puts every person in
contact with a barrel, box, wall, post, bag, debris, bush, furniture, fence, container or porous plant (back to it,
or the long side along it), some with a porous plant on their sight line, on ``variety``'s random sensors, day and
night. Seeds 940000+ (used by no fit and no other frozen set), frozen with range checksums in
``bench/data/detection_dev_near_set.json`` and measured with main's detector first. Recall and precision per light,
then per obstacle kind and posture; ``--ceiling`` splits each miss by cause (``segmentation_ceiling``),
``--list`` prints every miss and false alarm.
Run: ``python bench/detection_near_obstacle.py [--freeze] [--list] [--ceiling]``.
"""

from __future__ import annotations

import frozen_cpu  # noqa: F401  (first: the CPU code paths the frozen sets were checksummed with)

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection_dev import freeze, print_diagnosis  # noqa: E402
from detection_eval import _ood_table, finish_rates, match_people, score_ood_scene, tally_scene  # noqa: E402
from hardware.sim.ood_lidar.frozen import range_checksum  # noqa: E402
from hardware.sim.ood_lidar.near_obstacle import NearSpec, render_near  # noqa: E402
from segmentation_ceiling import CeilingTally, person_causes  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402

MANIFEST = Path(__file__).resolve().parent / "data" / "detection_dev_near_set.json"
SEED, SCENES, SIGHT_SHARE = 940_000, 50, 0.4  # SCENES per lighting condition


def near_specs() -> list[NearSpec]:
    """The dev-near draw: SCENES day then SCENES night scenes."""
    return [NearSpec(seed=SEED + 2 * i + night, night=bool(night), sight_share=SIGHT_SHARE) for night in (0, 1) for i in range(SCENES)]


def read_near() -> list[tuple[NearSpec, str]]:
    """The frozen dev-near set (spec, range checksum); exits with a message if it is missing."""
    if not MANIFEST.exists():
        raise SystemExit(f"{MANIFEST} missing: run python bench/detection_near_obstacle.py --freeze once")
    doc = json.loads(MANIFEST.read_text())
    return [(NearSpec(int(e["seed"]), bool(e["night"]), float(e["sight_share"])), str(e["range_sha256"])) for e in doc["scenes"]]


def evaluate_near(detector: ClassicalPeopleDetector, entries: list[tuple[NearSpec, str]], listing: list[str] | None = None,
                  ceiling: CeilingTally | None = None) -> tuple[dict[str, dict], dict[str, list[int]]]:
    """Rows per light (``detection_eval``'s) and, per obstacle kind and posture, [found, people]."""
    rows: dict[str, dict] = {}
    by: dict[str, list[int]] = {}
    for spec, expected in entries:
        scene = render_near(spec)
        if range_checksum(scene.frame.range_m) != expected:
            raise SystemExit(f"dev-near scene seed {spec.seed} drifted from its frozen checksum: the generator changed")
        t0 = time.perf_counter()
        found = list(detector.detect(scene.frame))
        ms = 1000.0 * (time.perf_counter() - t0)
        r = score_ood_scene(scene, found)
        for p, hit in [(q, 1) for q in r["hits"]] + [(q, 0) for q in r["missed"]]:
            for key in (f"near {p.neighbour.split(':')[0]}", f"posture {p.posture}"):
                t = by.setdefault(key, [0, 0])
                t[0] += hit
                t[1] += 1
        where = f"seed {spec.seed} {'night' if spec.night else 'day'}"
        if listing is not None:
            listing += [f"  miss  {p.posture:<9} {p.range_m:5.1f} m near {p.neighbour:<24} gap {p.neighbour_gap_m:.2f} {where}"
                        for p in r["missed"]]
            _, false = match_people([p for p in scene.people if not p.hidden], [p for p in scene.people if p.hidden], found)
            listing += [f"  false {label:<24} {d.range_m:5.1f} m score {d.score:.2f} {where}" for label, d in zip(r["false"], false)]
        if ceiling is not None:
            causes = person_causes(detector, scene, r)
            ceiling.add(causes)
            if listing is not None:
                listing += [f"  cause {p.posture:<9} {p.range_m:5.1f} m near {p.neighbour:<24} {where}: {cause} ({detail})"
                            for p, _, cause, detail in causes if cause != "found"]
        tally_scene(rows, spec.night, r, ms)
    for m in rows.values():
        finish_rates(m)
    return rows, by


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--freeze", action="store_true", help="write the manifest (refused if one exists)")
    parser.add_argument("--list", action="store_true", help="print every miss and false alarm")
    parser.add_argument("--ceiling", action="store_true", help="tally the segmentation ceiling and each miss's cause")
    args = parser.parse_args(argv)
    if args.freeze:
        return freeze(MANIFEST, "dev-near: hardware.sim.ood_lidar.near_obstacle, every person 0.05-0.5 m from an obstacle; "
                                "frozen before the detector was changed for it",
                      lambda: [{"seed": s.seed, "night": s.night, "sight_share": s.sight_share,
                                "range_sha256": range_checksum(render_near(s).frame.range_m)} for s in near_specs()])
    listing: list[str] | None = [] if args.list else None
    ceiling = CeilingTally() if args.ceiling else None
    rows, by = evaluate_near(ClassicalPeopleDetector(), read_near(), listing, ceiling)
    print(f"dev-near set (hardware.sim.ood_lidar.near_obstacle): every person 0.05-0.5 m from an obstacle, "
          f"a porous plant on {SIGHT_SHARE:.0%} of sight lines")
    print("\n".join(_ood_table({"near": rows})))
    for key, (hit, n) in sorted(by.items()):
        print(f"  {key:<20} found {hit}/{n}")
    print_diagnosis(ceiling, listing)
    return 0


if __name__ == "__main__":
    sys.exit(main())
