"""Simulated chest view: a textured torso that breathes, as the robot's camera films it in a chest window.

The image is a pure function of (config, t), so the simulator's camera can ask for any timestamp and the same
run gives the same bytes. What moves, from the inside out:

* breathing: the chest and abdomen surfaces expand and rise with a breathing waveform (rate, depth, a regular,
  irregular or apnoeic rhythm);
* the casualty's own body motion: rocking bouts or a sudden shift of the whole torso;
* the robot's camera: a smooth random shake and a zoom;
* the sensor: Gaussian noise and JPEG compression.

Geometry is kept in "body pixels" (pixels of the output image at zoom 1, origin at the image centre), so all
amplitudes in :class:`ChestViewConfig` scale with the image size.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

PATTERNS = ("regular", "irregular", "apnoea")
BODY_MOTIONS = ("still", "rocking", "shift")
_INHALE_SHARE = 0.42  # inhalation is quicker than exhalation
_EDGE_S = 0.6  # raised-cosine ramp for the start and end of a rocking bout


@dataclass(frozen=True)
class ChestViewConfig:
    """Everything that decides what the chest camera sees; every amplitude is relative to the image size.

    ``depth`` is the peak-to-peak chest excursion as a fraction of the image height. ``irregularity`` is the
    relative spread of breath durations (and of the slow drift of the rate) for ``pattern="irregular"``.
    For ``pattern="apnoea"`` the casualty breathes for ``apnoea_every_s`` then stops for ``apnoea_pause_s``.
    ``motion_amplitude`` is the rocking amplitude or the shift distance as a fraction of the image width;
    the body motion starts at ``motion_start_s`` and rocking lasts ``motion_duration_s`` at
    ``motion_rate_bpm``. ``camera_shake`` is the RMS camera translation in output pixels; ``noise`` the
    sensor noise standard deviation in grey levels; ``jpeg_quality`` None disables compression.
    """

    rate_bpm: float = 15.0
    depth: float = 0.02
    pattern: str = "regular"
    irregularity: float = 0.35
    apnoea_every_s: float = 12.0
    apnoea_pause_s: float = 8.0
    body_motion: str = "still"
    motion_amplitude: float = 0.06
    motion_rate_bpm: float = 30.0
    motion_start_s: float = 5.0
    motion_duration_s: float = 5.0
    camera_shake: float = 0.15
    zoom: float = 1.0
    noise: float = 2.0
    jpeg_quality: int | None = 85
    width: int = 160
    height: int = 120
    seed: int = 0
    horizon_s: float = 1800.0

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise ValueError(f"ChestViewConfig.pattern must be one of {PATTERNS}, got {self.pattern!r}")
        if self.body_motion not in BODY_MOTIONS:
            raise ValueError(f"ChestViewConfig.body_motion must be one of {BODY_MOTIONS}, got {self.body_motion!r}")
        if not 1.0 <= self.rate_bpm <= 120.0:
            raise ValueError(f"ChestViewConfig.rate_bpm must be in [1, 120], got {self.rate_bpm}")
        if self.width < 16 or self.height < 16:
            raise ValueError(f"ChestViewConfig image size must be at least 16x16, got {self.width}x{self.height}")
        if self.zoom <= 0.0:
            raise ValueError(f"ChestViewConfig.zoom must be positive, got {self.zoom}")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"ChestViewConfig.jpeg_quality must be in [1, 100] or None, got {self.jpeg_quality}")
        if self.depth < 0.0 or self.noise < 0.0 or self.camera_shake < 0.0 or self.irregularity < 0.0:
            raise ValueError("ChestViewConfig depth, noise, camera_shake and irregularity must be non-negative")
        if self.pattern == "apnoea" and (self.apnoea_every_s <= 0.0 or self.apnoea_pause_s <= 0.0):
            raise ValueError("ChestViewConfig apnoea_every_s and apnoea_pause_s must be positive")


class ChestView:
    """Renders the chest view of one casualty; ``frame(t)`` depends only on the config and ``t``."""

    def __init__(self, config: ChestViewConfig) -> None:
        self.config = config
        rng = np.random.default_rng([config.seed, 7919])
        self._phase0 = float(rng.uniform(0.0, 1.0))
        self._breath_starts, self._breath_depths = self._breath_schedule(rng)
        self._shake = _SmoothNoise(rng, n=6, f_lo=0.6, f_hi=5.0)
        self._shift_dir = float(rng.uniform(-np.pi, np.pi))
        self._rock_dir = float(rng.uniform(-0.5, 0.5))  # mostly side to side
        body, alpha, self._floor_tex = _textures(config, rng)
        # Torso and silhouette in one four-channel texture: one remap per frame samples both (each channel is
        # interpolated with the same weights as alone, so the values are those of two remaps).
        self._body_bgra = np.ascontiguousarray(np.dstack([body, alpha]))

    # ----------------------------------------------------------------- breathing
    def _breath_schedule(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Breath start times over the horizon (irregular only) and a depth factor per breath."""
        cfg = self.config
        period = 60.0 / cfg.rate_bpm
        n_max = int(cfg.horizon_s / period * 3) + 8
        if cfg.pattern == "irregular":
            drift_period = rng.uniform(12.0, 25.0)
            drift_phase = rng.uniform(0.0, 2 * np.pi)
            starts = [-self._phase0 * period]
            while starts[-1] < cfg.horizon_s and len(starts) < n_max:
                drift = 1.0 + cfg.irregularity * np.sin(2 * np.pi * starts[-1] / drift_period + drift_phase)
                dur = period * max(0.3, drift) * float(np.exp(cfg.irregularity * 0.8 * rng.standard_normal()))
                starts.append(starts[-1] + float(np.clip(dur, 0.25 * period, 3.0 * period)))
            depths = np.exp(cfg.irregularity * 0.7 * rng.standard_normal(len(starts)))
            return np.asarray(starts), depths
        depths = np.exp(0.05 * rng.standard_normal(n_max))
        return np.empty(0), depths

    def breath_phase(self, t: float) -> float:
        """Breathing phase in cycles (one unit per breath) at time ``t``; it stands still during apnoea."""
        cfg = self.config
        f0 = cfg.rate_bpm / 60.0
        if cfg.pattern == "irregular":
            starts = self._breath_starts
            span = starts[-1] - starts[0]
            laps, tt = divmod(t - starts[0], span)
            i = int(np.searchsorted(starts, starts[0] + tt, side="right") - 1)
            i = min(max(i, 0), len(starts) - 2)
            frac = (starts[0] + tt - starts[i]) / (starts[i + 1] - starts[i])
            return laps * (len(starts) - 1) + i + frac
        if cfg.pattern == "apnoea":
            n_breaths = max(2, round(cfg.apnoea_every_s * f0))
            cycle = n_breaths / f0 + cfg.apnoea_pause_s
            k, r = divmod(t + self._phase0 / f0, cycle)
            return k * n_breaths + min(r * f0, n_breaths)
        return f0 * t + self._phase0

    def breath_wave(self, t: float) -> float:
        """Chest excursion in [0, 1] (0 = end of exhalation) with a quicker inhalation than exhalation."""
        phase = self.breath_phase(t)
        index, u = divmod(phase, 1.0)
        v = 0.5 * u / _INHALE_SHARE if u < _INHALE_SHARE else 0.5 + 0.5 * (u - _INHALE_SHARE) / (1 - _INHALE_SHARE)
        depth = self._breath_depths[int(index) % len(self._breath_depths)]
        return float(depth * 0.5 * (1.0 - np.cos(2 * np.pi * v)))

    def mean_rate_bpm(self, t0: float, t1: float) -> float:
        """The true respiration rate over [t0, t1]: breaths counted per minute (the scorer's averaged truth)."""
        if t1 <= t0:
            raise ValueError(f"mean_rate_bpm needs t1 > t0, got [{t0}, {t1}]")
        return 60.0 * (self.breath_phase(t1) - self.breath_phase(t0)) / (t1 - t0)

    # ----------------------------------------------------------------- motion
    def body_offset(self, t: float) -> tuple[float, float, float]:
        """The torso's own motion at ``t``: (dx, dy) in body pixels and a rotation in radians."""
        cfg = self.config
        amp = cfg.motion_amplitude * cfg.width
        t_rel = t - cfg.motion_start_s
        if cfg.body_motion == "rocking":
            if t_rel <= 0.0 or t_rel >= cfg.motion_duration_s:
                return 0.0, 0.0, 0.0
            edge = min(1.0, t_rel / _EDGE_S, (cfg.motion_duration_s - t_rel) / _EDGE_S)
            env = 0.5 * (1.0 - np.cos(np.pi * edge))
            s = env * np.sin(2 * np.pi * cfg.motion_rate_bpm / 60.0 * t_rel)
            return (float(amp * s * np.cos(self._rock_dir)), float(amp * s * np.sin(self._rock_dir)),
                    float(0.5 * cfg.motion_amplitude * s))
        if cfg.body_motion == "shift":
            ramp = min(max(t_rel / 0.5, 0.0), 1.0)
            s = 0.5 * (1.0 - np.cos(np.pi * ramp))
            return (float(amp * s * np.cos(self._shift_dir)), float(amp * s * np.sin(self._shift_dir)),
                    float(0.8 * cfg.motion_amplitude * s))
        return 0.0, 0.0, 0.0

    def camera_offset(self, t: float) -> tuple[float, float]:
        """The camera's shake at ``t`` in output pixels (a smooth random process of RMS ``camera_shake``)."""
        sx, sy = self._shake(t)
        return self.config.camera_shake * sx, self.config.camera_shake * sy

    # ----------------------------------------------------------------- rendering
    @cached_property
    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Output pixel coordinates about the image centre: x per column, y per row (float32)."""
        cfg = self.config
        return (np.arange(cfg.width, dtype=np.float32) - (cfg.width - 1) / 2.0,
                np.arange(cfg.height, dtype=np.float32) - (cfg.height - 1) / 2.0)

    def frame(self, t: float) -> np.ndarray:
        """The H x W x 3 uint8 BGR image the camera records at time ``t`` (seconds).

        Every step is the same IEEE operation on the same values as the plain full-grid formulas (kept in
        ``tests/support/sim_reference``), so the bytes are identical; what is saved is work. Floor and body
        coordinates are separable in x and y until the body rotates, so they are computed per row and per
        column and only broadcast where they meet; temporaries are reused in place.
        """
        cfg = self.config
        qx, qy = self._axes
        cx, cy = self.camera_offset(t)
        wx = qx / cfg.zoom - cx  # world (floor) coordinates of every output column / row
        wy = qy / cfg.zoom - cy
        floor = _sample(self._floor_tex, wx[None, :], wy[:, None])

        dx, dy, rot = self.body_offset(t)
        pivot_y = 1.5 * cfg.height
        c, s = np.cos(-rot), np.sin(-rot)
        px, py = wx - dx, wy - dy - pivot_y
        if rot == 0.0:  # separable: s * px and s * py are zeros, whose sign no later sum can see
            bx, by = (c * px)[None, :], (c * py + pivot_y)[:, None]
        else:
            bx = (c * px)[None, :] - (s * py)[:, None]  # body coordinates
            by = (s * px)[None, :] + (c * py)[:, None] + pivot_y
        mx, my = self._breathing_displacement(bx, by, self.breath_wave(t))
        np.subtract(bx, mx, out=mx)
        np.subtract(by, my, out=my)
        blue, green, red, alpha = cv2.split(_sample(self._body_bgra, mx, my))
        # The silhouette repeated per channel: the same float32 products as broadcasting it, which numpy does a
        # pixel (three values) at a time, many times slower than over whole contiguous arrays.
        alpha = cv2.merge([alpha, alpha, alpha])
        image = alpha * cv2.merge([blue, green, red])
        floor *= 1.0 - alpha
        image += floor

        if cfg.noise > 0.0:
            # Generator.normal(0, s) is 0 + s * (a standard normal draw): the same draws, scaled as it scales them,
            # rounded to float32 as astype rounds them (the product is formed in float64, then stored).
            rng = np.random.default_rng([cfg.seed, 104729, int(round(t * 1e4)) & 0x7FFFFFFF])
            noise = np.empty(image.shape, np.float32)
            np.multiply(rng.standard_normal(size=image.shape), cfg.noise, out=noise)
            image += noise
        image += 0.5
        out = np.clip(image, 0, 255, out=image).astype(np.uint8)
        if cfg.jpeg_quality is not None:
            ok, buf = cv2.imencode(".jpg", out, [int(cv2.IMWRITE_JPEG_QUALITY), int(cfg.jpeg_quality)])
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        return out

    def _breathing_displacement(self, bx: np.ndarray, by: np.ndarray, wave: float) -> tuple[np.ndarray, np.ndarray]:
        """Chest and abdomen expand about their centres and rise towards the (oblique) camera.

        ``bx`` and ``by`` broadcast to the image (a row and a column while the body does not rotate); the
        displacements come back full size, as float64.
        """
        cfg = self.config
        amp = cfg.depth * cfg.height * wave
        shape = np.broadcast_shapes(bx.shape, by.shape)
        g = np.empty(shape)
        ddx = ddy = None
        for cx_f, cy_f, sig_f, gain in ((0.0, -0.12, 0.34, 1.0), (0.05, 0.38, 0.28, 0.7)):
            sig = sig_f * cfg.width
            ex, ey = bx - cx_f * cfg.width, by - cy_f * cfg.height
            np.add(-(ex * ex), -(ey * ey), out=g)  # -(x + y): rounding is symmetric in sign, so negate row and column
            g /= 2 * sig * sig
            np.exp(g, out=g)
            g *= gain * amp
            tx = np.multiply(g, 0.6)
            tx *= ex
            tx /= sig
            ty = np.multiply(g, 0.6 * ey / sig - 0.8)
            if ddx is None:  # the first terms are the sums (0 + x is x; only a zero's sign could differ, which the
                ddx, ddy = tx, ty  # caller's coordinate offsets erase)
            else:
                ddx += tx
                ddy += ty
        return ddx, ddy

def render_clip(config: ChestViewConfig, fps: float, duration_s: float, *, t0: float = 0.0,
                jitter_s: float = 0.0) -> tuple[list[np.ndarray], np.ndarray]:
    """Render ``duration_s`` of the chest view at ``fps``: (BGR frames, stamps in seconds).

    ``jitter_s`` adds a deterministic (seeded) timing jitter to each stamp, as a real camera's frames arrive.
    """
    if fps <= 0.0 or duration_s <= 0.0:
        raise ValueError(f"render_clip needs positive fps and duration, got fps={fps}, duration_s={duration_s}")
    view = ChestView(config)
    n = int(round(fps * duration_s))
    stamps = t0 + np.arange(n) / fps
    if jitter_s > 0.0:
        rng = np.random.default_rng([config.seed, 31337])
        stamps = stamps + rng.uniform(-jitter_s, jitter_s, size=n)
        stamps = np.maximum.accumulate(stamps + np.arange(n) * 1e-6)
    return [view.frame(float(t)) for t in stamps], stamps


class _SmoothNoise:
    """A smooth 2-D random process of unit RMS per axis: a seeded sum of sinusoids."""

    def __init__(self, rng: np.random.Generator, *, n: int, f_lo: float, f_hi: float) -> None:
        self.freqs = rng.uniform(f_lo, f_hi, size=(2, n))
        self.phases = rng.uniform(0.0, 2 * np.pi, size=(2, n))
        amps = rng.uniform(0.5, 1.0, size=(2, n))
        self.amps = amps / np.sqrt(0.5 * (amps ** 2).sum(axis=1, keepdims=True))

    def __call__(self, t: float) -> tuple[float, float]:
        v = (self.amps * np.sin(2 * np.pi * self.freqs * t + self.phases)).sum(axis=1)
        return float(v[0]), float(v[1])


def _maps(shape: tuple[int, ...], x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remap coordinates (float32, full size) of a centred texture of ``shape`` at body/world coordinates."""
    h, w = shape[:2]
    size = np.broadcast_shapes(x.shape, y.shape)
    return _shifted(x, (w - 1) / 2.0, size), _shifted(y, (h - 1) / 2.0, size)


def _shifted(v: np.ndarray, offset: float, size: tuple[int, ...]) -> np.ndarray:
    """``(v + offset).astype(float32)`` broadcast to ``size``: a full-size ``v`` is summed in float64 straight
    into the float32 map (the same rounding, one pass and one array fewer)."""
    if v.shape == size:
        out = np.empty(size, np.float32)
        np.add(v, offset, out=out)
        return out
    return np.ascontiguousarray(np.broadcast_to((v + offset).astype(np.float32), size))


def _sample(texture: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear look-up of a centred float32 texture at body/world coordinates (broadcast to one shape)."""
    mx, my = _maps(texture.shape, x, y)
    return cv2.remap(texture, mx, my, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def _noise_field(rng: np.random.Generator, h: int, w: int, scales: tuple[float, ...]) -> np.ndarray:
    """Band-limited multi-scale noise in roughly [-1, 1]."""
    field = np.zeros((h, w), np.float32)
    for scale in scales:
        gh, gw = max(2, int(h / scale)), max(2, int(w / scale))
        coarse = rng.standard_normal((gh, gw)).astype(np.float32)
        field += cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC) / len(scales)
    return field / (np.abs(field).max() + 1e-6)


def _textures(config: ChestViewConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The clothed torso (BGR float32), its silhouette (alpha) and the floor, on a canvas 3x the view."""
    h, w = 3 * config.height, 3 * config.width
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    xs -= (w - 1) / 2.0
    ys -= (h - 1) / 2.0
    unit = float(config.width)

    fabric = _noise_field(rng, h, w, (1.5, 3.0, 6.0))
    folds = _noise_field(rng, h, w, (25.0, 45.0))
    angle = rng.uniform(0.0, np.pi)
    period = rng.uniform(0.05, 0.12) * unit
    stripes = np.sin(2 * np.pi * (xs * np.cos(angle) + ys * np.sin(angle)) / period + 2.0 * folds)
    shade = 1.0 - 0.25 * (xs / (0.45 * unit)) ** 2  # a rounded torso is darker at its flanks
    lum = np.clip(0.55 + 0.18 * fabric + 0.12 * rng.uniform(0.5, 1.0) * stripes + 0.15 * folds, 0.05, 1.0)
    lum *= np.clip(shade, 0.4, 1.0)
    shirt = rng.uniform(60.0, 230.0, size=3).astype(np.float32)
    body = cv2.GaussianBlur(lum[..., None] * shirt, (0, 0), 0.7)

    half_w = rng.uniform(0.36, 0.44) * unit
    inside = (np.abs(xs) / half_w) ** 4 + (ys / (1.6 * config.height)) ** 4
    alpha = cv2.GaussianBlur(np.clip((1.0 - inside) * 12.0, 0.0, 1.0).astype(np.float32), (0, 0), 1.2)

    ground = _noise_field(rng, h, w, (1.0, 2.5, 8.0, 30.0))
    floor_col = rng.uniform(50.0, 140.0, size=3).astype(np.float32)
    floor = cv2.GaussianBlur((0.7 + 0.3 * ground)[..., None] * floor_col, (0, 0), 0.6)
    return body.astype(np.float32), alpha, floor.astype(np.float32)
