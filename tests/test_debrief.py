"""``triage debrief``: the page of a real (short) run, its map read back against the report, a killed run's
journal, bad input, the evidence the run journals (with known answers), and the page in headless Chromium.

One demo run (one casualty, ~2 simulated minutes) is made per session (``demo_run`` in conftest.py) and shared by
every test here.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import shutil
import struct
import subprocess
from html import unescape
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.frames import CameraFrame, Intrinsics
from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from mission.behaviours.windows import planned_vertices
from mission.cli import main
from mission.debrief.evidence import FRAMES_KEPT, MAX_EVIDENCE_BYTES, chest_motion, tag_crop
from mission.journal import JournalError, read_journal
from skills.identification import read_tags

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.yaml"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None and os.environ.get("HYPOTHESIS_PROFILE") != "ci",
                                    reason="no chromium here (apt-get install -y chromium); CI installs it")


@pytest.fixture(scope="module")
def run_files(demo_run) -> tuple[Path, Path]:
    """The demo run's journal and report file (a real ``triage run``, headless; the session's ``demo_run``)."""
    return demo_run.journal, demo_run.report


@pytest.fixture(scope="module")
def page(run_files, tmp_path_factory) -> Path:
    """The debrief page of the demo run."""
    journal, report = run_files
    html = tmp_path_factory.mktemp("page") / "debrief.html"
    assert main(["debrief", str(journal), "--report", str(report), "--html", str(html)]) == 0
    return html


def map_data(html: str) -> dict:
    """The site map's drawing as the page carries it."""
    found = re.search(r'<script type="application/json" id="map-data">(.*?)</script>', html, flags=re.S)
    assert found, "no map-data element"
    return json.loads(found.group(1))


def visible_text(dom: str) -> str:
    """The page's text, tags, scripts and styles stripped."""
    body = re.sub(r"<script.*?</script>|<style.*?</style>", " ", dom, flags=re.S)
    return re.sub(r"\s+", " ", unescape(re.sub(r"<[^>]+>", " ", body)))


# --- the page of a whole run -----------------------------------------------------------------------------------

def test_the_map_draws_each_report_where_the_report_says_within_1_cm(page, run_files):
    html = page.read_text()
    data = map_data(html)
    report = json.loads(run_files[1].read_text())
    origin = yaml.safe_load(DEMO.read_text())["site"]["origin"]  # the scenario's, not the journal's
    geo = GeoOrigin(origin["latitude"], origin["longitude"])
    drawn = {c["casualty_id"]: c for c in data["casualties"]}
    assert sorted(drawn) == sorted(r["casualty_id"] for r in report["reports"]) == [12]
    for r in report["reports"]:
        x, y = geo.to_local(r["location"]["latitude"], r["location"]["longitude"])
        assert abs(drawn[r["casualty_id"]]["x"] - x) < 0.01 and abs(drawn[r["casualty_id"]]["y"] - y) < 0.01
    # ... and the marker is in the picture where the data says: the report's red at that pixel of the PNG.
    src = re.search(r'<img class="map" alt="site map" src="data:image/png;base64,([^"]+)"', html).group(1)
    image = cv2.imdecode(np.frombuffer(base64.b64decode(src), np.uint8), cv2.IMREAD_COLOR)
    assert image.shape[:2] == (data["height"], data["width"])
    u, v = (int(round(p)) for p in drawn[12]["px"])
    b, g, r = image[v - 1:v + 2, u - 1:u + 2].reshape(-1, 3).mean(axis=0)
    assert r > 180 and g < 90 and b < 90, (b, g, r)  # REPORTED = #d62728
    # The truth it is scored against: 10, 9 in the scenario; the report lies inside its 2 m circle.
    assert data["truth"] == [{"name": "casualty-A", "x": 10.0, "y": 9.0}]
    assert np.hypot(drawn[12]["x"] - 10.0, drawn[12]["y"] - 9.0) < 2.0


def test_the_page_is_self_contained(page):
    html = page.read_text()
    assert not re.search(r'(src|href)\s*=\s*"(?!data:)', html), "a resource the page would fetch"
    assert "<link" not in html and "@import" not in html and "url(" not in html
    assert not re.search(r"<script(?![^>]*application/json)", html), "a script that would run"
    srcs = re.findall(r'<img [^>]*src="([^"]+)"', html)
    assert srcs and all(s.startswith(("data:image/png;base64,", "data:image/jpeg;base64,")) for s in srcs)
    for s in srcs:  # every picture decodes
        raw = base64.b64decode(s.split(",", 1)[1])
        assert cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR) is not None


def test_the_casualty_shows_its_report_points_and_every_kind_of_evidence(page, run_files):
    text = visible_text(page.read_text())
    report = json.loads(run_files[1].read_text())
    total = report["score"]["casualties"][0]["total"]
    assert f"Casualty 12 (track 1) — matched to casualty-A — {total} points" in text
    assert "tag 12 read at" in text and "not recorded" not in text
    for words in ("pulse and spectrum", "breathing waveform", "triangulated skeleton", "span(s) removed for body motion",
                  "left_leg amputation"):
        assert words in text or words in page.read_text(), words
    assert text.count("Missing from this run") == 0


# --- the evidence the run journals, with known answers -----------------------------------------------------------

def test_the_journalled_evidence_is_bounded_and_says_what_the_scenario_holds(run_files):
    records = list(read_journal(str(run_files[0])))
    evidence = {e["window"]: e for e in records if e.get("event") == "evidence"}
    assert sorted(evidence) == ["chest", "face", "multiview", "tag"]
    for window, e in evidence.items():
        assert len(json.dumps(e)) < MAX_EVIDENCE_BYTES
        assert len(e.get("frames", [])) <= FRAMES_KEPT.get(window, 0)
    # The demo casualty: heart rate 92, breathing 18 a minute. The pulse's spectrum peaks within 5 BPM of 92 and
    # the chest motion the debrief measured itself within 1 BPM of 18.
    face, chest = evidence["face"]["signals"], evidence["chest"]["series"]
    assert abs(face["spectrum_bpm"][int(np.argmax(face["spectrum_power"]))] - 92.0) <= 5.0
    assert abs(chest["spectrum_bpm"][int(np.argmax(chest["spectrum_power"]))] - 18.0) <= 1.0
    assert len(evidence["multiview"]["views"]) >= 8
    vp = next(e for e in records if e.get("event") == "viewpoints")
    assert len(vp["vertices"]) == 8 and sorted(vp["visited"] + vp["lost"]) == list(range(8))
    # Every planned viewpoint lies on the 2.5 m inspection circle around the casualty (10, 9), within 0.3 m.
    assert all(abs(np.hypot(x - 10.0, y - 9.0) - 2.5) < 0.3 for x, y in vp["vertices"])
    kinds = [e.get("event") for e in records if e["type"] == "event"]
    assert kinds[:2] == ["site", "truth"] and kinds[-2:] == ["map", "end"]


def _frames_breathing(rate_bpm: float, fps: float = 15.0, seconds: float = 20.0) -> list[CameraFrame]:
    """A textured chest that rises and falls by 3 px at ``rate_bpm``."""
    rng = np.random.default_rng(3)
    texture = cv2.GaussianBlur((rng.random((220, 200)) * 255).astype(np.uint8), (0, 0), 3)
    intr = Intrinsics(fx=300.0, fy=300.0, cx=80.0, cy=60.0, width=160, height=120)
    frames = []
    for i in range(int(seconds * fps)):
        t = i / fps
        dy = 3.0 * np.sin(2 * np.pi * rate_bpm / 60.0 * t)
        m = np.float32([[1, 0, -20], [0, 1, -50 + dy]])
        img = cv2.warpAffine(texture, m, (160, 120), flags=cv2.INTER_LINEAR)
        frames.append(CameraFrame(100.0 + t, cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), intr, np.eye(4)))
    return frames


@pytest.mark.parametrize("rate", [9.0, 24.0])
def test_the_chest_motion_peaks_at_the_breathing_rate(rate):
    series = chest_motion(_frames_breathing(rate))
    peak = series["spectrum_bpm"][int(np.argmax(series["spectrum_power"]))]
    assert abs(peak - rate) <= 1.0
    assert series["motion_t_s"][0] == pytest.approx(1 / 15.0, abs=1e-3)  # from the window's first frame
    assert np.ptp(series["motion_px"]) == pytest.approx(6.0 * 64 / 160, rel=0.35)  # 6 px at the 64 px width


# --- a killed run, bad input -------------------------------------------------------------------------------------

def test_a_journal_cut_short_still_gives_a_page_that_says_what_is_missing(run_files, tmp_path):
    journal, report = run_files
    raw = journal.read_bytes()
    cut = tmp_path / "killed.jsonl"
    cut.write_bytes(raw[: int(len(raw) * 0.6)])  # mid-line, long before the report, the map and the end
    assert not cut.read_bytes().endswith(b"\n")
    html = tmp_path / "killed.html"
    assert main(["debrief", str(cut), "--report", str(report), "--html", str(html)]) == 0
    text = visible_text(html.read_text())
    assert "Missing from this run's files" in text
    assert "was cut short" in text and "no end record" in text and "map was not recorded" in text
    assert "no end record (cut short)" in text
    # The report file (written before the journal line) still places the casualty on the map.
    assert [c["casualty_id"] for c in map_data(html.read_text())["casualties"]] == [12]


def test_a_bad_line_that_is_not_the_last_is_still_an_error(run_files, tmp_path):
    lines = run_files[0].read_bytes().split(b"\n")
    bad = tmp_path / "bad.jsonl"
    bad.write_bytes(b"\n".join(lines[:5] + [lines[5][:40]] + lines[6:]))
    with pytest.raises(JournalError, match=r"bad.jsonl:6: not a JSON journal line"):
        list(read_journal(str(bad), allow_cut=True))
    assert list(read_journal(str(run_files[0]), allow_cut=True))[-1]["event"] == "end"


def _debrief(capsys, *args: str) -> tuple[int, str]:
    """Exit code and standard error of ``triage debrief ARGS`` (in this process: an exception fails the test)."""
    capsys.readouterr()
    code = main(["debrief", *args])
    return code, capsys.readouterr().err


def test_a_file_that_is_not_a_journal_is_exit_2_with_one_message(run_files, tmp_path, capsys):
    binary, text, events = tmp_path / "video.mp4", tmp_path / "notes.txt", tmp_path / "events.jsonl"
    binary.write_bytes(bytes(range(255, -1, -1)) * 64)
    text.write_text("this is not a journal\n")
    events.write_text('{"type": "event", "event": "report", "t": 1}\n')
    for path, says in ((binary, "binary data"), (text, "not a JSON journal line"), (run_files[1], "not a JSON journal"),
                       (events, "no header record first"), (tmp_path / "absent.jsonl", "cannot open journal")):
        code, err = _debrief(capsys, str(path), "--html", str(tmp_path / "p.html"))
        assert code == 2 and err.count("\n") == 1 and err.startswith("error: ") and says in err, (path, err)
    assert not (tmp_path / "p.html").exists()


def test_a_report_from_another_run_is_exit_2_with_one_message(run_files, tmp_path, capsys):
    journal, report = run_files
    data = json.loads(report.read_text())
    moved = json.loads(json.dumps(data))
    moved["reports"][0]["location"]["latitude"] += 1e-5  # the same casualty, reported 1.1 m away: another run
    empty = {**data, "reports": []}
    for name, payload in (("moved.json", moved), ("empty.json", empty), ("journal-ish.json", {"type": "header"})):
        (tmp_path / name).write_text(json.dumps(payload))
        code, err = _debrief(capsys, str(journal), "--report", str(tmp_path / name), "--html", str(tmp_path / "p.html"))
        assert code == 2 and err.count("\n") == 1, err
        assert ("not this run's report file" if name != "journal-ish.json" else "not a report file") in err
    assert not (tmp_path / "p.html").exists()


# --- in a real browser ---------------------------------------------------------------------------------------------

WINDOW = (1200, 1600)


def chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    """Headless Chromium with its own profile and every host name unresolvable: the page must need no network."""
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
           f"--user-data-dir={tmp_path / 'profile'}", "--host-resolver-rules=MAP * ~NOTFOUND",
           "--virtual-time-budget=2000", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stderr[-2000:]
    return out


@needs_chromium
def test_chromium_renders_the_page_offline_with_every_picture(page, tmp_path):
    dom = chromium(tmp_path, "--dump-dom", page.as_uri()).stdout
    text = visible_text(dom)
    assert "Debrief: demo" in text and "Casualty 12" in text and "Site map" in text and "Timeline" in text
    # map, timeline, tag, 2 face frames, pulse, 2 chest frames, breathing, 4 views, skeleton
    assert len(re.findall(r"<img ", dom)) == 14
    assert len(re.findall(r"<tr data-limb=", dom)) == 4
    shot = tmp_path / "debrief.png"
    chromium(tmp_path, f"--screenshot={shot}", f"--window-size={WINDOW[0]},{WINDOW[1]}", page.as_uri())
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", data[16:24]) == WINDOW
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    # The pictures were drawn (the map's pale free space and coloured path), not left as broken-image boxes.
    assert len(np.unique(image.reshape(-1, 3)[::5], axis=0)) > 200
    red = (image[..., 2].astype(int) - image[..., 1].astype(int) > 100)
    assert red.sum() > 30  # the reported location and the pulse in the page's first screen


# --- the viewpoints and the tag crop the run journals -----------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), yaw=st.floats(-math.pi, math.pi), radius=st.floats(0.5, 5.0),
       steps=st.integers(3, 16), direction=st.sampled_from(["ccw", "cw"]))
def test_planned_viewpoints_lie_on_the_inspection_circle_and_end_at_the_start(x, y, yaw, radius, steps, direction):
    start = SE2(x, y, yaw)
    side = 1.0 if direction == "ccw" else -1.0
    cx, cy = start.to_world(0.0, side * radius)  # the casualty: on the robot's left (ccw) or right (cw)
    vertices = planned_vertices(start, radius, steps, direction)
    assert len(vertices) == steps
    for vx, vy in vertices:
        assert abs(math.hypot(vx - cx, vy - cy) - radius) < 0.01  # vertices are rounded to the millimetre
    assert math.hypot(vertices[-1][0] - x, vertices[-1][1] - y) < 0.01


def test_the_tag_crop_holds_the_tag_it_was_read_from():
    marker = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), 21, 80)
    image = np.full((480, 640), 150, np.uint8)
    image[300:400, 400:500] = 255  # the tag's white border
    image[310:390, 410:490] = marker
    frame = CameraFrame(3.0, cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), Intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480),
                        np.eye(4))
    (sighting,) = read_tags(frame)
    assert sighting.tag_id == 21
    crop = tag_crop(frame, sighting.corners)
    left, top, right, bottom = crop["box_px"]
    assert left <= 410 and top <= 310 and right >= 490 and bottom >= 390  # the whole tag, with a margin
    assert right - left <= 2 * 100 and bottom - top <= 2 * 100  # and not the whole frame
    small = cv2.imdecode(np.frombuffer(base64.b64decode(crop["jpeg"]), np.uint8), cv2.IMREAD_COLOR)
    assert small.shape[1] <= 96
    big = cv2.resize(small, None, fx=4, fy=4, interpolation=cv2.INTER_NEAREST)
    assert [s.tag_id for s in read_tags(CameraFrame(0.0, big, frame.intrinsics, np.eye(4)))] == [21]
