"""How far set C's and set D's objects float above or sink into the terrain (version 1 against version 2).

For every person and object, its contact error (``resting.contact_error``: base height above the terrain
minus base height above its own ground plane): the worst float (highest base point) and the worst sink
(lowest), by kind of thing. Founded things (walls, fences, posts, trees) are sunk on purpose in version 2
(a foundation), so only their float counts. Run: ``python -m bench.lidar_c.contact [--limit N]``: set C's
seeds drawn by version 1 (the set as frozen) and by version 2 (the same scenes, only the placement fixed),
and set D. Builds the scenes without rendering them (about 20 s of CPU).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from bench.lidar_c.resting import FOUNDED, UPRIGHT_POSTURES, contact_error
from bench.lidar_c.scenes import SceneSpec, build_scene

GROUPS = ("lying / sitting / kneeling people", "standing people", "bags, containers, furniture, debris", "cars", "walls, fences, posts, trees")


def group_of(label: str) -> str:
    family, kind = label.split(":")
    if family == "person":
        return GROUPS[1] if kind in UPRIGHT_POSTURES else GROUPS[0]
    if kind == "car":
        return GROUPS[3]
    return GROUPS[4] if kind in FOUNDED else GROUPS[2]


def measure(specs: list[SceneSpec]) -> dict[str, dict[str, list[float]]]:
    """Per group: each thing's worst float and worst sink (m), over every scene of ``specs``."""
    out: dict[str, dict[str, list[float]]] = {g: {"float": [], "sink": []} for g in GROUPS}
    for spec in specs:
        scene = build_scene(spec)
        for label, local, placed in scene.placements:
            err = contact_error(local, placed, scene.ground)
            g = out[group_of(label)]
            g["float"].append(max(0.0, float(err.max())))
            g["sink"].append(max(0.0, -float(err.min())))
    return out


def table(columns: dict[str, dict[str, dict[str, list[float]]]]) -> list[str]:
    """One row per group, per column "n, float max/p95, sink max/p95" in cm."""
    names = list(columns)
    lines = [f"{'contact error, cm':<38}" + "".join(f"{n:>34}" for n in names),
             f"{'':<38}" + "".join(f"{'n  float max/p95  sink max/p95':>34}" for _ in names)]
    for g in GROUPS:
        cells = []
        for n in names:
            f, s = np.array(columns[n][g]["float"]) * 100, np.array(columns[n][g]["sink"]) * 100
            if f.size == 0:
                cells.append(f"{'-':>34}")
                continue
            sink = "buried" if g == GROUPS[4] else f"{s.max():5.1f}/{np.percentile(s, 95):4.1f}"
            cells.append(f"{f.size:>5}  {f.max():6.1f}/{np.percentile(f, 95):4.1f}  {sink:>12}")
        lines.append(f"{g:<38}" + "".join(f"{c:>34}" for c in cells))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=120, help="scenes per set (default all 120)")
    args = parser.parse_args(argv)
    if not 1 <= args.limit <= 120:
        parser.error(f"--limit must be 1-120, got {args.limit}")
    from bench.detection_eval_c import set_c_specs, set_d_specs

    c = set_c_specs()[: args.limit]
    cols = {"C (version 1)": measure(c), "C seeds, version 2": measure([SceneSpec(s.seed, s.night, 2) for s in c]),
            "D (version 2)": measure(set_d_specs()[: args.limit])}
    print("\n".join(table(cols)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
