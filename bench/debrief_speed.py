"""``triage debrief`` on a site_12 journal: seconds per stage and the page's size, against reading the journal.

The baseline, run in the same process on the same file (this machine is shared and noisy), is one pass of
``read_journal`` over the journal: the least any tool reading the run must do. Wall and CPU seconds are both
printed: on a loaded machine the CPU seconds say what the command costs, the wall seconds what it took. The acceptance line is the
whole command under 30 s and the page under 20 MB.
Run: ``python bench/debrief_speed.py [RUN.jsonl OUT.json]``; without files it runs site_12 first (a few
minutes) with ``--journal`` and ``--report`` into a temporary folder.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]
sys.path.insert(0, str(ROOT))

from mission.journal import read_journal  # noqa: E402

LIMIT_S, LIMIT_MB = 30.0, 20.0


def site_12_run(folder: Path) -> tuple[Path, Path]:
    """Run site_12 headless with a journal and a report file in ``folder``."""
    journal, report = folder / "run.jsonl", folder / "out.json"
    subprocess.run([sys.executable, "-m", "mission.cli", "run", str(ROOT / "scenarios" / "site_12.yaml"),
                    "--headless", "--journal", str(journal), "--report", str(report)], cwd=ROOT, check=False,
                   stdout=subprocess.DEVNULL)
    return journal, report


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        if len(sys.argv) == 3:
            journal, report = Path(sys.argv[1]), Path(sys.argv[2])
        else:
            print("running site_12 for its journal ...", flush=True)
            journal, report = site_12_run(Path(tmp))
        html = Path(tmp) / "debrief.html"

        t0, c0 = time.perf_counter(), time.process_time()
        records = sum(1 for _ in read_journal(str(journal)))
        baseline, baseline_cpu = time.perf_counter() - t0, time.process_time() - c0

        import matplotlib
        matplotlib.use("Agg")
        from mission.debrief import page, plots
        from mission.debrief.model import build

        stages: dict[str, tuple[float, float]] = {}

        def timed(name, fn):
            t, c = time.perf_counter(), time.process_time()
            value = fn()
            stages[name] = (time.perf_counter() - t, time.process_time() - c)
            return value

        model = timed("read journal + report into the model", lambda: build(str(journal), str(report)))
        site = timed("site map", lambda: plots.site_map(model))
        line = timed("timeline", lambda: plots.timeline(model))
        text = timed(f"per-casualty plots and HTML ({len(model.casualties)} casualties)",
                     lambda: page.render(model, site_map=site, timeline=line, pulse=plots.pulse,
                                         breathing=plots.breathing, skeleton=plots.skeleton))
        html.write_text(text)

        t, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        out = subprocess.run([sys.executable, "-m", "mission.cli", "debrief", str(journal), "--report", str(report),
                              "--html", str(html)], cwd=ROOT, capture_output=True, text=True)
        command = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        command_cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)

    print(f"journal {journal}: {journal.stat().st_size / 1e6:.1f} MB, {records} records; "
          f"page {len(text.encode()) / 1e6:.2f} MB (limit {LIMIT_MB:g} MB)")
    print(f"{'stage':<58} {'wall s':>7} {'cpu s':>7} {'cpu x baseline':>15}")
    print(f"{'baseline: read_journal over the file':<58} {baseline:7.2f} {baseline_cpu:7.2f} {1.0:15.1f}")
    for name, (wall, cpu) in stages.items():
        print(f"{name:<58} {wall:7.2f} {cpu:7.2f} {cpu / baseline_cpu:15.1f}")
    wall, cpu = (sum(v[i] for v in stages.values()) for i in (0, 1))
    print(f"{'all stages, in process':<58} {wall:7.2f} {cpu:7.2f} {cpu / baseline_cpu:15.1f}")
    print(f"{'triage debrief as a command (interpreter + imports)':<58} {command:7.2f} {command_cpu:7.2f} "
          f"{command_cpu / baseline_cpu:15.1f}")
    print(f"command exit {out.returncode}: {out.stdout.strip() or out.stderr.strip()}")
    print(f"acceptance: under {LIMIT_S:g} s: {'yes' if command < LIMIT_S else 'NO'}; "
          f"under {LIMIT_MB:g} MB: {'yes' if len(text.encode()) / 1e6 < LIMIT_MB else 'NO'}")


if __name__ == "__main__":
    main()
