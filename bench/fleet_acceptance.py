"""Issue 29's acceptance runs: site_24_two against one robot, a robot SIGKILLed at 600 s, a 60 s link cut.

    python bench/fleet_acceptance.py [--scenario PATH] [--seeds 0,1,2] [--only NAME ...] [--no-skills]

Runs (each a real fleet: one process per robot plus the station, Zenoh on loopback, lockstep clock):
  one-SEED   the first robot alone on the same site and seed (``run_mission``, no fleet machinery)
  two-SEED   both robots through the station
  kill       two robots, the second SIGKILLed when the station's clock reaches 600 s (first seed)
  cut        two robots, the first robot's station link cut for 60 s at 300 s (first seed)
Prints per run: true casualties reported (reports matched to truth), reports sent, score, casualties that two
robots inspected, report ids sent twice, results the robots sent that the station never acknowledged, and
for ``kill`` when the killed robot's holds moved. Then the acceptance lines with their verdicts.
``--no-skills`` runs the capture windows (timed as ever) without their analyses: the counts the allocation
decides stay meaningful, the run is several times cheaper, the vitals are not scored.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from backends.sim import load_scenario, run_mission, simulated_skills  # noqa: E402
from backends.sim.fleet import FleetResult, run_fleet  # noqa: E402
from mission.fleet.robot_link import INCOMPLETE  # noqa: E402

KILL_AT_S = 600.0
CUT = (300.0, 60.0)
SILENCE_S = 30.0


def one(path: str, seed: int, skills: bool) -> dict:
    scenario = load_scenario(path, [("seed", str(seed))])
    mine = scenario.for_robot(scenario.robots[0][0])
    result = run_mission(mine, skills=simulated_skills(mine.world.casualties, mine.seed) if skills else None)
    ids = [r["casualty_id"] for r in result.reports]
    whole = sum(1 for n in result.casualties if not any(f.startswith(INCOMPLETE) for f in n["failures"]))
    return {"inspected": whole, "matched": result.score["matched"], "reports": len(ids), "score": result.score["total"],
            "both": 0, "twice": len(ids) - len(set(ids)), "unacked": 0, "note": ""}


def fleet_row(result: FleetResult, note: str = "") -> dict:
    ids = [r["casualty_id"] for r in result.reports]
    unacked = sum(len(a.get("unacked", [])) for a in result.robots.values())
    return {"inspected": result.inspected(), "matched": result.score["matched"], "reports": len(ids),
            "score": result.score["total"], "both": len(result.inspected_by_two()), "twice": len(ids) - len(set(ids)), "unacked": unacked,
            "note": note}


def two(path: str, seed: int, skills: bool, **kw) -> FleetResult:
    return run_fleet(load_scenario(path, [("seed", str(seed))]), [("seed", str(seed))], skills=skills,
                     silence_timeout_s=SILENCE_S, **kw)


def kill(path: str, seed: int, skills: bool) -> dict:
    victim = load_scenario(path).robots[1][0]
    killed: list[float] = []

    def on_tick(k: int, t: float, procs: dict) -> None:
        if t >= KILL_AT_S and not killed and victim in procs:
            os.kill(procs[victim].pid, signal.SIGKILL)
            killed.append(t)

    result = two(path, seed, skills, on_tick=on_tick)
    silent = next((e for e in result.events if e["robot"] == victim and e["event"] == "silent"), None)
    moved = f"holds {silent['holds']} freed at {silent['t']:.1f} s ({silent['t'] - killed[0]:.1f} s after the kill)" \
        if silent and killed else "no silence seen"
    return fleet_row(result, f"{victim} killed at {killed[0] if killed else '?'} s; {moved}") | {
        "freed_after_s": silent["t"] - killed[0] if silent and killed else None}


def cut(path: str, seed: int, skills: bool) -> dict:
    robot = load_scenario(path).robots[0][0]
    result = two(path, seed, skills, cuts={robot: [CUT]})
    sent = sum(a.get("results_sent", 0) for a in result.robots.values())
    log = result.robots[robot].get("link_log", [])
    return fleet_row(result, f"{robot} cut {CUT[1]:.0f} s at {CUT[0]:.0f} s; {sent} results sent, "
                             f"resent {result.duplicates['resent']}, log {log[:3]}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "site_24_two.yaml"))
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--only", nargs="*", default=[], help="run names or kinds (one, two, kill, cut)")
    p.add_argument("--no-skills", action="store_true")
    p.add_argument("--save", metavar="DIR", help="also write each run's row to DIR/NAME.json (runs split over processes)")
    p.add_argument("--summary", metavar="DIR", help="print the table and verdicts from the rows saved in DIR, run nothing")
    args = p.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    skills = not args.no_skills
    runs: list[tuple[str, object]] = []
    for s in seeds:
        runs += [(f"one-{s}", lambda s=s: one(args.scenario, s, skills)),
                 (f"two-{s}", lambda s=s: fleet_row(two(args.scenario, s, skills)))]
    runs += [("kill", lambda: kill(args.scenario, seeds[0], skills)), ("cut", lambda: cut(args.scenario, seeds[0], skills))]
    wanted = [(n, f) for n, f in runs if not args.only or n in args.only or n.split("-")[0] in args.only]
    rows: dict[str, dict] = {}
    if args.summary:
        wanted = []
        for f in sorted(Path(args.summary).glob("*.json")):
            rows[f.stem] = json.loads(f.read_text())
    print(f"{'run':8} {'inspected':>9} {'matched':>7} {'reports':>7} {'score':>5} {'both':>4} {'twice':>5} {'unacked':>7} {'wall s':>7}  note",
          flush=True)
    for name, fn in wanted:
        start = time.perf_counter()
        row = fn()
        row["wall_s"] = time.perf_counter() - start
        rows[name] = row
        if args.save:
            Path(args.save).mkdir(parents=True, exist_ok=True)
            (Path(args.save) / f"{name}.json").write_text(json.dumps(row))
    for name, row in rows.items():
        print(f"{name:8} {row['inspected']:9d} {row['matched']:7d} {row['reports']:7d} {row['score']:5d} {row['both']:4d} {row['twice']:5d} "
              f"{row['unacked']:7d} {row['wall_s']:7.1f}  {row['note']}", flush=True)
    print()
    seeds = sorted({int(n.split("-")[1]) for n in rows if n.startswith(("one-", "two-"))}) or seeds
    ratios = [rows[f"two-{s}"]["inspected"] / max(rows[f"one-{s}"]["inspected"], 1) for s in seeds
              if f"two-{s}" in rows and f"one-{s}" in rows]
    if ratios:
        print(f"two robots / one robot, casualties inspected and reported: {', '.join(f'{r:.2f}' for r in ratios)} "
              f"(need >= 1.8 each): {'PASS' if min(ratios) >= 1.8 else 'FAIL'}")
    fleet = [r for n, r in rows.items() if not n.startswith("one")]
    if fleet:
        print(f"no casualty inspected by both (fleet runs): {'PASS' if all(r['both'] == 0 for n, r in rows.items() if n.startswith('two')) else 'FAIL'}"
              f"; no report sent twice: {'PASS' if all(r['twice'] == 0 for r in fleet) else 'FAIL'}")
    if "kill" in rows:
        base = rows.get(f"one-{seeds[0]}", {}).get("inspected")
        k = rows["kill"]
        ok = k["freed_after_s"] is not None and k["freed_after_s"] <= SILENCE_S + 1.0 and (base is None or k["inspected"] >= base)
        print(f"kill: holds freed {k['freed_after_s']} s after the kill (timeout {SILENCE_S:.0f} s), "
              f"{k['inspected']} inspected vs one robot {base}: {'PASS' if ok else 'FAIL'}")
    if "cut" in rows:
        c = rows["cut"]
        print(f"cut: results never acknowledged {c['unacked']}, reports sent twice {c['twice']}: "
              f"{'PASS' if c['unacked'] == 0 and c['twice'] == 0 else 'FAIL'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
