"""Ray-cast rendering of a clip: perspective camera, height-field bodies under rigid motion, Lambertian
light, auto-exposure, sensor noise, blur, rolling shutter and JPEG, frame by frame.

Each camera ray is marched through every body part's height field in that part's own frame (the inverse of
its rigid pose at the frame's time), bracketed on a coarse step and refined by bisection; the world ground
plane is hit analytically; the nearest hit is shaded.
"""

from __future__ import annotations

import hashlib
from typing import Any, Iterator

import cv2
import numpy as np

from .breath import breaths_of, waveform
from .scene import GROUND_HALF, GROUND_RES, RES, X0, Y0, BodyField, build_body, build_ground

MARCH_STEP_M = 0.035  # horizontal march step through a height field's slab (m)
BISECTIONS = 4
RENDER_MAX_WIDTH = 320
INV_RES = np.float32(1 / RES)
GAMMA_LUT = (255 * np.linspace(0, 1, 4096) ** (1 / 2.2)).astype(np.float32)
NO_HIT = np.float32(1e9)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def smoothstep5(u: float) -> float:
    """Minimum-jerk 0 -> 1 over u in [0, 1]."""
    u = min(1.0, max(0.0, u))
    return u * u * u * (10 - 15 * u + 6 * u * u)


def internal_size(spec: dict[str, Any]) -> tuple[int, int]:
    """The ray-cast image size: the optics resolve at most RENDER_MAX_WIDTH px across; wider streams are
    that image upscaled (like a digital-zoom stream), with noise and compression at the stream's size."""
    scale = min(1.0, RENDER_MAX_WIDTH / spec["width"])
    return int(round(spec["width"] * scale)), int(round(spec["height"] * scale))


def stamps_of(spec: dict[str, Any]) -> np.ndarray:
    """Capture times (s): nominal frame times with jitter, some frames dropped."""
    rng = np.random.default_rng([spec["seed"], 3])
    n = int(spec["duration_s"] * spec["fps"])
    t = np.arange(n) / spec["fps"] + rng.normal(0, spec["stamp_jitter"] / spec["fps"], n)
    keep = rng.uniform(size=n) >= spec["drop_rate"]
    keep[0] = True
    t = np.maximum.accumulate(t[keep]) + np.arange(int(keep.sum())) * 1e-6
    return t - t[0]


class Motion:
    """Rigid poses of the body parts and the camera's sway as functions of time."""

    def __init__(self, motion: dict[str, Any]) -> None:
        self.m = motion

    def _osc(self, t: float) -> float:
        m = self.m
        phase = 2 * np.pi * m["freq_hz"] * t + m["phase"] + m["wander"] * np.sin(2 * np.pi * t / m["wander_s"])
        value = np.sin(phase) + m["harmonic"] * np.sin(2 * phase + 1.0)
        env = 1.0
        if m.get("bout"):
            a, b = m["bout"]
            env = smoothstep5((t - a) / 1.5) * (1 - smoothstep5((t - b) / 1.5))
        return float(env * value)

    def body(self, t: float) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """((R, T) of the upper body, (R, T) of the legs): body-frame point p -> world R p + T."""
        m = self.m
        eye = (np.eye(3), np.zeros(3))
        kind = m["kind"]
        if kind == "roll":
            r = (rot_x(np.deg2rad(m["amp"]) * self._osc(t)), np.array([0.0, 0.0, m["axis_z"]]))
            r = (r[0], r[1] - r[0] @ np.array([0.0, 0.0, m["axis_z"]]))
            return r, r
        if kind == "slide":
            o = self._osc(t)
            pose = (rot_z(np.deg2rad(m["yaw_amp"]) * o), np.array([m["amp"] * o * 0.3, m["amp"] * o, 0.0]))
            return pose, pose
        if kind == "pivot":
            lift = 0.5 * (1 + self._osc(t))
            return (rot_y(-np.deg2rad(m["amp"]) * lift), np.zeros(3)), eye
        if kind == "shift":
            state = np.zeros(4)
            for ev in m["events"]:
                state = state + np.asarray(ev["delta"]) * smoothstep5((t - ev["start"]) / ev["length"])
            dx, dy, yaw, roll = state
            pose = (rot_z(np.deg2rad(yaw)) @ rot_x(np.deg2rad(roll)), np.array([dx, dy, 0.0]))
            return pose, pose
        return eye, eye

    def camera(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(rotation in camera frame, translation in world m) added to the camera's base pose."""
        m = self.m
        if m["kind"] != "camera":
            return np.eye(3), np.zeros(3)
        o = self._osc(t)
        o2 = np.sin(2 * np.pi * m["freq_hz"] * 0.73 * t + 2.0)
        rot = rot_x(np.deg2rad(m["pitch_amp"]) * o) @ rot_y(np.deg2rad(m["yaw_amp"]) * o2)
        return rot, np.array([m["amp"] * o, m["amp"] * 0.5 * o2, 0.0])


class Renderer:
    """Everything fixed for a clip (scene, camera, breaths), and its frames at given times."""

    def __init__(self, spec: dict[str, Any]) -> None:
        self.spec = spec
        self.field: BodyField = build_body(spec["body"], spec["clothing"], spec["seed"])
        self._ground: np.ndarray | None = None
        self.motion = Motion(spec["motion"])
        b = spec["breathing"]
        self.breaths = breaths_of(b["pattern"], spec["seed"], spec["duration_s"])
        self.depth_m = b["depth_m"]
        self.chest_share = b["chest_share"]
        self.belly_lag = b["belly_lag_s"]
        f = self.field
        self.grad = {name: np.gradient(arr, RES) for name, arr in
                     (("upper", f.upper), ("lower", f.lower), ("chest", f.chest), ("belly", f.belly))}
        self.merged = spec["motion"]["kind"] != "pivot"
        self.static = spec["motion"]["kind"] == "none"  # only breathing moves: rays and bounds are fixed
        cam = spec["camera"]
        w, h = internal_size(spec)
        self.f_px = w * cam["distance_m"] / cam["view_m"]
        u, v = np.meshgrid(np.arange(w, dtype=np.float32) + 0.5, np.arange(h, dtype=np.float32) + 0.5)
        self.pix = np.stack([(u - w / 2) / self.f_px, (v - h / 2) / self.f_px, np.ones_like(u)], -1)
        target = np.asarray(cam["target"], float)
        e, a = np.deg2rad(cam["elevation_deg"]), np.deg2rad(cam["azimuth_deg"])
        self.centre = target + cam["distance_m"] * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        fwd = (target - self.centre) / np.linalg.norm(target - self.centre)
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        base = np.stack([right, down, fwd], 1)  # columns: camera axes in world
        self.cam_rot = base @ rot_z(np.deg2rad(cam["roll_deg"]))
        rng = np.random.default_rng([spec["seed"], 5])
        self.tremor = [(rng.uniform(2, 9), rng.uniform(0, 2 * np.pi), rng.normal(0, 1, 2)) for _ in range(3)]
        h, w = spec["height"], spec["width"]
        vy, vx = np.mgrid[0:h, 0:w].astype(np.float32)
        rr = ((vx - w / 2) ** 2 + (vy - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
        self.vignette = (1 - spec["sensor"]["vignette"] * rr)[..., None]

    @property
    def ground(self) -> np.ndarray:
        """The ground's albedo, built on first use (depth alone does not need it)."""
        if self._ground is None:
            self._ground = build_ground(self.spec["ground"], self.spec["seed"])
        return self._ground

    # -- geometry ---------------------------------------------------------------------------------------------
    def breathing(self, t: float) -> tuple[float, float]:
        """Chest and belly displacement (m) at time t."""
        chest = float(waveform(self.breaths, t)[0])
        belly = float(waveform(self.breaths, t - self.belly_lag)[0])
        d = self.depth_m
        return d * self.chest_share * chest, d * (1 - self.chest_share) * belly

    def tremor_px(self, t: float) -> tuple[float, float]:
        """The camera's idle tremor at time t as an image shift (px): a rotation this small is a translation."""
        tr = np.deg2rad(self.spec["camera"]["tremor_deg"]) / 1.7
        ang = sum(np.sin(2 * np.pi * fq * t + ph) * amp for fq, ph, amp in self.tremor) * tr
        return float(ang[0] * self.f_px), float(ang[1] * self.f_px)

    def _camera(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        rot, shift = self.motion.camera(t)
        r = self.cam_rot @ rot
        dirs = self.pix @ r.T.astype(np.float32)
        return self.centre + shift, dirs

    def _parts(self, t: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """(height, grad x, grad y, R, T) of each separately moving part at time t."""
        c, b = self.breathing(t)
        f, g = self.field, self.grad
        up_h = f.upper + np.float32(c) * f.chest + np.float32(b) * f.belly
        up_gy = g["upper"][0] + c * g["chest"][0] + b * g["belly"][0]
        up_gx = g["upper"][1] + c * g["chest"][1] + b * g["belly"][1]
        (ru, tu), (rl, tl) = self.motion.body(t)
        if self.merged:
            top = up_h >= f.lower
            return [(np.maximum(up_h, f.lower), np.where(top, up_gx, g["lower"][1]),
                     np.where(top, up_gy, g["lower"][0]), ru, tu)]
        return [(up_h, up_gx, up_gy, ru, tu), (f.lower, g["lower"][1], g["lower"][0], rl, tl)]

    def _march(self, height: np.ndarray, c: np.ndarray, d: np.ndarray, t_top: np.ndarray | None = None,
               t_bot: np.ndarray | None = None, steps: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Ray parameter of each ray's first crossing of ``height`` between t_top and t_bot, and whether it is
        a hit on the field (not its empty ground).

        By default the slab between the field's top and its ground is stepped at about MARCH_STEP_M to
        bracket the first crossing; bisection then a secant step place it to well under a millimetre.
        """
        hmax = np.float32(self.field.hmax)
        dz = np.minimum(d[..., 2], np.float32(-1e-4))
        cx, cy, cz = (np.float32(v) for v in c)
        if t_top is None:
            t_top = np.maximum((hmax - cz) / dz, 0)
            t_bot = (0 - cz) / dz
            slab = float(np.max(hmax * np.hypot(d[..., 0], d[..., 1]) / -dz))
            steps = int(np.clip(np.ceil(slab / MARCH_STEP_M), 3, 14))

        def gap(t: np.ndarray) -> np.ndarray:
            x, y = cx + t * d[..., 0], cy + t * d[..., 1]
            h = cv2.remap(height, (x - X0) * INV_RES, (y - Y0) * INV_RES, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            return cz + t * d[..., 2] - h

        lo, hi = t_top.copy(), t_bot.copy()
        g_lo = np.maximum(gap(t_top), 0)
        g_hi = np.minimum(gap(t_bot), 0)
        found = np.zeros(lo.shape, bool)
        prev, g_prev = t_top, g_lo.copy()
        span = t_bot - t_top
        for k in range(1, steps):
            t = t_top + span * np.float32(k / steps)
            g = gap(t)
            new = (~found) & (g <= 0)
            lo[new], hi[new], g_lo[new], g_hi[new] = prev[new], t[new], g_prev[new], g[new]
            found |= new
            if found.all():
                break
            prev, g_prev = t, g
        rest = ~found
        lo[rest], g_lo[rest] = prev[rest], g_prev[rest]
        for _ in range(BISECTIONS):
            mid = (lo + hi) * np.float32(0.5)
            g = gap(mid)
            below = g <= 0
            hi, g_hi = np.where(below, mid, hi), np.where(below, g, g_hi)
            lo, g_lo = np.where(below, lo, mid), np.where(below, g_lo, g)
        t_hit = lo + (hi - lo) * g_lo / np.maximum(g_lo - g_hi, np.float32(1e-9))
        hit_h = cz + t_hit * d[..., 2]
        return t_hit, (hit_h > 0.002) & (d[..., 2] < -1e-4)

    def _static_bounds(self, c: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For a body that only breathes: the first hit on the deepest-breath field and on the rest field.

        Breathing only raises the field, so every frame's first hit lies between the two; a short march
        between them finds it.
        """
        if not hasattr(self, "_bounds"):
            f = self.field
            top_amp = max([b.amp for b in self.breaths], default=0.0) * self.depth_m
            deepest = np.maximum(f.upper + np.float32(top_amp * self.chest_share) * f.chest
                                 + np.float32(top_amp * (1 - self.chest_share)) * f.belly, f.lower)
            t_lo, _ = self._march(deepest, c, d)
            t_hi, _ = self._march(np.maximum(f.upper, f.lower), c, d)
            self._bounds = (np.minimum(t_lo, t_hi), t_hi)
        return self._bounds

    def geometry(self, t: float, shade: bool = True) -> dict[str, np.ndarray]:
        """Per pixel: ray depth along the camera axis, world normal, albedo, and which surface was hit."""
        c_world, d_world = self._camera(t)
        t_ground = np.where(d_world[..., 2] < -1e-4, -np.float32(c_world[2]) / np.minimum(d_world[..., 2], -1e-4),
                            NO_HIT)
        best = t_ground.copy()
        normal = np.zeros(d_world.shape, np.float32)
        normal[..., 2] = 1
        gx_w = c_world[0] + best * d_world[..., 0]
        gy_w = c_world[1] + best * d_world[..., 1]
        albedo = None if not shade else cv2.remap(self.ground, ((gx_w + GROUND_HALF) / GROUND_RES).astype(np.float32),
                           ((gy_w + GROUND_HALF) / GROUND_RES).astype(np.float32), cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REFLECT)
        body = np.zeros(best.shape, bool)
        for height, gx, gy, r, tr in self._parts(t):
            c = r.T @ (c_world - tr)
            d = d_world @ r.astype(np.float32)
            if self.static:
                t_lo, t_hi = self._static_bounds(c, d)
                th, valid = self._march(height, c, d, t_lo, t_hi, 3)
            else:
                th, valid = self._march(height, c, d)
            x, y = np.float32(c[0]) + th * d[..., 0], np.float32(c[1]) + th * d[..., 1]
            th = np.where(valid, th, NO_HIT)
            nearer = th < best
            if not nearer.any():
                continue
            best = np.where(nearer, th, best)
            body |= nearer
            if not shade:
                continue
            mx, my = ((x - X0) / RES).astype(np.float32), ((y - Y0) / RES).astype(np.float32)
            ggx = cv2.remap(gx.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            ggy = cv2.remap(gy.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            n_body = np.stack([-ggx, -ggy, np.ones_like(ggx)], -1)
            n_body /= np.linalg.norm(n_body, axis=-1, keepdims=True)
            n_world = n_body @ r.T.astype(np.float32)
            alb = cv2.remap(self.field.albedo, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            normal = np.where(nearer[..., None], n_world, normal)
            albedo = np.where(nearer[..., None], alb, albedo)
        return {"t": best, "normal": normal, "albedo": albedo, "body": body, "dirs": d_world}

    def depth(self, t: float) -> np.ndarray:
        """Distance (m) along the camera's optical axis of the surface seen at each pixel."""
        geo = self.geometry(t, shade=False)
        fwd = self._camera(t)[1][geo["t"].shape[0] // 2, geo["t"].shape[1] // 2]
        return geo["t"] * (geo["dirs"] @ (fwd / np.linalg.norm(fwd)).astype(np.float32))

    # -- light and sensor -------------------------------------------------------------------------------------
    def radiance(self, t: float) -> np.ndarray:
        """Linear radiance: albedo x (sky ambient + sun Lambert), the sun's direction drifting slowly."""
        light = self.spec["light"]
        geo = self.geometry(t)
        az = np.deg2rad(light["azimuth_deg"] + light["drift_deg_per_s"] * t)
        el = np.deg2rad(light["elevation_deg"])
        sun_dir = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], np.float32)
        sun = light["sun"]
        for cloud in light["clouds"]:
            a, length, depth = cloud
            sun *= 1 - depth * np.exp(-(((t - a) / length) ** 2))
        n = geo["normal"]
        lam = np.clip(n @ sun_dir, 0, None)[..., None]
        sky = (0.6 + 0.4 * n[..., 2:3]) * light["ambient"]
        return geo["albedo"] * (sky + sun * lam) * np.asarray(light["tint"], np.float32)


def frames_of(spec: dict[str, Any], renderer: Renderer | None = None) -> Iterator[tuple[float, np.ndarray]]:
    """(stamp, uint8 BGR frame) of every frame of the clip."""
    r = renderer or Renderer(spec)
    sensor = spec["sensor"]
    rng = np.random.default_rng([spec["seed"], 9])
    gain = None
    last = 0.0
    h = spec["height"]
    for stamp in stamps_of(spec):
        t = float(stamp)
        if sensor["rolling_shutter_s"] > 0:
            top, bottom = r.radiance(t), r.radiance(t + sensor["rolling_shutter_s"])
            row = np.linspace(0, 1, top.shape[0], dtype=np.float32)[:, None, None]  # read out top to bottom
            img = top * (1 - row) + bottom * row
        elif sensor["motion_blur_s"] > 0:
            e = sensor["motion_blur_s"]
            img = 0.5 * (r.radiance(t - e / 2) + r.radiance(t + e / 2))
        else:
            img = r.radiance(t)
        dx, dy = r.tremor_px(t)  # render pixels
        if abs(dx) + abs(dy) > 1e-3:
            img = cv2.warpAffine(img, np.float32([[1, 0, dx], [0, 1, dy]]), (img.shape[1], img.shape[0]),
                                 flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        if img.shape[0] != h:
            img = cv2.resize(img, (spec["width"], h), interpolation=cv2.INTER_CUBIC)
        img = img * r.vignette
        mean = float(img.mean())
        target = sensor["exposure_target"] * (1 + sensor["exposure_drift"] * np.sin(2 * np.pi * t / sensor["drift_s"]))
        want = target / max(mean, 1e-4)
        if gain is None:
            gain = want
        else:
            dt = t - last
            gain += (want - gain) * min(1.0, dt / sensor["exposure_tau_s"])
        last = t
        lin = np.clip(img * np.float32(gain), 0, 1)
        noise = rng.standard_normal(lin.shape, dtype=np.float32)
        lin = lin + noise * np.sqrt(np.float32(sensor["shot"]) * lin)
        out = GAMMA_LUT[(np.clip(lin, 0, 1) * 4095).astype(np.int32)]
        out += rng.standard_normal(out.shape, dtype=np.float32) * np.float32(sensor["read_noise"])
        if sensor["defocus_px"] > 0.2:
            out = cv2.GaussianBlur(out, (0, 0), sensor["defocus_px"])
        frame = np.clip(np.rint(out), 0, 255).astype(np.uint8)[..., ::-1].copy()  # RGB -> BGR
        if sensor["jpeg_quality"] < 100:
            ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, sensor["jpeg_quality"]])
            frame = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        yield t, frame


class FrameDigest:
    """SHA-256 over every frame's stamp and pixels, in order."""

    def __init__(self) -> None:
        self._h = hashlib.sha256()

    def add(self, stamp: float, frame: np.ndarray) -> None:
        self._h.update(np.float64(stamp).tobytes())
        self._h.update(np.ascontiguousarray(frame).tobytes())

    def hexdigest(self) -> str:
        return self._h.hexdigest()
