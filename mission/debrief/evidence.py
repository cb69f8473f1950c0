"""The small evidence a debrief shows, cut from a window's frames while the run goes on.

A capture window holds hundreds of full-size frames; the journal keeps a few of them downscaled to JPEG, the
camera positions of the multi-view walk, and the short float series a person can read (the chest's motion
over the window). Everything here is bounded per window (:data:`MAX_EVIDENCE_BYTES`), so a 12-casualty run
adds well under a megabyte to its journal and every line stays far below the journal's line limit.
"""

from __future__ import annotations

import base64
from typing import Any, Sequence

import cv2
import numpy as np
from scipy.signal import lombscargle

from hardware.frames import CameraFrame

#: Width of a kept frame: enough to recognise a face or a posture on a page, ~5 KB as JPEG.
FRAME_WIDTH_PX = 160
#: Width of a kept tag crop.
TAG_WIDTH_PX = 96
JPEG_QUALITY = 80
#: How many frames each window keeps (spread over the window).
FRAMES_KEPT = {"face": 2, "chest": 2, "multiview": 4}
#: The chest's motion is measured at this width: breathing moves the whole chest, not single pixels.
WAVEFORM_WIDTH_PX = 64
MAX_SAMPLES = 600
MAX_VIEWS = 200
#: No window's evidence is journalled above this (frames are dropped first, then the series shortened).
MAX_EVIDENCE_BYTES = 200_000
BREATHING_BAND_BPM = (5.0, 60.0)


def jpeg_base64(image: np.ndarray, width: int = FRAME_WIDTH_PX) -> str:
    """``image`` (BGR uint8) shrunk to ``width`` pixels wide (never enlarged), as base64 JPEG text."""
    h, w = image.shape[:2]
    if w > width:
        image = cv2.resize(image, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return base64.b64encode(data.tobytes()).decode("ascii")


def spread(items: Sequence[Any], n: int) -> list[Any]:
    """``n`` items evenly spread over ``items`` (first and last included), or all of them when fewer."""
    if len(items) <= n:
        return list(items)
    index = np.linspace(0, len(items) - 1, n).round().astype(int)
    return [items[i] for i in index]


def kept_frames(frames: Sequence[CameraFrame], n: int, t0: float) -> list[dict[str, Any]]:
    """A few frames of the window, downscaled, with their time from the window's first frame."""
    return [{"t_s": round(f.stamp - t0, 3), "jpeg": jpeg_base64(f.image)} for f in spread(frames, n)]


def chest_motion(frames: Sequence[CameraFrame]) -> dict[str, list[float]]:
    """The chest's motion over the window: its mean optical flow, integrated and projected on its main axis.

    The respiration skill folds its flow into spectral sums and keeps no waveform, so the debrief measures
    one here at a coarse scale: the frame's mean Farneback flow (camera shake included) summed over time is
    the chest's displacement; its principal direction turns the 2-D path into one trace in pixels, and a
    Lomb-Scargle power over the breathing band is that trace's spectrum.
    """
    if len(frames) < 3:
        return {}
    t0 = frames[0].stamp
    prev = None
    t, du, dv = [], [], []
    for frame in spread(frames, MAX_SAMPLES + 1):
        img = frame.image
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
        h, w = gray.shape
        gray = cv2.resize(gray, (WAVEFORM_WIDTH_PX, max(8, round(h * WAVEFORM_WIDTH_PX / w))),
                          interpolation=cv2.INTER_AREA)
        if prev is not None and prev.shape == gray.shape:
            flow = cv2.calcOpticalFlowFarneback(prev, gray, None, 0.5, 2, 9, 3, 5, 1.1, 0)
            t.append(frame.stamp - t0)
            du.append(float(flow[..., 0].mean()))
            dv.append(float(flow[..., 1].mean()))
        prev = gray
    if len(t) < 3:
        return {}
    path = np.cumsum(np.stack([du, dv], axis=1), axis=0)
    path -= path.mean(axis=0)
    _, _, vt = np.linalg.svd(path, full_matrices=False)
    trace = path @ vt[0]
    times = np.asarray(t)
    slope = np.polyfit(times, trace, 1)
    trace = trace - np.polyval(slope, times)  # slow drift (the camera settling) is not breathing
    freqs_bpm = np.arange(BREATHING_BAND_BPM[0], BREATHING_BAND_BPM[1] + 0.25, 0.5)
    trace = trace - trace.mean()
    power = lombscargle(times, trace, 2 * np.pi * freqs_bpm / 60.0) if np.ptp(trace) > 0 else np.zeros_like(freqs_bpm)
    return {"motion_t_s": [round(float(v), 3) for v in times], "motion_px": [round(float(v), 4) for v in trace],
            "spectrum_bpm": [round(float(v), 2) for v in freqs_bpm],
            "spectrum_power": [float(f"{v:.5g}") for v in power]}


def view_positions(frames: Sequence[CameraFrame]) -> list[list[float]]:
    """Where the camera stood for the window's frames (odometry x, y, z in metres), at most MAX_VIEWS."""
    return [[round(float(v), 2) for v in f.camera_to_world[:3, 3]] for f in spread(frames, MAX_VIEWS)]


def window_evidence(window: str, frames: Sequence[CameraFrame]) -> dict[str, Any]:
    """What the debrief keeps of one capture window: a few frames, and per window its own series.

    Runs on the skill worker beside the window's skill, never on the tick.
    """
    if not frames:
        return {"frames": [], "series": {}}
    t0 = frames[0].stamp
    out: dict[str, Any] = {"t0": round(t0, 3), "frame_count": len(frames),
                           "frames": kept_frames(frames, FRAMES_KEPT.get(window, 2), t0), "series": {}}
    if window == "chest":
        out["series"] = chest_motion(frames)
    if window == "multiview":
        out["views"] = view_positions(frames)
    return bounded(out)


def bounded(evidence: dict[str, Any]) -> dict[str, Any]:
    """``evidence`` cut to :data:`MAX_EVIDENCE_BYTES` of JSON: frames go first (the series say more)."""
    def size() -> int:
        return sum(len(f["jpeg"]) for f in evidence.get("frames", [])) + 12 * sum(
            len(v) for v in evidence.get("series", {}).values()) + 20 * len(evidence.get("views", []))
    while evidence.get("frames") and size() > MAX_EVIDENCE_BYTES:
        evidence["frames"] = evidence["frames"][:-1]
        evidence["cut"] = "frames dropped to stay under the evidence limit"
    return evidence


def tag_crop(frame: CameraFrame, corners: Sequence[tuple[float, float]]) -> dict[str, Any]:
    """The tag as the camera saw it: its corners' box with a margin of half its size, as a small JPEG."""
    quad = np.asarray(corners, dtype=float)
    (x0, y0), (x1, y1) = quad.min(axis=0), quad.max(axis=0)
    margin = 0.5 * max(x1 - x0, y1 - y0)
    h, w = frame.image.shape[:2]
    left, top = max(0, int(x0 - margin)), max(0, int(y0 - margin))
    right, bottom = min(w, int(np.ceil(x1 + margin))), min(h, int(np.ceil(y1 + margin)))
    crop = frame.image[top:bottom, left:right]
    if crop.size == 0:
        return {}
    return {"jpeg": jpeg_base64(crop, TAG_WIDTH_PX), "box_px": [left, top, right, bottom]}
