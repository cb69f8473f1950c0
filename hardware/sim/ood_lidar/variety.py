"""Scenes whose sensor, terrain and look-alike families vary: the development draw for people detection.

The scenes of ``scenes.py`` are all seen by one 128 x 1024 sensor on near-flat ground. A detector fitted
on them learns that sensor's point density and mount height, and its five clutter families. Here every
scene draws its own sensor (32-128 beams, 512-2048 columns, 22-90 degree vertical field, uniform to
strongly gradient beam spacing, 0.4-2.0 m mount, up to 8 degrees of tilt, noise, dropouts, mixed pixels),
ground sloping by up to 12 degrees with low mounds on it, and, besides the generator's own families,
vegetation, furniture, fences and containers. A scene is a pure function of (seed, night, porous_share).
With ``porous_share`` above 0 (off by default, so every earlier draw is unchanged) that share of the scenes
also holds 1-4 porous plants (``foliage``: shrubs, tall grass, hedges, saplings a beam may pass through),
drawn from a stream of their own after the rest of the scene's objects.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hardware.sim.ood_lidar.beams import BeamModel
from hardware.sim.ood_lidar.clutter import Clutter, _refl
from hardware.sim.ood_lidar.foliage import make_foliage
from hardware.sim.ood_lidar.primitives import Box, Cylinder, Ellipsoid, Shape, frame_from_axis, yaw_rotation
from hardware.sim.ood_lidar.scenes import (
    PEBBLE_OWNER, Layout, OodScene, SceneSpec, _ground_z, _reach, _seg_dist, render_layout, sample_scene,
)

EXTRA_FAMILIES: tuple[str, ...] = ("vegetation", "furniture", "fence", "container")


@dataclass(frozen=True)
class VariedSpec:
    """One varied scene: its seed and lighting (everything else is drawn from the seed); ``person_range_m``
    is the base scene's (a training draw places people beyond the evaluated 2-15 m, so that no range near
    15 m holds look-alikes alone); ``porous_share`` the chance that the scene also holds porous plants."""

    seed: int
    night: bool
    person_range_m: tuple[float, float] = (2.0, 15.0)
    porous_share: float = 0.0


def random_sensor(rng: np.random.Generator) -> BeamModel:
    """A sensor of its own: beams, columns, field, spacing, noise, dropouts and mixed pixels."""
    fov = float(rng.uniform(22.0, 90.0))
    return BeamModel(rows=int(rng.choice([32, 32, 64, 64, 128, 128, 48, 96])), columns=int(rng.choice([512, 1024, 1024, 2048])),
                     el_centre_deg=float(rng.uniform(-0.15, 0.05) * fov), el_half_deg=fov / 2.0,
                     gradient=float(rng.choice([0.0, rng.uniform(0.0, 0.8)])), beam_error_deg=float(rng.uniform(0.0, 0.08)),
                     noise_m=float(rng.uniform(0.002, 0.015)), noise_per_m=float(rng.uniform(0.0003, 0.003)),
                     random_dropout=float(rng.uniform(0.0, 0.04)), burst_columns=float(rng.uniform(0.0, 0.04)),
                     flying_pixel=float(rng.uniform(0.0, 0.7)), gain=float(rng.uniform(1.5e5, 6e5)))


def _bush(rng: np.random.Generator, owner: int) -> tuple[str, list[Shape]]:
    height, width = rng.uniform(0.3, 1.6), rng.uniform(0.3, 1.4)
    refl = _refl("grass", rng)
    shapes: list[Shape] = []
    for _ in range(int(rng.integers(6, 18))):
        r = rng.uniform(0.08, 0.3) * np.array([1.0, rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.2)])
        c = np.array([rng.normal(0, width / 4), rng.normal(0, width / 4), rng.uniform(r[2], max(height - r[2], r[2] + 0.01))])
        shapes.append(Ellipsoid(centre=c, rotation=yaw_rotation(rng.uniform(-np.pi, np.pi)), material="grass", owner=owner,
                                reflectivity=float(refl * rng.uniform(0.7, 1.3)), radii=r))
    return "bush", shapes


def _furniture(rng: np.random.Generator, owner: int, yaw: float) -> tuple[str, list[Shape]]:
    kind = str(rng.choice(["chair", "table", "armchair", "cabinet"]))
    mat = str(rng.choice(["wood", "plastic", "painted_metal"]))
    refl = _refl(mat, rng)
    rot = yaw_rotation(yaw)
    if kind == "cabinet":
        size = np.array([rng.uniform(0.4, 1.0), rng.uniform(0.35, 0.6), rng.uniform(0.8, 1.9)])
        return kind, [Box(centre=np.array([0.0, 0.0, size[2] / 2]), rotation=rot, material=mat, owner=owner, reflectivity=refl,
                          half=size / 2)]
    if kind == "armchair":
        w, d, seat = rng.uniform(0.7, 1.0), rng.uniform(0.7, 0.9), rng.uniform(0.38, 0.48)
        mat, refl = "canvas", _refl("canvas", rng)
        return kind, [Box(centre=np.array([0.0, 0.0, seat / 2]), rotation=rot, material=mat, owner=owner, reflectivity=refl,
                          half=np.array([d, w, seat]) / 2),
                      Box(centre=rot @ np.array([-d / 2 + 0.1, 0.0, seat + 0.22]), rotation=rot, material=mat, owner=owner,
                          reflectivity=refl, half=np.array([0.1, w / 2, 0.22])),
                      Box(centre=rot @ np.array([0.0, w / 2 - 0.08, seat + 0.1]), rotation=rot, material=mat, owner=owner,
                          reflectivity=refl, half=np.array([d / 2, 0.08, 0.1])),
                      Box(centre=rot @ np.array([0.0, -w / 2 + 0.08, seat + 0.1]), rotation=rot, material=mat, owner=owner,
                          reflectivity=refl, half=np.array([d / 2, 0.08, 0.1]))]
    w, d = (rng.uniform(0.4, 0.5), rng.uniform(0.4, 0.5)) if kind == "chair" else (rng.uniform(0.8, 1.8), rng.uniform(0.6, 1.0))
    top = rng.uniform(0.42, 0.48) if kind == "chair" else rng.uniform(0.7, 0.78)
    leg = rng.uniform(0.015, 0.04)
    shapes: list[Shape] = [Box(centre=np.array([0.0, 0.0, top]), rotation=rot, material=mat, owner=owner, reflectivity=refl,
                               half=np.array([d / 2, w / 2, 0.02]))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            c = rot @ np.array([sx * (d / 2 - leg), sy * (w / 2 - leg), 0.0])
            shapes.append(Cylinder(centre=c, rotation=np.eye(3), material=mat, owner=owner, reflectivity=refl, height=top, radius=leg))
    if kind == "chair":
        shapes.append(Box(centre=rot @ np.array([-d / 2, 0.0, top + 0.22]), rotation=rot, material=mat, owner=owner,
                          reflectivity=refl, half=np.array([0.015, w / 2, 0.2])))
    return kind, shapes


def _fence(rng: np.random.Generator, owner: int, yaw: float) -> tuple[str, list[Shape]]:
    mat = str(rng.choice(["wood", "metal", "painted_metal"]))
    refl = _refl(mat, rng)
    length, height = rng.uniform(1.5, 4.0), rng.uniform(0.8, 1.8)
    axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    posts = int(max(2, round(length / rng.uniform(1.0, 2.0))) + 1)
    shapes: list[Shape] = [Cylinder(centre=axis * s, rotation=np.eye(3), material=mat, owner=owner, reflectivity=refl,
                                    height=height, radius=rng.uniform(0.03, 0.07)) for s in np.linspace(-length / 2, length / 2, posts)]
    for z in np.linspace(0.25, height - 0.1, int(rng.integers(2, 4))):
        shapes.append(Box(centre=np.array([0.0, 0.0, z]), rotation=yaw_rotation(yaw), material=mat, owner=owner, reflectivity=refl,
                          half=np.array([length / 2, 0.02, 0.04])))
    return "fence", shapes


def _container(rng: np.random.Generator, owner: int, yaw: float) -> tuple[str, list[Shape]]:
    kind = str(rng.choice(["bin", "crate", "water_tank"]))
    if kind == "bin":
        mat, r, h = "plastic", rng.uniform(0.25, 0.4), rng.uniform(0.8, 1.1)
        refl = _refl(mat, rng)
        return kind, [Cylinder(centre=np.zeros(3), rotation=np.eye(3), material=mat, owner=owner, reflectivity=refl, height=h, radius=r),
                      Ellipsoid(centre=np.array([0.0, 0.0, h]), rotation=np.eye(3), material=mat, owner=owner, reflectivity=refl,
                                radii=np.array([r * 1.05, r * 1.05, 0.05]))]
    if kind == "crate":
        mat = str(rng.choice(["plastic", "wood"]))
        size = np.array([rng.uniform(0.4, 1.2), rng.uniform(0.3, 0.8), rng.uniform(0.25, 0.6)])
        return kind, [Box(centre=np.array([0.0, 0.0, size[2] / 2]), rotation=yaw_rotation(yaw), material=mat, owner=owner,
                          reflectivity=_refl(mat, rng), half=size / 2)]
    r, length = rng.uniform(0.3, 0.5), rng.uniform(0.9, 1.8)
    axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    return kind, [Cylinder(centre=-axis * length / 2 + np.array([0.0, 0.0, r]), rotation=frame_from_axis(axis), material="plastic",
                           owner=owner, reflectivity=_refl("plastic", rng), height=length, radius=r)]


def make_extra(rng: np.random.Generator, family: str, xy: np.ndarray, owner: int, ground_z: float) -> Clutter:
    """One look-alike of an ``EXTRA_FAMILIES`` family resting on the ground at ``xy``."""
    yaw = float(rng.uniform(-np.pi, np.pi))
    if family == "vegetation":
        kind, shapes = _bush(rng, owner)
    elif family == "furniture":
        kind, shapes = _furniture(rng, owner, yaw)
    elif family == "fence":
        kind, shapes = _fence(rng, owner, yaw)
    elif family == "container":
        kind, shapes = _container(rng, owner, yaw)
    else:
        raise ValueError(f"unknown extra family {family!r}; expected one of {EXTRA_FAMILIES}")
    return _placed(family, kind, shapes, xy, owner, ground_z)


def _placed(family: str, kind: str, shapes: list[Shape], xy: np.ndarray, owner: int, ground_z: float) -> Clutter:
    """Shapes drawn about the origin, moved to rest on the ground at ``xy``."""
    lowest = max(s.support(np.array([0.0, 0.0, -1.0])) for s in shapes)
    shift = np.array([xy[0], xy[1], ground_z + lowest])
    return Clutter(shapes=tuple(replace(s, centre=s.centre + shift) for s in shapes), family=family, kind=kind,
                   position=shift.copy(), owner=owner)


def varied_layout(spec: VariedSpec) -> tuple[Layout, BeamModel]:
    """The layout and sensor of one varied scene."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0x5EED]))
    base = SceneSpec(seed=spec.seed, night=spec.night, person_range_m=spec.person_range_m, sensor_height_m=(0.4, 2.0), slope_deg=(0.0, float(rng.choice([3.0, 12.0]))),
                     tilt_deg=float(rng.uniform(1.0, 8.0)), neighbour_share=0.5)
    layout = sample_scene(base)
    model = random_sensor(rng)
    people = layout.people
    sensor_xy = layout.sensor_to_world[:2, 3]
    reach_p = [_reach(p, p.pelvis) for p in people]
    clutter = list(layout.clutter)
    owner = max([p.owner for p in people] + [c.owner for c in clutter] + [-1]) + 1

    def free(xy: np.ndarray, r_obj: float) -> bool:
        if np.linalg.norm(xy - sensor_xy) < r_obj + 1.0:
            return False
        for k, p in enumerate(people):
            dist, t = _seg_dist(xy, sensor_xy, p.pelvis[:2])
            if (dist < r_obj + reach_p[k] * 0.5 + 0.3 and t < 0.999) or np.linalg.norm(xy - p.pelvis[:2]) < r_obj + reach_p[k] + 0.6:
                return False
        return all(np.linalg.norm(xy - c.position[:2]) > r_obj + _reach(c, c.position) + 0.2 for c in clutter)

    for family in rng.choice(EXTRA_FAMILIES, size=int(rng.integers(1, 5))):
        for _try in range(40):
            d, az = rng.uniform(1.5, 16.0), rng.uniform(-np.pi, np.pi)
            xy = np.array([d * np.cos(az), d * np.sin(az)])
            obj = make_extra(rng, str(family), xy, owner, _ground_z(layout.ground, *xy))
            if free(xy, _reach(obj, obj.position)):
                clutter.append(obj)
                owner += 1
                break
    if spec.porous_share > 0.0:
        plants = np.random.default_rng(np.random.SeedSequence([spec.seed, 0xF011A6E]))
        if plants.uniform() < spec.porous_share:
            for _ in range(int(plants.integers(1, 5))):
                for _try in range(40):
                    d, az = plants.uniform(1.5, 16.0), plants.uniform(-np.pi, np.pi)
                    xy = np.array([d * np.cos(az), d * np.sin(az)])
                    kind, shapes = make_foliage(plants, owner, float(plants.uniform(-np.pi, np.pi)))
                    obj = _placed("vegetation", kind, shapes, xy, owner, _ground_z(layout.ground, *xy))
                    if free(xy, _reach(obj, obj.position)):
                        clutter.append(obj)
                        owner += 1
                        break
    mounds = list(layout.pebbles)
    for _ in range(int(rng.integers(0, 8))):  # rough ground: low wide mounds, clear of people and objects
        d, az = rng.uniform(2.0, 18.0), rng.uniform(-np.pi, np.pi)
        xy = np.array([d * np.cos(az), d * np.sin(az)])
        radii = np.array([rng.uniform(0.8, 2.5), rng.uniform(0.8, 2.5), rng.uniform(0.04, 0.15)])
        clear = all(np.linalg.norm(xy - p.pelvis[:2]) > radii[:2].max() + reach_p[k] + 0.3 for k, p in enumerate(people))
        clear = clear and all(np.linalg.norm(xy - c.position[:2]) > radii[:2].max() + _reach(c, c.position) for c in clutter)
        if clear:
            mounds.append(Ellipsoid(centre=np.array([xy[0], xy[1], _ground_z(layout.ground, *xy) - 0.3 * radii[2]]),
                                    rotation=yaw_rotation(az), material="soil", owner=PEBBLE_OWNER, reflectivity=_refl("soil", rng),
                                    radii=radii))
    return replace(layout, clutter=tuple(clutter), pebbles=tuple(mounds)), model


def render_varied(spec: VariedSpec) -> OodScene:
    """Ray-cast one varied scene: frame and truth, as ``render_scene`` gives them."""
    layout, model = varied_layout(spec)
    return render_layout(layout, model)
