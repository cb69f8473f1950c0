"""``triage run SCENARIO``: run a simulated mission end to end, with the live operator view or headless."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from rich.console import Console
from rich.live import Live

from hardware.clock import WallClock
from mission.journal import Journal
from mission.runner import MissionResult, run_mission
from mission.scenario import Scenario, load_or_explain
from mission.skills_registry import default_skills
from mission.terminal import HeadlessPrinter, print_score, render


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand."""
    p = sub.add_parser("run", help="run a scenario end to end in the simulator and print its score")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--headless", action="store_true", help="print one line per status change, no live view")
    p.add_argument("--report", metavar="FILE", help="write reports, score and per-casualty notes as JSON")
    p.add_argument("--journal", metavar="FILE", help="write every snapshot and event as JSON lines")
    p.add_argument("--speed", type=float, default=20.0,
                   help="live view pace in multiples of real time (0 = as fast as it can draw; default 20)")
    p.set_defaults(handler=run)


class _LiveView:
    """Redraws the operator screen from each snapshot, paced to ``speed`` x real time."""

    def __init__(self, live: Live, speed: float) -> None:
        self.live, self.speed, self.wall = live, speed, WallClock()

    def __call__(self, snap: dict[str, Any]) -> None:
        if self.speed > 0:
            self.wall.sleep_until(snap["t"] / self.speed)
        self.live.update(render(snap))


def run(args: argparse.Namespace) -> int:
    """Exit 0 when the mission finished (and met the scenario's expectations), 2 on bad input, 1 otherwise."""
    scenario = load_or_explain(args.scenario, sys.stderr)
    if scenario is None:
        return 2
    if args.speed < 0:
        print("error: --speed must be 0 or more", file=sys.stderr)
        return 2
    try:
        journal_file = open(args.journal, "w", encoding="utf-8") if args.journal else None
        report_file = open(args.report, "w", encoding="utf-8") if args.report else None
    except OSError as exc:
        print(f"error: {exc.filename}: cannot write ({exc.strerror})", file=sys.stderr)
        return 2
    observers: list = []
    journal = Journal(journal_file) if journal_file else None
    if journal:
        journal.write("header", {"scenario": scenario.name, "path": scenario.path, "seed": scenario.seed})
        observers.append(journal.snapshot)
    live = None
    if args.headless:
        observers.append(HeadlessPrinter(sys.stdout))
    else:
        live = Live(console=Console(), refresh_per_second=12, screen=False, transient=False)
        observers.append(_LiveView(live, args.speed))
    try:
        if live:
            live.start()
        result = run_mission(scenario, skills=default_skills(scenario), observers=observers,
                             journal=journal.event if journal else (lambda e: None))
    finally:
        if live:
            live.stop()
        if journal_file:
            journal_file.close()
    if report_file:
        with report_file:
            json.dump(result.to_json(), report_file, indent=2, sort_keys=True)
            report_file.write("\n")
    print_score(result.score, sys.stdout)
    return _verdict(scenario, result)


def _verdict(scenario: Scenario, result: MissionResult) -> int:
    """1 when the mission failed or missed the scenario's expectations, saying which; else 0."""
    problems = []
    if result.status != "SUCCESS":
        problems.append(f"mission ended {result.status}")
    exp = scenario.expected
    if exp.reported is not None and len(result.reports) < exp.reported:
        problems.append(f"{len(result.reports)} reports sent, {exp.reported} expected")
    if exp.min_score is not None and result.score["total"] < exp.min_score:
        problems.append(f"score {result.score['total']} below the expected {exp.min_score:g}")
    for p in problems:
        print(f"failed: {p}", file=sys.stderr)
    return 1 if problems else 0
