"""Evaluate the heart-rate skill: rendered sets per method, then the real clips scored as DTC does.

Varied set: random rates 45-180 BPM, 15-30 fps, 10-30 s, skin tones, pulse strengths, lighting, motion,
noise and compression drawn from ``--seed`` (the tests and the confidence calibration use other seeds),
plus pulse-free clips that the skill must stay silent on. Poor-footage set (``--seed`` + 1): the same plus
the nuisances of the real clips (crop jitter, exposure hunting, low resolution, strong compression).
Dark-camera set (``--seed`` + 2): what the real forehead clips look like, measured on them: an all-skin crop of
a dark face resolved by 60 x 30 pixels, lit dimly (mean level ~7-70 of 255), a sensor black level (so the
colour moves with exposure, as in the real clips), a per-frame exposure jitter that is not uniform over the
view, occasional flash frames, strong JPEG, blown up again; 20-60 s. Its per-frame chroma noise (1-4 %,
~10 % for the darkest) is that of the real clips (1-2 %, 7-9 % for the two darkest).
Prints, per method: ``raw<5`` the share of pulse clips whose estimate before the confidence gate is
within +-5 BPM, its MAE, ``reported`` the share of pulse clips with a rate, ``right<5`` the share of ALL
pulse clips reported within +-5 BPM (the issue's target for the default on the varied set: >= 90 %),
the wrong reports, the reports on pulse-free clips, and the DTC score (+1 right, -1 wrong or on a
pulse-free clip).

Real clips (``shared/data/rppg``): +1 within 5 BPM, -1 outside, 0 when no rate is reported.

    /work/venv/bin/python bench/heart_rate_eval.py [--clips 30] [--seed 1000] [--methods pos,chrom,green]
"""

from __future__ import annotations

import argparse
import csv
import re
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

# Run as a script, this directory comes first on sys.path, and bench/mission.py would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from hardware.sim.face_view import FaceViewConfig, render_clip  # noqa: E402
from mission.commands.heart_rate import read_video  # noqa: E402
from skills.physiology.heart_rate import HeartRateConfig, HeartRateEstimate, estimate_heart_rate  # noqa: E402

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
RPPG = SHARED / "data" / "rppg"


@dataclass(frozen=True)
class Clip:
    """One rendered clip's recipe."""

    config: FaceViewConfig
    fps: float
    duration_s: float
    camera: DarkCamera | None = None

    @property
    def truth(self) -> float | None:
        """The rate the clip shows, None for a pulse-free clip."""
        return self.config.heart_rate_bpm if self.config.pulse_amplitude > 0 else None


def _pulse(rng: np.random.Generator, null_share: float) -> dict[str, float]:
    """A clip's heart: rate 45-180 BPM, a pulse of 0.15-0.5 % (none for ``null_share`` of clips), variability."""
    return {"heart_rate_bpm": float(rng.uniform(45.0, 180.0)),
            "pulse_amplitude": 0.0 if rng.random() < null_share else float(rng.uniform(0.0015, 0.005)),
            "hrv_bpm": float(rng.uniform(0.0, 3.0))}


def varied_clips(count: int, seed: int, null_share: float = 0.2, poor: bool = False) -> list[Clip]:
    """A varied rendered set: every nuisance drawn independently, a share of clips without any pulse.

    ``poor`` adds what makes real footage hard (see the real clips): a tracker's crop box jumping every
    frame, auto exposure swinging the brightness up to ~35 % frame to frame, a face resolved by as few as
    a few dozen pixels and blown up, and strong compression, each drawn from none to as bad as the real clips.
    """
    rng = np.random.default_rng(seed)
    clips = []
    for k in range(count):
        config = FaceViewConfig(
            **_pulse(rng, null_share),
            skin_tone=float(rng.uniform(0.0, 1.0)),
            lighting_change=float(rng.uniform(0.0, 0.08)),
            side_light=float(rng.uniform(0.0, 0.1)),
            light_flicker=float(rng.uniform(0.0, 0.004)),
            colour_drift=float(rng.uniform(0.0, 0.02)),
            head_motion_px=float(rng.uniform(0.0, 3.0)),
            head_motion_hz=float(rng.uniform(0.1, 0.5)),
            sensor_noise=float(rng.uniform(0.5, 4.0)),
            jpeg_quality=None if rng.random() < 0.2 else int(rng.integers(75, 96)),
            face_scale=float(rng.uniform(0.65, 0.95)),
            seed=seed * 1000 + k,
        )
        if poor:
            config = replace(config, frame_jitter_px=float(rng.uniform(0.0, 4.0)),
                             exposure_jitter=float(rng.uniform(0.0, 0.35)),
                             source_scale=float(rng.uniform(0.3, 1.0)), jpeg_quality=int(rng.integers(40, 90)))
        clips.append(Clip(config, fps=float(rng.choice([15.0, 20.0, 25.0, 30.0])),
                          duration_s=float(rng.uniform(10.0, 30.0))))
    return clips


@dataclass(frozen=True)
class DarkCamera:
    """A dim phone camera filming a small skin region: applied to rendered frames (see the module docstring).

    ``light`` scales the scene; ``black_level`` grey levels are subtracted before clipping at 0 (the
    nonlinearity that makes chroma follow exposure); ``exposure_jitter`` is the std of a per-frame log gain
    whose x and y ramps have ``gain_ramp`` of its size; ``flash_share`` of the frames are 5-20 x too bright.
    """

    light: float
    black_level: float
    exposure_jitter: float
    flash_share: float
    jpeg_quality: int
    gain_ramp: float = 0.5
    noise: float = 1.0
    source_px: tuple[int, int] = (60, 30)
    output_px: int = 100
    seed: int = 0

    def apply(self, frames: np.ndarray) -> np.ndarray:
        """The frames as this camera records them (all-skin crop, dark, jittered, compressed, upscaled)."""
        rng = np.random.default_rng([self.seed, 0xDA4C])
        sw, sh = self.source_px
        yy, xx = np.mgrid[0:sh, 0:sw].astype(np.float32)
        ramp_x, ramp_y = (xx - sw / 2) / sw, (yy - sh / 2) / sh
        h, w = frames.shape[1:3]
        crop = frames[:, int(0.52 * h) : int(0.70 * h), int(0.28 * w) : int(0.72 * w)]  # cheeks and nose: all skin
        out = []
        for frame in crop:
            small = cv2.resize(frame, (sw, sh), interpolation=cv2.INTER_AREA).astype(np.float32)
            a, bx, by = rng.normal(0.0, self.exposure_jitter, 3)
            gain = np.exp(a + 2.0 * self.gain_ramp * (bx * ramp_x + by * ramp_y))
            if rng.random() < self.flash_share:
                gain = gain * rng.uniform(5.0, 20.0)
            value = small * self.light * gain[..., None] - self.black_level + rng.normal(0.0, self.noise, small.shape)
            _, buf = cv2.imencode(".jpg", np.clip(np.rint(value), 0, 255).astype(np.uint8),
                                  [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            out.append(cv2.resize(cv2.imdecode(buf, cv2.IMREAD_COLOR), (self.output_px, self.output_px),
                                  interpolation=cv2.INTER_LINEAR))
        return np.stack(out)


def dark_camera_clips(count: int, seed: int, null_share: float = 0.25) -> list[Clip]:
    """Clips of dark skin as the real forehead clips show it; 15 fps, 20-60 s, a share without a pulse."""
    rng = np.random.default_rng(seed)
    clips = []
    for k in range(count):
        config = FaceViewConfig(
            **_pulse(rng, null_share), skin_tone=float(rng.uniform(0.7, 1.0)),
            lighting_change=float(rng.uniform(0.0, 0.08)), head_motion_px=float(rng.uniform(0.0, 1.5)),
            sensor_noise=float(rng.uniform(0.5, 4.0)), jpeg_quality=None, face_scale=1.0, seed=seed * 1000 + k)
        camera = DarkCamera(light=float(rng.uniform(0.15, 1.0)), black_level=float(rng.uniform(0.0, 15.0)),
                            exposure_jitter=float(rng.uniform(0.05, 0.3)), flash_share=float(rng.choice([0.0, 0.03])),
                            jpeg_quality=int(rng.integers(30, 90)), seed=seed * 1000 + k)
        clips.append(Clip(config, fps=15.0, duration_s=float(rng.uniform(20.0, 60.0)), camera=camera))
    return clips


def score(estimate: float | None, truth: float) -> int:
    """DTC heart-rate scoring: +1 within 5 BPM, -1 outside, 0 for no report."""
    if estimate is None:
        return 0
    return 1 if abs(estimate - truth) < 5.0 else -1


def real_clips() -> list[tuple[Path, float]]:
    """The real clips with their ground-truth mean rate (``<Region>_videoN_forehead.avi`` -> row videoN)."""
    out = []
    for video in sorted(RPPG.glob("*_forehead.avi")):
        match = re.match(r"(.+)_(video\d+)_forehead\.avi$", video.name)
        if not match:
            continue
        with open(RPPG / f"{match.group(1)}_GT.csv", newline="", encoding="utf-8-sig") as handle:
            rows = {r[0].strip(): float(r[1]) for r in csv.reader(handle) if r and r[0].strip().startswith("video")}
        out.append((video, rows[match.group(2)]))
    return out


def estimate_file(path: Path, method: str) -> HeartRateEstimate:
    """Run the skill on a video file, as the CLI does."""
    frames, stamps = read_video(path)
    return estimate_heart_rate(frames, stamps, config=HeartRateConfig(method=method))


def rendered_table(title: str, clips: list[Clip], methods: list[str]) -> None:
    """Render every clip once, run every method on it, print one row per method."""
    results: dict[str, list[tuple[float | None, HeartRateEstimate]]] = {m: [] for m in methods}
    started = time.perf_counter()
    for clip in clips:
        frames, stamps = render_clip(clip.config, clip.fps, clip.duration_s)
        if clip.camera is not None:
            frames = clip.camera.apply(frames)
        for method in methods:
            est = estimate_heart_rate(frames, stamps, config=HeartRateConfig(method=method))
            results[method].append((clip.truth, est))
    n_pulse = sum(c.truth is not None for c in clips)
    print(f"\n{title}: {len(clips)} clips ({n_pulse} with a pulse, {len(clips) - n_pulse} pulse-free), "
          f"{time.perf_counter() - started:.0f} s")
    print(f"{'method':7s} {'raw<5':>7s} {'MAE':>6s} {'reported':>9s} {'right<5':>8s} {'wrong':>6s} "
          f"{'null-rep':>9s} {'score':>6s}")
    for method in methods:
        pulse = [(t, e) for t, e in results[method] if t is not None]
        null = [e for t, e in results[method] if t is None]
        raw = np.array([abs(e.diagnostics.get("bpm_estimate", np.nan) - t) for t, e in pulse])
        raw = np.where(np.isnan(raw), np.inf, raw)
        reported = [(t, e) for t, e in pulse if e.bpm is not None]
        right = sum(abs(e.bpm - t) < 5.0 for t, e in reported)
        null_reports = sum(e.bpm is not None for e in null)
        total = sum(score(e.bpm, t) for t, e in pulse) - null_reports
        finite = raw[np.isfinite(raw)]
        share = 100.0 / max(1, len(pulse))
        print(f"{method:7s} {100 * np.mean(raw < 5.0):6.1f}% {np.mean(finite) if len(finite) else np.nan:6.2f} "
              f"{share * len(reported):8.1f}% {share * right:7.1f}% {len(reported) - right:6d} "
              f"{null_reports:5d}/{len(null):<3d} {total:+6d}")


def main() -> None:
    """Print the rendered-set tables, then the real-clip table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--methods", default="pos,chrom,green")
    args = parser.parse_args()
    methods = args.methods.split(",")

    rendered_table(f"Varied rendered set, seed {args.seed}", varied_clips(args.clips, args.seed), methods)
    rendered_table(f"Poor-footage rendered set, seed {args.seed + 1}",
                   varied_clips(args.clips, args.seed + 1, null_share=0.3, poor=True), methods)
    rendered_table(f"Dark-camera rendered set (like the real clips), seed {args.seed + 2}",
                   dark_camera_clips(args.clips, args.seed + 2), methods)

    clips_real = real_clips()
    if not clips_real:
        print(f"\nNo real clips under {RPPG}")
        return
    print(f"\nReal clips ({RPPG}), scored +1 within 5 BPM / -1 outside / 0 silent")
    print(f"{'clip':34s} {'truth':>6s} " + " ".join(f"{m:>22s}" for m in methods))
    totals = {m: 0 for m in methods}
    evidence = []
    for path, truth in clips_real:
        cells = []
        for method in methods:
            est = estimate_file(path, method)
            if method == methods[0]:
                evidence.append((path.name, est.diagnostics))
            s = score(est.bpm, truth)
            totals[method] += s
            shown = "silent" if est.bpm is None else f"{est.bpm:.1f}"
            raw = est.diagnostics.get("bpm_estimate")
            cells.append(f"{shown:>7s} ({raw if raw is not None else '-':>6}) c{est.confidence:.2f} {s:+d}")
        print(f"{path.name:34s} {truth:6.1f} " + " ".join(f"{c:>22s}" for c in cells))
    print(f"{'total (target >= +30 % of clips)':34s} {'':6s} "
          + " ".join(f"{f'{totals[m]:+d} = {100 * totals[m] / len(clips_real):+.0f} %':>22s}" for m in methods))
    print(f"\nEvidence behind the {methods[0]} confidence (white-noise peaks sit at snr_excess ~0; a heart "
          "keeps its rate over the disjoint stretches)")
    print(f"{'clip':34s} {'snr_excess':>10s} {'agreement':>9s} {'stability':>9s}  "
          "rates of the halves / of the stretches")
    for name, diag in evidence:
        print(f"{name:34s} {diag.get('snr_excess', float('nan')):10.2f} {diag.get('agreement', float('nan')):9.2f} "
              f"{diag.get('stability', float('nan')):9.2f}  {diag.get('group_bpm')} / {diag.get('segment_bpm')}")


if __name__ == "__main__":
    main()
