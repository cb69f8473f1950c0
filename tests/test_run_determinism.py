"""`triage run` end to end: the same scenario and seed give the same report file, byte for byte; the
journal replays the lines the headless run printed.

The first run is the session's ``demo_run`` (conftest.py: a headless run with a journal, in this process);
the second is made here, in the same process and without a journal, so the bytes must agree after another
run in the process and whether or not a journal is written. Without a journal nothing keeps the debrief's
evidence, so the run does not have it cut (the journalled run's evidence: tests/test_debrief.py)."""

from __future__ import annotations

import re

from mission.behaviours.windows import window_evidence
from mission.cli import main
from mission.skill_process import ProcessSkillExecutor

STATUS_LINE = re.compile(r"^\s*\d+\.\d\ds  \S")  # "   12.35s  Read tag  SUCCESS  tag 12"


def test_same_scenario_same_report_bytes(demo_run, scenario_dir, tmp_path, capsys, monkeypatch):
    submitted = []
    submit = ProcessSkillExecutor.submit

    def recording(self, fn, *args):
        submitted.append(fn)
        return submit(self, fn, *args)
    monkeypatch.setattr(ProcessSkillExecutor, "submit", recording)
    out = tmp_path / "report.json"
    assert main(["run", str(scenario_dir / "demo.yaml"), "--headless", "--report", str(out)]) == 0
    outs = [demo_run.report.read_bytes(), out.read_bytes()]
    assert outs[0] == outs[1]
    assert b'"casualty_id": 12' in outs[0]
    skills = {getattr(fn, "__qualname__", "") for fn in submitted}
    assert {"HeartRateSkill.analyse", "RespirationSkill.analyse", "AmputationSkill.analyse"} <= skills
    assert window_evidence not in submitted  # no journal: no evidence cut


def test_replay_prints_what_the_headless_run_printed(demo_run, capsys):
    status_lines = [line for line in demo_run.stdout.splitlines() if STATUS_LINE.match(line)]
    assert main(["replay", str(demo_run.journal), "--headless", "--speed", "0"]) == 0
    replay_lines = capsys.readouterr().out.splitlines()
    assert len(status_lines) > 50 and status_lines == replay_lines
