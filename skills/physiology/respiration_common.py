"""What both respiration methods share: the result type, preprocessing, flow parameters and input checks."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

Roi = tuple[int, int, int, int]


@dataclass(frozen=True)
class RespirationResult:
    """A respiration estimate for one window.

    ``rr_bpm`` is None when the method is not confident enough, and ``reason`` says why. ``arrhythmic`` is
    None when the rhythm could not be judged (``arrhythmia_reason`` says why); ``apnoea`` likewise.
    ``removed_spans_s`` are the large-motion spans (seconds from the first frame) left out of the estimate.
    """

    rr_bpm: float | None
    confidence: float
    reason: str | None
    arrhythmic: bool | None
    arrhythmia_reason: str | None
    apnoea: bool | None
    removed_spans_s: tuple[tuple[float, float], ...]
    method: str
    diagnostics: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The CLI's JSON object (every value JSON-serialisable)."""
        return {
            "rr_bpm": None if self.rr_bpm is None else round(self.rr_bpm, 2),
            "confidence": round(self.confidence, 3),
            "arrhythmic": self.arrhythmic,
            "apnoea": self.apnoea,
            "reason": self.reason,
            "arrhythmia_reason": self.arrhythmia_reason,
            "removed_spans_s": [[round(a, 2), round(b, 2)] for a, b in self.removed_spans_s],
            "method": self.method,
            "diagnostics": self.diagnostics,
        }


@dataclass(frozen=True)
class FarnebackParams:
    """cv2.calcOpticalFlowFarneback parameters (OpenCV's documented defaults for dense flow)."""

    pyr_scale: float = 0.5
    levels: int = 3
    winsize: int = 15
    iterations: int = 3
    poly_n: int = 5
    poly_sigma: float = 1.2

    def flow(self, prev: np.ndarray, cur: np.ndarray) -> np.ndarray:
        """Dense flow (H x W x 2, pixels) from ``prev`` to ``cur`` (grey uint8 images)."""
        return cv2.calcOpticalFlowFarneback(prev, cur, None, self.pyr_scale, self.levels, self.winsize,
                                            self.iterations, self.poly_n, self.poly_sigma, 0)


def prepare_gray(image: np.ndarray, *, width: int, roi: Roi | None = None) -> np.ndarray:
    """Crop to ``roi`` (x, y, w, h in image pixels), convert to grey and resize to ``width`` pixels wide.

    Algorithm 1's preprocessing; the analysis resolution bounds every later cost.
    """
    if not isinstance(image, np.ndarray) or image.ndim not in (2, 3) or image.size == 0:
        raise ValueError(f"expected an H x W (x 3) image array, got {getattr(image, 'shape', type(image))}")
    if roi is not None:
        x, y, w, h = roi
        if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > image.shape[1] or y + h > image.shape[0]:
            raise ValueError(f"roi {roi} (x, y, w, h) does not fit inside the {image.shape[1]}x{image.shape[0]} image")
        image = image[y:y + h, x:x + w]
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if image.dtype != np.uint8:
        image = np.clip(image, 0, 255).astype(np.uint8)
    h, w = image.shape
    if w != width:
        height = max(8, int(round(h * width / w)))
        image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    return image


@dataclass
class FrameChecks:
    """Counts what makes a window unusable (blank frames, a frozen camera, bad stamps) as frames arrive."""

    min_duration_s: float = 5.0
    frames: int = 0
    blank: int = 0
    pairs: int = 0
    identical_pairs: int = 0
    out_of_order: int = 0
    first_stamp: float | None = None
    last_stamp: float | None = None

    def accept(self, stamp: float, gray: np.ndarray, prev: np.ndarray | None) -> bool:
        """Record one frame; False when its stamp does not advance (the frame is then ignored)."""
        if not np.isfinite(stamp) or (self.last_stamp is not None and stamp <= self.last_stamp):
            self.out_of_order += 1
            return False
        self.frames += 1
        self.first_stamp = stamp if self.first_stamp is None else self.first_stamp
        self.last_stamp = stamp
        if float(cv2.meanStdDev(gray)[1][0, 0]) < 1.5:
            self.blank += 1
        if prev is not None and prev.shape == gray.shape:
            self.pairs += 1
            if cv2.norm(prev, gray, cv2.NORM_INF) <= 1:
                self.identical_pairs += 1
        return True

    @property
    def duration_s(self) -> float:
        """Seconds between the first and the last accepted frame."""
        if self.first_stamp is None or self.last_stamp is None:
            return 0.0
        return self.last_stamp - self.first_stamp

    def problem(self) -> str | None:
        """Why the window cannot give a rate, or None when it can be analysed."""
        if self.frames < 2:
            return f"need at least 2 frames with increasing stamps, got {self.frames}"
        if self.duration_s < self.min_duration_s:
            return f"window of {self.duration_s:.1f} s is shorter than the {self.min_duration_s:.0f} s minimum"
        if self.blank > 0.5 * self.frames:
            return f"{self.blank} of {self.frames} frames are black or blank (no texture to track)"
        if self.identical_pairs > 0.8 * max(self.pairs, 1):
            return (f"frozen camera: {self.identical_pairs} of {self.pairs} consecutive frame pairs are identical")
        return None
