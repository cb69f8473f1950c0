"""The out-of-family respiration generator (bench/respiration_c): its truth is what it renders, and its
frozen sets C and D refuse to be evaluated once the generator no longer reproduces them."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from respiration_c import manifest  # noqa: E402
from respiration_c.breath import breaths_of  # noqa: E402
from respiration_c.render import Renderer, stamps_of  # noqa: E402
from respiration_c.spec import sample_spec  # noqa: E402
from respiration_c.truth import truth_of  # noqa: E402


def small(spec: dict, *, duration: float, fps: float) -> dict:
    """The same scene as a short, low-resolution clip, the camera on the chest."""
    spec = copy.deepcopy(spec)
    spec.update(width=96, height=72, fps=fps, duration_s=duration, stamp_jitter=0.0, drop_rate=0.0)
    s = spec["body"]["scale"]
    spec["camera"].update(target=[spec["body"]["chest_x"] * s, 0.0, 0.15], view_m=0.3, distance_m=1.2,
                          elevation_deg=60.0)
    return spec


def chest_depth(spec: dict, times: np.ndarray) -> np.ndarray:
    """Mean distance (m) of the rendered chest from the camera at each time."""
    r = Renderer(spec)
    return np.array([float(r.depth(float(t)).mean()) for t in times])


def test_still_clip_breath_count_from_rendered_depth_equals_truth() -> None:
    spec = sample_spec("still", 31)
    spec["breathing"].update(depth_m=0.02, chest_share=0.8)
    spec["breathing"]["pattern"].update(rate_bpm=24.0, rest_share=0.05, amp_cv=0.05)
    spec = small(spec, duration=8.0, fps=8.0)
    stamps = stamps_of(spec)
    depth = chest_depth(spec, stamps)
    # a breath's peak is the chest nearest the camera: a local minimum of depth at least 1 mm deep
    swing = depth.max() - depth.min()
    inner = [k for k in range(1, len(depth) - 1) if depth[k] < depth[k - 1] and depth[k] <= depth[k + 1]
             and depth[k] < depth.max() - 0.3 * swing]
    peaks = [b.start + b.inhale for b in breaths_of(spec["breathing"]["pattern"], spec["seed"], spec["duration_s"])]
    inside = [p for p in peaks if stamps[1] <= p <= stamps[-2]]
    assert swing > 0.001
    assert len(inner) == len(inside)
    assert np.allclose(stamps[inner], inside, atol=1.5 / spec["fps"])
    truth = truth_of(spec, stamps)
    assert truth.arrhythmic is False and truth.apnoea_spans_s == []
    assert abs(truth.rate_bpm - 60 * len(inside) / (stamps[-1] - stamps[0])) <= 60 / (stamps[-1] - stamps[0])


def test_apnoea_clip_chest_is_still_during_its_spans_and_moves_outside() -> None:
    spec = small(sample_spec("apnoea", 32), duration=30.0, fps=12.0)
    spec["breathing"]["depth_m"] = 0.015
    spans = truth_of(spec, stamps_of(spec)).apnoea_spans_s
    assert spans and all(b - a >= 10.0 for a, b in spans)
    a, b = spans[0]
    during = chest_depth(spec, np.linspace(a + 0.05, b - 0.05, 6))
    before = chest_depth(spec, np.linspace(max(0.0, a - 6.0), a, 8))
    assert np.ptp(during) < 1e-5
    assert np.ptp(before) > 5e-4


def test_frozen_clip_renders_to_its_digest_and_specs_match() -> None:
    clips = manifest.load("C")  # every spec re-drawn and compared
    assert [c["family"] for c in clips].count("still") == manifest.COMPOSITION["still"]
    smallest = min(clips, key=lambda c: c["spec"]["width"] * c["spec"]["height"])
    manifest.check_head(smallest)


def test_changed_generator_is_refused_with_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    clips = manifest.load("D")
    clip = min(clips, key=lambda c: c["spec"]["width"] * c["spec"]["height"])
    changed = copy.deepcopy(clip)
    changed["spec"]["light"]["sun"] += 0.1  # what a changed generator would render
    with pytest.raises(manifest.DriftError, match="first 8 frames differ"):
        manifest.check_head(changed)
    drawn = sample_spec

    def drifted(family: str, seed: int) -> dict:
        spec = drawn(family, seed)
        spec["fps"] = spec["fps"] + 1.0
        return spec

    monkeypatch.setattr(manifest, "sample_spec", drifted)
    with pytest.raises(manifest.DriftError, match=r"now draws other fps; the set has drifted"):
        manifest.load("D")


def test_bad_names_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown family 'sleeping'"):
        sample_spec("sleeping", 1)
    with pytest.raises(manifest.DriftError, match="no set 'E'"):
        manifest.set_entries("E")
