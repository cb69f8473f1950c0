"""People with their back against a wall, on the dev generator's sensors: found with and without the peel.

The frozen out-of-family sets miss people sitting against a wall more than any other kind; the dev set has few
(its neighbours stand 0.05-0.5 m away in any direction, rarely straight behind). This bench builds that case
from the dev generator's parts (``hardware.sim.ood_lidar``: its bodies and walls, and ``variety``'s random
sensors, day and night) on seeds of its own (930000+, used by no fit and no frozen set): one person 3-12 m
away, facing the sensor within 30 degrees, a 2-5 m wall 0.02-0.15 m behind their back, across the line of
sight. It reports people found and false alarms for the detector with and without ``peel``.
Run: ``python bench/detection_against_wall.py [--scenes 40]``.
"""

from __future__ import annotations

import frozen_cpu  # noqa: F401  (first: the CPU code paths the generator's scenes are rendered with)

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection_eval import match_people  # noqa: E402
from hardware.sim.ood_lidar.clutter import Clutter, wall  # noqa: E402
from hardware.sim.ood_lidar.people import POSTURES, make_person  # noqa: E402
from hardware.sim.ood_lidar.scenes import OodScene, layout_of, render_layout  # noqa: E402
from hardware.sim.ood_lidar.variety import random_sensor  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402

SEED = 930_000


def against_wall_scene(seed: int, night: bool) -> OodScene:
    """One person with their back to a wall (see the module docstring), rendered by a random dev sensor."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xA6A1]))
    d, az = rng.uniform(3.0, 12.0), rng.uniform(-np.pi, np.pi)
    xy = np.array([d * math.cos(az), d * math.sin(az)])
    posture = str(rng.choice(POSTURES))
    person = make_person(rng, posture, xy, heading=az + math.pi + math.radians(rng.uniform(-30.0, 30.0)), owner=0)
    u = np.array([math.cos(az), math.sin(az), 0.0])
    back = person.support(u) - float(person.pelvis @ u)
    kind, shapes = wall(rng, 1, yaw=az + math.pi / 2, length=float(rng.uniform(2.0, 5.0)))
    half = shapes[0].half
    centre = person.pelvis[:2] + u[:2] * (back + rng.uniform(0.02, 0.15) + half[1])
    shift = np.array([centre[0], centre[1], half[2]])
    w = Clutter(shapes=tuple(replace(s, centre=s.centre + shift) for s in shapes), family="wall", kind=kind,
                position=shift, owner=1)
    layout = layout_of((person,), (w,), sensor_height_m=float(rng.uniform(0.5, 1.8)), night=night, seed=seed)
    return render_layout(layout, random_sensor(rng))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=40, help="scenes per light")
    args = parser.parse_args(argv)
    detectors = {"without peel": ClassicalPeopleDetector(peel=False), "with peel": ClassicalPeopleDetector(peel=True)}
    tally = {name: {"found": 0, "people": 0, "false": 0, "by": {}} for name in detectors}
    for i in range(2 * args.scenes):
        scene = against_wall_scene(SEED + i, night=bool(i % 2))
        visible = [p for p in scene.people if not p.hidden]
        for name, det in detectors.items():
            r, _ = match_people(visible, [p for p in scene.people if p.hidden], list(det.detect(scene.frame)))
            t = tally[name]
            t["found"] += r["tp"]
            t["people"] += r["tp"] + r["fn"]
            t["false"] += r["fp"]
            for p in visible:
                got = t["by"].setdefault(p.posture, [0, 0])
                got[0] += int(p in r["hits"])
                got[1] += 1
    print(f"people with their back 0.02-0.15 m from a wall, {2 * args.scenes} scenes (seeds {SEED}+, day and night), dev sensors")
    for name, t in tally.items():
        by = ", ".join(f"{k} {a}/{b}" for k, (a, b) in sorted(t["by"].items()))
        print(f"  {name:<13} found {t['found']}/{t['people']}  false alarms {t['false']}  ({by})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
