"""Person-sized things that are not people (look-alikes) and the clutter around them.

Look-alike families: bag (duffel, trash bag, sleeping bag, backpack on the ground), container (barrel,
bin, traffic cone), post (post, hydrant, bollard), furniture (crate, chair, tyre), debris (rubble pile).
Clutter: car, wall, fence (porous chain-link or pickets), vegetation (porous bushes and a tree).
Each builder returns solids in the object's own frame, resting on z = 0, facing +x.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from bench.lidar_c.shapes import Primitive, frame_from_axis, rot_x, rot_y, rot_z

EYE = np.eye(3)

Builder = Callable[[np.random.Generator, int], list[Primitive]]


def _e(c, s, refl, owner, mat, rot=EYE, **kw) -> Primitive:
    return Primitive("ellipsoid", np.asarray(c, dtype=float), rot, np.asarray(s, dtype=float), refl, owner, mat, **kw)


def _b(c, s, refl, owner, mat, rot=EYE, **kw) -> Primitive:
    return Primitive("box", np.asarray(c, dtype=float), rot, np.asarray(s, dtype=float), refl, owner, mat, **kw)


def _c(c, r, h, refl, owner, mat, rot=EYE, **kw) -> Primitive:
    return Primitive("cylinder", np.asarray(c, dtype=float), rot, np.array([r, r, h], dtype=float), refl, owner, mat, **kw)


def duffel(rng, o):
    l, r = rng.uniform(0.3, 0.5), rng.uniform(0.14, 0.22)
    return [_e([0, 0, r * 0.9], [l, r, r * 0.9], rng.uniform(0.05, 0.5), o, "synthetic")]


def trash_bag(rng, o):
    refl = rng.uniform(0.03, 0.1)
    n = int(rng.integers(1, 4))
    out = []
    for _ in range(n):
        a, b, c = rng.uniform(0.25, 0.4), rng.uniform(0.2, 0.35), rng.uniform(0.25, 0.45)
        out.append(_e([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), c * 0.85], [a, b, c], refl, o, "plastic", rot_z(rng.uniform(0, 6.3)), specular=1.5))
    return out


def sleeping_bag(rng, o):
    l, w, h = rng.uniform(0.85, 1.05), rng.uniform(0.3, 0.42), rng.uniform(0.1, 0.2)
    refl = rng.uniform(0.05, 0.5)
    return [_e([0, 0, h], [l, w, h], refl, o, "synthetic"), _e([l * 0.85, 0, h * 0.9], [0.22, w * 0.9, h * 0.9], refl, o, "synthetic")]


def ground_backpack(rng, o):
    h = rng.uniform(0.2, 0.3)
    refl = rng.uniform(0.05, 0.5)
    return [_b([0, 0, h], [0.13, 0.17, h], refl, o, "synthetic"), _e([0.12, 0, h * 0.8], [0.06, 0.14, h * 0.6], refl, o, "synthetic")]


def barrel(rng, o):
    r, h = rng.uniform(0.27, 0.31), rng.uniform(0.42, 0.46)
    return [_c([0, 0, h], r, h, rng.uniform(0.1, 0.6), o, "painted_metal", specular=3.0)]


def bin_(rng, o):
    if rng.random() < 0.5:
        w, d, h = rng.uniform(0.25, 0.4), rng.uniform(0.25, 0.4), rng.uniform(0.45, 0.6)
        return [_b([0, 0, h], [d, w, h], rng.uniform(0.05, 0.4), o, "plastic", specular=1.5)]
    r, h = rng.uniform(0.2, 0.3), rng.uniform(0.35, 0.5)
    return [_c([0, 0, h], r, h, rng.uniform(0.05, 0.5), o, "plastic", specular=1.5)]


def cone(rng, o):
    h = rng.uniform(0.45, 0.9)
    out = [_b([0, 0, 0.015], [0.18 * h / 0.7, 0.18 * h / 0.7, 0.015], 0.4, o, "plastic")]
    for i in range(4):
        z0, z1 = 0.03 + i * (h - 0.03) / 4, 0.03 + (i + 1) * (h - 0.03) / 4
        r = 0.14 * h / 0.7 * (1 - (i + 0.5) / 4.5)
        refl = rng.uniform(4, 10) if i == 2 else 0.55
        out.append(_c([0, 0, (z0 + z1) / 2], r, (z1 - z0) / 2, refl, o, "retro" if i == 2 else "plastic"))
    return out


def post(rng, o):
    h, r = rng.uniform(0.9, 2.5), rng.uniform(0.04, 0.15)
    return [_c([0, 0, h / 2], r, h / 2, rng.uniform(0.1, 0.5), o, "painted_metal" if rng.random() < 0.6 else "wood", specular=2.0)]


def hydrant(rng, o):
    refl = rng.uniform(0.2, 0.6)
    return [_c([0, 0, 0.3], 0.12, 0.3, refl, o, "painted_metal", specular=2.5), _e([0, 0, 0.62], [0.13, 0.13, 0.08], refl, o, "painted_metal"),
            _c([0, 0, 0.4], 0.05, 0.2, refl, o, "painted_metal", rot_x(np.pi / 2)), _c([0.12, 0, 0.38], 0.06, 0.06, refl, o, "painted_metal", rot_y(np.pi / 2))]


def bollard(rng, o):
    h = rng.uniform(0.7, 1.1)
    return [_c([0, 0, h / 2], rng.uniform(0.08, 0.12), h / 2, rng.uniform(0.2, 0.6), o, "concrete")]


def crate(rng, o):
    sx, sy, h = rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.65)
    return [_b([0, 0, h], [sx, sy, h], rng.uniform(0.3, 0.65), o, "wood" if rng.random() < 0.5 else "cardboard")]


def chair(rng, o):
    refl = rng.uniform(0.05, 0.6)
    seat, out = rng.uniform(0.42, 0.48), []
    out.append(_b([0, 0, seat], [0.22, 0.22, 0.025], refl, o, "plastic"))
    out.append(_b([-0.2, 0, seat + 0.22], [0.025, 0.22, 0.2], refl, o, "plastic", rot_y(np.radians(rng.uniform(0, 12)))))
    for sx in (-1, 1):
        for sy in (-1, 1):
            out.append(_c([0.19 * sx, 0.19 * sy, seat / 2], 0.018, seat / 2, refl, o, "painted_metal"))
    return out


def tyre(rng, o):
    r, w = rng.uniform(0.3, 0.4), rng.uniform(0.09, 0.14)
    if rng.random() < 0.5:
        return [_c([0, 0, w], r, w, rng.uniform(0.03, 0.08), o, "rubber")]
    return [_c([0, 0, r], r, w, rng.uniform(0.03, 0.08), o, "rubber", rot_x(np.pi / 2))]


def rubble(rng, o):
    out = []
    for _ in range(int(rng.integers(4, 10))):
        s = rng.uniform(0.08, 0.35, 3)
        pos = [rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), s[2] * rng.uniform(0.3, 1.4)]
        rot = rot_z(rng.uniform(0, 6.3)) @ rot_x(rng.uniform(-0.5, 0.5))
        maker = _b if rng.random() < 0.6 else _e
        out.append(maker(pos, s, rng.uniform(0.15, 0.4), o, "concrete", rot))
    return out


LOOKALIKES: dict[str, dict[str, Builder]] = {
    "bag": {"duffel": duffel, "trash_bag": trash_bag, "sleeping_bag": sleeping_bag, "backpack": ground_backpack},
    "container": {"barrel": barrel, "bin": bin_, "cone": cone},
    "post": {"post": post, "hydrant": hydrant, "bollard": bollard},
    "furniture": {"crate": crate, "chair": chair, "tyre": tyre},
    "debris": {"rubble": rubble},
}


def car(rng, o):
    l, w = rng.uniform(3.8, 4.8), rng.uniform(1.65, 1.9)
    paint = rng.uniform(0.05, 0.7)
    out = [_b([0, 0, 0.55], [l / 2, w / 2, 0.33], paint, o, "painted_metal", specular=3.0),
           _b([-0.2, 0, 1.12], [l * 0.27, w / 2 - 0.08, 0.25], rng.uniform(0.02, 0.08), o, "glass", specular=4.0)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            out.append(_c([sx * l * 0.32, sy * (w / 2 - 0.1), 0.32], 0.32, 0.1, 0.04, o, "rubber", rot_x(np.pi / 2)))
    return out


def wall(rng, o):
    l, h, t = rng.uniform(2.0, 10.0), rng.uniform(0.6, 3.0), rng.uniform(0.1, 0.35)
    return [_b([0, 0, h / 2], [t / 2, l / 2, h / 2], rng.uniform(0.15, 0.6), o, "concrete" if rng.random() < 0.5 else "brick")]


def fence(rng, o):
    l, h = rng.uniform(2.0, 8.0), rng.uniform(1.0, 2.0)
    if rng.random() < 0.5:  # chain-link: most rays pass
        return [_b([0, 0, h / 2], [0.01, l / 2, h / 2], rng.uniform(0.2, 0.5), o, "metal_mesh", porosity=rng.uniform(0.55, 0.85)),
                *[_c([0, y, h / 2], 0.03, h / 2, 0.3, o, "painted_metal") for y in np.arange(-l / 2, l / 2 + 0.01, 2.5)]]
    gap = rng.uniform(0.05, 0.15)
    return [_b([0, y, h / 2], [0.012, 0.045, h / 2], rng.uniform(0.3, 0.6), o, "wood") for y in np.arange(-l / 2, l / 2, 0.09 + gap)]


def vegetation(rng, o):
    out = []
    if rng.random() < 0.35:  # a tree: trunk and a porous crown
        h = rng.uniform(2.5, 5.0)
        out.append(_c([0, 0, h / 2], rng.uniform(0.1, 0.25), h / 2, rng.uniform(0.2, 0.4), o, "wood"))
        out.append(_e([0, 0, h + 0.5], rng.uniform(1.0, 2.0, 3), rng.uniform(0.4, 0.6), o, "foliage", porosity=rng.uniform(0.3, 0.7)))
        return out
    for _ in range(int(rng.integers(2, 6))):
        s = rng.uniform(0.3, 0.9, 3)
        out.append(_e([rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), s[2] * 0.8], s, rng.uniform(0.35, 0.65), o, "foliage",
                      porosity=rng.uniform(0.25, 0.7)))
    return out


CLUTTER: dict[str, Builder] = {"car": car, "wall": wall, "fence": fence, "vegetation": vegetation}
