"""A set C scene from a seed: sensor, ground, 1-4 people, 3-7 look-alikes, clutter, and the truth.

Layout (all drawn from the seed): the sensor stands at a random spot with a random yaw; people at 2-15 m
(horizontal) in any of the postures, a third of them placed 0.05-0.5 m from an obstacle and every
``sitting_against`` person with their back to a wall or crate; look-alikes at 2-15 m and clutter at
3-25 m, none overlapping, sight lines NOT kept clear (partial occlusion happens). Truth per person: the
pelvis centre (hip-joint midpoint), the posture, the horizontal range, the nearest obstacle within 0.5 m
(measured between surface samples), and how many returns the person gave (under ``HIDDEN_RETURNS``: the
sensor barely saw them, so they are not scored).

Generator versions: 1 (set C, frozen) stands every solid at the ground height under its anchor, so long
things float or sink on a slope; 2 (set D) rests every object and person on the terrain under it
(``resting.py``). Version 1's code path is kept exactly as it was, so set C still renders to its checksums.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from bench.lidar_c import people as bodies
from bench.lidar_c import resting
from bench.lidar_c.lookalikes import CLUTTER, LOOKALIKES
from bench.lidar_c.sensor import MIXED, Ground, Render, SensorSpec, random_sensor, render, sensor_pose
from bench.lidar_c.shapes import Primitive, rot_z
from hardware.frames import LidarFrame

HIDDEN_RETURNS = 12
NEAR_M = 0.5
VERSIONS = (1, 2)
GROUNDS = {"asphalt": (0.07, 0.15), "grass": (0.35, 0.55), "dirt": (0.18, 0.3), "concrete": (0.25, 0.38)}


@dataclass(frozen=True)
class SceneSpec:
    """What identifies a scene: its seed, its light and the generator version (the rest is drawn from the seed)."""

    seed: int
    night: bool
    version: int = 1


@dataclass
class PersonTruth:
    name: str
    posture: str
    position: np.ndarray  # pelvis centre, world frame
    range_m: float  # horizontal, from the sensor
    stature_m: float
    neighbour: str | None = None
    gap_m: float | None = None
    returns: int = 0

    @property
    def hidden(self) -> bool:
        return self.returns < HIDDEN_RETURNS


@dataclass
class ObjectTruth:
    name: str
    family: str  # a look-alike family, or "clutter"
    kind: str
    position: np.ndarray  # centre on the ground, world frame
    samples: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 3)))
    returns: int = 0


def surface_samples(prims: list[Primitive], rng: np.random.Generator, n: int = 60) -> np.ndarray:
    """Points on the solids' surfaces (world), to measure gaps between a person and an obstacle."""
    out = []
    for p in prims:
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        if p.kind == "box":
            v = v / np.abs(v).max(axis=1, keepdims=True)
        elif p.kind == "cylinder":
            xy = v[:, :2] / np.maximum(np.linalg.norm(v[:, :2], axis=1, keepdims=True), 1e-9)
            v = np.column_stack([xy, rng.uniform(-1, 1, n)])
        out.append(p.centre + (v * p.size) @ p.rotation.T)
    return np.vstack(out)


def horizontal_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Least horizontal distance between two sample clouds."""
    return float(cKDTree(b[:, :2]).query(a[:, :2], k=1)[0].min())


@dataclass
class Scene:
    """A drawn scene; ``frame`` renders it once (cached), ``rendered`` keeps the per-pixel owners too."""

    spec: SceneSpec
    sensor: SensorSpec
    ground: Ground
    pose: np.ndarray
    primitives: list[Primitive]
    people: list[PersonTruth]
    clutter: list[ObjectTruth]
    placements: list[tuple[str, list[Primitive], list[Primitive]]] = field(default_factory=list, repr=False)
    """Per person then object: "family:kind" (people "person:posture"), its solids in its own frame and placed."""

    @cached_property
    def rendered(self) -> Render:
        out = render(self.sensor, self.pose, self.ground, self.primitives, night=self.spec.night,
                     rng=np.random.default_rng([self.spec.seed, 1]), stamp=float(self.spec.seed))
        counts = np.bincount(out.owner[out.owner >= 0].ravel(), minlength=len(self.people) + len(self.clutter))
        for i, p in enumerate(self.people):
            p.returns = int(counts[i])
        for j, o in enumerate(self.clutter):
            o.returns = int(counts[len(self.people) + j])
        return out

    @property
    def frame(self) -> LidarFrame:
        return self.rendered.frame

    def summary(self) -> dict:
        """The spec and what was drawn from it (for the manifest and for reading a failure)."""
        r = self.rendered
        version = {"version": self.spec.version} if self.spec.version != 1 else {}
        return {"seed": self.spec.seed, "night": self.spec.night, **version, "sensor": self.sensor.to_json(),
                "ground": {"material": self.ground.material, "slope_deg": round(float(np.degrees(np.arccos(self.ground.normal()[2]))), 2)},
                "people": [{"posture": p.posture, "range_m": round(p.range_m, 2), "stature_m": round(p.stature_m, 2),
                            "neighbour": p.neighbour, "returns": p.returns, "hidden": p.hidden} for p in self.people],
                "objects": [f"{o.family}:{o.kind}" for o in self.clutter], "mixed_pixels": int((r.owner == MIXED).sum())}


def _random_ground(rng: np.random.Generator) -> Ground:
    material = str(rng.choice(list(GROUNDS)))
    slope = np.radians(rng.uniform(0, 2) if rng.random() < 0.5 else rng.uniform(2, 8))
    az = rng.uniform(-np.pi, np.pi)
    waves = []
    for _ in range(int(rng.integers(0, 4))):
        k = 2 * np.pi / rng.uniform(0.4, 6.0)
        th = rng.uniform(0, np.pi)
        waves.append((float(rng.uniform(0.0, 0.025)), float(k * np.cos(th)), float(k * np.sin(th)), float(rng.uniform(0, 6.3))))
    lo, hi = GROUNDS[material]
    return Ground(z0=0.0, gx=float(np.tan(slope) * np.cos(az)), gy=float(np.tan(slope) * np.sin(az)),
                  reflectivity=float(rng.uniform(lo, hi)), material=material, waves=tuple(waves))


def _put(prims: list[Primitive], ground: Ground, x: float, y: float, yaw: float) -> list[Primitive]:
    rot = rot_z(yaw)
    return [p.moved(rot, np.array([x, y, float(ground.height(x, y))])) for p in prims]


def _circle(prims: list[Primitive]) -> tuple[np.ndarray, float]:
    return bodies.footprint(prims)


def _clear(c: np.ndarray, r: float, taken: list[tuple[np.ndarray, float]], margin: float) -> bool:
    return all(float(np.linalg.norm(c - c2)) > r + r2 + margin for c2, r2 in taken)


def build_scene(spec: SceneSpec) -> Scene:
    """Draw the whole scene from ``spec.seed``."""
    if not isinstance(spec.seed, (int, np.integer)) or spec.seed < 0:
        raise ValueError(f"scene seed must be a non-negative integer, got {spec.seed!r}")
    if spec.version not in VERSIONS:
        raise ValueError(f"generator version must be one of {VERSIONS}, got {spec.version!r}")
    v2 = spec.version == 2
    rng = np.random.default_rng(spec.seed)
    sensor = random_sensor(rng)
    ground = _random_ground(rng)
    sx, sy, yaw = float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-np.pi, np.pi))
    pose = sensor_pose(sensor, ground, sx, sy, yaw)
    origin = np.array([sx, sy])
    taken: list[tuple[np.ndarray, float]] = [(origin, 0.6)]
    prims: list[Primitive] = []
    people: list[PersonTruth] = []
    person_prims: list[list[Primitive]] = []
    objects: list[tuple[str, str, list[Primitive], np.ndarray]] = []  # family, kind, solids, centre
    placements: list[tuple[str, list[Primitive], list[Primitive]]] = []
    object_locals: list[list[Primitive]] = []

    def put(local: list[Primitive], kind: str, x: float, y: float, yaw_: float) -> tuple[list[Primitive], list[Primitive]]:
        """An object's solids in its own frame and in the world (version 2 may split a wall into steps)."""
        if v2:
            return resting.rest_object(local, kind, x, y, yaw_, ground)
        return local, _put(local, ground, x, y, yaw_)

    lookalike_kinds = [(f, k) for f, ks in LOOKALIKES.items() for k in ks]

    def object_near(person: list[Primitive], pelvis: np.ndarray, heading: float, behind: bool) -> None:
        """Put an obstacle 0.05-0.5 m (0.02-0.15 m behind a seated back) from a person's surface."""
        if behind:
            family, kind = ("clutter", "wall") if rng.random() < 0.6 else ("furniture", "crate")
            gap = rng.uniform(0.02, 0.15)
            theta = heading + np.pi
        else:
            family, kind = [("clutter", "wall"), ("clutter", "car"), ("clutter", "vegetation"), ("furniture", "crate"),
                            ("container", "barrel"), ("container", "bin"), ("debris", "rubble"), ("bag", "sleeping_bag"),
                            ("bag", "trash_bag"), ("furniture", "chair"), ("post", "post")][int(rng.integers(0, 11))]
            gap = rng.uniform(0.05, NEAR_M)
            theta = rng.uniform(-np.pi, np.pi)
        builder = CLUTTER[kind] if family == "clutter" else LOOKALIKES[family][kind]
        local = builder(rng, -1)
        if kind == "wall":  # a wall beside a person is a short one, faced toward them
            local = [Primitive(p.kind, p.centre, p.rotation, np.array([p.size[0], min(p.size[1], 1.8), p.size[2]]), p.reflectivity,
                               p.owner, p.material) for p in local]
        yaw_o = theta if kind in ("wall", "car") else rng.uniform(-np.pi, np.pi)
        ps = surface_samples(person, rng, 30)
        os_ = surface_samples(_put(local, ground, 0.0, 0.0, yaw_o), rng, 30)  # the gap is horizontal: shift, not re-sample
        lo, hi = 0.0, 6.0
        for _ in range(14):
            mid = (lo + hi) / 2
            shift = np.array([pelvis[0] + mid * np.cos(theta), pelvis[1] + mid * np.sin(theta), 0.0])
            if horizontal_gap(ps, os_ + shift) < gap:
                lo = mid
            else:
                hi = mid
        d = hi
        cx, cy = pelvis[0] + d * np.cos(theta), pelvis[1] + d * np.sin(theta)
        local, placed = put(local, kind, cx, cy, yaw_o)
        c, r = _circle(placed)
        if _clear(c, r, taken[:1], 0.3) and _clear(c, r, taken[1:-1], 0.2):
            objects.append((family, kind, placed, np.array([cx, cy])))
            object_locals.append(local)
            taken.append((c, r))

    for i in range(int(rng.integers(1, 5))):
        posture = str(rng.choice(bodies.POSTURES))
        stature, build = float(rng.uniform(1.5, 1.95)), float(rng.uniform(0.85, 1.25))
        outfit = bodies.random_outfit(rng)
        local, pelvis_local = bodies.body_primitives(posture, stature, build, outfit, -1, rng)
        for _ in range(40):
            d, az = rng.uniform(2.0, 15.0), rng.uniform(-np.pi, np.pi)
            x, y = sx + d * np.cos(az), sy + d * np.sin(az)
            heading = float(rng.uniform(-np.pi, np.pi))
            if v2:
                placed, pelvis = resting.rest_person(local, pelvis_local, posture, x, y, heading, ground)
            else:
                tilt = None
                if posture in bodies.LYING or posture.startswith("sitting"):
                    n = ground.normal()
                    tilt = np.array(_align(n))
                placed, pelvis = bodies.place(local, pelvis_local, x, y, heading, float(ground.height(x, y)), tilt)
            c, r = bodies.footprint(placed)
            if _clear(c, r, taken, 0.4):
                break
        else:
            continue
        taken.append((c, r))
        people.append(PersonTruth(name=f"p{i}", posture=posture, position=pelvis, range_m=float(np.hypot(pelvis[0] - sx, pelvis[1] - sy)),
                                  stature_m=stature))
        person_prims.append(placed)
        placements.append((f"person:{posture}", local, placed))
        if posture == "sitting_against":
            object_near(placed, pelvis, heading, behind=True)
        elif rng.random() < 0.33:
            object_near(placed, pelvis, heading, behind=False)

    def scatter(family: str, kind: str, local, near_m: float, far_m: float) -> None:
        """Up to 40 tries at a random spot near_m-far_m from the sensor, clear of everything placed."""
        for _ in range(40):
            d, az = rng.uniform(near_m, far_m), rng.uniform(-np.pi, np.pi)
            x, y = sx + d * np.cos(az), sy + d * np.sin(az)
            solids, placed = put(local, kind, x, y, float(rng.uniform(-np.pi, np.pi)))
            c, r = _circle(placed)
            if _clear(c, r, taken, 0.3):
                objects.append((family, kind, placed, np.array([x, y])))
                object_locals.append(solids)
                taken.append((c, r))
                return

    for _ in range(int(rng.integers(3, 8))):
        family, kind = lookalike_kinds[int(rng.integers(0, len(lookalike_kinds)))]
        scatter(family, kind, LOOKALIKES[family][kind](rng, -1), 2.0, 15.0)
    for _ in range(int(rng.integers(1, 5))):
        kind = str(rng.choice(list(CLUTTER)))
        scatter("clutter", kind, CLUTTER[kind](rng, -1), 3.0, 25.0)
    # owners: people first, then objects
    truths: list[ObjectTruth] = []
    for i, solids in enumerate(person_prims):
        prims += [_own(p, i) for p in solids]
    placements += [(f"{family}:{kind}", local, solids) for (family, kind, solids, _), local in zip(objects, object_locals)]
    for j, (family, kind, solids, centre) in enumerate(objects):
        owner = len(people) + j
        own = [_own(p, owner) for p in solids]
        prims += own
        truths.append(ObjectTruth(name=f"o{j}", family=family, kind=kind, position=centre, samples=surface_samples(own, rng, 30)))
    for person, solids in zip(people, person_prims):
        ps = surface_samples(solids, rng)
        best = min(((horizontal_gap(ps, o.samples), o) for o in truths), key=lambda t: t[0], default=None)
        if best is not None and best[0] <= NEAR_M:
            person.neighbour, person.gap_m = f"{best[1].family}:{best[1].kind}", best[0]
    return Scene(spec=spec, sensor=sensor, ground=ground, pose=pose, primitives=prims, people=people, clutter=truths,
                 placements=placements)


def _own(p: Primitive, owner: int) -> Primitive:
    return Primitive(p.kind, p.centre, p.rotation, p.size, p.reflectivity, owner, p.material, p.specular, p.porosity, p.stripe)


def _align(n: np.ndarray) -> np.ndarray:
    """The rotation taking +z to the ground normal ``n`` (a body lying on a slope lies along it)."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, n)
    s, c = float(np.linalg.norm(v)), float(z @ n)
    if s < 1e-9:
        return np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = np.arctan2(s, c)
    return np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * (k @ k)
