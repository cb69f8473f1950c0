"""`triage run` end to end: the same scenario and seed give the same report file, byte for byte; the
journal replays the lines the headless run printed."""

from __future__ import annotations

import re

from mission.cli import main

STATUS_LINE = re.compile(r"^\s*\d+\.\d\ds  \S")  # "   12.35s  Read tag  SUCCESS  tag 12"


def test_same_scenario_same_report_bytes(scenario_dir, tmp_path, capsys):
    scenario = str(scenario_dir / "demo.yaml")
    outs = []
    for n in range(2):
        out = tmp_path / f"report{n}.json"
        assert main(["run", scenario, "--headless", "--report", str(out)]) == 0
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert b'"casualty_id": 12' in outs[0]


def test_replay_prints_what_the_headless_run_printed(scenario_dir, tmp_path, capsys):
    journal = tmp_path / "run.jsonl"
    assert main(["run", str(scenario_dir / "demo.yaml"), "--headless", "--journal", str(journal)]) == 0
    status_lines = [line for line in capsys.readouterr().out.splitlines() if STATUS_LINE.match(line)]
    assert main(["replay", str(journal), "--headless", "--speed", "0"]) == 0
    replay_lines = capsys.readouterr().out.splitlines()
    assert len(status_lines) > 50 and status_lines == replay_lines
