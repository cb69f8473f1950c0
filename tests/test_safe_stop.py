"""SIGINT and SIGTERM during a headless run stop it safely: exit 0, the devices got stop, stow and home, and the
report file and the journal are complete and valid. A second SIGINT exits at once with status 1."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TRIAGE = [sys.executable, "-c", "import sys; from mission.cli import main; sys.exit(main())"]


def _start(args: list[str], tmp_path: Path) -> tuple[subprocess.Popen, Path, Path]:
    journal, report = tmp_path / "run.jsonl", tmp_path / "out.json"
    proc = subprocess.Popen(TRIAGE + args + ["--headless", "--journal", str(journal), "--report", str(report)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, journal, report


def _wait_for(journal: Path, text: str, proc: subprocess.Popen, timeout_s: float = 120.0) -> None:
    """Poll the journal (bounded) until ``text`` appears: the mission is then past setup."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if journal.exists() and text in journal.read_text():
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    proc.kill()
    pytest.fail(f"{text!r} never reached the journal")


def _journal(journal: Path) -> list[dict]:
    return [json.loads(line) for line in journal.read_text().splitlines()]


def _journal_lines(journal: Path) -> list[dict]:
    """The complete lines of a journal whose writer was killed (the last line may be cut)."""
    out = []
    for line in journal.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_field_run_stops_it_safely(tmp_path, sig):
    proc, journal, report = _start(["field", "robots/sim_demo.yaml", "--time-scale", "4"], tmp_path)
    _wait_for(journal, '"Detect people","RUNNING"', proc)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    records = _journal(journal)  # every line parses
    steps = {e["step"]: e["status"] for e in records if e.get("event") == "safe_stop"}
    assert steps["stop base"] == steps["stow arm"] == steps["home gimbal"] == "succeeded", steps
    assert steps["power off and release"] == "succeeded"
    body = json.loads(report.read_text())
    assert set(body) == {"reports", "score", "casualties", "faults", "notes"} and body["notes"] == []
    assert f"{signal.Signals(sig).name}: stopping safely" in err


def test_sigterm_stops_a_simulated_run_safely_too(tmp_path):
    proc, journal, report = _start(["run", "scenarios/demo.yaml"], tmp_path)
    _wait_for(journal, '"Detect people","RUNNING"', proc)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    steps = [e["step"] for e in _journal(journal) if e.get("event") == "safe_stop"]
    assert steps[:4] == ["cancel commands", "stop base", "stow arm", "home gimbal"]
    assert "score" in json.loads(report.read_text())


def test_a_second_sigint_exits_at_once_with_status_1(tmp_path):
    proc, journal, report = _start(["field", "robots/sim_demo.yaml", "--time-scale", "1"], tmp_path)
    _wait_for(journal, '"Detect people","RUNNING"', proc)
    proc.send_signal(signal.SIGINT)
    _wait_for(journal, '"safe_stop"', proc)  # the safe stop has begun (stow and home take seconds at 1x)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert "second SIGINT: exiting now" in err


def test_the_operator_q_in_the_live_view_stops_safely_and_gives_the_terminal_back(tmp_path):
    """The live view on a real pseudo-terminal: 'q' asks for the safe stop; the terminal is cooked again after."""
    import pty
    import termios

    master, slave = pty.openpty()
    journal, report = tmp_path / "run.jsonl", tmp_path / "out.json"
    proc = subprocess.Popen(TRIAGE + ["run", "scenarios/demo.yaml", "--speed", "0", "--journal", str(journal),
                                      "--report", str(report)], cwd=REPO, stdin=slave, stdout=slave,
                            stderr=subprocess.PIPE, text=True)
    def drain() -> None:  # read the screen, as a terminal would, so the live view never blocks on a full pty
        try:
            while os.read(master, 65536):
                pass
        except OSError:
            pass
    import threading

    threading.Thread(target=drain, daemon=True).start()
    try:
        _wait_for(journal, '"Detect people","RUNNING"', proc)
        os.write(master, b"q")
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    steps = [e for e in _journal(journal) if e.get("event") == "safe_stop"]
    assert [s["step"] for s in steps][:4] == ["cancel commands", "stop base", "stow arm", "home gimbal"]
    lflag = termios.tcgetattr(slave)[3]
    assert lflag & termios.ICANON and lflag & termios.ECHO  # cbreak undone
    os.close(slave)


def test_a_run_killed_after_a_report_leaves_a_valid_report_file_with_it(tmp_path):
    report = tmp_path / "out.json"
    report.write_text('{"an earlier run": true}')  # replaced only by a complete file
    proc, journal, report = _start(["run", "scenarios/site_12.yaml"], tmp_path)  # 12 casualties: still running
    _wait_for(journal, '"event":"report"', proc)
    proc.kill()
    proc.wait(timeout=30)
    sent = [e["body"] for e in _journal_lines(journal) if e.get("event") == "report"]
    body = json.loads(report.read_text())
    assert body["score"] is None and body["reports"] and body["reports"] == sent[:len(body["reports"])]
