"""The ouster-sdk driver on the real recordings, its error messages, and the detect-people CLI."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from hardware.frames import LidarFrame
from hardware.ouster.npz import CHANNELS
from hardware.sim.body import skeleton
from hardware.sim.lidar import SimLidar, save_npz
from hardware.sim.world import Casualty
from mission.cli import main
from skills.navigation.people_detection import ClassicalPeopleDetector
from lidar_scenes import pose, world

pytest.importorskip("ouster.sdk")
from hardware.ouster import OusterError, read_frames  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ouster"
OS2 = (DATA / "OS-2-128-U1_v2.3.0_1024x10.pcap", DATA / "OS-2-128-U1_v2.3.0_1024x10.json")
OS1_LB = (DATA / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap", DATA / "OS-1-128_v2.3.0_1024x10.json")
needs_data = pytest.mark.skipif(not OS2[0].is_file(), reason="shared Ouster recordings not present")


@needs_data
@pytest.mark.parametrize("recording,frames,missing", [(OS2, 1, ()), (OS1_LB, 3, ("signal",))], ids=["os2", "os1-lowbandwidth"])
def test_real_recordings_load_and_detector_runs(recording, frames: int, missing: tuple[str, ...]) -> None:
    loaded = read_frames(*recording)
    assert len(loaded) == frames
    for f in loaded:
        assert f.range_m.shape == (128, 1024) and f.xyz.shape == (128, 1024, 3) and f.missing == missing
        hit = f.range_m > 0
        assert hit.mean() > 0.4 and 5.0 < np.median(f.range_m[hit]) < 50.0  # metres, not millimetres
        # destaggered points and ranges are the same returns (beam-origin offsets are a few cm)
        assert np.percentile(np.abs(np.linalg.norm(f.xyz[hit], axis=1) - f.range_m[hit]), 99) < 0.1
        assert np.all(f.xyz[~hit] == 0)
        if "signal" in missing:
            assert np.all(f.signal == 0)
        assert np.median(f.reflectivity[hit]) > 1
        result = ClassicalPeopleDetector().detect(f)
        assert result.reason is None and result.diagnostics["ground"]["tilt_deg"] < 5.0
        assert 1.0 < result.diagnostics["ground"]["sensor_height_m"] < 3.0


@needs_data
def test_truncated_mismatched_and_missing_inputs(tmp_path) -> None:
    truncated = tmp_path / "cut.pcap"
    truncated.write_bytes(OS2[0].read_bytes()[: OS2[0].stat().st_size // 2])
    with pytest.raises(OusterError, match="truncated"):
        read_frames(truncated, OS2[1])
    with pytest.raises(OusterError, match="no frame decoded"):
        read_frames(OS1_LB[0], OS2[1])
    with pytest.raises(OusterError, match="no such recording"):
        read_frames(tmp_path / "none.pcap", OS2[1])
    bad_meta = tmp_path / "meta.json"
    bad_meta.write_text('{"prod_line": "OS-1-128"}')
    with pytest.raises(OusterError, match="cannot open"):
        read_frames(OS2[0], bad_meta)


@needs_data
def test_cli_on_recording_and_errors(tmp_path, capsys) -> None:
    assert main(["detect-people", str(OS1_LB[0]), "--meta", str(OS1_LB[1]), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["frames"]) == 3 and all(f["reason"] is None for f in out["frames"])
    truncated = tmp_path / "cut.pcap"
    truncated.write_bytes(OS2[0].read_bytes()[:200_000])
    assert main(["detect-people", str(truncated), "--meta", str(OS2[1])]) == 2
    err = capsys.readouterr().err
    assert "cut.pcap" in err and "Traceback" not in err
    assert main(["detect-people", str(OS1_LB[0]), "--meta", str(OS2[1])]) == 2
    assert "no frame decoded" in capsys.readouterr().err


def test_cli_on_saved_frame(tmp_path, capsys) -> None:
    c = Casualty("p", 6.0, -2.0, heading=0.5, posture="prone")
    p = pose(x=1.0, yaw=0.4)
    frame = SimLidar(world((c,)), seed=2).scan(p, 4.0)
    path = save_npz(frame, tmp_path / "frame.npz")
    assert main(["detect-people", str(path), "--json"]) == 0
    people = json.loads(capsys.readouterr().out)["people"]
    assert len(people) == 1 and people[0]["points"] > 50 and len(people[0]["bbox"]) == 4
    hip_sensor = np.linalg.inv(p) @ np.append(skeleton(c).hip_centre, 1.0)
    assert math.hypot(people[0]["position"][0] - hip_sensor[0], people[0]["position"][1] - hip_sensor[1]) < 0.3


def test_cli_zero_frame_and_bad_npz(tmp_path, capsys) -> None:
    z = np.zeros((128, 1024), np.float32)
    zeros = save_npz(LidarFrame(stamp=0.0, range_m=z, signal=z, near_ir=z, reflectivity=z, xyz=np.zeros((128, 1024, 3), np.float32)),
                     tmp_path / "zeros.npz")
    assert main(["detect-people", str(zeros), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["people"] == [] and "no returns" in out["frames"][0]["reason"]
    np.savez(tmp_path / "bad.npz", range=z)
    assert main(["detect-people", str(tmp_path / "bad.npz")]) == 2
    assert "missing array" in capsys.readouterr().err
    (tmp_path / "junk.npz").write_bytes(b"junk")
    assert main(["detect-people", str(tmp_path / "junk.npz")]) == 2
    assert "not a readable .npz" in capsys.readouterr().err
    assert main(["detect-people", str(tmp_path / "absent.npz")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize("extra, words", [
    ({"stamp": np.array([1.0, 2.0])}, "'stamp' must be one number"),
    ({"stamp": np.array("noon")}, "'stamp' is not real-valued"),
    ({"sensor_to_world": np.full((4, 4), np.nan)}, "'sensor_to_world' contains NaN"),
    ({"sensor_to_world": np.zeros((4, 4))}, "'sensor_to_world' is not a rigid transform"),
    ({"range": np.full((8, 16), 1e300)}, "'range' has values too large for float32"),
    ({"range": np.full((8, 16), 1 + 1j)}, "'range' is not real-valued"),
])
def test_a_saved_frame_with_bad_values_is_one_message_naming_the_array(tmp_path, capsys, extra, words) -> None:
    """Every array of a saved frame is checked before use: one line on stderr, no traceback, no numpy warning."""
    frame = {name: np.ones((8, 16), np.float32) for name in CHANNELS}
    frame["xyz"] = np.ones((8, 16, 3), np.float32)
    np.savez(tmp_path / "good.npz", **frame)
    assert main(["detect-people", str(tmp_path / "good.npz")]) == 0
    capsys.readouterr()
    np.savez(tmp_path / "bad.npz", **{**frame, **extra})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a cast that overflows or drops an imaginary part would warn first
        assert main(["detect-people", str(tmp_path / "bad.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{tmp_path / 'bad.npz'}: {words}" in err, err
