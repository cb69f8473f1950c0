"""Real forehead clips (shared/data/rppg) scored as the challenge scores heart rate.

+1 within 5 BPM, -1 outside, 0 when the skill reports no rate. The issue's target is a total of at least
+30 % of the clips, reached only by a confidence that knows when to stay silent.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

from mission.commands.heart_rate import read_video
from skills.physiology.heart_rate import estimate_heart_rate

RPPG = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "rppg"


def _clips() -> list[tuple[Path, float]]:
    out = []
    for video in sorted(RPPG.glob("*_forehead.avi")):
        match = re.match(r"(.+)_(video\d+)_forehead\.avi$", video.name)
        assert match, video.name
        with open(RPPG / f"{match.group(1)}_GT.csv", newline="", encoding="utf-8-sig") as handle:
            truth = {r[0].strip(): float(r[1]) for r in csv.reader(handle) if r and r[0].strip().startswith("video")}
        out.append((video, truth[match.group(2)]))
    return out


@pytest.fixture(scope="module")
def scores() -> list[int]:
    clips = _clips()
    if not clips:
        pytest.skip(f"no real rPPG clips under {RPPG}")
    result = []
    for path, truth in clips:
        frames, stamps = read_video(path)
        est = estimate_heart_rate(frames, stamps)
        assert est.reason, path  # silent or not, the skill says why
        result.append(0 if est.bpm is None else (1 if abs(est.bpm - truth) < 5.0 else -1))
    return result


def test_real_clips_never_cost_points(scores: list[int]) -> None:
    """Every rate the skill dares to report on real video is right, or it stays silent."""
    assert min(scores) >= 0, scores

