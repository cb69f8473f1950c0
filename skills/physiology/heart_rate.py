"""Heart rate from face video (remote photoplethysmography): skin patches, POS/CHROM/GREEN, spectral peak.

Blood volume changes tint the skin by a few tenths of a percent each beat. The skill registers the frames
against head motion (phase correlation, then ECC), keeps each frame's skin pixels, leaves out frames with
an exposure jump and averages the skin of every cell of a grid. Each patch's colour trace is divided by
its own brightness frame by frame (exposure and shading drop out), turned into a pulse signal (POS by
default) and band-passed; the patches' signals are combined in the time domain (robustly standardised,
clipped, inverse-variance weighted), where the pulse adds coherently and the noise does not. The peak of the combined
signal's Welch spectrum, with sub-bin precision, is the rate. Combining many small patches rather than one
skin mean is what pyVHR recommends; averaging their signals beats averaging their spectra when each patch
alone is noise-dominated (compression, distant faces).

A wrong rate costs a point in the DARPA scoring and a missing one costs nothing, so the confidence has to
mean something. It scores three pieces of evidence:

* ``snr_excess``: the peak's SNR (de Haan's: power at the peak and its harmonic over the rest of the band)
  in standard deviations above what white noise reaches through the very same analysis, so one threshold
  holds for every clip length and frame rate;
* ``agreement``: the share of the two skin halves (left, right) whose own combined signal peaks at the
  same rate; noise that is independent between regions puts their peaks elsewhere;
* ``stability``: the share of disjoint stretches of the clip whose own peak agrees; an artefact rarely
  holds one frequency through independent stretches while a heart does.

Their weighted sum goes through a logistic calibrated on rendered clips with and without a pulse, with
and without real-footage nuisances. Below ``min_confidence`` no rate is returned and the reason names
the evidence that fell shortest.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import cv2
import numpy as np
from scipy import interpolate, ndimage

from hardware.frames import CameraFrame
from skills.outcome import SkillOutcome
from skills.physiology.rppg_methods import METHODS
from skills.physiology.rppg_spectrum import bandpass, null_snr_db, peak_hz, snr_db, window_spectra

#: Plausible heart rates, 42-210 BPM (the issue's band).
BAND_HZ = (0.7, 3.5)
#: A frame this many times brighter or darker than the running median of its neighbours is unusable: the
#: camera's response is far from linear there (clipping, black level), so no colour ratio survives.
MAX_EXPOSURE_JUMP = 2.0
_SQUARE_3 = np.ones((3, 3), np.uint8)  # the skin mask's opening and erosion element


@dataclass(frozen=True)
class HeartRateConfig:
    """Tuning of the estimator; defaults follow the literature and a rendered calibration set.

    ``working_px`` bounds the longer image side the frames are shrunk to (area averaging keeps the pulse
    and makes long clips cheap); ``patch_px`` is the patch side at that size (None: 1/12 of the shorter
    side). ``subwindow_s`` is the Welch window, ``segment_s`` the shortest disjoint stretch the stability
    check uses (at most ``max_segments``), ``tolerance_bpm`` how close a region's or a stretch's rate must
    be to agree.

    The confidence is a logistic of an evidence score: the peak's SNR in standard deviations above what
    white noise reaches through the same analysis, plus ``agreement_weight`` times the agreement and
    ``stability_weight`` times the stability (each in [0, 1]); it is 0.5 at ``evidence_mid`` and
    ``min_confidence`` gates the report. The weights and ``evidence_mid`` were set on 120 rendered clips
    (bench seeds 2000, 2001, 3000 and 6000; the tests and the default bench seeds 1000/1001 are held out),
    a quarter of them pulse-free and half with real-footage nuisances (crop jitter, exposure hunting, low
    resolution, strong compression): ``evidence_mid`` is 0.5 above the highest-scoring pulse-free or wrong
    clip, and the weights report the most right rates at that margin. Agreement weighs little because
    what fools the halves (lighting, exposure, compression) is common to both; stability across disjoint
    stretches is what separates a heart from an artefact. Nothing is fitted to the real clips.
    """

    method: str = "pos"
    band_hz: tuple[float, float] = BAND_HZ
    min_duration_s: float = 8.0
    min_fps: float = 8.0
    working_px: int = 96
    patch_px: int | None = None
    min_skin_fraction: float = 0.6
    min_patches: int = 4
    motion_compensation: bool = True
    subwindow_s: float = 10.0
    segment_s: float = 5.0
    max_segments: int = 4
    tolerance_bpm: float = 6.0
    agreement_weight: float = 0.5
    stability_weight: float = 3.0
    evidence_mid: float = 5.2
    evidence_scale: float = 0.5
    min_confidence: float = 0.5

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown rPPG method {self.method!r}; choose one of {sorted(METHODS)}")
        lo, hi = self.band_hz
        if not 0.0 < lo < hi:
            raise ValueError(f"band_hz must be increasing and positive, got {self.band_hz}")
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ValueError(f"min_confidence must be in [0, 1], got {self.min_confidence}")


@dataclass(frozen=True)
class HeartRateEstimate:
    """A heart rate (None when not confident enough), its confidence in [0, 1], why, and the evidence."""

    bpm: float | None
    confidence: float
    reason: str
    method: str
    diagnostics: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, list[float]] = field(default_factory=dict)  # the pulse and its spectrum, to look at


# --------------------------------------------------------------------------------------------- skin


def skin_mask(image_bgr: np.ndarray, gain: float = 1.0) -> np.ndarray:
    """Pixels that look like skin of any tone: the YCrCb box of Chai & Ngan, minus saturated pixels.

    Chrominance, not brightness, separates skin from hair, eyes, lips and most backgrounds, and it holds
    from light to dark skin; a saturated pixel cannot follow a 0.3 % pulse, so it goes (dark pixels stay:
    averaged over many pixels their quantisation dithers out, and the confidence judges what is left).
    YCrCb chrominance still scales with exposure, so the box is applied to the image times ``gain`` (the
    caller's exposure correction): otherwise a camera hunting for exposure makes skin blink in and out.
    """
    exposed = image_bgr if gain == 1.0 else cv2.convertScaleAbs(image_bgr, alpha=gain)
    ycrcb = cv2.cvtColor(exposed, cv2.COLOR_BGR2YCrCb)
    # The same tests as per-channel comparisons, as OpenCV range checks (0 or 255): 133 <= Cr <= 173 and
    # 77 <= Cb <= 127; the brightest channel under 250 (every channel <= 249) and over 4 (not all <= 4).
    chroma = cv2.inRange(ycrcb, (0, 133, 77), (255, 173, 127))
    unclipped = cv2.bitwise_and(cv2.inRange(image_bgr, (0, 0, 0), (249, 249, 249)),
                                cv2.bitwise_not(cv2.inRange(image_bgr, (0, 0, 0), (4, 4, 4))))
    mask = cv2.bitwise_and(chroma, unclipped)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _SQUARE_3)  # min and max filters: 255 opens as 1 does
    return cv2.erode(mask, _SQUARE_3) > 0  # edges mix skin with what moves past


@dataclass(frozen=True)
class PatchTraces:
    """Mean RGB of the skin in every patch of a grid in every frame, and where each patch is."""

    rgb: np.ndarray  # (patches, frames, 3), RGB order
    centres: np.ndarray  # (patches, 2) x, y in working pixels
    skin_fraction: float  # mean share of the view that is skin


def _working_frames(images: Iterable[np.ndarray], roi: tuple[int, int, int, int] | None, working_px: int
                    ) -> np.ndarray:
    """Crop to the ROI and shrink by area averaging, validating each image on the way."""
    out: list[np.ndarray] = []
    first_shape: tuple[int, ...] | None = None
    size = (0, 0)
    for k, image in enumerate(images):
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"frame {k} must be H x W x 3 uint8 BGR, got shape {image.shape} dtype {image.dtype}")
        if first_shape is None:
            first_shape = image.shape
        elif image.shape != first_shape:
            raise ValueError(f"frame {k} is {image.shape[1]} x {image.shape[0]}, frame 0 was "
                             f"{first_shape[1]} x {first_shape[0]}")
        if roi is not None:
            x, y, w, h = roi
            if w < 4 or h < 4:
                raise ValueError(f"roi {roi} is under 4 x 4 pixels: too few to average skin colour over")
            if x < 0 or y < 0 or x + w > image.shape[1] or y + h > image.shape[0]:
                raise ValueError(f"roi {roi} does not fit the {image.shape[1]} x {image.shape[0]} frames")
            image = image[y : y + h, x : x + w]
        if not out:
            scale = min(1.0, working_px / max(image.shape[:2]))
            size = (max(4, int(round(image.shape[1] * scale))), max(4, int(round(image.shape[0] * scale))))
        same = size == (image.shape[1], image.shape[0])
        out.append(image.copy() if same else cv2.resize(image, size, interpolation=cv2.INTER_AREA))
    if not out:
        return np.zeros((0, 4, 4, 3), np.uint8)
    return np.stack(out)


def _register(frames: np.ndarray) -> np.ndarray:
    """Undo head sway and roll against the middle frame, in place: phase correlation, then ECC.

    A pulse of 0.3 % is tiny next to the intensity change when an edge moves across a patch, so patches
    must stay on the same skin. Phase correlation finds the translation even for large jumps (a tracker's
    crop box); ECC (Evangelidis & Psarakis 2008) refines it to a rigid motion and, maximising a normalised
    correlation, ignores the exposure changes between frames. A frame that neither method can place keeps
    its phase-correlation shift, or none when that peak is weak.
    """
    grey = [cv2.GaussianBlur(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY).astype(np.float32), (0, 0), 1.0) for f in frames]
    ref = grey[len(grey) // 2]
    h, w = ref.shape
    window = cv2.createHanningWindow((w, h), cv2.CV_32F)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 1e-4)
    for k, g in enumerate(grey):
        (dx, dy), response = cv2.phaseCorrelate(ref, g, window)
        warp = np.eye(2, 3, dtype=np.float32)
        if response > 0.05 and abs(dx) < w / 4 and abs(dy) < h / 4:
            warp[:, 2] = (dx, dy)
        try:
            _, refined = cv2.findTransformECC(ref, g, warp.copy(), cv2.MOTION_EUCLIDEAN, criteria, None, 1)
            if np.all(np.isfinite(refined)) and np.abs(refined[:, 2] - warp[:, 2]).max() < w / 8:
                warp = refined
        except cv2.error:  # ECC did not converge (flat or too different picture): keep the translation
            pass
        if np.abs(warp - np.eye(2, 3)).max() > 1e-3:
            frames[k] = cv2.warpAffine(frames[k], warp, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                       borderMode=cv2.BORDER_REPLICATE)
    return frames


def _fill_gaps(values: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per-patch traces from sums and pixel counts; frames where a patch had no skin are interpolated."""
    out = np.empty_like(values)
    t = np.arange(values.shape[1])
    for p in range(values.shape[0]):
        ok = counts[p] > 0
        mean = values[p, ok] / counts[p, ok][:, None]
        out[p] = np.stack([np.interp(t, t[ok], mean[:, c]) for c in range(3)], axis=1)
    return out


def patch_traces(frames: np.ndarray, *, patch_px: int, min_skin_fraction: float) -> PatchTraces:
    """Average each frame's own skin pixels in every cell of a grid (frames already registered).

    The skin mask is recomputed per frame (at the clip's median exposure), so hair, brows or an eye
    drifting through a patch are left out of it instead of adding their much larger intensity change to
    the trace. A frame exposed more than ``MAX_EXPOSURE_JUMP`` times brighter or darker than its
    neighbours (a flash, an exposure step) is left out and bridged. A cell counts as a patch when it is
    mostly skin on average and holds some skin in nearly every remaining frame.
    """
    n, h, w, _ = frames.shape
    rows, cols = h // patch_px, w // patch_px
    if rows == 0 or cols == 0 or n == 0:
        return PatchTraces(np.zeros((0, n, 3)), np.zeros((0, 2)), 0.0)
    hh, ww = rows * patch_px, cols * patch_px
    level = np.maximum(frames.reshape(n, -1).mean(axis=1), 1e-3)
    gains = ndimage.median_filter(level, size=31, mode="nearest") / level
    usable = np.abs(np.log(gains)) < np.log(MAX_EXPOSURE_JUMP)
    masks = np.zeros((n, hh, ww), dtype=bool)  # an unusable frame has no skin: its sums and counts are 0
    for k in np.flatnonzero(usable):
        masks[k] = skin_mask(frames[k], float(gains[k]))[:hh, :ww]
    # Whole-clip integer sums: a patch holds at most 256 x 256 pixels of at most 255, so every sum is exact
    # (as the float32 sums per frame were) and the values are the same, for far fewer numpy calls.
    # Rows of a patch first (contiguous runs), then its columns: integers, so the order changes no sum.
    skin = frames[:, :hh, :ww] * masks[..., None]
    by_row = skin.reshape(n, rows, patch_px, ww * 3).sum(axis=2, dtype=np.int64)
    sums = by_row.reshape(n, rows, cols, patch_px, 3).sum(axis=3).astype(float)
    counts = masks.reshape(n, rows, patch_px, ww).sum(axis=2, dtype=np.int64).reshape(n, rows, cols, patch_px).sum(
        axis=3).astype(float)
    if usable.sum() < 2:
        return PatchTraces(np.zeros((0, n, 3)), np.zeros((0, 2)), 0.0)
    skin_fraction = float(counts[usable].sum(axis=(1, 2)).mean() / (h * w))
    present = counts[usable]
    keep = (present.mean(axis=0) >= min_skin_fraction * patch_px**2) & ((present > 0).mean(axis=0) >= 0.95)
    ri, ci = np.nonzero(keep)
    rgb = _fill_gaps(sums[:, keep].transpose(1, 0, 2), counts[:, keep].T)[..., ::-1]
    centres = np.stack([(ci + 0.5) * patch_px, (ri + 0.5) * patch_px], axis=1).astype(float)
    return PatchTraces(rgb=rgb, centres=centres, skin_fraction=skin_fraction)


def _uniform(rgb: np.ndarray, stamps: np.ndarray) -> tuple[np.ndarray, float]:
    """Resample traces onto a uniform clock at the frames' median rate (camera timestamps jitter)."""
    fs = 1.0 / float(np.median(np.diff(stamps)))
    grid = stamps[0] + np.arange(int(np.floor((stamps[-1] - stamps[0]) * fs)) + 1) / fs
    return interpolate.interp1d(stamps, rgb, axis=1, assume_sorted=True)(grid), fs


def combine_pulses(pulses: np.ndarray, clip_sigma: float = 4.0) -> np.ndarray:
    """One pulse signal from many patches' pulse signals (patches, samples), combined in the time domain.

    The pulse reaches all facial skin nearly in phase and with the same sign, while noise (sensor,
    compression, texture shifting under a patch) is largely independent between patches, so averaging the
    signals adds the pulse coherently and the noise only in quadrature; averaging spectra instead keeps
    each patch's noise floor. Each patch is standardised by a robust scale and spikes beyond
    ``clip_sigma`` (a badly exposed or misregistered frame) are clipped; the patches are then averaged with
    inverse-variance weights (the standardised signal weighted by 1 / scale), the optimal linear
    combination when the noise dominates each patch and is independent between them.
    """
    centred = pulses - np.median(pulses, axis=1, keepdims=True)
    scale = np.maximum(1.4826 * np.median(np.abs(centred), axis=1, keepdims=True), 1e-12)
    z = np.clip(centred / scale, -clip_sigma, clip_sigma)
    weight = (1.0 / scale) / (1.0 / scale).sum()
    return (weight * z).sum(axis=0)


def _spatial_groups(centres: np.ndarray) -> list[np.ndarray]:
    """Patches split into left and right halves about their median position (independent skin areas)."""
    right = centres[:, 0] >= np.median(centres[:, 0])
    return [np.nonzero(g)[0] for g in (right, ~right) if g.sum() >= 2]


def _segment_rates(signal_: np.ndarray, fs: float, band: tuple[float, float], count: int) -> list[float]:
    """Rate (BPM) of the spectral peak in each of ``count`` disjoint consecutive stretches of a signal.

    Disjoint, so that each stretch is independent evidence: a heart keeps (nearly) its rate from one
    stretch to the next, while the highest noise peak lands somewhere new each time.
    """
    length = len(signal_) // count
    out = []
    for k in range(count):
        chunk = signal_[k * length : (k + 1) * length][None]
        spectrum = window_spectra(chunk, fs, band, window_s=length / fs, step_s=length / fs)
        out.append(60.0 * peak_hz(spectrum.freqs, spectrum.power[0, 0]))
    return out


# --------------------------------------------------------------------------------------- estimator


def too_little_data(stamps: Sequence[float], config: HeartRateConfig = HeartRateConfig()) -> str:
    """Why frames taken at ``stamps`` (increasing seconds) are too little to measure a pulse from, or ''.

    Too few frames, too short a clip, too low a frame rate: a property of the clip's length, not of what it
    shows. The skill returns no rate with this reason; ``triage heart-rate`` refuses such a file (exit 2).
    """
    t = np.asarray(stamps, dtype=float)
    if len(t) < 2:
        return f"too few frames ({len(t)}) for a heart rate"
    duration = float(t[-1] - t[0])
    if duration < config.min_duration_s:
        return f"clip too short: {duration:.1f} s, need {config.min_duration_s:.0f} s"
    fps = 1.0 / float(np.median(np.diff(t)))
    if fps < config.min_fps:
        return f"frame rate too low: {fps:.1f} fps, need {config.min_fps:.0f}"
    return ""


def estimate_heart_rate(images: Iterable[np.ndarray], stamps: Sequence[float], *,
                        roi: tuple[int, int, int, int] | None = None,
                        config: HeartRateConfig = HeartRateConfig()) -> HeartRateEstimate:
    """Heart rate of the face (or skin) filmed in ``images`` (BGR uint8) taken at ``stamps`` (seconds).

    ``images`` may be a generator (it is consumed once, before ``stamps`` is read). Raises ValueError
    for malformed input (wrong image type, sizes that change, a ROI outside the frame, stamps that do not
    match the frames or go backwards); returns ``bpm=None`` with the reason when the input is well-formed
    but holds no measurable pulse (too short, no skin, a frozen picture, low confidence).
    """
    method = config.method
    frames = _working_frames(images, roi, config.working_px)
    t = np.asarray(stamps, dtype=float)
    if t.ndim != 1 or len(t) != len(frames):
        raise ValueError(f"got {len(frames)} frames but {t.size} timestamps")

    def silent(reason: str, confidence: float = 0.0, **diag: Any) -> HeartRateEstimate:
        return HeartRateEstimate(None, confidence, reason, method, {"method": method, **diag})

    if len(t) >= 2 and np.any(np.diff(t) <= 0):
        raise ValueError("frame timestamps must be strictly increasing")
    short = too_little_data(t, config)
    if short:
        return silent(short, **({"duration_s": float(t[-1] - t[0])} if len(t) >= 2 else {}))
    duration = float(t[-1] - t[0])
    sample = frames[:: max(1, len(frames) // 60)].astype(np.int16)
    if int(np.abs(sample - sample[0]).max()) <= 1:
        return silent("the picture does not change (frozen or uniform video): no pulse to see")

    if config.motion_compensation:
        frames = _register(frames)
    patch_px = config.patch_px or max(3, min(frames.shape[1:3]) // 12)
    traces = patch_traces(frames, patch_px=patch_px, min_skin_fraction=config.min_skin_fraction)
    if len(traces.rgb) < config.min_patches:
        return silent(f"no skin found: {len(traces.rgb)} skin patches (skin {100 * traces.skin_fraction:.0f} % "
                      "of view)", skin_fraction=traces.skin_fraction, patches=int(len(traces.rgb)))
    rgb, fs = _uniform(traces.rgb, t)
    rgb = rgb / np.maximum(rgb.mean(axis=2, keepdims=True), 1e-9)  # per-frame exposure and shading drop out

    band = (config.band_hz[0], min(config.band_hz[1], 0.45 * fs))
    pulses = bandpass(METHODS[method](rgb, fs), fs, band)
    groups = _spatial_groups(traces.centres)
    signals = np.stack([combine_pulses(pulses)] + [combine_pulses(pulses[g]) for g in groups])
    window_s = min(config.subwindow_s, max(config.min_duration_s * 0.75, duration / 2.0))
    spectra = window_spectra(signals, fs, band, window_s=window_s, step_s=1.0)
    welch = spectra.power.mean(axis=1)
    hw = spectra.half_width_hz
    bpm = 60.0 * peak_hz(spectra.freqs, welch[0])
    snr = snr_db(spectra.freqs, welch[0], bpm / 60.0, hw)
    null_mean, null_std = null_snr_db(signals.shape[1], round(fs, 3), band, window_s, 1.0)
    excess = (snr - null_mean) / max(null_std, 1e-6)

    group_bpm = [60.0 * peak_hz(spectra.freqs, w) for w in welch[1:]]
    agreement = float(np.mean([abs(b - bpm) <= config.tolerance_bpm for b in group_bpm])) if group_bpm else 0.0
    count = int(np.clip(duration // config.segment_s, 2, config.max_segments))
    segment_bpm = _segment_rates(signals[0], fs, band, count)
    stability = float(np.mean([abs(b - bpm) <= config.tolerance_bpm for b in segment_bpm]))

    evidence = excess + config.agreement_weight * agreement + config.stability_weight * stability
    confidence = float(1.0 / (1.0 + np.exp(-(evidence - config.evidence_mid) / config.evidence_scale)))
    diagnostics = {
        "method": method, "fps": round(fs, 3), "duration_s": round(duration, 2), "patches": int(len(traces.rgb)),
        "patch_px": patch_px, "skin_fraction": round(traces.skin_fraction, 3), "bpm_estimate": round(bpm, 2),
        "snr_db": round(snr, 2), "snr_excess": round(excess, 2), "agreement": round(agreement, 3),
        "stability": round(stability, 3), "evidence": round(evidence, 2), "window_s": round(window_s, 2),
        "group_bpm": [round(b, 1) for b in group_bpm], "segment_bpm": [round(b, 1) for b in segment_bpm],
    }
    stride = max(1, signals.shape[1] // 600)  # a few hundred samples: enough to see the beats
    series = {"pulse_t_s": [round(float(v), 3) for v in np.arange(0, signals.shape[1], stride) / fs],
              "pulse": [round(float(v), 5) for v in signals[0, ::stride]],
              "spectrum_bpm": [round(60.0 * float(v), 2) for v in spectra.freqs],
              "spectrum_power": [float(f"{v:.5g}") for v in welch[0]]}
    if confidence < config.min_confidence:
        shortfalls = {  # how far each piece of evidence is from its best, in evidence units
            f"spectral peak barely above noise (SNR {snr:.1f} dB, {excess:.1f} sd above chance)":
                max(0.0, config.evidence_mid - excess),
            f"skin regions disagree ({100 * agreement:.0f} % agree)": config.agreement_weight * (1 - agreement),
            f"rate unstable over time ({100 * stability:.0f} % of the clip agrees)":
                config.stability_weight * (1 - stability),
        }
        why = max(shortfalls, key=shortfalls.__getitem__)
        return HeartRateEstimate(None, confidence, f"low confidence {confidence:.2f}: {why}", method, diagnostics,
                                 series)
    return HeartRateEstimate(round(bpm, 1), confidence, "ok", method, diagnostics, series)


def frames_of_one_view(frames: Sequence[CameraFrame]) -> tuple[list[CameraFrame], int]:
    """The window's frames of its most common image size, and how many others were left out.

    A window may begin before the camera settles on the face (the gimbal still turning, a zoom not yet applied):
    those frames show another view at another size, and the face's colour cannot be followed across them.
    """
    sizes = Counter(np.shape(f.image)[:2] for f in frames)
    if len(sizes) <= 1:
        return list(frames), 0
    size = sizes.most_common(1)[0][0]
    kept = [f for f in frames if np.shape(f.image)[:2] == size]
    return kept, len(frames) - len(kept)


class HeartRateSkill:
    """The face window's skill: heart rate (``hr``) from the frames the mission collected of the face."""

    window = "face"

    def __init__(self, config: HeartRateConfig = HeartRateConfig(), roi: tuple[int, int, int, int] | None = None
                 ) -> None:
        self.config = config
        self.roi = roi

    def analyse(self, frames: Sequence[CameraFrame]) -> SkillOutcome:
        """Estimate ``hr`` from the window; leave it out with the reason when not confident or malformed."""
        frames, other_view = frames_of_one_view(frames)
        try:
            est = estimate_heart_rate([f.image for f in frames], [f.stamp for f in frames], roi=self.roi,
                                      config=self.config)
        except ValueError as exc:
            return SkillOutcome(fields={}, confidence=0.0, reasons={"hr": f"bad face frames: {exc}"},
                                diagnostics={"method": self.config.method})
        if other_view:
            est.diagnostics["frames_of_another_view"] = other_view
        if est.bpm is None:
            return SkillOutcome(fields={}, confidence=est.confidence, reasons={"hr": est.reason},
                                diagnostics=est.diagnostics, signals=est.signals)
        return SkillOutcome(fields={"hr": est.bpm}, confidence=est.confidence, diagnostics=est.diagnostics,
                            signals=est.signals)
