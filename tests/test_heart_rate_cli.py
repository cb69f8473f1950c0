"""``triage heart-rate``: a rendered video file in, the rate out; unusable files get exit 2 and one message."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from hardware.sim.face_view import FaceViewConfig, render_clip
from mission.cli import main


def _write_video(path: Path, frames: np.ndarray, fps: float) -> Path:
    h, w = frames.shape[1:3]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


@pytest.fixture(scope="module")
def face_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    config = FaceViewConfig(heart_rate_bpm=90.0, pulse_amplitude=0.004, sensor_noise=1.5, jpeg_quality=None, seed=21)
    frames, _ = render_clip(config, 20.0, 15.0)
    return _write_video(tmp_path_factory.mktemp("hr") / "face.avi", frames, 20.0)


def test_json_output_has_the_rate(face_video: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["heart-rate", str(face_video), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert abs(result["hr_bpm"] - 90.0) < 3.0
    assert result["confidence"] >= 0.5 and result["reason"] == "ok" and result["method"] == "pos"


@pytest.mark.parametrize("options", [["--method", "chrom"], ["--method", "green"], ["--roi", "8,8,112,112"]])
def test_roi_and_method_options(options: list[str], face_video: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Other methods and a ROI around the face still find the rate; plain output is one readable line."""
    assert main(["heart-rate", str(face_video), *options]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "BPM" in out, out
    assert abs(float(out.split(": ")[1].split(" BPM")[0]) - 90.0) < 3.0


def test_uniform_grey_video_gives_null_rate_with_reason(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write_video(tmp_path / "grey.avi", np.full((200, 64, 64, 3), 128, np.uint8), 20.0)
    assert main(["heart-rate", str(path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["hr_bpm"] is None and result["reason"]


@pytest.mark.parametrize("kind", ["missing", "not_a_video", "too_short_roi", "tiny_roi"])
def test_bad_input_exits_2_with_one_message(kind: str, tmp_path: Path, face_video: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    if kind == "missing":
        argv, expected = ["heart-rate", str(tmp_path / "nope.avi")], "no such file"
    elif kind == "not_a_video":
        text = tmp_path / "notes.avi"
        text.write_text("this is not a video\n")
        argv, expected = ["heart-rate", str(text)], "not a video"
    elif kind == "tiny_roi":  # inside the frame, but too small to average over: say so, not "does not fit"
        argv, expected = ["heart-rate", str(face_video), "--roi", "2,2,2,2"], "under 4 x 4 pixels"
    else:
        argv, expected = ["heart-rate", str(face_video), "--roi", "120,120,64,64"], "does not fit"
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
