"""Porous foliage: crowns of leaves a beam may pass through, so vegetation is not drawn as closed solids.

A crown (a shrub, a clump of tall grass, a hedge, a sapling's head) is a volume of leaves with a leaf area
density ``lad`` (m^2 of leaf per m^3) and a projection function ``g`` (the leaves' mean projected area per
unit area seen along the beam: 0.5 for a spherical leaf-angle distribution, 2/pi for vertical blades seen
from the side). By Beer-Lambert a beam crossing a path ``s`` of the crown goes through with probability
exp(-g * lad * s) (the gap fraction), and where it is stopped the free path is exponential with rate
g * lad, so the return is drawn from anywhere along the path: neighbouring beams jump in depth and many
pass through to what is behind. A crown's leaves are split into a few populations of their own
reflectivity (each with its share of the density: the populations' gap fractions multiply to the crown's),
and the nearest hit wins, so reflectivity varies from leaf to leaf. Each leaf faces a random direction.
Stems and branches are thin solid capsules. A beam's draw is a hash of the shape's seed and the beam's
direction, so a scene stays a pure function of its seed and the shapes stay pure functions of the rays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hardware.sim.ood_lidar.primitives import Capsule, Shape, capsule_between, yaw_rotation

FOLIAGE_KINDS: tuple[str, ...] = ("porous_shrub", "tall_grass", "hedge", "sapling")
SPHERICAL_G = 0.5
VERTICAL_G = 2.0 / np.pi
_MASK64 = np.uint64(0xFFFFFFFFFFFFFFFF)


def _mix(h: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser: a well-spread 64-bit hash of each element."""
    with np.errstate(over="ignore"):
        h = (h ^ (h >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return h ^ (h >> np.uint64(31))


def ray_uniforms(seed: int, dirs: np.ndarray, count: int) -> np.ndarray:
    """``count`` uniforms in (0, 1) per ray (n x count), a pure function of ``seed`` and each direction's bits."""
    bits = np.ascontiguousarray(dirs, dtype=np.float64).view(np.uint64)
    with np.errstate(over="ignore"):
        h = np.full(bits.shape[0], np.uint64(seed & 0xFFFFFFFFFFFFFFFF) * np.uint64(0x9E3779B97F4A7C15) & _MASK64)
        for k in range(3):
            h = _mix(h ^ bits[:, k])
        out = np.empty((bits.shape[0], count))
        for j in range(count):
            h = _mix(h + np.uint64(0x9E3779B97F4A7C15))
            out[:, j] = ((h >> np.uint64(11)).astype(np.float64) + 0.5) / float(1 << 53)
    return out


@dataclass(frozen=True)
class LeafVolume(Shape):
    """An ellipsoid (semi-axes ``radii``) or, with ``box``, a box (half extents ``radii``) filled with leaves."""

    radii: np.ndarray = field(default_factory=lambda: np.full(3, 0.5))
    box: bool = False
    lad: float = 2.0
    g: float = SPHERICAL_G
    seed: int = 0

    def bound(self) -> tuple[np.ndarray, float]:
        return self.centre, float(np.linalg.norm(self.radii) if self.box else np.max(self.radii))

    def support(self, u: np.ndarray) -> float:
        local = self.rotation.T @ u
        reach = np.abs(local) @ self.radii if self.box else np.linalg.norm(local * self.radii)
        return float(self.centre @ u + reach)

    def chord(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where each ray enters and leaves the volume (entry clipped to the origin; both inf on a miss)."""
        o, d = self._local(origin, dirs)
        if self.box:
            with np.errstate(divide="ignore", invalid="ignore"):
                ta, tb = (-self.radii - o) / d, (self.radii - o) / d
            lo = np.where(np.isnan(ta) | np.isnan(tb), -np.inf, np.fmin(ta, tb)).max(axis=1)
            hi = np.where(np.isnan(ta) | np.isnan(tb), np.inf, np.fmax(ta, tb)).min(axis=1)
        else:
            os_, ds = o / self.radii, d / self.radii
            a = np.einsum("ij,ij->i", ds, ds)
            b = ds @ os_
            disc = b * b - a * (os_ @ os_ - 1.0)
            sq = np.sqrt(np.maximum(disc, 0.0))
            lo = np.where(disc >= 0.0, (-b - sq) / a, np.inf)
            hi = np.where(disc >= 0.0, (-b + sq) / a, -np.inf)
        lo = np.maximum(lo, 0.0)
        inside = hi > lo
        return np.where(inside, lo, np.inf), np.where(inside, hi, np.inf)

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t0, t1 = self.chord(origin, dirs)
        u = ray_uniforms(self.seed, dirs, 3)
        free_path = -np.log(u[:, 0]) / (self.g * self.lad)
        path = np.where(np.isfinite(t0), t1 - np.where(np.isfinite(t0), t0, 0.0), 0.0)
        hit = (free_path < path) & (t0 + free_path > 1e-6)
        t = np.where(hit, t0 + free_path, np.inf)
        z = 2.0 * u[:, 1] - 1.0  # a leaf facing a uniformly random direction (the spherical distribution)
        phi = 2.0 * np.pi * u[:, 2]
        s = np.sqrt(1.0 - z * z)
        n = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
        n = np.where((np.einsum("ij,ij->i", n, dirs) > 0.0)[:, None], -n, n)
        return t, np.where(hit[:, None], n, 0.0)


def gap_fraction(volume: LeafVolume, origin: np.ndarray, dirs: np.ndarray) -> tuple[float, float]:
    """(share of the rays crossing ``volume`` that go through, the Beer-Lambert mean of exp(-g * lad * path))."""
    t0, t1 = volume.chord(origin, dirs)
    crossing = np.isfinite(t0)
    t, _ = volume.intersect(origin, dirs[crossing])
    path = t1[crossing] - t0[crossing]
    return float(np.mean(~np.isfinite(t))), float(np.mean(np.exp(-volume.g * volume.lad * path)))


def _crown(rng: np.random.Generator, centre: np.ndarray, radii: np.ndarray, owner: int, lad: float, g: float,
           box: bool = False, yaw: float = 0.0) -> list[Shape]:
    """A crown's leaves in 3-5 populations of their own reflectivity, each with its share of the density."""
    base = rng.uniform(30.0, 60.0)  # leaves at 865 nm: bright when green, duller when dry
    k = int(rng.integers(3, 6))
    return [LeafVolume(centre=centre, rotation=yaw_rotation(yaw), material="grass", owner=owner,
                       reflectivity=float(np.clip(base * rng.lognormal(0.0, 0.35), 5.0, 95.0)), radii=radii, box=box,
                       lad=lad / k, g=g, seed=int(rng.integers(1, 2**62))) for _ in range(k)]


def _stems(rng: np.random.Generator, top: float, spread: float, owner: int, count: int,
           radius: tuple[float, float]) -> list[Capsule]:
    """Thin woody stems from the ground up into the crown, leaning outwards."""
    out = []
    for _ in range(count):
        a = rng.uniform(-np.pi, np.pi)
        lean = rng.uniform(0.0, spread)
        end = np.array([lean * np.cos(a), lean * np.sin(a), top * rng.uniform(0.6, 1.0)])
        out.append(capsule_between(np.zeros(3), end, float(rng.uniform(*radius)), "wood", owner,
                                   reflectivity=float(rng.uniform(25.0, 50.0))))
    return out


def make_foliage(rng: np.random.Generator, owner: int, yaw: float) -> tuple[str, list[Shape]]:
    """One porous plant standing on z = 0 at the origin: a shrub, a clump of tall grass, a hedge or a sapling,
    0.4-2.5 m tall (the sizes of a person lying, sitting or standing)."""
    kind = str(rng.choice(FOLIAGE_KINDS))
    if kind == "porous_shrub":
        h, w = rng.uniform(0.5, 2.0), rng.uniform(0.5, 2.0)
        base = rng.uniform(0.05, 0.3) * h
        radii = np.array([w / 2, w / 2 * rng.uniform(0.6, 1.0), (h - base) / 2])
        shapes = _crown(rng, np.array([0.0, 0.0, base + radii[2]]), radii, owner, rng.uniform(1.0, 5.0), SPHERICAL_G, yaw=yaw)
        return kind, shapes + _stems(rng, h * 0.8, w / 3, owner, int(rng.integers(2, 7)), (0.008, 0.025))
    if kind == "tall_grass":
        h = rng.uniform(0.4, 1.3)
        half = np.array([rng.uniform(0.3, 1.3), rng.uniform(0.3, 1.0), h / 2])
        return kind, _crown(rng, np.array([0.0, 0.0, h / 2]), half, owner, rng.uniform(2.0, 8.0), VERTICAL_G, box=True, yaw=yaw)
    if kind == "hedge":
        h = rng.uniform(0.6, 2.0)
        half = np.array([rng.uniform(0.75, 2.0), rng.uniform(0.25, 0.6), h / 2])
        shapes = _crown(rng, np.array([0.0, 0.0, h / 2]), half, owner, rng.uniform(3.0, 8.0), SPHERICAL_G, box=True, yaw=yaw)
        return kind, shapes + _stems(rng, h * 0.7, 0.2, owner, int(rng.integers(2, 6)), (0.01, 0.03))
    h = rng.uniform(1.2, 2.5)  # sapling: one stem to a crown
    crown_base = rng.uniform(0.3, 0.6) * h
    w = rng.uniform(0.6, 1.5)
    radii = np.array([w / 2, w / 2 * rng.uniform(0.7, 1.0), (h - crown_base) / 2])
    stem = capsule_between(np.zeros(3), np.array([0.0, 0.0, h * 0.85]), float(rng.uniform(0.02, 0.06)), "wood", owner,
                           reflectivity=float(rng.uniform(25.0, 50.0)))
    shapes = _crown(rng, np.array([0.0, 0.0, crown_base + radii[2]]), radii, owner, rng.uniform(1.0, 4.0), SPHERICAL_G, yaw=yaw)
    return kind, shapes + [stem] + _stems(rng, h * 0.9, w / 2, owner, int(rng.integers(1, 4)), (0.006, 0.015))
