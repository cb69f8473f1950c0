"""How long one redraw of the operator screen takes, at 80 x 24 and 160 x 50, for a site_12-sized snapshot.

The baseline, run in the same process, is rich filling the same screen with an empty layout: the ratio says
what the tree folding, the casualty table, the site map and the dial add to the cost of drawing at all. The
live view redraws at most ``REDRAW_HZ`` times a wall second, so a redraw well under 1 / REDRAW_HZ keeps up.

    python bench/live_view_speed.py [--repeat 30]
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rich.console import Console  # noqa: E402
from rich.layout import Layout  # noqa: E402

from mission.outputs import REDRAW_HZ  # noqa: E402
from mission.terminal import render  # noqa: E402


def snapshot() -> dict:
    """A site_12-like instant: the multi-view window of the third casualty, 12 casualties, a fault."""
    nodes = [[0, "Mission", "RUNNING", ""], [1, "Setup", "SUCCESS", ""]]
    nodes += [[2, n, "SUCCESS", "done"] for n in ("Connect", "Power on", "Stand", "Gimbal home")]
    nodes += [[1, "Triage", "RUNNING", ""], [2, "Detect people", "RUNNING", "12 people tracked"],
              [2, "Georeference", "RUNNING", ""], [2, "Time budget", "RUNNING", "900 s left"],
              [3, "Health guard", "RUNNING", ""], [4, "Until all reported", "RUNNING", ""], [5, "Cycle", "RUNNING", ""],
              [6, "Next casualty", "RUNNING", ""], [7, "Select casualty", "SUCCESS", ""],
              [7, "Keep the report", "RUNNING", ""], [8, "Inspect", "RUNNING", ""]]
    for window in ("Face", "Chest"):
        nodes += [[9, f"{window} window", "SUCCESS", ""], [10, f"{window} capture", "SUCCESS", ""],
                  [11, f"{window} timer", "SUCCESS", ""], [11, f"Track {window.lower()}", "INVALID", ""],
                  [11, f"{window} frames", "INVALID", ""], [10, f"Analyse {window.lower()}", "SUCCESS", ""]]
    nodes += [[9, "Multi-view window", "RUNNING", ""], [10, "Multi-view capture", "RUNNING", ""]]
    nodes += [[11, n, "RUNNING", "…"] for n in ("Polygon walk", "Arm gaze", "Track hip", "Watch for tag", "Multi-view frames")]
    nodes += [[10, "Analyse multi-view", "INVALID", ""], [7, "Collect analyses", "INVALID", ""],
              [7, "Report", "INVALID", ""], [6, "Explore", "SUCCESS", ""], [1, "Flush reports", "INVALID", ""]]
    states = ["reported", "inspecting", "pending"]
    casualties = [{"track": k, "casualty_id": 1000 + k if k % 4 == 0 else k + 10, "id_source": "track" if k % 4 == 0 else "tag",
                   "state": states[min(k, 2)] if k < 3 else states[k % 3 if k % 3 != 1 else 2],
                   "odom": [3.0 * k, 2.0 + 2.0 * k], "fields": {"hr": 70 + k, "rr": 14}} for k in range(12)]
    return {"t": 412.0, "nodes": nodes, "casualties": casualties, "reports": 2, "paused": "",
            "window": {"name": "multiview", "remaining_s": 41.0, "instruction": "walk the polygon",
                       "progress": "viewpoint 3 of 8", "estimated": True},
            "gimbal": {"yaw_deg": 35.0, "limit_deg": 170.0},
            "robot": {"x": 14.0, "y": 9.0, "yaw_deg": 30.0, "state": "standing"},
            "site": {"fence": [[0.0, 0.0], [40.0, 0.0], [40.0, 30.0], [0.0, 30.0]]},
            "events": [[300.1, "FAULT gimbal_camera: no frames for 3.0 s in the face window", "fault"],
                       [320.5, "gimbal_camera back after 20 s", "info"]], "faults": 0}


def per_redraw_ms(make, width: int, height: int, repeat: int) -> float:
    """Median wall milliseconds of one ``Console.print`` of ``make()`` on a terminal of that size."""
    console = Console(file=io.StringIO(), width=width, height=height, force_terminal=True, color_system="truecolor")
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        console.print(make())
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2] * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    args = parser.parse_args()
    snap = snapshot()
    print(f"{'screen':>9} {'empty layout ms':>16} {'operator view ms':>17} {'ratio':>6} {'of a redraw period':>19}")
    for width, height in ((80, 24), (160, 50)):
        base = per_redraw_ms(Layout, width, height, args.repeat)
        view = per_redraw_ms(lambda: render(snap), width, height, args.repeat)
        print(f"{width:>4} x {height:<3} {base:16.2f} {view:17.2f} {view / base:6.1f} {view * REDRAW_HZ / 1000.0:19.2f}")


if __name__ == "__main__":
    main()
