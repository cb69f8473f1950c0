"""Wall time of a headless simulated mission against the simulated mission time it covers.

    python bench/mission_speed.py [SCENARIO] [--thread]     (default scenarios/site_12.yaml)

Prints one table: the mission's simulated seconds, the wall seconds it took, and their ratio, next to a
baseline measured in the same process (the same scenario with no window skills registered), so the cost of
the skills and of the tree can be read apart on a noisy shared machine. The full mission runs its skills in
a process, as ``triage run`` does; ``--thread`` adds a row with them on a thread (sharing the simulation's
GIL), the way it was before. Target: 20 simulated minutes of site_12 in under 60 s.

Beside the wall time, the CPU seconds each process spent on the run (the mission's process, and the skill
process(es), read from /proc): on a machine other people load, CPU moves far less than wall time, and how it
splits between the processes says which one the other waits for.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from backends.sim import load_scenario, run_mission, simulated_skills  # noqa: E402
from mission import skill_process  # noqa: E402


def worker_cpu_s() -> dict[int, float]:
    """CPU seconds (user + system) so far of each skill process, by pid (Linux /proc; {} before the first job)."""
    pool = skill_process._pool  # the interpreter's shared pool; its worker pids, for the bench only
    out: dict[int, float] = {}
    for pid in list(getattr(pool, "_processes", None) or {}):
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[pid] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return out


def main() -> int:
    args = [a for a in sys.argv[1:] if a != "--thread"]
    path = args[0] if args else str(Path(__file__).resolve().parents[1] / "scenarios" / "site_12.yaml")
    scenario = load_scenario(path)
    rows = []
    runs = [("baseline: no window skills", False, False), ("full mission (default skills)", True, True)]
    if "--thread" in sys.argv[1:]:
        runs.append(("full, skills on a thread", True, False))
    for label, with_skills, in_process in runs:
        skills = simulated_skills(scenario.world.casualties, scenario.seed) if with_skills else {}
        before, cpu0, start = worker_cpu_s(), time.process_time(), time.perf_counter()
        result = run_mission(scenario, skills=skills, skill_process=in_process)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
        workers = sorted(v - before.get(pid, 0.0) for pid, v in worker_cpu_s().items())
        rows.append((label, result.end_time_s, wall, len(result.reports), result.score["total"], cpu,
                     "+".join(f"{w:.1f}" for w in workers if w > 0.05) or "-"))
    base_wall = rows[0][2]
    print(f"scenario {scenario.name}: {path}")
    print(f"{'run':<32}{'sim s':>9}{'wall s':>9}{'sim/wall':>10}{'wall vs baseline':>18}{'reports':>9}{'score':>7}"
          f"{'main CPU s':>12}  skill CPU s")
    for label, sim, wall, reports, score, cpu, skill_cpu in rows:
        print(f"{label:<32}{sim:>9.1f}{wall:>9.2f}{sim / wall:>10.1f}{wall / base_wall:>17.2f}x{reports:>9}{score:>7}"
              f"{cpu:>12.1f}  {skill_cpu}")
    print("target: 1200 simulated s of site_12 in under 60 wall s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
