"""Simulated face view: what a zoomed camera sees of a casualty's face, with a pulse in the skin colour.

The heart-rate skill needs video in which the pulse is as faint as in real life (a few tenths of a percent
of the skin intensity, strongest in green) and buried under what makes rPPG hard: slow and side lighting
changes, head motion, sensor noise and compression, with hair, eyes, brows and background around the skin
so that skin selection matters. ``FaceView.frame(t)`` is a pure function of (config, t): the simulator's
camera can ask for any timestamp, in any order, and always gets the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: Relative pulsatile amplitude per channel (R, G, B), green = 1: blood volume pulse signature of skin
#: (de Haan & van Leest 2014 report roughly 0.33 : 0.77 : 0.53).
PULSE_SIGNATURE_RGB = (0.43, 1.0, 0.69)

_LIGHT_SKIN_RGB = np.array([228.0, 184.0, 158.0])
_DARK_SKIN_RGB = np.array([96.0, 62.0, 44.0])


@dataclass(frozen=True)
class FaceViewConfig:
    """Everything that decides the face view, so one config plus a time gives one image.

    ``pulse_amplitude`` is the relative green-channel change at a well-perfused skin point (0.003 =
    0.3 %); ``skin_tone`` runs from 0 (light) to 1 (dark); ``lighting_change`` is the relative amplitude of
    slow global light changes, ``side_light`` of a moving left-right light gradient and ``light_flicker``
    of white-light fluctuations inside the heart-rate band (shadows, a moving robot arm); ``head_motion_px``
    the head's translation amplitude in pixels; ``sensor_noise`` the per-pixel noise std in grey levels;
    ``jpeg_quality`` None for no compression. ``hrv_bpm`` is the amplitude of a slow wander of the rate
    around ``heart_rate_bpm`` (the mean rate stays ``heart_rate_bpm``).

    Poor real footage (a distant, hand-held or tracker-cropped face, an auto-exposing camera) adds three
    nuisances that are off by default: ``frame_jitter_px``, the std of an independent per-frame shift of the
    whole view (a face tracker's crop box jumping); ``exposure_jitter``, the std of an independent per-frame
    relative gain before clipping (auto exposure hunting, frames 10-50 % brighter or darker); and
    ``source_scale``, the share of the resolution the camera really resolves (the view is shrunk to it,
    compressed there and upscaled again, as with a small face region blown up).
    """

    heart_rate_bpm: float = 72.0
    pulse_amplitude: float = 0.003
    hrv_bpm: float = 2.0
    skin_tone: float = 0.3
    lighting_change: float = 0.03
    side_light: float = 0.05
    light_flicker: float = 0.002
    colour_drift: float = 0.01
    head_motion_px: float = 1.0
    head_motion_hz: float = 0.25
    sensor_noise: float = 2.0
    jpeg_quality: int | None = 90
    width: int = 128
    height: int = 128
    face_scale: float = 0.8
    frame_jitter_px: float = 0.0
    exposure_jitter: float = 0.0
    source_scale: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not 20.0 <= self.heart_rate_bpm <= 250.0:
            raise ValueError(f"heart_rate_bpm must be in [20, 250], got {self.heart_rate_bpm}")
        if not 0.0 <= self.skin_tone <= 1.0:
            raise ValueError(f"skin_tone must be in [0, 1], got {self.skin_tone}")
        if self.width < 32 or self.height < 32:
            raise ValueError(f"image must be at least 32 x 32, got {self.width} x {self.height}")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in [1, 100] or None, got {self.jpeg_quality}")
        if not 0.05 <= self.source_scale <= 1.0:
            raise ValueError(f"source_scale must be in [0.05, 1], got {self.source_scale}")
        if self.frame_jitter_px < 0.0 or self.exposure_jitter < 0.0:
            raise ValueError(f"frame_jitter_px and exposure_jitter must be >= 0, got {self.frame_jitter_px}, "
                             f"{self.exposure_jitter}")


class FaceView:
    """Renders the face view at any time ``t`` (seconds) as an H x W x 3 uint8 BGR image."""

    def __init__(self, config: FaceViewConfig) -> None:
        self.config = config
        rng = np.random.default_rng([config.seed, 0x5EED])
        self._background = _background(config, rng)
        self._face_bgra, self._perfusion = _face_layers(config, rng)
        self._phases = rng.uniform(0.0, 2.0 * np.pi, size=12)
        self._flicker_hz = rng.uniform(0.5, 3.0, size=5)
        self._flicker_phase = rng.uniform(0.0, 2.0 * np.pi, size=5)
        h, w = config.height, config.width
        self._x_rel = np.broadcast_to((np.arange(w, dtype=np.float32) - w / 2) / w, (h, w))
        self._signature_bgr = np.array(PULSE_SIGNATURE_RGB[::-1], dtype=np.float32)

    def pulse(self, t: float) -> float:
        """The pulse waveform at ``t`` in [-1, 1]: systolic upstroke plus a dicrotic wave, with slow HRV."""
        c, ph = self.config, self._phases
        f0 = c.heart_rate_bpm / 60.0
        df = c.hrv_bpm / 60.0
        f_hrv = 0.1
        phase = 2.0 * np.pi * f0 * t - (df / f_hrv) * np.cos(2.0 * np.pi * f_hrv * t + ph[0]) + ph[1]
        wave = np.sin(phase) + 0.35 * np.sin(2.0 * phase - 0.8) + 0.1 * np.sin(3.0 * phase - 1.2)
        return float(wave / 1.3)

    def _illumination(self, t: float) -> tuple[float, float, np.ndarray]:
        """Global light level, side-light gradient strength and per-channel colour drift at ``t``."""
        c, ph = self.config, self._phases
        level = 1.0 + c.lighting_change * (
            0.6 * np.sin(2 * np.pi * 0.05 * t + ph[2]) + 0.3 * np.sin(2 * np.pi * 0.17 * t + ph[3])
            + 0.1 * np.sin(2 * np.pi * 0.45 * t + ph[4])
        ) + c.light_flicker * float(np.mean(np.sin(2 * np.pi * self._flicker_hz * t + self._flicker_phase)) * 2.0)
        gradient = c.side_light * np.sin(2 * np.pi * 0.04 * t + ph[5])
        drift = 1.0 + c.colour_drift * np.sin(2 * np.pi * 0.03 * t + ph[6:9])
        return float(level), float(gradient), drift.astype(np.float32)

    def _head_pose(self, t: float) -> np.ndarray:
        """2x3 affine of the face at ``t``: a small sway, a nod and a slight roll about the face centre."""
        c, ph = self.config, self._phases
        f = c.head_motion_hz
        dx = c.head_motion_px * (np.sin(2 * np.pi * f * t + ph[9]) + 0.4 * np.sin(2 * np.pi * 2.3 * f * t))
        dy = c.head_motion_px * (0.7 * np.sin(2 * np.pi * 0.8 * f * t + ph[10]))
        roll_deg = 1.5 * c.head_motion_px * np.sin(2 * np.pi * 0.6 * f * t + ph[11])
        centre = (c.width / 2.0, c.height * 0.52)
        affine = cv2.getRotationMatrix2D(centre, float(roll_deg), 1.0)
        affine[:, 2] += (dx, dy)
        return affine

    def skin_region(self, t: float) -> np.ndarray:
        """Where pulsing skin is at ``t`` (bool H x W): the ground truth for skin selection."""
        c = self.config
        moved = cv2.warpAffine(self._perfusion, self._head_pose(t), (c.width, c.height), flags=cv2.INTER_NEAREST)
        return moved > 0

    def frame(self, t: float) -> np.ndarray:
        """The image at ``t``: a pure function of (config, t)."""
        c = self.config
        size = (c.width, c.height)
        frame_rng = np.random.default_rng([c.seed, 0x0015E, int(round(t * 1e6)) & 0xFFFFFFFF])
        affine = self._head_pose(t)
        background = self._background
        if c.frame_jitter_px > 0.0:  # the whole view jumps with the crop box, not only the face
            jitter = np.eye(2, 3, dtype=np.float32)
            jitter[:, 2] = frame_rng.normal(0.0, c.frame_jitter_px, size=2)
            affine[:, 2] += jitter[:, 2]
            background = cv2.warpAffine(background, jitter, size, flags=cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_REFLECT)
        blue, green, red, alpha = cv2.split(cv2.warpAffine(self._face_bgra, affine, size, flags=cv2.INTER_LINEAR,
                                                           borderValue=0))
        perfusion = cv2.warpAffine(self._perfusion, affine, size, flags=cv2.INTER_LINEAR, borderValue=0)
        level, gradient, drift = self._illumination(t)
        if c.exposure_jitter > 0.0:
            level *= float(np.exp(frame_rng.normal(0.0, c.exposure_jitter)))
        # The same operations on the same values as the plain formulas (tests/support/sim_reference), done in
        # place, and the light, which varies only along x, computed for one row and broadcast. Per-pixel factors
        # (coverage, pulse) are repeated per channel with cv2.merge: numpy broadcasts an H x W x 1 array against
        # three channels a pixel at a time, many times slower than the same products over contiguous arrays.
        light = (level * (1.0 + gradient * self._x_rel[:1]))[..., None] * drift
        strength = perfusion * (c.pulse_amplitude * self.pulse(t))
        sig_b, sig_g, sig_r = self._signature_bgr
        pulse = cv2.merge([strength * sig_b, strength * sig_g, strength * sig_r])
        pulse += 1.0
        pulse *= cv2.merge([blue, green, red])
        image = background * (1.0 - cv2.merge([alpha, alpha, alpha]))
        image += pulse
        image *= light
        # Generator.normal(0, s) is 0 + s * (a standard normal draw): the same draws, scaled as it scales them.
        noisy = frame_rng.standard_normal(size=image.shape)
        noisy *= c.sensor_noise
        noisy += image
        np.rint(noisy, out=noisy)
        out = np.clip(noisy, 0, 255, out=noisy).astype(np.uint8)
        return _camera_output(out, c.source_scale, c.jpeg_quality)


def _camera_output(image: np.ndarray, source_scale: float, jpeg_quality: int | None) -> np.ndarray:
    """What the file holds: the view at the resolution the camera resolves, compressed, scaled back up."""
    h, w = image.shape[:2]
    if source_scale < 1.0:
        image = cv2.resize(image, (max(4, round(w * source_scale)), max(4, round(h * source_scale))),
                           interpolation=cv2.INTER_AREA)
    if jpeg_quality is not None:
        _, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        image = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if image.shape[:2] != (h, w):
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_LINEAR)
    return image


def render_clip(config: FaceViewConfig, fps: float, duration_s: float, start_s: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Frames (N x H x W x 3 uint8 BGR) and their timestamps (s) of a clip, for tests and benches."""
    if fps <= 0 or duration_s <= 0:
        raise ValueError(f"fps and duration_s must be positive, got fps={fps}, duration_s={duration_s}")
    view = FaceView(config)
    stamps = start_s + np.arange(int(round(fps * duration_s))) / fps
    frames = np.stack([view.frame(float(t)) for t in stamps]) if len(stamps) else np.zeros((0, config.height, config.width, 3), np.uint8)
    return frames, stamps


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma: float) -> np.ndarray:
    """Zero-mean, unit-std Gaussian-blurred noise: blotches and texture that stay put on the face."""
    field = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)
    return (field - field.mean()) / max(float(field.std()), 1e-6)


def _ellipse(shape: tuple[int, int], centre: tuple[float, float], axes: tuple[float, float]) -> np.ndarray:
    """Normalised radius ((x-cx)/ax)^2 + ((y-cy)/ay)^2 on the pixel grid: < 1 inside the ellipse."""
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float32)
    return ((xx - centre[0]) / axes[0]) ** 2 + ((yy - centre[1]) / axes[1]) ** 2


def _background(config: FaceViewConfig, rng: np.random.Generator) -> np.ndarray:
    """A blue-grey wall with a vertical gradient and some texture (never skin-coloured)."""
    h, w = config.height, config.width
    base_rgb = np.array([70.0, 92.0, 118.0]) * rng.uniform(0.8, 1.2)
    ramp = np.linspace(0.85, 1.15, h, dtype=np.float32)[:, None, None]
    texture = 1.0 + 0.05 * _smooth_noise(rng, (h, w), 4.0)[..., None]
    return (base_rgb[::-1].astype(np.float32) * ramp * texture).astype(np.float32)


def _face_layers(config: FaceViewConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The face at rest as premultiplied BGRA (alpha = face coverage) plus its perfusion map (pulse strength per pixel).

    Skin has a textured, shaded tone and a perfusion that is strongest on forehead and cheeks; hair,
    brows, eyes and background carry no pulse.
    """
    h, w = config.height, config.width
    shape = (h, w)
    cx, cy = w / 2.0, h * 0.52
    ax, ay = 0.36 * w * config.face_scale, 0.46 * h * config.face_scale
    r_face = _ellipse(shape, (cx, cy), (ax, ay))
    alpha = np.clip((1.0 - r_face) * 12.0, 0.0, 1.0)

    tone = (1.0 - config.skin_tone) * _LIGHT_SKIN_RGB + config.skin_tone * _DARK_SKIN_RGB
    tone = tone * rng.uniform(0.95, 1.05, size=3)
    shading = 0.72 + 0.28 * np.sqrt(np.clip(1.0 - r_face, 0.0, 1.0))
    texture = 1.0 + 0.05 * _smooth_noise(rng, shape, 3.0) + 0.02 * _smooth_noise(rng, shape, 0.7)
    rgb = tone[None, None, :] * (shading * texture)[..., None]

    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    skin = np.ones(shape, dtype=np.float32)

    def paint(mask: np.ndarray, colour_rgb: tuple[float, float, float], grain: float, pulses: bool = False) -> None:
        tex = 1.0 + grain * _smooth_noise(rng, shape, 1.0)
        rgb[mask] = np.array(colour_rgb)[None, :] * tex[mask][:, None]
        skin[mask] = 1.0 if pulses else 0.0

    hairline = cy - 0.55 * ay + 0.06 * ay * np.sin(xx / w * 9.0 + rng.uniform(0, 6.28))
    scalp = (_ellipse(shape, (cx, cy - 0.1 * ay), (ax * 1.08, ay * 1.02)) < 1.0) & (yy < cy - 0.35 * ay)
    paint(((r_face < 1.0) & (yy < hairline)) | scalp, (34.0, 28.0, 26.0), 0.25)
    alpha = np.maximum(alpha, np.where(skin == 0.0, 1.0, 0.0)).astype(np.float32)
    for side in (-1.0, 1.0):
        ex, ey = cx + side * 0.38 * ax, cy - 0.12 * ay
        brow = _ellipse(shape, (ex, ey - 0.16 * ay), (0.2 * ax, 0.035 * ay)) < 1.0
        paint(brow, (45.0, 35.0, 30.0), 0.2)
        paint(_ellipse(shape, (ex, ey), (0.17 * ax, 0.07 * ay)) < 1.0, (232.0, 230.0, 226.0), 0.03)
        paint(_ellipse(shape, (ex, ey), (0.06 * ax, 0.06 * ay)) < 1.0, (60.0, 80.0, 95.0), 0.1)
        paint(_ellipse(shape, (ex, ey), (0.025 * ax, 0.025 * ay)) < 1.0, (12.0, 12.0, 14.0), 0.05)
    paint(_ellipse(shape, (cx, cy + 0.52 * ay), (0.28 * ax, 0.06 * ay)) < 1.0, (150.0, 70.0, 75.0), 0.05, pulses=True)  # lips

    cheeks = np.exp(-(_ellipse(shape, (cx - 0.45 * ax, cy + 0.15 * ay), (0.3 * ax, 0.25 * ay))))
    cheeks += np.exp(-(_ellipse(shape, (cx + 0.45 * ax, cy + 0.15 * ay), (0.3 * ax, 0.25 * ay))))
    forehead = np.exp(-(_ellipse(shape, (cx, cy - 0.35 * ay), (0.6 * ax, 0.2 * ay))))
    perfusion = (0.6 + 0.5 * (cheeks + forehead)) * (1.0 + 0.25 * _smooth_noise(rng, shape, 5.0))
    perfusion = np.clip(perfusion, 0.2, None) * skin * (r_face < 1.0)
    perfusion = perfusion / max(float(perfusion[perfusion > 0].mean()), 1e-6) if np.any(perfusion > 0) else perfusion

    bgra = np.dstack([rgb[..., ::-1] * alpha[..., None], alpha]).astype(np.float32)  # premultiplied
    return bgra, perfusion.astype(np.float32)
