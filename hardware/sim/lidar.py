"""A simulated Ouster OS1-128: the world ray-cast into a destaggered 128 x 1024 four-channel panorama.

Rays follow the real sensor's layout (row 0 the highest beam, column ``W/2`` looking along +x, columns
turning clockwise seen from above, as ``ouster.sdk`` destaggers them), so detectors see the same image
geometry on simulated and recorded frames. Each primitive (ground plane, box obstacles, the casualties'
limb capsules) is intersected only with the rays inside its bounding cone, which keeps a frame well
under 0.3 s with numpy alone. Channels follow the sensor's physics to first order:

- RANGE: true distance plus Gaussian noise growing with range; dropouts at random, for weak returns
  (dark, far or grazing surfaces) and beyond the maximum range (0 = no return).
- REFLECTIVITY: the material's calibrated reflectivity (Ouster's scale, 0-100 for diffuse targets)
  with a little texture; independent of range and lighting, which is why the thesis found it best.
- SIGNAL: return strength, reflectivity x incidence cosine / range squared, with shot noise.
- NEAR_IR: ambient sunlight reflected by the surface (and bright sky) by day, dark noise at night.

The frame is a pure function of (world, seed, pose, stamp): the same inputs give the same bytes.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

from hardware.frames import LidarFrame
from hardware.ouster.npz import save_npz
from hardware.sim.body import Capsule, capsules, skeleton
from hardware.sim.world import Box, Casualty, World

__all__ = ["LidarModel", "SimLidar", "MATERIAL_REFLECTIVITY", "casualty_reflectivity", "save_npz"]

# Calibrated reflectivity (percent of a Lambertian target) at 865 nm, typical values.
MATERIAL_REFLECTIVITY: dict[str, float] = {
    "ground": 18.0, "asphalt": 10.0, "gravel": 22.0, "soil": 20.0, "grass": 45.0, "concrete": 28.0,
    "brick": 32.0, "rubble": 25.0, "wood": 45.0, "metal": 12.0, "steel": 12.0, "plastic": 55.0,
    "fabric": 40.0, "tarp": 50.0, "foliage": 60.0, "glass": 6.0, "retroreflector": 220.0,
    "skin": 50.0, "clothing": 40.0,
}
DEFAULT_REFLECTIVITY = 30.0  # an obstacle material not in the table
GROUND_MATERIAL = "ground"
_OCCLUSION_MARGIN_M = 1e-3  # far above the rounding of a ray's distance, so skipping a hidden body is exact
SKIN_PARTS = frozenset({"head", "left_forearm", "right_forearm"})


def casualty_reflectivity(casualty: Casualty) -> float:
    """Clothing reflectivity of one casualty, 25-70 %, fixed by its name so every scan agrees."""
    return 25.0 + 45.0 * (zlib.crc32(casualty.name.encode()) % 1000) / 999.0


@dataclass(frozen=True)
class LidarModel:
    """Sensor geometry and noise; the defaults are an OS1-128 in 1024x10 mode."""

    rows: int = 128
    columns: int = 1024
    fov_up_deg: float = 22.5
    fov_down_deg: float = -22.5
    min_range_m: float = 0.3
    max_range_m: float = 120.0
    range_noise_m: float = 0.008
    range_noise_per_m: float = 0.0008
    dropout: float = 0.01
    signal_gain: float = 2.0e5
    min_signal: float = 2.0
    day_ambient: float = 400.0
    night_ambient: float = 1.5

    def __post_init__(self) -> None:
        if self.rows < 2 or self.columns < 4:
            raise ValueError(f"LidarModel needs at least 2 rows and 4 columns, got {self.rows} x {self.columns}")
        if not self.fov_up_deg > self.fov_down_deg:
            raise ValueError(f"fov_up_deg ({self.fov_up_deg}) must exceed fov_down_deg ({self.fov_down_deg})")

    def elevations(self) -> np.ndarray:
        """Beam elevation per row (radians), row 0 the highest."""
        return np.radians(np.linspace(self.fov_up_deg, self.fov_down_deg, self.rows))

    def azimuths(self) -> np.ndarray:
        """Azimuth per column (radians, counter-clockwise from +x): pi at column 0, 0 at W/2."""
        return np.pi - 2.0 * np.pi * np.arange(self.columns) / self.columns

    def directions(self) -> np.ndarray:
        """Unit ray directions in the sensor frame, rows x columns x 3."""
        el, az = self.elevations()[:, None], self.azimuths()[None, :]
        return np.stack(np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)), axis=-1)


@dataclass
class _Hits:
    """Depth buffer while casting: nearest distance, its surface normal and reflectivity per pixel."""

    t: np.ndarray
    normal: np.ndarray
    reflectivity: np.ndarray

    def merge(self, rows: np.ndarray, cols: np.ndarray, t: np.ndarray, normal: np.ndarray, refl: float | np.ndarray) -> None:
        closer = t < self.t[rows, cols]
        r, c = rows[closer], cols[closer]
        self.t[r, c] = t[closer]
        self.normal[r, c] = normal[closer]
        self.reflectivity[r, c] = refl if np.isscalar(refl) else np.asarray(refl)[closer]


def _pixels(rows: np.ndarray, cols: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of the window's pixels ``idx`` (row-major flat indices: how :func:`_rays` orders them)."""
    return rows[0] + idx // cols.size, cols[idx % cols.size]


def _rays(dirs: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The window's ray directions, row-major, N x 3: a block gather, cheaper than one index pair per pixel."""
    return dirs[rows[0] : rows[-1] + 1][:, cols].reshape(-1, 3)


def _bounding_sphere(parts: list) -> tuple[np.ndarray, float]:
    """A sphere holding every capsule of a body: the centre of their ends' box, the farthest end plus its radius."""
    ends = np.array([p for part in parts for p in (part.start, part.end)])
    centre = (ends.min(axis=0) + ends.max(axis=0)) / 2.0
    reach = max(float(np.linalg.norm(part.start - centre)) + part.radius for part in parts)
    reach = max(reach, max(float(np.linalg.norm(part.end - centre)) + part.radius for part in parts))
    return centre, reach


@dataclass(frozen=True)
class _Limb:
    """One limb capsule with what casting it needs that does not depend on the sensor pose."""

    a: np.ndarray
    b: np.ndarray
    radius: float
    reflectivity: float
    centre: np.ndarray  # of its bounding sphere, which picks the rays that may meet it
    reach: float
    ba: np.ndarray
    baba: float

    @staticmethod
    def of(part: Capsule, reflectivity: float) -> "_Limb":
        """The limb of ``part``, returning ``reflectivity``."""
        a, b = part.start, part.end
        ba = b - a
        return _Limb(a, b, part.radius, reflectivity, (a + b) / 2.0, float(np.linalg.norm(b - a)) / 2.0 + part.radius,
                     ba, ba @ ba)


def _rowwise_dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u[i] . v[i] for N x 3 arrays, summed in index order (within an ulp of numpy's matrix-vector product)."""
    return u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1] + u[:, 2] * v[:, 2]


class SimLidar:
    """Ray-casts ``world`` from any sensor pose into :class:`LidarFrame` panoramas."""

    def __init__(self, world: World, seed: int = 0, *, model: LidarModel | None = None,
                 sun_direction: tuple[float, float, float] = (0.4, 0.3, 0.87)) -> None:
        self.world = world
        self.seed = int(seed)
        self.model = model or LidarModel()
        self._dirs = self.model.directions()
        self._el = self.model.elevations()
        sun = np.asarray(sun_direction, dtype=float)
        self._sun = sun / np.linalg.norm(sun)
        self._bodies = [(c, capsules(skeleton(c)), casualty_reflectivity(c)) for c in world.casualties]
        self._spheres = [_bounding_sphere(parts) for _, parts, _ in self._bodies]
        self._parts = [[_Limb.of(part, MATERIAL_REFLECTIVITY["skin"] if part.part in SKIN_PARTS else clothing)
                        for part in parts] for _, parts, clothing in self._bodies]

    # ---- public -------------------------------------------------------------------------------------
    def scan(self, sensor_to_world: np.ndarray, stamp: float) -> LidarFrame:
        """One panorama seen from ``sensor_to_world`` (4x4) at ``stamp``; deterministic in (seed, stamp)."""
        pose = np.asarray(sensor_to_world, dtype=float)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValueError(f"sensor_to_world must be a finite 4x4 matrix, got shape {pose.shape}")
        rot, origin = pose[:3, :3], pose[:3, 3]
        m = self.model
        hits = _Hits(t=np.full((m.rows, m.columns), np.inf), normal=np.zeros((m.rows, m.columns, 3)),
                     reflectivity=np.zeros((m.rows, m.columns)))
        dirs_world = self._dirs @ rot.T
        self._cast_ground(hits, origin, dirs_world)
        for box in self.world.obstacles:
            self._cast_box(hits, box, origin, rot, dirs_world)
        # A body hidden behind the ground and the obstacles is skipped (exactly: it could change no pixel); the
        # limbs of the others are cast together, merged as casting them one after another would merge them.
        shown = [i for i, (centre, radius) in enumerate(self._spheres)
                 if not self._hidden(hits, centre, radius, origin, rot)]
        self._cast_capsules(hits, [part for i in shown for part in self._parts[i]], origin, rot, dirs_world)
        return self._channels(hits, dirs_world, pose, float(stamp))

    # ---- geometry -----------------------------------------------------------------------------------
    def _window(self, centre: np.ndarray, radius: float, origin: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel rows and columns whose rays can meet a sphere (the primitive's bounding sphere)."""
        m = self.model
        c = rot.T @ (centre - origin)
        d = float(np.linalg.norm(c))
        all_rows, all_cols = np.arange(m.rows), np.arange(m.columns)
        if d <= radius * 1.01 + 1e-6:
            return all_rows, all_cols
        pad = 2.0 * np.pi / m.columns
        half = math.asin(min(1.0, radius / d)) + pad
        el_c = math.asin(c[2] / d)
        up, down = math.radians(m.fov_up_deg), math.radians(m.fov_down_deg)
        step = (up - down) / (m.rows - 1)
        r0 = max(0, int(math.floor((up - (el_c + half)) / step)))
        r1 = min(m.rows - 1, int(math.ceil((up - (el_c - half)) / step)))
        if r0 > r1:
            return all_rows[:0], all_cols[:0]
        rows = np.arange(r0, r1 + 1)
        dh = math.hypot(c[0], c[1])
        if dh <= radius or abs(el_c) + half >= math.pi / 2:
            return rows, all_cols
        az_half = math.asin(min(1.0, radius / dh)) + pad
        az_c = math.atan2(c[1], c[0])
        per_col = m.columns / (2.0 * np.pi)
        u0 = int(math.floor((math.pi - (az_c + az_half)) * per_col))
        u1 = int(math.ceil((math.pi - (az_c - az_half)) * per_col))
        if u1 - u0 + 1 >= m.columns:
            return rows, all_cols
        return rows, np.arange(u0, u1 + 1) % m.columns

    def _hidden(self, hits: _Hits, centre: np.ndarray, radius: float, origin: np.ndarray, rot: np.ndarray) -> bool:
        """Whether every ray that could meet the sphere already hit something nearer than the sphere's near side
        (a body behind a wall): then none of its parts can change a pixel, and casting them is skipped."""
        rows, cols = self._window(centre, radius, origin, rot)
        if rows.size == 0:
            return True
        near = float(np.linalg.norm(centre - origin)) - radius - _OCCLUSION_MARGIN_M
        return near > 0.0 and float(hits.t[rows[0] : rows[-1] + 1][:, cols].max()) < near

    def _cast_ground(self, hits: _Hits, origin: np.ndarray, dirs: np.ndarray) -> None:
        """The ground is cast first, into an empty buffer: every ray that meets it is a hit, written in place."""
        if not origin[2] > 0:
            return
        dz = dirs[..., 2]
        down = dz < -1e-9
        np.divide(-origin[2], dz, out=hits.t, where=down)
        hits.normal[down, 2] = 1.0
        hits.reflectivity[down] = MATERIAL_REFLECTIVITY[GROUND_MATERIAL]

    def _cast_box(self, hits: _Hits, box: Box, origin: np.ndarray, rot: np.ndarray, dirs: np.ndarray) -> None:
        half = np.array([box.size_x / 2.0, box.size_y / 2.0, box.height / 2.0])
        centre = np.array([box.x, box.y, box.height / 2.0])
        rows, cols = self._window(centre, float(np.linalg.norm(half)), origin, rot)
        if rows.size == 0:
            return
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        to_box = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        o = to_box @ (origin - centre)
        d = _rays(dirs, rows, cols) @ to_box.T
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t_a, t_b = (-half - o) * inv, (half - o) * inv
        t_near, t_far = np.minimum(t_a, t_b), np.maximum(t_a, t_b)
        t_near = np.where(np.isnan(t_near), -np.inf, t_near)
        t_far = np.where(np.isnan(t_far), np.inf, t_far)
        axis = np.argmax(t_near, axis=1)
        t_in, t_out = t_near.max(axis=1), t_far.min(axis=1)
        ok = (t_out >= np.maximum(t_in, 0.0)) & (t_in > 0.0)
        if not np.any(ok):
            return
        idx = np.nonzero(ok)[0]
        local_n = np.zeros((idx.size, 3))
        local_n[np.arange(idx.size), axis[idx]] = -np.sign(d[idx, axis[idx]])
        refl = MATERIAL_REFLECTIVITY.get(box.material, DEFAULT_REFLECTIVITY)
        hits.merge(*_pixels(rows, cols, idx), t_in[idx], local_n @ to_box, refl)

    def _cast_capsules(self, hits: _Hits, limbs: list[_Limb], origin: np.ndarray, rot: np.ndarray,
                       dirs: np.ndarray) -> None:
        """Ray-capsule intersection (cylinder body plus hemispherical caps) of every limb at once.

        Each limb meets only the rays of its own window; the rays of all windows are stacked with their limb's
        constants beside them, so a frame costs a few dozen array operations instead of that many per limb. A
        pixel two limbs cover takes the nearer, the earlier limb on a tie: what merging one limb after another
        gives.
        """
        columns = self.model.columns
        pixels, kept, consts = [], [], []
        for limb in limbs:
            rows, cols = self._window(limb.centre, limb.reach, origin, rot)
            if rows.size == 0:
                continue
            oa, ob = origin - limb.a, origin - limb.b
            baoa, r2 = limb.ba @ oa, limb.radius * limb.radius
            k0 = limb.baba * (oa @ oa) - baoa * baoa - r2 * limb.baba
            pixels.append((rows[:, None] * columns + cols[None, :]).ravel())
            kept.append((limb.a, limb.ba, oa, ob))
            consts.append((limb.baba, baoa, k0, oa @ oa - r2, ob @ ob - r2, limb.reflectivity))
        if not kept:
            return
        pix = np.concatenate(pixels)
        owner = np.repeat(np.arange(len(kept)), [p.size for p in pixels])
        per_limb = np.array(consts)[owner]
        baba, baoa, k0, cq_a, cq_b, refl = (per_limb[:, j] for j in range(6))
        vectors = np.array(kept)[owner]  # rays x (a, ba, origin - a, origin - b) x 3
        a, ba, oa, ob = (vectors[:, j] for j in range(4))
        rd = dirs.reshape(-1, 3)[pix]
        bard, rdoa, rdob = _rowwise_dot(rd, ba), _rowwise_dot(rd, oa), _rowwise_dot(rd, ob)
        k2 = baba - bard * bard
        k1 = baba * rdoa - baoa * bard
        disc = k1 * k1 - k2 * k0
        hit = disc >= 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            t_body = (-k1 - np.sqrt(np.where(hit, disc, 0.0))) / k2
        y = baoa + t_body * bard
        body = hit & (y > 0.0) & (y < baba) & (k2 > 1e-12) & (t_body > 0.0)
        t = np.where(body, t_body, np.inf)
        for bq, cq in ((rdoa, cq_a), (rdob, cq_b)):
            hq = bq * bq - cq
            cap_hit = (hq >= 0.0) & ~body
            t_cap = -bq - np.sqrt(np.where(cap_hit, hq, 0.0))
            better = cap_hit & (t_cap > 0.0) & (t_cap < t)
            t = np.where(better, t_cap, t)
        sel = np.flatnonzero(np.isfinite(t) & (t > 0.0))
        if sel.size == 0:
            return
        t, pix, a, ba = t[sel], pix[sel], a[sel], ba[sel]
        p = origin + rd[sel] * t[:, None]
        along = np.clip(_rowwise_dot(p - a, ba) / baba[sel], 0.0, 1.0)
        normal = p - (a + along[:, None] * ba)
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
        order = np.lexsort((t, pix))  # by pixel, then distance; stable, so limbs in casting order on a tie
        first = np.ones(order.size, dtype=bool)
        first[1:] = pix[order[1:]] != pix[order[:-1]]
        win = order[first]
        flat_t = hits.t.reshape(-1)
        closer = win[t[win] < flat_t[pix[win]]]
        flat_t[pix[closer]] = t[closer]
        hits.normal.reshape(-1, 3)[pix[closer]] = normal[closer]
        hits.reflectivity.reshape(-1)[pix[closer]] = refl[sel][closer]

    # ---- sensor physics -----------------------------------------------------------------------------
    def _channels(self, hits: _Hits, dirs_world: np.ndarray, pose: np.ndarray, stamp: float) -> LidarFrame:
        m = self.model
        stamp_key = int(round(stamp * 1e6)) % (2**62)
        rng = np.random.default_rng(np.random.SeedSequence([self.seed & 0xFFFFFFFF, stamp_key]))
        t = hits.t
        finite = np.isfinite(t) & (t >= m.min_range_m) & (t <= m.max_range_m)
        t_safe = np.where(finite, t, 1.0)
        cos_inc = np.abs(np.einsum("hwk,hwk->hw", hits.normal, dirs_world))
        refl_true = hits.reflectivity
        expected_signal = m.signal_gain * (refl_true / 100.0) * cos_inc / np.maximum(t_safe, 1.0) ** 2
        signal = expected_signal + np.sqrt(expected_signal + 1.0) * rng.standard_normal(t.shape)
        returned = finite & (signal >= m.min_signal) & (rng.random(t.shape) >= m.dropout)
        sigma = m.range_noise_m + m.range_noise_per_m * t_safe
        measured = np.where(returned, t_safe + sigma * rng.standard_normal(t.shape), 0.0)
        returned &= measured > 0.0
        measured = np.where(returned, measured, 0.0)
        texture = 1.0 + 0.06 * rng.standard_normal(t.shape)
        reflectivity = np.where(returned, np.clip(refl_true * texture, 1.0, 255.0), 0.0)
        signal = np.where(returned, np.clip(signal, 0.0, 65535.0), 0.0)
        near_ir = self._ambient(hits, dirs_world, finite, rng)
        xyz = self._dirs * measured[..., None]
        return LidarFrame(
            stamp=stamp,
            range_m=measured.astype(np.float32),
            signal=signal.astype(np.float32),
            near_ir=near_ir.astype(np.float32),
            reflectivity=reflectivity.astype(np.float32),
            xyz=xyz.astype(np.float32),
            sensor_to_world=pose.copy(),
        )

    def _ambient(self, hits: _Hits, dirs_world: np.ndarray, finite: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """NEAR_IR: sunlit surfaces and bright sky by day; only dark counts at night."""
        m = self.model
        if self.world.night:
            level = np.full(finite.shape, m.night_ambient)
        else:
            lit = 0.25 + 0.75 * np.clip(hits.normal @ self._sun, 0.0, 1.0)
            surface = m.day_ambient * (hits.reflectivity / 100.0) * lit
            sky = m.day_ambient * (0.6 + 0.4 * np.clip(dirs_world[..., 2], 0.0, 1.0))
            level = np.where(finite, surface, sky)
        return np.clip(level + np.sqrt(level + 1.0) * rng.standard_normal(level.shape), 0.0, 65535.0)
