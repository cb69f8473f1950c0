"""Separating large body motion from breathing with a Laplacian pyramid (thesis 2.3, "motion at varying scale").

A coarse Laplacian level (level 3 of a 160 px frame is 20 px wide: roughly "the whole chest") barely moves
while the casualty only breathes and responds strongly when the torso rocks, shifts or the camera jumps.
Flow on that level gives one large-motion score per frame pair; frames whose score stands out are dropped,
with a guard on both sides, from the fine-level signal before the spectral estimate.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class MotionSeparationParams:
    """How large motion is detected.

    ``level``: the Laplacian level whose flow measures large motion. A frame pair is "large motion" when
    its score (``percentile`` of the coarse flow speed, in analysis-image widths per second) exceeds both
    ``floor_widths_per_s`` and ``relative`` x the ``baseline_percentile``-th score so far (a low percentile,
    so that motion filling most of the window does not raise its own threshold). ``guard_s`` is dropped on
    either side of a large-motion frame (the motion ramps up and settles around what crosses the threshold).
    Decisions wait for ``min_history`` scored pairs.
    """

    level: int = 3
    percentile: float = 75.0
    floor_widths_per_s: float = 0.06
    relative: float = 4.0
    baseline_percentile: float = 25.0
    guard_s: float = 0.6
    min_history: int = 10


def laplacian_band(gray: np.ndarray, level: int) -> np.ndarray:
    """Laplacian pyramid level ``level`` of a grey image as uint8 (offset 128), ready for Farneback flow."""
    if level < 0:
        raise ValueError(f"laplacian level must be >= 0, got {level}")
    g = gray
    for _ in range(level):
        g = cv2.pyrDown(g)
    g = g.astype(np.float32)
    low = cv2.pyrUp(cv2.pyrDown(g), dstsize=(g.shape[1], g.shape[0]))
    return cv2.addWeighted(g, 2.0, low, -2.0, 128.0, dtype=cv2.CV_8U)  # 2 (g - low) + 128, saturated


class LargeMotionDetector:
    """Scores each frame pair on the coarse Laplacian level and decides, as frames arrive, what is large."""

    def __init__(self, params: MotionSeparationParams, width_px: int) -> None:
        self.params = params
        self.width_px = width_px
        self._prev: np.ndarray | None = None
        self.scores: list[float] = []  # kept sorted: the threshold is a percentile of them

    def reset(self, gray: np.ndarray) -> None:
        """Start again from ``gray`` (after a gap in the stream), without scoring."""
        self._prev = laplacian_band(gray, self.params.level)

    def score(self, gray: np.ndarray, dt: float) -> float | None:
        """Large-motion score of the pair (previous frame, ``gray``) in image widths per second."""
        band = laplacian_band(gray, self.params.level)
        prev, self._prev = self._prev, band
        if prev is None:
            return None
        small = min(band.shape)
        flow = cv2.calcOpticalFlowFarneback(prev, band, None, 0.5, 1, max(3, min(7, small // 2 * 2 - 1)),
                                            3, 5, 1.1, 0)
        speed = np.hypot(flow[..., 0], flow[..., 1]) * (2 ** self.params.level) / max(dt, 1e-6)
        flat = speed.ravel()
        k = int(round(self.params.percentile / 100.0 * (flat.size - 1)))
        value = float(np.partition(flat, k)[k]) / self.width_px
        bisect.insort(self.scores, value)
        return value

    def threshold(self) -> float:
        """The current large-motion threshold: the floor, or ``relative`` x the still baseline if higher."""
        if len(self.scores) < self.params.min_history:
            return self.params.floor_widths_per_s
        baseline = self.scores[int(self.params.baseline_percentile / 100.0 * (len(self.scores) - 1))]
        return max(self.params.floor_widths_per_s, self.params.relative * baseline)

    @property
    def ready(self) -> bool:
        """Whether enough pairs were scored for the relative threshold to mean something."""
        return len(self.scores) >= self.params.min_history


def merge_spans(times: list[float], *, gap_s: float) -> list[tuple[float, float]]:
    """Sorted sample times -> contiguous (start, end) spans, joining samples closer than ``gap_s``."""
    spans: list[tuple[float, float]] = []
    for t in sorted(times):
        if spans and t - spans[-1][1] <= gap_s:
            spans[-1] = (spans[-1][0], t)
        else:
            spans.append((t, t))
    return spans
