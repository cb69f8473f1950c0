"""``triage respiration``: a written video gives the rendered rate; bad input gives exit 2 and one message."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from hardware.sim.chest_view import ChestView, ChestViewConfig, render_clip
from mission.cli import main

FPS = 15.0


def write_avi(path: Path, frames: list[np.ndarray], fps: float = FPS) -> Path:
    """Write BGR frames as an MJPG .avi."""
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert writer.isOpened()
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


@pytest.fixture(scope="module")
def chest_clip() -> tuple[list[np.ndarray], float]:
    config = ChestViewConfig(rate_bpm=21.0, seed=31, depth=0.02, jpeg_quality=None)
    frames, stamps = render_clip(config, FPS, 14.0)
    return frames, ChestView(config).mean_rate_bpm(float(stamps[0]), float(stamps[-1]))


def test_json_output_gives_the_rendered_rate(tmp_path: Path, chest_clip, capsys) -> None:
    frames, truth = chest_clip
    video = write_avi(tmp_path / "chest.avi", frames)
    assert main(["respiration", str(video), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rr_bpm"] is not None and abs(out["rr_bpm"] - truth) <= 1.5
    assert 0.0 <= out["confidence"] <= 1.0
    assert out["arrhythmic"] in (True, False, None)
    assert out["removed_spans_s"] == [] or all(len(span) == 2 for span in out["removed_spans_s"])


def test_roi_and_thesis_method_and_text_output(tmp_path: Path, chest_clip, capsys) -> None:
    frames, truth = chest_clip
    video = write_avi(tmp_path / "chest.avi", frames)
    assert main(["respiration", str(video), "--roi", "20,10,120,100", "--method", "thesis"]) == 0
    text = capsys.readouterr().out
    rate = float(text.split("respiration rate:")[1].split("BPM")[0])
    assert abs(rate - truth) <= 3.0


def _bad(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1 and "Traceback" not in captured.err
    return captured.err


def test_missing_file(tmp_path: Path, capsys) -> None:
    err = _bad(["respiration", str(tmp_path / "nope.mp4")], capsys)
    assert "nope.mp4" in err and "no such file" in err


def test_not_a_video(tmp_path: Path, capsys) -> None:
    fake = tmp_path / "notes.avi"
    fake.write_text("this is not a video\n")
    err = _bad(["respiration", str(fake), "--json"], capsys)
    assert "notes.avi" in err


def test_one_frame_video(tmp_path: Path, chest_clip, capsys) -> None:
    video = write_avi(tmp_path / "one.avi", chest_clip[0][:1])
    err = _bad(["respiration", str(video)], capsys)
    assert "one.avi" in err and "frame" in err


def test_too_short_video(tmp_path: Path, chest_clip, capsys) -> None:
    video = write_avi(tmp_path / "short.avi", chest_clip[0][:45])
    err = _bad(["respiration", str(video)], capsys)
    assert "short.avi" in err and "shorter" in err


@pytest.mark.parametrize("roi", ["1,2,3", "a,b,c,d", "0,0,500,500"])
def test_bad_roi(tmp_path: Path, chest_clip, capsys, roi: str) -> None:
    video = write_avi(tmp_path / "chest.avi", chest_clip[0][:80])
    err = _bad(["respiration", str(video), "--roi", roi], capsys)
    assert "roi" in err


def test_black_video_gives_null_rate_with_reason(tmp_path: Path, capsys) -> None:
    black = [np.zeros((120, 160, 3), np.uint8)] * 100
    video = write_avi(tmp_path / "black.avi", black)
    assert main(["respiration", str(video), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rr_bpm"] is None and "black" in out["reason"]
