"""Porous foliage of the out-of-family generator (``hardware.sim.ood_lidar.foliage``): beams pass through a crown
as Beer-Lambert says, stop at a depth drawn along their path, and the option leaves every earlier draw unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hardware.sim.ood_lidar.beams import BeamModel
from hardware.sim.ood_lidar.clutter import Clutter
from hardware.sim.ood_lidar.foliage import FOLIAGE_KINDS, SPHERICAL_G, LeafVolume, gap_fraction
from hardware.sim.ood_lidar.frozen import range_checksum
from hardware.sim.ood_lidar.primitives import Box
from hardware.sim.ood_lidar.scenes import GROUND_OWNER, layout_of, render_layout
from hardware.sim.ood_lidar.variety import VariedSpec, render_varied, varied_layout

DEV_MANIFEST = Path(__file__).resolve().parents[1] / "bench" / "data" / "detection_dev_set.json"
CROWN, WALL = 7, 8


def _crown(lad: float, populations: int = 3) -> list[LeafVolume]:
    """A 1.2 m ellipsoidal crown 3 m in front of the sensor, its leaves in populations of their own reflectivity."""
    return [LeafVolume(centre=np.array([3.0, 0.0, 0.7]), rotation=np.eye(3), material="grass", owner=CROWN,
                       reflectivity=30.0 + 10.0 * k, radii=np.array([0.5, 0.6, 0.6]), lad=lad / populations,
                       g=SPHERICAL_G, seed=11 + k) for k in range(populations)]


def test_rendered_crown_lets_through_the_beer_lambert_gap_fraction() -> None:
    """Of the beams crossing a rendered crown (LAD 2.5, G 0.5, paths up to 1.2 m), the share that return from
    behind it (the wall or the ground) is the mean of exp(-G * LAD * path) over those beams, within 0.03 (about 3
    binomial sigmas)."""
    lad = 2.5
    crown = _crown(lad)
    wall = Box(centre=np.array([4.5, 0.0, 1.0]), rotation=np.eye(3), material="concrete", owner=WALL, reflectivity=30.0,
               half=np.array([0.05, 2.0, 1.0]))
    model = BeamModel(rows=128, columns=2048, random_dropout=0.0, burst_columns=0.0, flying_pixel=0.0)
    layout = layout_of((), (Clutter(shapes=(*crown, wall), family="vegetation", kind="test", position=np.zeros(3), owner=CROWN),),
                       sensor_height_m=0.7, night=True, seed=3)
    scene = render_layout(layout, model)
    elevations = model.elevations(np.random.default_rng(np.random.SeedSequence([3, 0xBEA3])))
    pose = layout.sensor_to_world
    dirs = (model.directions(elevations) @ pose[:3, :3].T).reshape(-1, 3)
    t0, t1 = crown[0].chord(pose[:3, 3], dirs)
    crossing = np.isfinite(t0)
    owner = scene.owner.reshape(-1)[crossing]
    assert crossing.sum() > 3000 and np.all(np.isin(owner, (CROWN, WALL, GROUND_OWNER)))
    through = float(np.mean(owner != CROWN))
    expected = float(np.mean(np.exp(-SPHERICAL_G * lad * (t1[crossing] - t0[crossing]))))
    assert 0.3 < expected < 0.7
    assert abs(through - expected) < 0.03, (through, expected)


def test_return_depth_is_drawn_along_the_path() -> None:
    """Through a 1 m slab of leaves (G * LAD = 1.5 per m) a stopped beam's depth past the entry is the truncated
    exponential's, mean 1/k - L e^(-kL) / (1 - e^(-kL)) = 0.384 m, and the gap fraction exp(-1.5) = 0.223, each
    within 0.02; neighbouring beams jump in depth (median |difference| over 0.2 m)."""
    slab = LeafVolume(centre=np.array([5.0, 0.0, 0.0]), rotation=np.eye(3), material="grass", owner=0,
                      radii=np.array([0.5, 2.0, 2.0]), box=True, lad=3.0, g=0.5, seed=5)
    az = np.linspace(-0.2, 0.2, 20000)
    dirs = np.column_stack([np.cos(az), np.sin(az), np.zeros_like(az)])
    t, _ = slab.intersect(np.zeros(3), dirs)
    t0, _ = slab.chord(np.zeros(3), dirs)
    hit = np.isfinite(t)
    k, length = 1.5, 1.0
    depth = t[hit] - t0[hit]
    assert abs(float(np.mean(depth)) - (1 / k - length * np.exp(-k * length) / (1 - np.exp(-k * length)))) < 0.02
    assert abs(float(np.mean(~hit)) - np.exp(-k * length)) < 0.02
    both = hit[1:] & hit[:-1]
    assert float(np.median(np.abs(t[1:][both] - t[:-1][both]))) > 0.2
    gone, beer = gap_fraction(slab, np.zeros(3), dirs)
    assert abs(gone - beer) < 0.02


def test_porous_option_is_off_by_default_and_draws_plants_when_on() -> None:
    """The frozen dev set's first scene keeps its checksum (the option is off by default); with every scene
    porous, a draw holds porous plants, and without it none."""
    first = json.loads(DEV_MANIFEST.read_text())["scenes"][0]
    scene = render_varied(VariedSpec(int(first["seed"]), bool(first["night"])))
    assert range_checksum(scene.frame.range_m) == first["range_sha256"]
    kinds_on = [c.kind for s in range(950_000, 950_004) for c in varied_layout(VariedSpec(s, False, porous_share=1.0))[0].clutter]
    kinds_off = [c.kind for s in range(950_000, 950_004) for c in varied_layout(VariedSpec(s, False))[0].clutter]
    assert any(k in FOLIAGE_KINDS for k in kinds_on)
    assert not any(k in FOLIAGE_KINDS for k in kinds_off)
