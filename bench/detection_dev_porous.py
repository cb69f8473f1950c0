"""People detection on "dev-porous": a second dev draw of ``ood_lidar.variety`` in which porous plants grow.

The first dev set (``detection_dev.py``) draws vegetation as closed solids only (a bush of solid ellipsoids), so
it cannot say whether the detector takes see-through foliage for people; on frozen sets never tuned on,
vegetation was the largest false-alarm family. Here ``POROUS_SHARE`` of the scenes also hold 1-4 porous plants
(``foliage``: shrubs, tall grass, hedges, saplings whose returns follow Beer-Lambert gap fractions). Seeds
915000+ (inside the dev range ``bench/detection_fit.py`` refuses to fit on), frozen with range checksums in
``bench/data/detection_dev_porous_set.json``; measured with main's trees before any refit. Scoring, tables and
``--list`` are ``detection_dev``'s.
Run: ``python bench/detection_dev_porous.py [--freeze] [--list]``.
"""

from __future__ import annotations

import frozen_cpu  # noqa: F401  (first: the CPU code paths the frozen sets were checksummed with)

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection_dev import evaluate_dev, freeze, print_diagnosis, tag_lines  # noqa: E402
from detection_eval import _ood_table  # noqa: E402
from hardware.sim.ood_lidar.frozen import range_checksum  # noqa: E402
from hardware.sim.ood_lidar.variety import VariedSpec, render_varied  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402

MANIFEST = Path(__file__).resolve().parent / "data" / "detection_dev_porous_set.json"
SEED, SCENES, POROUS_SHARE = 915_000, 60, 0.7  # SCENES per lighting condition


def porous_specs() -> list[VariedSpec]:
    """The dev-porous draw: SCENES day then SCENES night scenes."""
    return [VariedSpec(seed=SEED + 2 * i + night, night=bool(night), porous_share=POROUS_SHARE)
            for night in (0, 1) for i in range(SCENES)]


def read_porous() -> list[tuple[VariedSpec, str]]:
    """The frozen dev-porous set (spec, range checksum); exits with a message if it is missing."""
    if not MANIFEST.exists():
        raise SystemExit(f"{MANIFEST} missing: run python bench/detection_dev_porous.py --freeze once")
    doc = json.loads(MANIFEST.read_text())
    return [(VariedSpec(int(e["seed"]), bool(e["night"]), porous_share=float(e["porous_share"])), str(e["range_sha256"]))
            for e in doc["scenes"]]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--freeze", action="store_true", help="write the manifest (refused if one exists)")
    parser.add_argument("--list", action="store_true", help="print every miss and false alarm")
    args = parser.parse_args(argv)
    if args.freeze:
        return freeze(MANIFEST, "dev-porous: hardware.sim.ood_lidar.variety with porous plants; frozen before the detector "
                                "was refitted for it",
                      lambda: [{"seed": s.seed, "night": s.night, "porous_share": s.porous_share,
                                "range_sha256": range_checksum(render_varied(s).frame.range_m)} for s in porous_specs()])
    listing: list[str] | None = [] if args.list else None
    rows, by_tag = evaluate_dev(ClassicalPeopleDetector(), read_porous(), listing)
    print(f"dev-porous set (hardware.sim.ood_lidar.variety, porous plants in {POROUS_SHARE:.0%} of the scenes)")
    print("\n".join(_ood_table({"dev": rows})))
    print("\n".join(tag_lines(by_tag)))
    print_diagnosis(None, listing)
    return 0


if __name__ == "__main__":
    sys.exit(main())
