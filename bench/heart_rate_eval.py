"""Evaluate the heart-rate skill: rendered sets per method, then the real clips scored as DTC does.

Varied set: random rates 45-180 BPM, 15-30 fps, 10-30 s, skin tones, pulse strengths, lighting, motion,
noise and compression drawn from ``--seed`` (the tests and the confidence calibration use other seeds),
plus pulse-free clips that the skill must stay silent on. Poor-footage set (``--seed`` + 1): the same plus
the nuisances of the real clips (crop jitter, exposure hunting, low resolution, strong compression).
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

import numpy as np

# Run as a script, this directory comes first on sys.path, and bench/mission.py would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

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

    @property
    def truth(self) -> float | None:
        """The rate the clip shows, None for a pulse-free clip."""
        return self.config.heart_rate_bpm if self.config.pulse_amplitude > 0 else None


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
            heart_rate_bpm=float(rng.uniform(45.0, 180.0)),
            pulse_amplitude=0.0 if rng.random() < null_share else float(rng.uniform(0.0015, 0.005)),
            hrv_bpm=float(rng.uniform(0.0, 3.0)),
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

    clips_real = real_clips()
    if not clips_real:
        print(f"\nNo real clips under {RPPG}")
        return
    print(f"\nReal clips ({RPPG}), scored +1 within 5 BPM / -1 outside / 0 silent")
    print(f"{'clip':34s} {'truth':>6s} " + " ".join(f"{m:>22s}" for m in methods))
    totals = {m: 0 for m in methods}
    for path, truth in clips_real:
        cells = []
        for method in methods:
            est = estimate_file(path, method)
            s = score(est.bpm, truth)
            totals[method] += s
            shown = "silent" if est.bpm is None else f"{est.bpm:.1f}"
            raw = est.diagnostics.get("bpm_estimate")
            cells.append(f"{shown:>7s} ({raw if raw is not None else '-':>6}) c{est.confidence:.2f} {s:+d}")
        print(f"{path.name:34s} {truth:6.1f} " + " ".join(f"{c:>22s}" for c in cells))
    print(f"{'total (target >= +30 % of clips)':34s} {'':6s} "
          + " ".join(f"{f'{totals[m]:+d} = {100 * totals[m] / len(clips_real):+.0f} %':>22s}" for m in methods))


if __name__ == "__main__":
    main()
