"""Primitives a scene is made of, and their vectorised ray intersections (rays from one origin).

Three kinds cover every body part, look-alike and piece of clutter: ellipsoids (limbs, torsos, bags,
foliage), oriented boxes (walls, crates, cars, backpacks) and capped cylinders (barrels, posts, tyres).
Each is intersected in its own frame, so one rotation and one quadratic (or slab test) per ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("ellipsoid", "box", "cylinder")


@dataclass(frozen=True)
class Primitive:
    """One solid: ``centre`` and ``rotation`` (local to world) place it; ``size`` is semi-axes (ellipsoid),
    half extents (box) or (radius, radius, half height) (cylinder, axis local z).

    ``reflectivity`` is the diffuse NIR reflectance (above 1 for retroreflective material), ``specular``
    how sharply the return falls with obliquity (painted metal, wet plastic), ``porosity`` the fraction of
    rays that pass through (foliage, chain-link). ``stripe`` optionally gives a band (z_lo, z_hi) of the
    local z axis made of another reflectivity (hi-vis strips on a jacket). ``owner`` indexes the object.
    """

    kind: str
    centre: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    reflectivity: float
    owner: int
    material: str = ""
    specular: float = 1.0
    porosity: float = 0.0
    stripe: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"primitive kind {self.kind!r} is not one of {KINDS}")
        if np.any(np.asarray(self.size) <= 0):
            raise ValueError(f"primitive size must be positive, got {self.size}")

    @property
    def bound_radius(self) -> float:
        """Radius of a sphere about ``centre`` holding the whole solid (for picking the rays to test)."""
        s = np.asarray(self.size, dtype=float)
        if self.kind == "ellipsoid":
            return float(s.max())
        if self.kind == "box":
            return float(np.linalg.norm(s))
        return float(np.hypot(s[0], s[2]))

    def lowest_z(self) -> float:
        """Lowest world z of the solid (to rest bodies and objects on the ground)."""
        r, s, c = np.asarray(self.rotation), np.asarray(self.size, dtype=float), float(self.centre[2])
        if self.kind == "ellipsoid":
            return c - float(np.sqrt(np.sum((r[2] * s) ** 2)))
        if self.kind == "box":
            return c - float(np.sum(np.abs(r[2]) * s))
        a = abs(float(r[2, 2]))
        return c - (a * s[2] + s[0] * float(np.sqrt(max(0.0, 1.0 - a * a))))

    def footprint_radius(self) -> float:
        """Horizontal radius about the centre holding the solid's footprint."""
        r, s = np.asarray(self.rotation), np.asarray(self.size, dtype=float)
        if self.kind == "ellipsoid":
            return float(max(np.sqrt(np.sum((r[0] * s) ** 2)), np.sqrt(np.sum((r[1] * s) ** 2))))
        return self.bound_radius

    def moved(self, rotation: np.ndarray, translation: np.ndarray) -> "Primitive":
        """The same solid after the rigid motion x -> rotation @ x + translation."""
        return Primitive(self.kind, rotation @ self.centre + translation, rotation @ self.rotation, self.size,
                         self.reflectivity, self.owner, self.material, self.specular, self.porosity, self.stripe)


def frame_from_axis(axis: np.ndarray, up_hint: np.ndarray | None = None) -> np.ndarray:
    """A rotation whose local z is ``axis`` (unit), x chosen perpendicular to it (stable for any axis)."""
    z = np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z)
    hint = np.array([0.0, 0.0, 1.0]) if up_hint is None else np.asarray(up_hint, dtype=float)
    if abs(float(z @ hint)) > 0.95:
        hint = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(hint, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def intersect_local(kind: str, size: np.ndarray, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray (inf on a miss or from inside) and the local surface normal at the hit.

    ``origin`` (3,) and ``dirs`` (N, 3) are in the primitive's frame; ``dirs`` need not be unit, the
    distance is in units of ``dirs``.
    """
    s = np.asarray(size, dtype=float)
    n = dirs.shape[0]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if kind == "ellipsoid":
            o, d = origin / s, dirs / s
            a = np.einsum("ij,ij->i", d, d)
            b = 2.0 * (d @ o)
            c = float(o @ o) - 1.0
            disc = b * b - 4.0 * a * c
            t = np.where((disc >= 0) & (c > 0), (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a), np.inf)
            t = np.where(t > 0, t, np.inf)
            p = origin + t[:, None] * dirs
            normal = p / (s * s)
        elif kind == "box":
            t1 = (-s - origin) / dirs
            t2 = (s - origin) / dirs
            lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
            lo = np.nan_to_num(lo, nan=-np.inf)
            hi = np.nan_to_num(hi, nan=np.inf)
            axis = np.argmax(lo, axis=1)
            tn, tf = lo[np.arange(n), axis], hi.min(axis=1)
            t = np.where((tn <= tf) & (tn > 0), tn, np.inf)
            normal = np.zeros((n, 3))
            normal[np.arange(n), axis] = -np.sign(dirs[np.arange(n), axis])
        else:
            r, h = s[0], s[2]
            a = dirs[:, 0] ** 2 + dirs[:, 1] ** 2
            b = 2.0 * (dirs[:, 0] * origin[0] + dirs[:, 1] * origin[1])
            c = origin[0] ** 2 + origin[1] ** 2 - r * r
            disc = b * b - 4.0 * a * c
            ts = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a), np.inf)
            zs = origin[2] + ts * dirs[:, 2]
            ts = np.where((ts > 0) & (np.abs(zs) <= h) & (c > 0), ts, np.inf)
            cap_z = np.where(origin[2] > 0, h, -h)
            tc = (cap_z - origin[2]) / dirs[:, 2]
            pc = origin[:2] + tc[:, None] * dirs[:, :2]
            tc = np.where((tc > 0) & (np.sum(pc * pc, axis=1) <= r * r) & (abs(origin[2]) > h), tc, np.inf)
            t = np.minimum(ts, tc)
            p = origin + np.where(np.isfinite(t), t, 0.0)[:, None] * dirs
            normal = np.where((tc < ts)[:, None], np.array([0.0, 0.0, 1.0]) * np.sign(cap_z),
                              np.column_stack([p[:, 0], p[:, 1], np.zeros(n)]))
    t = np.where(np.isfinite(t), t, np.inf)
    return t, np.nan_to_num(normal)
