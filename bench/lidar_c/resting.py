"""Generator version 2's placement: every object and person rests on the terrain under it.

Version 1 (set C) stood each solid at the ground height under its anchor only, so on a slope a long
object floated at one end and sank at the other (a 10 m wall on 8 degrees by 0.7 m). Version 2 rests things
the way they rest in the world:

- free-standing things (bags, containers, furniture, rubble, cars, lying, sitting, kneeling people) turn onto the
  plane fitted to the terrain under their footprint, then drop until their base touches it (on rough
  ground a rigid thing sits on the highest bump; a soft one, a body or a bag, then lets each solid of its
  base down onto the bump under it);
- standing people stay upright and drop until their uphill foot touches; the downhill foot goes down onto the
  terrain and its shin lengthens to reach it (kneeling people turn onto the slope like sitting ones: their
  shins lie on it, and the lean is within the posture's own range);
- founded things (walls, fences, posts, hydrants, bollards, trees, bushes) stay upright; long walls and
  fence panels become steps of at most ``STEP_M``, each piece stands on the terrain under its own centre,
  and a piece standing on the ground reaches ``BURY_M`` below the lowest terrain under it (a foundation),
  so no gap opens under the downhill side.

``contact_error`` measures it the same way for both versions: for every point of an object's base (the
surface within ``BASE_M`` of its own ground plane), its height above the terrain minus its height above
its own ground plane; zero is resting exactly, above zero floating, below zero sunk.
"""

from __future__ import annotations

import math

import numpy as np

from bench.lidar_c.sensor import Ground
from bench.lidar_c.shapes import Primitive, rot_z

STEP_M = 1.0  # longest wall or fence piece: a wall on a slope steps down with it
BURY_M = 0.03  # a founded piece reaches this far below the lowest terrain under it
BASE_M = 0.03  # base of an object: its surface within this height of its own ground plane
FOUNDED = frozenset({"wall", "fence", "vegetation", "post", "hydrant", "bollard"})
SOFT = frozenset({"duffel", "trash_bag", "sleeping_bag"})  # bags that sag onto the ground's bumps
UPRIGHT_POSTURES = frozenset({"standing"})  # a kneeling body's shins lie on the slope: it turns onto it


def _fibonacci(n: int) -> np.ndarray:
    """n unit vectors spread evenly over the sphere (deterministic: placement draws nothing from the rng)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


_SPHERE = np.vstack([_fibonacci(160), np.eye(3), -np.eye(3)])
_g = np.linspace(-1.0, 1.0, 7)
_FACE = np.array([(a, b) for a in _g for b in _g])
_CUBE = np.unique(np.vstack([np.insert(_FACE, k, s, axis=1) for k in range(3) for s in (-1.0, 1.0)]), axis=0)
_ang = np.linspace(0.0, 2.0 * math.pi, 32, endpoint=False)
_RIM = np.column_stack([np.cos(_ang), np.sin(_ang)])
_CYL = np.vstack([np.column_stack([_RIM, np.full(32, z)]) for z in np.linspace(-1.0, 1.0, 7)]
                 + [np.column_stack([_RIM * f, np.full(32, s)]) for f in (0.0, 0.5) for s in (-1.0, 1.0)])


def unit_samples(p: Primitive, m: np.ndarray | None = None) -> np.ndarray:
    """Points of a primitive's surface in its unit parameters (world point = centre + rotation @ (u * size)).

    ``m`` = (-gx, -gy, 1) of a plane adds an ellipsoid's exact lowest point above that plane, so a drop
    computed from samples is not off by the spacing of the samples.
    """
    if p.kind == "box":
        return _CUBE
    if p.kind == "cylinder":
        return _CYL
    if m is None:
        return _SPHERE
    w = np.asarray(p.size) * (np.asarray(p.rotation).T @ m)
    return np.vstack([_SPHERE, -w / np.linalg.norm(w)])


def _points(p: Primitive, u: np.ndarray) -> np.ndarray:
    return np.asarray(p.centre) + (u * np.asarray(p.size)) @ np.asarray(p.rotation).T


def _base_gaps(local: list[Primitive], placed: list[Primitive], ground: Ground) -> list[np.ndarray | None]:
    """Per solid, its base points' height above the terrain minus their height above the object's own ground
    plane (None for a solid not in the base): what ``contact_error`` reports and ``settle`` closes."""
    m = np.array([-ground.gx, -ground.gy, 1.0])
    us = [unit_samples(w, m) for w in placed]
    lz = [_points(lo, u)[:, 2] for lo, u in zip(local, us)]
    floor = min(float(z.min()) for z in lz)
    out: list[np.ndarray | None] = []
    for w, u, z in zip(placed, us, lz):
        base = z <= floor + BASE_M
        if not base.any():
            out.append(None)
            continue
        pw = _points(w, u[base])
        out.append(pw[:, 2] - ground.height(pw[:, 0], pw[:, 1]) - z[base])
    return out


def contact_error(local: list[Primitive], placed: list[Primitive], ground: Ground) -> np.ndarray:
    """Per base point: height above the terrain minus height above the object's own ground plane (m).

    ``local`` are the solids in the object's own frame (resting on z = 0), ``placed`` the same solids in the
    world, one for one (a founded piece may be taller in the world: its unit parameters map base to base).
    """
    if len(local) != len(placed) or not local:
        raise ValueError(f"contact_error needs the same solids in both frames, got {len(local)} local and {len(placed)} placed")
    return np.concatenate([g for g in _base_gaps(local, placed, ground) if g is not None])


def fit_plane(ground: Ground, centre: np.ndarray, radius: float) -> tuple[float, float, float]:
    """Least-squares plane z = a + b x + c y through the terrain over a disc (the slope a thing rests on)."""
    g = np.linspace(-1.0, 1.0, 9)
    gx, gy = np.meshgrid(g, g)
    keep = gx ** 2 + gy ** 2 <= 1.0
    x = centre[0] + max(radius, 0.05) * gx[keep]
    y = centre[1] + max(radius, 0.05) * gy[keep]
    a = np.column_stack([np.ones_like(x), x, y])
    coef, *_ = np.linalg.lstsq(a, ground.height(x, y), rcond=None)
    return float(coef[0]), float(coef[1]), float(coef[2])


def align_z(n: np.ndarray) -> np.ndarray:
    """The least rotation taking +z to the unit vector ``n``."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, n)
    s, c = float(np.linalg.norm(v)), float(z @ n)
    if s < 1e-12:
        return np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = math.atan2(s, c)
    return np.eye(3) + math.sin(ang) * k + (1 - math.cos(ang)) * (k @ k)


def _footprint(prims: list[Primitive]) -> tuple[np.ndarray, float]:
    c = np.array([np.asarray(p.centre)[:2] for p in prims])
    mid = (c.min(0) + c.max(0)) / 2
    return mid, max(float(np.linalg.norm(np.asarray(p.centre)[:2] - mid)) + p.footprint_radius() for p in prims)


def _rest_rigid(local: list[Primitive], anchor: np.ndarray, x: float, y: float, yaw: float, ground: Ground,
                tilt: bool) -> tuple[list[Primitive], np.ndarray]:
    """Yaw, turn onto the terrain's plane under the footprint (``tilt``), put ``anchor`` over (x, y), and drop
    until the lowest base point touches; returns the solids and the rigid motion's (rotation, translation)."""
    yawed = rot_z(yaw)
    a_xy = yawed @ np.array([anchor[0], anchor[1], 0.0])
    mid, rad = _footprint([p.moved(yawed, np.array([x, y, 0.0]) - a_xy) for p in local])
    _, b, c = fit_plane(ground, mid, rad)
    m = np.array([-b, -c, 1.0])
    rot = align_z(m / np.linalg.norm(m)) @ yawed if tilt else yawed
    ra = rot @ np.array([anchor[0], anchor[1], 0.0])
    off = np.array([x - ra[0], y - ra[1], -ra[2]])
    moved = [p.moved(rot, off) for p in local]
    err = contact_error(local, moved, ground)
    off = off - np.array([0.0, 0.0, float(err.min())])
    return [p.moved(rot, off) for p in local], np.vstack([rot, off])


def rest_person(local: list[Primitive], pelvis: np.ndarray, posture: str, x: float, y: float, heading: float,
                ground: Ground) -> tuple[list[Primitive], np.ndarray]:
    """A body (own frame, resting on z = 0) with its pelvis over (x, y), resting on the terrain; and the pelvis."""
    placed, motion = _rest_rigid(local, pelvis, x, y, heading, ground, tilt=posture not in UPRIGHT_POSTURES)
    placed = _plant_feet(local, placed, ground) if posture in UPRIGHT_POSTURES else settle(local, placed, ground)
    return placed, motion[:3] @ pelvis + motion[3]


def settle(local: list[Primitive], placed: list[Primitive], ground: Ground) -> list[Primitive]:
    """A soft thing (a body lying, sitting or kneeling; a bag) on rough ground: each solid of its base drops
    onto the terrain under it, so it follows the bumps a rigid thing would bridge (a few cm; joints overlap)."""
    out = []
    for w, gaps in zip(placed, _base_gaps(local, placed, ground)):
        gap = float(gaps.min()) if gaps is not None else 0.0
        if gap > 0:
            w = w.moved(np.eye(3), np.array([0.0, 0.0, -gap]))
        out.append(w)
    return out


def _plant_feet(local: list[Primitive], placed: list[Primitive], ground: Ground) -> list[Primitive]:
    """A standing body rests on its uphill foot; the downhill foot goes down onto the terrain under it and
    its shin (the solid built just before it, ``people.body_primitives``) lengthens by as much."""
    out = list(placed)
    for i, (lo, w) in enumerate(zip(local, placed)):
        if lo.material != "rubber" or i == 0 or local[i - 1].material != "cloth":
            continue
        d = float(contact_error([lo], [w], ground).min())  # this foot's own gap to the terrain
        if d <= 0:
            continue
        out[i] = w.moved(np.eye(3), np.array([0.0, 0.0, -d]))
        shin = out[i - 1]
        az = abs(float(np.asarray(shin.rotation)[2, 2]))
        if az < 0.5:  # not a standing shin: leave it
            out[i] = w
            continue
        size = np.asarray(shin.size, dtype=float) + np.array([0.0, 0.0, d / (2 * az)])
        out[i - 1] = Primitive(shin.kind, np.asarray(shin.centre) - np.array([0.0, 0.0, d / 2]), shin.rotation, size, shin.reflectivity,
                               shin.owner, shin.material, shin.specular, shin.porosity, shin.stripe)
    return out


def _split(p: Primitive) -> list[Primitive]:
    """A box longer than ``STEP_M`` along a horizontal local axis, as equal pieces of at most that length."""
    if p.kind != "box":
        return [p]
    size = np.asarray(p.size, dtype=float)
    k = int(np.argmax(size[:2]))
    n = int(math.ceil(2.0 * size[k] / STEP_M - 1e-9))
    if n <= 1:
        return [p]
    axis = np.asarray(p.rotation)[:, k]
    half = size.copy()
    half[k] = size[k] / n
    return [Primitive(p.kind, np.asarray(p.centre) + axis * (2 * i - n + 1) * half[k], p.rotation, half, p.reflectivity, p.owner,
                      p.material, p.specular, p.porosity, p.stripe) for i in range(n)]


def _lowest_under(ground: Ground, p: Primitive) -> float:
    """Lowest terrain height under an upright piece's horizontal footprint."""
    u = unit_samples(p)
    pts = _points(p, u[u[:, 2] <= -1.0 + 1e-9]) if p.kind in ("box", "cylinder") else _points(p, u)
    return float(ground.height(pts[:, 0], pts[:, 1]).min())


def _upright(p: Primitive) -> bool:
    return p.kind in ("box", "cylinder") and abs(float(np.asarray(p.rotation)[2, 2])) > 1 - 1e-9


def rest_founded(local: list[Primitive], x: float, y: float, yaw: float, ground: Ground) -> tuple[list[Primitive], list[Primitive]]:
    """Founded things: long pieces split into steps, each piece on the terrain under its own centre (a small
    thing, under 0.5 m across, stays rigid on the terrain under its anchor), upright pieces on the ground
    reaching ``BURY_M`` below it. Returns the pieces in the object's frame and in the world, one for one."""
    pieces = [q for p in local for q in _split(p)]
    rot = rot_z(yaw)
    flat = [q.moved(rot, np.array([x, y, 0.0])) for q in pieces]
    rigid = _footprint(flat)[1] < 0.5
    floor = min(q.lowest_z() for q in pieces)
    out = []
    for q, f in zip(pieces, flat):
        at = (x, y) if rigid else (float(f.centre[0]), float(f.centre[1]))
        w = f.moved(np.eye(3), np.array([0.0, 0.0, float(ground.height(*at))]))
        if _upright(w) and q.lowest_z() <= floor + BASE_M:
            bottom, top = w.lowest_z(), w.lowest_z() + 2 * float(w.size[2])
            bottom = min(bottom, _lowest_under(ground, w) - BURY_M)
            size = np.array([w.size[0], w.size[1], (top - bottom) / 2])
            w = Primitive(w.kind, np.array([w.centre[0], w.centre[1], (top + bottom) / 2]), w.rotation, size, w.reflectivity,
                          w.owner, w.material, w.specular, w.porosity, w.stripe)
        out.append(w)
    return pieces, out


def rest_object(local: list[Primitive], kind: str, x: float, y: float, yaw: float,
                ground: Ground) -> tuple[list[Primitive], list[Primitive]]:
    """A look-alike or piece of clutter (own frame, resting on z = 0, anchor at the origin) resting on the
    terrain at (x, y): its solids in its own frame and in the world, one for one."""
    if kind in FOUNDED:
        return rest_founded(local, x, y, yaw, ground)
    placed, _ = _rest_rigid(local, np.zeros(3), x, y, yaw, ground, tilt=True)
    return local, settle(local, placed, ground) if kind in SOFT else placed
