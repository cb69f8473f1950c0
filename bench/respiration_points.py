"""The DTC scorer's points for the two respiration fields, so every respiration table shows what a change earns.

Why: "within ±3" and "distress ok/bad" each show one side; the scorer weighs them. Its rules: the rate earns
+1 within ±3 BPM of truth, -1 when reported and wrong, 0 when left out; ``respiratory_distress`` earns +4
right, -4 wrong, 0 when left out. A clip with no truth (nothing breathes in view: the right answer is to
abstain) makes any reported value wrong.
"""

from __future__ import annotations

from typing import Iterable

RATE_TOLERANCE_BPM = 3.0
RATE_POINTS = 1.0
DISTRESS_POINTS = 4.0


def rate_points(rr_bpm: float | None, truth_bpm: float | None) -> float:
    """+1 within ±3 BPM of truth, -1 reported and wrong (or reported with no truth), 0 not reported."""
    if rr_bpm is None:
        return 0.0
    if truth_bpm is not None and abs(rr_bpm - truth_bpm) <= RATE_TOLERANCE_BPM:
        return RATE_POINTS
    return -RATE_POINTS


def distress_points(distress: int | None, truth: int | None) -> float:
    """+4 right, -4 wrong (or reported with no truth), 0 not reported."""
    if distress is None:
        return 0.0
    return DISTRESS_POINTS if truth is not None and distress == truth else -DISTRESS_POINTS


def clip_points(rr_bpm: float | None, truth_bpm: float | None, distress: int | None,
                truth_distress: int | None) -> float:
    """One clip's points for both fields."""
    return rate_points(rr_bpm, truth_bpm) + distress_points(distress, truth_distress)


def mean_points(points: Iterable[float]) -> str:
    """Mean points per clip as printed ('-' for no clips)."""
    values = list(points)
    return f"{sum(values) / len(values):+.2f}" if values else "-"
