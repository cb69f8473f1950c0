"""Hard imaging for the ``hardstill`` dev family: a camera model between the scene's radiance and the frames.

Written from imaging physics, not from any frozen generator. A still chest is filmed through:

* a sensor: photo-electrons (shot noise, Poisson ~ Gaussian with variance = mean), read noise, a 10-bit ADC and
  a gain capped at the camera's maximum, so a dark scene stays dark and its noise and quantisation are
  amplified with it (noise >> texture);
* defocus (a Gaussian point spread) applied to the radiance before the sensor;
* mains flicker: the lamp's light pulses at twice the mains frequency (100 or 120 Hz); a rolling shutter reads
  the rows at successive times, so the pulse is a band pattern whose phase, sampled at the frame rate (with
  the camera clock's small drift), aliases to a slow roll up or down the frame;
* compression: a JPEG at low quality with 4:2:0 chroma subsampling, or a codec-like scheme (a key frame every
  GOP, and between them each 16 x 16 block is either skipped, i.e. copied from the previous decoded frame,
  when it changed by less than the codec's threshold, or re-coded at low quality).

``ideal_observer_snr`` says whether the breath is measurable at all: the matched-filter SNR of the difference
between full inhalation and exhalation against the sensor noise, integrated over the eye's ~0.1 s; below the
Rose criterion (5) no observer can see the chest move.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

ROSE_SNR = 5.0  # Rose (1948): an object is reliably seen when its SNR is about 5
EYE_INTEGRATION_S = 0.1  # the eye's temporal integration
ADC_LEVELS = 1023.0  # a 10-bit converter


@dataclass(frozen=True)
class Camera:
    """One camera's imaging chain (see the module docstring); ``exposure`` 1 is a well-lit scene."""

    exposure: float  # collected light relative to a well-lit scene
    full_well: float  # electrons at DN 255 of a well-lit scene
    read_noise: float  # electrons rms
    max_gain: float  # the auto-gain's ceiling
    blur_px: float  # defocus point-spread sigma (output px), 0 for none
    flicker: float  # peak relative modulation of the light, 0 for none
    mains_hz: float  # the light's pulse rate (twice the mains frequency)
    readout_s: float  # rolling-shutter top-to-bottom read time
    clock_drift: float  # relative error of the camera's frame clock
    flicker_phase: float
    jpeg: int  # quality of every coded picture
    gop: int  # frames between key frames; 0: every frame an independent JPEG
    skip_dn: float  # mean absolute change below which a codec block is copied

    @property
    def gain(self) -> float:
        """The output gain: what brings a dark scene back to a well-lit level, up to the ceiling."""
        return min(1.0 / self.exposure, self.max_gain)

    def noise_dn(self, radiance: np.ndarray) -> np.ndarray:
        """Noise rms in output DN at the scene radiance ``radiance`` (DN of a well-lit scene)."""
        electrons = np.maximum(radiance, 0.0) * self.exposure * self.full_well / 255.0
        return np.sqrt(electrons + self.read_noise ** 2) * 255.0 / self.full_well * self.gain

    def defocus(self, radiance: np.ndarray) -> np.ndarray:
        """The lens' point spread (a Gaussian of ``blur_px``)."""
        return cv2.GaussianBlur(radiance, (0, 0), self.blur_px) if self.blur_px > 0.0 else radiance

    def optics(self, radiance: np.ndarray, t: float, fps: float) -> np.ndarray:
        """The radiance reaching the sensor: defocused and lit by the flickering lamp (rolling shutter)."""
        radiance = self.defocus(radiance)
        if self.flicker > 0.0:
            h = radiance.shape[0]
            n = round(t * fps - 0.15)  # the frame's index: its exposure starts on the camera's own clock
            row_t = n * (1.0 + self.clock_drift) / fps + np.arange(h) / h * self.readout_s
            light = 1.0 + self.flicker * np.sin(2 * np.pi * self.mains_hz * row_t + self.flicker_phase)
            radiance = radiance * light.astype(np.float32)[:, None, None]
        return radiance

    def sense(self, radiance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Electrons with shot and read noise, a 10-bit ADC, the gain: an 8-bit frame."""
        electrons = np.maximum(radiance, 0.0) * np.float32(self.exposure * self.full_well / 255.0)
        noisy = electrons + np.sqrt(electrons) * rng.standard_normal(electrons.shape, np.float32) \
            + np.float32(self.read_noise) * rng.standard_normal(electrons.shape, np.float32)
        raw = np.clip(np.round(noisy * np.float32(ADC_LEVELS / self.full_well)), 0, ADC_LEVELS)
        return np.clip(raw * np.float32(255.0 / ADC_LEVELS * self.gain), 0, 255).astype(np.uint8)

    def code(self, img: np.ndarray) -> np.ndarray:
        """One picture JPEG-coded at the camera's quality with 4:2:0 chroma."""
        ok, buf = cv2.imencode(".jpg", img, [int(cv2.IMWRITE_JPEG_QUALITY), self.jpeg,
                                             int(cv2.IMWRITE_JPEG_SAMPLING_FACTOR),
                                             int(cv2.IMWRITE_JPEG_SAMPLING_FACTOR_420)])
        return cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else img

    def inter(self, img: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """An inter frame: blocks that changed less than ``skip_dn`` from the reference are copied from it."""
        coded = self.code(img)
        h, w = img.shape[:2]
        bh, bw = -(-h // 16), -(-w // 16)
        pad = ((0, bh * 16 - h), (0, bw * 16 - w), (0, 0))
        change = np.abs(np.pad(img, pad, mode="edge").astype(np.int16) - np.pad(ref, pad, mode="edge"))
        per_block = change.reshape(bh, 16, bw, 16, 3).mean(axis=(1, 3, 4))
        skip = np.repeat(np.repeat(per_block < self.skip_dn, 16, axis=0), 16, axis=1)[:h, :w]
        return np.where(skip[..., None], ref, coded)


def draw_camera(rng: np.random.Generator, fps: float, conditions: set[str]) -> Camera:
    """A camera with the hard ``conditions`` ("dark", "blur", "flicker", "codec", "jpeg") and mild settings
    for the rest."""
    dark = "dark" in conditions
    exposure = float(np.exp(rng.uniform(np.log(0.015), np.log(0.25)))) if dark else 1.0
    codec = "codec" in conditions
    return Camera(exposure=exposure, full_well=float(rng.uniform(6000.0, 15000.0)),
                  read_noise=float(rng.uniform(2.0, 8.0)), max_gain=float(rng.uniform(4.0, 24.0)),
                  blur_px=float(rng.uniform(0.8, 3.0)) if "blur" in conditions else 0.0,
                  flicker=float(rng.uniform(0.03, 0.15)) if "flicker" in conditions else 0.0,
                  mains_hz=float(rng.choice([100.0, 120.0])), readout_s=float(rng.uniform(0.3, 0.9)) / fps,
                  clock_drift=float(rng.uniform(-2e-3, 2e-3)), flicker_phase=float(rng.uniform(0, 2 * np.pi)),
                  jpeg=int(rng.integers(10, 31)) if codec or "jpeg" in conditions else int(rng.integers(40, 80)),
                  gop=int(round(float(rng.uniform(1.0, 4.0)) * fps)) if codec else 0,
                  skip_dn=float(rng.uniform(1.5, 5.0)))


def ideal_observer_snr(camera: Camera, exhaled: np.ndarray, inhaled: np.ndarray, fps: float) -> float:
    """The matched-filter SNR of full inhalation against exhalation (noise-free radiance, H x W x 3) over the
    eye's integration time: sqrt(sum((difference / noise)^2) x frames integrated)."""
    a = camera.defocus(exhaled) * np.float32(camera.exposure * camera.gain)  # the lamp at its mean: the
    b = camera.defocus(inhaled) * np.float32(camera.exposure * camera.gain)  # flicker's bands are no breath
    sigma = camera.noise_dn(0.5 * (exhaled + inhaled))
    frames = max(1.0, fps * EYE_INTEGRATION_S)
    return float(np.sqrt(np.sum(((b - a) / sigma) ** 2) * frames))
