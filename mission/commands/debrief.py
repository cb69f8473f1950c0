"""``triage debrief JOURNAL --report FILE --html PAGE``: one self-contained HTML page of a run.

matplotlib is imported only here, when the command runs (``pip install ".[debrief]"``), with its Agg backend:
the page is drawn without a display and nothing else of the CLI pays for it.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from hardware.clock import WallClock
from mission.debrief.model import DebriefError, build
from mission.files import write_text_atomic


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``debrief`` subcommand."""
    p = sub.add_parser("debrief", help="one self-contained HTML page of a run: map, timeline, evidence per casualty")
    p.add_argument("journal", help="JSON-lines journal written by 'triage run --journal'")
    p.add_argument("--report", metavar="FILE", help="the same run's --report file (points, per-casualty notes)")
    p.add_argument("--html", metavar="PAGE", help="where to write the page (default: JOURNAL with .html)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Exit 0 with the page written, 2 for a file that is not a journal or a report of another run, 1 when the
    page cannot be written."""
    wall = WallClock()  # the command's own duration, printed: no mission runs here
    start = wall.now()
    out = args.html or str(Path(args.journal).with_suffix(".html"))
    if os.path.isdir(out):
        print(f"error: {out}: is a folder, not a file", file=sys.stderr)
        return 2
    try:
        model = build(args.journal, args.report)
    except DebriefError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        import matplotlib
    except ImportError:
        print('error: triage debrief needs matplotlib (pip install ".[debrief]")', file=sys.stderr)
        return 1
    matplotlib.use("Agg")
    from mission.debrief import page, plots

    html = page.render(model, site_map=plots.site_map(model), timeline=plots.timeline(model), pulse=plots.pulse,
                       breathing=plots.breathing, skeleton=plots.skeleton)
    try:
        write_text_atomic(out, html)
    except OSError as exc:
        print(f"error: {out}: page not written ({exc.strerror})", file=sys.stderr)
        return 1
    size_mb = len(html.encode("utf-8")) / 1e6
    print(f"{out}: {len(model.casualties)} casualties, {size_mb:.2f} MB, written in {wall.now() - start:.1f} s"
          + (f"; missing: {len(model.missing)} item(s)" if model.missing else ""))
    return 0
