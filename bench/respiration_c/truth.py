"""A clip's truth from its spec: the mean breath count per minute, the rhythm and the apnoea spans."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .breath import apnoea_spans, breath_count, breaths_of

IRREGULAR_KINDS = ("cheyne_stokes", "clusters", "alternating", "ataxic")


@dataclass(frozen=True)
class Truth:
    """What the scorer compares against (the same fields as sets A and B)."""

    rate_bpm: float | None
    arrhythmic: bool
    apnoea_spans_s: list[tuple[float, float]]


def truth_of(spec: dict[str, Any], stamps: np.ndarray) -> Truth:
    """Breath cycles per minute between the first and last frame (None when nothing breathes)."""
    pattern = spec["breathing"]["pattern"]
    if pattern["kind"] == "none":
        return Truth(None, False, [])
    t0, t1 = float(stamps[0]), float(stamps[-1])
    breaths = breaths_of(pattern, spec["seed"], spec["duration_s"])
    rate = 60.0 * breath_count(breaths, t0, t1) / (t1 - t0)
    return Truth(rate, pattern["kind"] in IRREGULAR_KINDS, apnoea_spans(breaths, t0, t1))
