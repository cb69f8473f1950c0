"""Scenes of people among look-alikes, ray-cast by this generator into ``LidarFrame`` panoramas with truth.

A scene is a pure function of its :class:`SceneSpec` (seed, day or night and the ranges drawn from):
1-4 people at 2-15 m in random postures, some within 0.5 m of an obstacle (beside or behind them, never
in front), 2-7 look-alikes from at least two clutter families, walls, and pebbles, on a ground that may
slope by up to 2 degrees (``slope_deg``), seen by a sensor 0.45-1.1 m up (``sensor_height_m``; a training draw may ask for
higher mounts) with a little pitch and roll (``tilt_deg``). Look-alikes other
than a person's own neighbour are kept off every person's sight line.

The truth says, per person, how much of the body the sensor saw (``visible_share`` of the pixels it would
cover with nothing in front): a person below ``MIN_VISIBLE_SHARE`` or ``MIN_VISIBLE_PIXELS`` is ``hidden``
and an evaluation should neither count a miss nor a false alarm there.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from hardware.frames import LidarFrame
from hardware.sim.ood_lidar.beams import MATERIALS, SPECULAR, BeamModel, measure
from hardware.sim.ood_lidar.clutter import FAMILIES, Clutter, make_clutter
from hardware.sim.ood_lidar.people import POSTURES, Person, make_person
from hardware.sim.ood_lidar.primitives import Ellipsoid, Plane, Shape, frame_from_axis, yaw_rotation

MIN_VISIBLE_SHARE = 0.3
MIN_VISIBLE_PIXELS = 12
NEIGHBOUR_FAMILIES: tuple[str, ...] = ("barrel", "box", "wall", "post", "bag", "debris")
GROUND_OWNER, PEBBLE_OWNER, NOTHING = -1, -3, -2


@dataclass(frozen=True)
class SceneSpec:
    """Everything a scene is drawn from; the frozen sets store these."""

    seed: int
    night: bool
    person_range_m: tuple[float, float] = (2.0, 15.0)
    people: tuple[int, int] = (1, 4)
    lookalikes: tuple[int, int] = (2, 7)
    neighbour_share: float = 0.45
    sensor_height_m: tuple[float, float] = (0.45, 1.1)
    slope_deg: tuple[float, float] = (0.0, 2.0)
    tilt_deg: float = 2.5  # the sensor's pitch and roll are each drawn in +- this

    def __post_init__(self) -> None:
        lo, hi = self.sensor_height_m
        if not 0.2 <= lo <= hi <= 3.0:
            raise ValueError(f"SceneSpec seed {self.seed}: sensor_height_m {self.sensor_height_m} must be "
                             f"an ordered (low, high) pair within 0.2-3.0 m")
        if not 0.0 <= self.slope_deg[0] <= self.slope_deg[1] <= 25.0:
            raise ValueError(f"SceneSpec seed {self.seed}: slope_deg {self.slope_deg} must be an ordered pair within 0-25")
        if not 0.0 <= self.tilt_deg <= 20.0:
            raise ValueError(f"SceneSpec seed {self.seed}: tilt_deg {self.tilt_deg} must be within 0-20")

    def to_json(self) -> dict:
        """The manifest form of the spec (the sensor heights only when not the default, so older manifests match)."""
        out = {"seed": self.seed, "night": self.night, "person_range_m": list(self.person_range_m),
               "people": list(self.people), "lookalikes": list(self.lookalikes), "neighbour_share": self.neighbour_share}
        if self.sensor_height_m != SceneSpec.sensor_height_m:
            out["sensor_height_m"] = list(self.sensor_height_m)
        if self.slope_deg != SceneSpec.slope_deg:
            out["slope_deg"] = list(self.slope_deg)
        if self.tilt_deg != SceneSpec.tilt_deg:
            out["tilt_deg"] = self.tilt_deg
        return out

    @staticmethod
    def from_json(d: dict) -> "SceneSpec":
        """A spec from its manifest form."""
        return SceneSpec(seed=int(d["seed"]), night=bool(d["night"]), person_range_m=tuple(d["person_range_m"]),
                         people=tuple(d["people"]), lookalikes=tuple(d["lookalikes"]), neighbour_share=float(d["neighbour_share"]),
                         sensor_height_m=tuple(float(v) for v in d.get("sensor_height_m", SceneSpec.sensor_height_m)),
                         slope_deg=tuple(float(v) for v in d.get("slope_deg", SceneSpec.slope_deg)),
                         tilt_deg=float(d.get("tilt_deg", SceneSpec.tilt_deg)))


@dataclass(frozen=True)
class PersonTruth:
    """Where a person is (pelvis centre, world frame) and how well the sensor saw them."""

    position: tuple[float, float, float]
    posture: str
    variant: str
    range_m: float
    pixels: int
    visible_share: float
    neighbour: str | None
    neighbour_gap_m: float | None

    @property
    def hidden(self) -> bool:
        """Too little of the body reached the sensor to ask a detector for it."""
        return self.visible_share < MIN_VISIBLE_SHARE or self.pixels < MIN_VISIBLE_PIXELS


@dataclass(frozen=True)
class ClutterTruth:
    """A look-alike's family, kind, position (world frame) and pixel count."""

    family: str
    kind: str
    position: tuple[float, float, float]
    pixels: int


@dataclass(frozen=True)
class Layout:
    """A sampled scene before rendering."""

    spec: SceneSpec
    sensor_to_world: np.ndarray
    ground: Plane
    people: tuple[Person, ...]
    clutter: tuple[Clutter, ...]
    pebbles: tuple[Shape, ...]
    sun: np.ndarray
    ambient: float
    neighbours: dict[int, tuple[str, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class OodScene:
    """A rendered scene: the frame, the truth and the per-pixel owner image (person/clutter index, -1 ground)."""

    spec: SceneSpec
    frame: LidarFrame
    people: tuple[PersonTruth, ...]
    clutter: tuple[ClutterTruth, ...]
    owner: np.ndarray


def _ground_z(plane: Plane, x: float, y: float) -> float:
    n = plane.rotation[:, 2]
    return float(plane.centre[2] - (n[0] * (x - plane.centre[0]) + n[1] * (y - plane.centre[1])) / n[2])


def _reach(obj: Person | Clutter, centre: np.ndarray) -> float:
    """Horizontal radius of ``obj`` about ``centre`` (max support over 16 directions)."""
    out = 0.0
    for a in np.linspace(0.0, 2 * np.pi, 16, endpoint=False):
        u = np.array([np.cos(a), np.sin(a), 0.0])
        out = max(out, obj.support(u) - float(centre @ u))
    return out


def _moved(obj: Clutter, xy: np.ndarray, plane: Plane) -> Clutter:
    dz = _ground_z(plane, xy[0], xy[1]) - _ground_z(plane, obj.position[0], obj.position[1])
    delta = np.array([xy[0] - obj.position[0], xy[1] - obj.position[1], dz])
    return replace(obj, shapes=tuple(replace(s, centre=s.centre + delta) for s in obj.shapes), position=obj.position + delta)


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    ab = b - a
    t = float(np.clip((p - a) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab))), t


def sample_scene(spec: SceneSpec) -> Layout:
    """Draw a scene's objects and sensor from ``spec`` (deterministic in the seed)."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0x0D1D]))
    slope = np.radians(rng.uniform(*spec.slope_deg))
    slope_dir = rng.uniform(-np.pi, np.pi)
    normal = np.array([np.sin(slope) * np.cos(slope_dir), np.sin(slope) * np.sin(slope_dir), np.cos(slope)])
    ground_mat = str(rng.choice(["soil", "asphalt", "grass", "concrete", "gravel"]))
    ground = Plane(centre=np.zeros(3), rotation=frame_from_axis(normal), material=ground_mat, owner=GROUND_OWNER,
                   reflectivity=float(np.clip(MATERIALS[ground_mat][0] + MATERIALS[ground_mat][1] * rng.uniform(-1, 1), 3, 90)))
    h_s = rng.uniform(*spec.sensor_height_m)
    tilt = spec.tilt_deg
    pitch, roll, yaw = np.radians(rng.uniform(-tilt, tilt)), np.radians(rng.uniform(-tilt, tilt)), rng.uniform(-np.pi, np.pi)
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    rot = yaw_rotation(yaw) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]) @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = (0.0, 0.0, h_s)
    sensor_xy = np.zeros(2)
    owner = 0
    people: list[Person] = []
    for _ in range(int(rng.integers(spec.people[0], spec.people[1] + 1))):
        for _try in range(60):
            d, az = rng.uniform(*spec.person_range_m), rng.uniform(-np.pi, np.pi)
            xy = np.array([d * np.cos(az), d * np.sin(az)])
            if all(np.linalg.norm(xy - p.pelvis[:2]) > 2.4 for p in people):
                posture = str(rng.choice(POSTURES))
                people.append(make_person(rng, posture, xy, rng.uniform(-np.pi, np.pi), owner, _ground_z(ground, *xy)))
                owner += 1
                break
    clutter: list[Clutter] = []
    neighbours: dict[int, tuple[str, float]] = {}
    reach_p = [_reach(p, p.pelvis) for p in people]

    def blocks(obj: Clutter, r_obj: float, skip: int | None) -> bool:
        for k, p in enumerate(people):
            if k == skip:
                continue
            dist, t = _seg_dist(obj.position[:2], sensor_xy, p.pelvis[:2])
            if dist < r_obj + reach_p[k] * 0.5 + 0.3 and t < 0.999:
                return True
            if np.linalg.norm(obj.position[:2] - p.pelvis[:2]) < r_obj + reach_p[k] + 0.6:
                return True
        return False

    def collides(obj: Clutter, r_obj: float) -> bool:
        if np.linalg.norm(obj.position[:2] - sensor_xy) < r_obj + 1.0:
            return True
        return any(np.linalg.norm(obj.position[:2] - c.position[:2]) < r_obj + _reach(c, c.position) + 0.2 for c in clutter)

    for k, p in enumerate(people):  # a neighbour within 0.5 m, beside or behind
        if rng.uniform() >= spec.neighbour_share:
            continue
        family = str(rng.choice(NEIGHBOUR_FAMILIES))
        for _try in range(30):
            obj = make_clutter(rng, family, p.pelvis[:2], owner, _ground_z(ground, *p.pelvis[:2]))
            away = np.arctan2(p.pelvis[1] - sensor_xy[1], p.pelvis[0] - sensor_xy[0])
            a = away + np.radians(rng.uniform(-100.0, 100.0))
            u = np.array([np.cos(a), np.sin(a), 0.0])
            gap = rng.uniform(0.05, 0.5)
            person_reach = p.support(u) - float(p.pelvis @ u)
            obj_reach = obj.support(-u) - float(obj.position @ -u)
            obj = _moved(obj, p.pelvis[:2] + u[:2] * (person_reach + gap + obj_reach), ground)
            r_obj = _reach(obj, obj.position)
            if not blocks(obj, r_obj, k) and not collides(obj, r_obj):
                clutter.append(obj)
                neighbours[k] = (f"{family}:{obj.kind}", float(gap))
                owner += 1
                break
    n_look = int(rng.integers(spec.lookalikes[0], spec.lookalikes[1] + 1))
    families = list(rng.choice(FAMILIES, size=2, replace=False)) + list(rng.choice(FAMILIES, size=max(0, n_look - 2)))
    for family in families + ["wall"] * int(rng.integers(0, 3)):
        lo, hi = (6.0, 18.0) if family == "wall" else (1.5, 16.0)
        for _try in range(40):
            d, az = rng.uniform(lo, hi), rng.uniform(-np.pi, np.pi)
            xy = np.array([d * np.cos(az), d * np.sin(az)])
            obj = make_clutter(rng, str(family), xy, owner, _ground_z(ground, *xy))
            r_obj = _reach(obj, obj.position)
            if not blocks(obj, r_obj, None) and not collides(obj, r_obj):
                clutter.append(obj)
                owner += 1
                break
    pebbles = []
    for _ in range(int(rng.integers(0, 25))):
        d, az = rng.uniform(1.0, 15.0), rng.uniform(-np.pi, np.pi)
        xy = np.array([d * np.cos(az), d * np.sin(az)])
        r = rng.uniform(0.03, 0.09)
        pebbles.append(Ellipsoid(centre=np.array([xy[0], xy[1], _ground_z(ground, *xy) + r * 0.4]), rotation=yaw_rotation(az),
                                 material="rubble", owner=PEBBLE_OWNER, reflectivity=25.0, radii=np.array([r, r * 0.8, r * 0.6])))
    sun_el, sun_az = np.radians(rng.uniform(20, 70)), rng.uniform(-np.pi, np.pi)
    sun = np.array([np.cos(sun_el) * np.cos(sun_az), np.cos(sun_el) * np.sin(sun_az), np.sin(sun_el)])
    return Layout(spec=spec, sensor_to_world=pose, ground=ground, people=tuple(people), clutter=tuple(clutter),
                  pebbles=tuple(pebbles), sun=sun, ambient=float(rng.uniform(300.0, 1200.0)), neighbours=neighbours)


class _Caster:
    """Depth buffer over the beam table; each shape is tested only against rays in its bounding cone."""

    def __init__(self, model: BeamModel, elevations: np.ndarray, pose: np.ndarray) -> None:
        self.model, self.el = model, elevations
        self.rot, self.origin = pose[:3, :3], pose[:3, 3]
        self.dirs = model.directions(elevations) @ self.rot.T
        h, w = model.rows, model.columns
        self.t = np.full((h, w), np.inf)
        self.normal = np.zeros((h, w, 3))
        self.refl = np.zeros((h, w))
        self.specular = np.zeros((h, w), dtype=bool)
        self.owner = np.full((h, w), NOTHING, dtype=np.int32)

    def window(self, centre: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        c = self.rot.T @ (centre - self.origin)
        d = float(np.linalg.norm(c))
        rows_all, cols_all = np.arange(m.rows), np.arange(m.columns)
        if not np.isfinite(radius) or d <= radius * 1.02:
            return rows_all, cols_all
        half = np.arcsin(min(1.0, radius / d)) + 0.01
        el_c = np.arcsin(c[2] / d)
        rows = np.flatnonzero(np.abs(self.el - el_c) <= half)
        dh = float(np.hypot(c[0], c[1]))
        if dh <= radius * 1.02:
            return rows, cols_all
        az_half = np.arcsin(min(1.0, radius / dh)) + 2.0 * 2 * np.pi / m.columns
        az_c = np.arctan2(c[1], c[0])
        per = m.columns / (2 * np.pi)
        u0 = int(np.floor((np.pi - az_c - az_half) * per - 0.5))
        u1 = int(np.ceil((np.pi - az_c + az_half) * per - 0.5))
        if u1 - u0 + 1 >= m.columns:
            return rows, cols_all
        return rows, np.arange(u0, u1 + 1) % m.columns

    def cast(self, shape: Shape) -> np.ndarray:
        """Merge one shape into the buffer; returns the (rows, cols) mask of rays it would hit unoccluded."""
        rows, cols = self.window(*shape.bound())
        covered = np.zeros(self.t.shape, dtype=bool)
        if rows.size == 0 or cols.size == 0:
            return covered
        rr, cc = (a.ravel() for a in np.meshgrid(rows, cols, indexing="ij"))
        t, n = shape.intersect(self.origin, self.dirs[rr, cc])
        hit = np.isfinite(t)
        covered[rr[hit], cc[hit]] = True
        closer = hit & (t < self.t[rr, cc])
        r, c = rr[closer], cc[closer]
        self.t[r, c] = t[closer]
        self.normal[r, c] = n[closer]
        typical = MATERIALS[shape.material][0]
        self.refl[r, c] = typical if shape.reflectivity is None else shape.reflectivity
        self.specular[r, c] = shape.material in SPECULAR
        self.owner[r, c] = shape.owner
        return covered


def render_scene(spec: SceneSpec, model: BeamModel | None = None) -> OodScene:
    """Sample and ray-cast the scene of ``spec``: the frame (sensor frame, with its pose) and the truth."""
    return render_layout(sample_scene(spec), model)


def layout_of(people: tuple[Person, ...], clutter: tuple[Clutter, ...], *, sensor_height_m: float = 0.7, night: bool = False,
              seed: int = 0, neighbours: dict[int, tuple[str, float]] | None = None) -> Layout:
    """A hand-made scene on flat soil (for known-answer tests): a level sensor at the origin facing +x."""
    ground = Plane(centre=np.zeros(3), rotation=np.eye(3), material="soil", owner=GROUND_OWNER, reflectivity=16.0)
    pose = np.eye(4)
    pose[2, 3] = sensor_height_m
    return Layout(spec=SceneSpec(seed=seed, night=night), sensor_to_world=pose, ground=ground, people=people, clutter=clutter,
                  pebbles=(), sun=np.array([0.3, 0.2, 0.93]), ambient=600.0, neighbours=neighbours or {})


def render_layout(layout: Layout, model: BeamModel | None = None) -> OodScene:
    """Ray-cast a sampled or hand-made layout; noise is drawn from the layout's spec seed."""
    spec = layout.spec
    model = model or BeamModel()
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0xBEA3]))
    elevations = model.elevations(rng)
    caster = _Caster(model, elevations, layout.sensor_to_world)
    caster.cast(layout.ground)
    for s in layout.pebbles:
        caster.cast(s)
    for c in layout.clutter:
        for s in c.shapes:
            caster.cast(s)
    person_cover = []
    for p in layout.people:
        cover = np.zeros(caster.t.shape, dtype=bool)
        for s in p.shapes:
            cover |= caster.cast(s)
        person_cover.append(cover)
    cos_inc = np.abs(np.einsum("hwk,hwk->hw", caster.normal, caster.dirs))
    sun_lit = caster.normal @ layout.sun
    sky = 0.55 + 0.45 * np.clip(caster.dirs[..., 2], 0.0, 1.0)
    range_m, signal, near_ir, refl = measure(model, caster.t, cos_inc, caster.refl, caster.specular, sun_lit, sky,
                                             spec.night, layout.ambient, rng)
    # ranges are measured from each beam's own origin on the lens ring
    ring = model.beam_offset_m * np.cos(elevations)[:, None]
    range_m = np.where(range_m > 0, np.maximum(range_m - ring, model.min_range_m), 0.0).astype(np.float32)
    dirs_s = model.directions(elevations)
    xyz = np.where(range_m[..., None] > 0, model.origins() + dirs_s * range_m[..., None], 0.0).astype(np.float32)
    frame = LidarFrame(stamp=float(spec.seed), range_m=range_m, signal=signal, near_ir=near_ir, reflectivity=refl, xyz=xyz,
                       sensor_to_world=layout.sensor_to_world.copy())
    returned = range_m > 0
    owner = np.where(returned, caster.owner, NOTHING)
    origin = layout.sensor_to_world[:3, 3]
    people = []
    for k, (p, cover) in enumerate(zip(layout.people, person_cover)):
        seen = int(np.sum(owner == p.owner))
        share = float(np.sum(caster.owner == p.owner) / max(int(cover.sum()), 1))
        nb = layout.neighbours.get(k)
        people.append(PersonTruth(position=tuple(float(v) for v in p.pelvis), posture=p.posture, variant=p.variant,
                                  range_m=float(np.hypot(*(p.pelvis[:2] - origin[:2]))), pixels=seen, visible_share=share,
                                  neighbour=None if nb is None else nb[0], neighbour_gap_m=None if nb is None else nb[1]))
    clutter = tuple(ClutterTruth(family=c.family, kind=c.kind, position=tuple(float(v) for v in c.position),
                                 pixels=int(np.sum(owner == c.owner))) for c in layout.clutter)
    return OodScene(spec=spec, frame=frame, people=tuple(people), clutter=clutter, owner=owner)
