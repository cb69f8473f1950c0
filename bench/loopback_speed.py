"""The demo on the loopback backend at several time scales, against the simulator backend's run of it.

    python bench/loopback_speed.py [--scales 2,4,6] [--scenario scenarios/demo.yaml]

Baseline, in the same process: ``triage run SCENARIO`` on the simulator (as fast as the machine allows). Then the
same scenario on ``--backend loopback`` (the fakes in their own process, the mission through the real drivers on
the wall clock) at each time scale. Per row: wall seconds and their ratio to the baseline, the mission seconds the
run took, the face window's frame rate (the phone's throughput, the first thing to go on a loaded machine), tick
overruns, whether the report has the simulator's fields, and how far its location is from the simulator's.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from hardware.clock import Stopwatch  # noqa: E402
from hardware.geodesy import GeoOrigin  # noqa: E402
from mission.cli import main  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def one_run(scenario: str, out: Path, extra: list[str]) -> tuple[float, dict, dict]:
    """Wall seconds of one ``triage run``, its report file and its journal's tick statistics."""
    journal = out.with_suffix(".jsonl")
    watch = Stopwatch()
    code = main(["run", scenario, "--headless", "--report", str(out), "--journal", str(journal), *extra])
    seconds = watch.elapsed()
    if code not in (0, 1):
        raise SystemExit(f"triage run {' '.join(extra)} exited {code}")
    stats = next((json.loads(line) for line in journal.read_text().splitlines() if '"tick_stats"' in line), {})
    return seconds, json.loads(out.read_text()), stats


def main_bench() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default=str(REPO / "scenarios" / "demo.yaml"))
    parser.add_argument("--scales", default="2,4,6", help="comma-separated time scales for the loopback runs")
    args = parser.parse_args()
    scales = [float(s) for s in args.scales.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        base_s, base, _ = one_run(args.scenario, Path(tmp) / "sim.json", [])
        rows = []
        for scale in scales:
            seconds, run, stats = one_run(args.scenario, Path(tmp) / f"loop_{scale:g}.json",
                                          ["--backend", "loopback", "--time-scale", f"{scale:g}"])
            rows.append((scale, seconds, run, stats))
    origin = _origin(args.scenario)
    ref = base["reports"][0] if base["reports"] else {}
    print(f"{'backend':<16}{'wall s':>8}{'ratio':>7}{'mission s':>11}{'face fps':>10}{'overruns':>10}"
          f"{'same fields':>13}{'location m':>12}")
    print(f"{'sim':<16}{base_s:>8.1f}{1.0:>7.2f}{'':>11}{_face_fps(base):>10}{'':>10}{'':>13}{'':>12}")
    for scale, seconds, run, stats in rows:
        report = run["reports"][0] if run["reports"] else {}
        same = bool(report) and set(report) == set(ref)
        where = "-"
        if report.get("location") and ref.get("location"):
            (xa, ya), (xb, yb) = (origin.to_local(r["location"]["latitude"], r["location"]["longitude"])
                                  for r in (ref, report))
            where = f"{math.hypot(xa - xb, ya - yb):.2f}"
        print(f"{'loopback x' + format(scale, 'g'):<16}{seconds:>8.1f}{seconds / base_s:>7.2f}"
              f"{stats.get('t', float('nan')):>11.1f}{_face_fps(run):>10}{stats.get('overruns', '-'):>10}"
              f"{'yes' if same else 'no':>13}{where:>12}")
    return 0


def _face_fps(run: dict) -> str:
    """Frames per second of the first casualty's face window, from the window's own diagnostics."""
    for casualty in run.get("casualties", []):
        face = casualty.get("windows", {}).get("face", {})
        frames, seconds = face.get("frames"), face.get("diagnostics", {}).get("duration_s")
        if frames and seconds:
            return f"{frames / seconds:.1f}"
    return "-"


def _origin(scenario: str) -> GeoOrigin:
    """The scenario's site origin, so locations compare in metres."""
    from backends.sim.scenario import load_scenario

    return load_scenario(scenario).world.origin


if __name__ == "__main__":
    raise SystemExit(main_bench())
