"""The sensor: beam layout, mounting, and the physics that turns ray hits into an Ouster-like frame.

Choices made here, not copied from anywhere: beams 32/64/128, columns 512/1024/2048, vertical FOV 22-90
degrees spread uniformly or denser near the horizon (gradient), a mount 0.4-2.0 m up with a few degrees of
tilt, a return that needs enough signal (reflectivity x obliquity / range^2 against the sensor's 10 %
target range, so dark and oblique surfaces drop out), range noise that grows with range and falls with
signal, mixed pixels at depth edges, signal and near-IR from reflectivity, range and ambient light.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from bench.lidar_c.shapes import Primitive, intersect_local
from hardware.frames import LidarFrame

NO_RETURN = -3
GROUND = -1
MIXED = -2


@dataclass(frozen=True)
class SensorSpec:
    """One sensor's layout and quality; everything a render needs besides the scene."""

    beams: int
    columns: int
    fov_deg: float
    top_deg: float  # elevation of row 0 (the highest beam)
    gradient: float  # 1 = uniform spacing; > 1 = beams packed toward the middle of the FOV
    mount_m: float
    roll_deg: float
    pitch_deg: float
    range_10pct_m: float  # a 10 % target at normal incidence returns half the time at this range
    max_range_m: float
    noise_m: float  # range noise at zero range ...
    noise_per_m: float  # ... growing this much per metre
    mixed_fraction: float  # share of depth-edge pixels that come back as a mixture of both surfaces

    def __post_init__(self) -> None:
        if self.beams < 2 or self.columns < 8:
            raise ValueError(f"sensor needs at least 2 beams and 8 columns, got {self.beams} x {self.columns}")
        if not 0 < self.fov_deg <= 180:
            raise ValueError(f"vertical FOV must be in (0, 180] degrees, got {self.fov_deg}")

    def elevations(self) -> np.ndarray:
        """Beam elevations in radians, row 0 highest; a gradient > 1 packs beams toward the FOV's middle."""
        u = np.linspace(1.0, -1.0, self.beams)
        v = np.sign(u) * np.abs(u) ** self.gradient
        mid = self.top_deg - self.fov_deg / 2
        return np.radians(mid + v * self.fov_deg / 2)

    def azimuths(self) -> np.ndarray:
        """Column azimuths in radians: column 0 looks backwards and azimuth falls with the column."""
        return np.pi - 2 * np.pi * (np.arange(self.columns) + 0.5) / self.columns

    def directions(self) -> np.ndarray:
        """H x W x 3 unit ray directions in the sensor frame (x forward, y left, z up)."""
        el, az = self.elevations()[:, None], self.azimuths()[None, :]
        return np.stack(np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)), axis=-1)

    def to_json(self) -> dict:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def random_sensor(rng: np.random.Generator) -> SensorSpec:
    """A sensor drawn from the whole range of layouts (the set C family)."""
    beams = int(rng.choice([32, 64, 128]))
    columns = int(rng.choice([512, 1024, 2048], p=[0.3, 0.45, 0.25]))
    fov = float(rng.uniform(22.0, 90.0))
    top = fov * float(rng.uniform(0.3, 0.6))
    gradient = 1.0 if rng.random() < 0.5 else float(rng.uniform(1.2, 2.0))
    return SensorSpec(beams=beams, columns=columns, fov_deg=fov, top_deg=top, gradient=gradient,
                      mount_m=float(rng.uniform(0.4, 2.0)), roll_deg=float(np.clip(rng.normal(0, 1.5), -4, 4)),
                      pitch_deg=float(np.clip(rng.normal(0, 1.5), -4, 4)), range_10pct_m=float(rng.uniform(35, 110)),
                      max_range_m=float(rng.uniform(60, 150)), noise_m=float(rng.uniform(0.003, 0.012)),
                      noise_per_m=float(rng.uniform(0.0003, 0.0015)), mixed_fraction=float(rng.uniform(0.1, 0.7)))


@dataclass(frozen=True)
class Ground:
    """A sloped, rough ground: z = z0 + gx x + gy y + sum of sinusoids (world frame)."""

    z0: float
    gx: float
    gy: float
    reflectivity: float
    material: str
    waves: tuple[tuple[float, float, float, float], ...] = ()  # (amplitude, kx, ky, phase)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        z = self.z0 + self.gx * np.asarray(x) + self.gy * np.asarray(y)
        for a, kx, ky, ph in self.waves:
            z = z + a * np.sin(kx * np.asarray(x) + ky * np.asarray(y) + ph)
        return z

    def normal(self) -> np.ndarray:
        n = np.array([-self.gx, -self.gy, 1.0])
        return n / np.linalg.norm(n)


@dataclass
class Render:
    """A rendered frame with its per-pixel truth (which object each return came from)."""

    frame: LidarFrame
    owner: np.ndarray  # H x W int: object index, GROUND, MIXED or NO_RETURN
    clean_range: np.ndarray  # H x W range of the first surface before noise (inf on no hit)


def sensor_pose(spec: SensorSpec, ground: Ground, x: float, y: float, yaw: float) -> np.ndarray:
    """4x4 sensor-to-world: mounted ``mount_m`` above the ground at (x, y), tilted by roll and pitch."""
    r, p = np.radians(spec.roll_deg), np.radians(spec.pitch_deg)
    cz, sz, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    pose = np.eye(4)
    pose[:3, :3] = rz @ ry @ rx
    pose[:3, 3] = [x, y, float(ground.height(x, y)) + spec.mount_m]
    return pose


def _window(spec: SensorSpec, el: np.ndarray, centre: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Rows and columns whose rays can reach a sphere (sensor frame), or None if none can."""
    d = float(np.linalg.norm(centre))
    if d <= radius * 1.02:
        return np.arange(spec.beams), np.arange(spec.columns)
    ang = float(np.arcsin(min(1.0, radius / d))) + 1e-3
    e = float(np.arcsin(centre[2] / d))
    rows = np.nonzero((el >= e - ang) & (el <= e + ang))[0]
    if rows.size == 0:
        return None
    horiz = float(np.hypot(centre[0], centre[1]))
    if horiz <= radius * 1.02:
        return rows, np.arange(spec.columns)
    half = float(np.arcsin(min(1.0, radius / horiz))) + 1e-3
    az = float(np.arctan2(centre[1], centre[0]))
    w = spec.columns
    c_hi = (np.pi - (az - half)) / (2 * np.pi) * w - 0.5
    c_lo = (np.pi - (az + half)) / (2 * np.pi) * w - 0.5
    lo, hi = int(np.floor(c_lo)), int(np.ceil(c_hi))
    if hi - lo + 1 >= w:
        return rows, np.arange(w)
    return rows, np.arange(lo, hi + 1) % w


def cast(spec: SensorSpec, pose: np.ndarray, ground: Ground | None, prims: list[Primitive], rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """First hit of every ray: distance, owner, reflectivity, specular exponent and |cos| of incidence."""
    h, w = spec.beams, spec.columns
    dirs = spec.directions().reshape(-1, 3)
    rot, trans = pose[:3, :3], pose[:3, 3]
    depth = np.full(h * w, np.inf)
    owner = np.full(h * w, NO_RETURN, dtype=np.int32)
    refl = np.zeros(h * w)
    spec_exp = np.ones(h * w)
    cosine = np.ones(h * w)
    if ground is not None:
        n_w = ground.normal() / ground.normal()[2]  # (-gx, -gy, 1): n . p = z0 at the plane
        n_s = rot.T @ n_w
        denom = dirs @ n_s
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ground.z0 - n_w @ trans) / denom
            for _ in range(2):  # roughness: re-intersect with the plane shifted to the local height
                pw = trans + np.where(np.isfinite(t) & (t > 0), t, 0.0)[:, None] * np.einsum("ij,nj->ni", rot, dirs)
                bump = ground.height(pw[:, 0], pw[:, 1]) - (ground.z0 + ground.gx * pw[:, 0] + ground.gy * pw[:, 1])
                t = (ground.z0 + bump - n_w @ trans) / denom
        ok = np.isfinite(t) & (t > 0)
        depth[ok] = t[ok]
        owner[ok] = GROUND
        refl[ok] = ground.reflectivity
        cosine[ok] = np.abs(denom[ok]) / np.linalg.norm(n_w)
    el = spec.elevations()
    for p in prims:
        c_s = rot.T @ (np.asarray(p.centre, dtype=float) - trans)
        win = _window(spec, el, c_s, p.bound_radius)
        if win is None:
            continue
        rows, cols = win
        idx = (rows[:, None] * w + cols[None, :]).ravel()
        r_s = rot.T @ p.rotation  # primitive local -> sensor
        d_local = dirs[idx] @ r_s
        t, n_local = intersect_local(p.kind, p.size, r_s.T @ (-c_s), d_local)
        hit = t < depth[idx]
        if p.porosity > 0:
            hit &= rng.random(idx.size) >= p.porosity
        if not hit.any():
            continue
        k = idx[hit]
        depth[k] = t[hit]
        owner[k] = p.owner
        n_s = n_local[hit] @ r_s.T
        cosine[k] = np.abs(np.einsum("ij,ij->i", n_s, dirs[k])) / np.maximum(np.linalg.norm(n_s, axis=1), 1e-12)
        rr = np.full(k.size, p.reflectivity)
        if p.stripe is not None:
            z_local = (r_s.T @ (-c_s))[2] + t[hit] * d_local[hit, 2]
            rr = np.where((z_local >= p.stripe[0]) & (z_local <= p.stripe[1]), p.stripe[2], rr)
        refl[k] = rr
        spec_exp[k] = p.specular
    return depth, owner, refl, spec_exp, cosine


def render(spec: SensorSpec, pose: np.ndarray, ground: Ground | None, prims: list[Primitive], *, night: bool,
           rng: np.random.Generator, stamp: float = 0.0, ideal: bool = False) -> Render:
    """Cast every ray and apply the sensor physics; ``ideal`` turns off noise, dropouts and mixed pixels."""
    h, w = spec.beams, spec.columns
    dirs = spec.directions().reshape(-1, 3)
    depth, owner, refl, spec_exp, cosine = cast(spec, pose, ground, prims, rng)
    clean = depth.copy()
    hit = np.isfinite(depth) & (depth <= spec.max_range_m)
    r = np.where(hit, depth, 0.0)
    retro = refl > 1.0
    falloff = np.where(retro, np.sqrt(cosine), cosine ** spec_exp)
    ambient = float(rng.uniform(0.6, 1.4)) if not night else float(rng.uniform(0.003, 0.03))
    snr = refl * falloff / np.maximum(r, 0.3) ** 2 / (0.1 / spec.range_10pct_m ** 2) * (1.0 - 0.35 * min(ambient, 1.0))
    if not ideal:
        p_return = 1.0 / (1.0 + np.exp(-4.0 * np.log(np.maximum(snr, 1e-9))))
        hit &= rng.random(h * w) < p_return
        sigma = spec.noise_m + spec.noise_per_m * r + 0.004 / np.sqrt(np.maximum(snr, 1e-3))
        r = np.where(hit, r + rng.normal(0.0, 1.0, h * w) * sigma, 0.0)
        r = np.where(hit, np.maximum(r, 0.05), 0.0)
    r = np.where(hit, r, 0.0)
    owner = np.where(hit, owner, NO_RETURN)
    img = r.reshape(h, w)
    own = owner.reshape(h, w)
    if not ideal and spec.mixed_fraction > 0:
        img, own = _mix_edges(img, own, spec.mixed_fraction, rng)
    signal = np.where(own.ravel() != NO_RETURN, 40.0 * np.minimum(snr, 2000.0) ** 0.8, 0.0)
    signal = np.maximum(signal + rng.normal(0, 1, h * w) * np.sqrt(signal + 5.0 * ambient * 10), 0.0) if not ideal else signal
    sky = 0.0 if night else 300.0
    near_ir = np.where(own.ravel() != NO_RETURN, 900.0 * ambient * np.minimum(refl, 1.0) * (0.5 + 0.5 * cosine), sky * ambient)
    near_ir = np.maximum(near_ir + rng.normal(0, 1, h * w) * np.sqrt(near_ir + 4.0), 0.0) if not ideal else near_ir
    reflectivity = np.where(own.ravel() != NO_RETURN, np.clip(np.where(retro, 150.0 + 10.0 * refl, 100.0 * refl), 0, 255), 0.0)
    xyz = (img.reshape(-1, 1) * dirs).reshape(h, w, 3)
    frame = LidarFrame(stamp=stamp, range_m=img.astype(np.float32), signal=signal.reshape(h, w).astype(np.float32),
                       near_ir=near_ir.reshape(h, w).astype(np.float32),
                       reflectivity=reflectivity.reshape(h, w).astype(np.float32), xyz=xyz.astype(np.float32),
                       sensor_to_world=pose.copy())
    return Render(frame=frame, owner=own, clean_range=clean.reshape(h, w))


def _mix_edges(img: np.ndarray, own: np.ndarray, fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """At a depth jump between horizontal neighbours (both returns, > 0.3 m apart), the far pixel of a
    share of them comes back somewhere between the two surfaces (the footprint straddled the edge)."""
    img, own = img.copy(), own.copy()
    a, b = img[:, :-1], img[:, 1:]
    edge = (a > 0) & (b > 0) & (np.abs(a - b) > 0.3)
    edge &= rng.random(edge.shape) < fraction
    rows, cols = np.nonzero(edge)
    far_right = b[rows, cols] > a[rows, cols]
    fc = np.where(far_right, cols + 1, cols)
    near = np.minimum(a[rows, cols], b[rows, cols])
    far = np.maximum(a[rows, cols], b[rows, cols])
    u = rng.uniform(0.15, 0.85, rows.size)
    img[rows, fc] = near + u * (far - near)
    own[rows, fc] = MIXED
    return img, own
