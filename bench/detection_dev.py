"""People detection on the development draw of varied sensors, terrain and look-alikes (``ood_lidar.variety``).

Frozen sets A and B are all seen by one 128 x 1024 sensor on near-flat ground; here each scene has its own
sensor (32-128 beams, 512-2048 columns, 22-90 degree field, uniform or gradient spacing, 0.4-2.0 m mount,
tilt, noise, dropouts, mixed pixels), ground sloping up to 12 degrees with mounds, and vegetation, furniture,
fences and containers beside the generator's own families. The dev set (seeds 910000+, frozen with range
checksums in ``bench/data/detection_dev_set.json``) was measured with main's detector before any change; it is
in-family to this work (the detector is refitted on a training draw of the same generator, seeds 920000+, which
``bench/detection_fit.py`` refuses to overlap with it). Matching and rows are ``detection_eval``'s; misses and
false alarms are also split by sensor (beams <= 48, mount >= 1.4 m, slope >= 5 degrees).
``--list`` prints every miss and false alarm with its scene's sensor (beams, field, mount), range and family.
``--ceiling`` adds the segmentation ceiling (``segmentation_ceiling``): per group of people, how many were cut
out as a clean piece, and each miss's cause (segmentation, gating or the classifier).
``--no-peel`` runs the detector without peeling obstacles' faces off (``surface_peel``), as before it.
Run: ``python bench/detection_dev.py [--freeze] [--list] [--ceiling] [--no-peel]``.
"""

from __future__ import annotations

import frozen_cpu  # noqa: F401  (first: the CPU code paths the frozen sets were checksummed with)

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection_eval import _ood_table, finish_rates, match_people, score_ood_scene, tally_scene  # noqa: E402
from hardware.sim.ood_lidar.frozen import range_checksum  # noqa: E402
from hardware.sim.ood_lidar.variety import VariedSpec, render_varied, varied_layout  # noqa: E402
from segmentation_ceiling import CLEAN_SHARE, CeilingTally, person_causes  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector, PeopleDetector  # noqa: E402

DEV_MANIFEST = Path(__file__).resolve().parent / "data" / "detection_dev_set.json"
DEV_SEED, DEV_SCENES = 910_000, 40  # per lighting condition
TRAIN_SEED = 920_000


def dev_specs() -> list[VariedSpec]:
    """The dev set: DEV_SCENES day then DEV_SCENES night scenes."""
    return [VariedSpec(seed=DEV_SEED + 2 * i + night, night=bool(night)) for night in (0, 1) for i in range(DEV_SCENES)]


def read_dev() -> list[tuple[VariedSpec, str]]:
    """The frozen dev set (spec, range checksum); exits with a message if it is missing."""
    if not DEV_MANIFEST.exists():
        raise SystemExit(f"{DEV_MANIFEST} missing: run python bench/detection_dev.py --freeze once")
    doc = json.loads(DEV_MANIFEST.read_text())
    return [(VariedSpec(int(e["seed"]), bool(e["night"])), str(e["range_sha256"])) for e in doc["scenes"]]


def _tags(spec: VariedSpec) -> list[str]:
    layout, model = varied_layout(spec)
    tags = []
    if model.rows <= 48:
        tags.append("beams<=48")
    if layout.sensor_to_world[2, 3] >= 1.4:
        tags.append("mount>=1.4m")
    if np.degrees(np.arccos(layout.ground.rotation[2, 2])) >= 5.0:
        tags.append("slope>=5deg")
    return tags


def _sensor(spec: VariedSpec) -> str:
    layout, model = varied_layout(spec)
    return f"{model.rows}x{model.columns} {2.0 * model.el_half_deg:.0f}deg mount {layout.sensor_to_world[2, 3]:.2f}m"


def failure_lines(spec: VariedSpec, scene, scored: dict, found: list) -> list[str]:
    """One line per miss and false alarm of a scored scene: what, how far, and the scene's sensor."""
    where = f"seed {spec.seed} {'night' if spec.night else 'day'} [{_sensor(spec)}]"
    out = [f"  miss  {p.posture:<9} {p.range_m:5.1f} m {'near ' + p.neighbour if p.neighbour else '':<16} {where}"
           for p in scored["missed"]]
    _, false = match_people([p for p in scene.people if not p.hidden], [p for p in scene.people if p.hidden], found)
    for label, d in zip(scored["false"], false):
        out.append(f"  false {label:<24} {d.range_m:5.1f} m score {d.score:.2f} {d.posture:<8} {where}")
    return out


def evaluate_dev(detector: PeopleDetector, entries: list[tuple[VariedSpec, str]],
                 listing: list[str] | None = None, ceiling: CeilingTally | None = None) -> tuple[dict[str, dict], dict[str, list[int]]]:
    """Rows per light (as ``detection_eval.evaluate_ood``) and, per sensor tag, [tp, fn, fp]; with ``listing``,
    every miss and false alarm appended to it (``failure_lines``); with ``ceiling``, each scored person's
    segmentation cause tallied into it (the detector must then be the classical one)."""
    rows: dict[str, dict] = {}
    by_tag: dict[str, list[int]] = {}
    for spec, expected in entries:
        scene = render_varied(spec)
        if range_checksum(scene.frame.range_m) != expected:
            raise SystemExit(f"dev scene seed {spec.seed} drifted from its frozen checksum: the generator changed")
        t0 = time.perf_counter()
        found = list(detector.detect(scene.frame))
        ms = 1000.0 * (time.perf_counter() - t0)
        r = score_ood_scene(scene, found)
        if listing is not None:
            listing += failure_lines(spec, scene, r, found)
        if ceiling is not None:
            causes = person_causes(detector, scene, r)
            ceiling.add(causes)
            if listing is not None:
                listing += [f"  cause {p.posture:<9} {p.range_m:5.1f} m {'near ' + p.neighbour if p.neighbour else '':<16} "
                            f"seed {spec.seed}: {cause} ({detail})" for p, _, cause, detail in causes if cause != "found"]
        for tag in _tags(spec) + ["all"]:
            t = by_tag.setdefault(tag, [0, 0, 0])
            t[0] += r["tp"]
            t[1] += r["fn"]
            t[2] += r["fp"]
        tally_scene(rows, spec.night, r, ms)
    for m in rows.values():
        finish_rates(m)
    return rows, by_tag


def tag_lines(by_tag: dict[str, list[int]]) -> list[str]:
    """One line per sensor tag: recall, precision and the counts behind them."""
    return [f"  {tag:<12} recall {tp / max(tp + fn, 1):.3f}  precision {tp / max(tp + fp, 1):.3f}  TP/FN/FP {tp}/{fn}/{fp}"
            for tag, (tp, fn, fp) in sorted(by_tag.items())]


def freeze(manifest: Path, about: str, scenes: Callable[[], list[dict]]) -> int:
    """Write a frozen set's manifest once (``scenes`` renders them only then); exit status 2 if it exists."""
    if manifest.exists():
        print(f"{manifest} exists: a frozen set is never re-frozen", file=sys.stderr)
        return 2
    manifest.write_text(json.dumps({"about": about, "scenes": scenes()}, indent=1) + "\n")
    print(f"wrote {manifest}")
    return 0


def print_diagnosis(ceiling: CeilingTally | None, listing: list[str] | None) -> None:
    """The segmentation ceiling's table and the miss / false-alarm listing, for whichever was asked for."""
    if ceiling is not None:
        print(f"segmentation ceiling: a clean piece holds >= {CLEAN_SHARE:.0%} of the person's returns, <= {CLEAN_SHARE:.0%} of its own foreign")
        print("\n".join(ceiling.table()))
    if listing is not None:
        print("misses and false alarms:")
        print("\n".join(listing))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--freeze", action="store_true", help="write the dev-set manifest (refused if one exists)")
    parser.add_argument("--list", action="store_true", help="print every miss and false alarm")
    parser.add_argument("--ceiling", action="store_true", help="tally the segmentation ceiling and each miss's cause")
    parser.add_argument("--no-peel", action="store_true", help="judge without peeling obstacles' faces off (surface_peel)")
    args = parser.parse_args(argv)
    if args.freeze:
        return freeze(DEV_MANIFEST, "dev set of hardware.sim.ood_lidar.variety; frozen before the detector was changed for it",
                      lambda: [{"seed": s.seed, "night": s.night, "range_sha256": range_checksum(render_varied(s).frame.range_m)}
                               for s in dev_specs()])
    listing: list[str] | None = [] if args.list else None
    ceiling = CeilingTally() if args.ceiling else None
    rows, by_tag = evaluate_dev(ClassicalPeopleDetector(peel=not args.no_peel), read_dev(), listing, ceiling)
    print("dev set (hardware.sim.ood_lidar.variety): a sensor of its own per scene, slopes, mounds, extra look-alike families")
    print("\n".join(_ood_table({"dev": rows})))
    print("\n".join(tag_lines(by_tag)))
    print_diagnosis(ceiling, listing)
    return 0


if __name__ == "__main__":
    sys.exit(main())
