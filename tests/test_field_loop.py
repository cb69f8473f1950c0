"""The field loop end to end: every device simulated but paced 20 Hz on the wall clock (6x real time), services
on worker threads. Its report has the same fields as the simulated run's, the location within 0.5 m."""

from __future__ import annotations

import json
import math
from pathlib import Path

from hardware.geodesy import GeoOrigin
from mission.cli import main

REPO = Path(__file__).resolve().parents[1]
ORIGIN = GeoOrigin(39.0002, -77.0004)  # robots/demo_mission.yaml


def _reports(path: Path) -> list[dict]:
    return json.loads(path.read_text())["reports"]


def test_the_field_loop_reports_what_the_simulated_run_reports(demo_run, tmp_path, capsys):
    sim, field = demo_run.report, tmp_path / "field.json"  # the simulated run: the session's headless demo run
    journal = tmp_path / "field.jsonl"
    assert main(["field", str(REPO / "robots" / "sim_demo.yaml"), "--headless", "--time-scale", "6",
                 "--report", str(field), "--journal", str(journal)]) == 0
    [a], [b] = _reports(sim), _reports(field)
    assert a["casualty_id"] == b["casualty_id"] == 12
    assert set(a) == set(b), (sorted(a), sorted(b))
    (xa, ya), (xb, yb) = (ORIGIN.to_local(r["location"]["latitude"], r["location"]["longitude"]) for r in (a, b))
    assert math.hypot(xa - xb, ya - yb) <= 0.5
    stats = [json.loads(line) for line in journal.read_text().splitlines() if '"tick_stats"' in line]
    assert stats and stats[0]["ticks"] > 1000 and stats[0]["p50_ms"] is not None
