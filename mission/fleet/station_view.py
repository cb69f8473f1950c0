"""The operator station's live view (rich): a panel per robot, the fused casualty table, each robot's link.

Rendered from the station's state on the station's thread; the same renderable serves ``triage station``.
"""

from __future__ import annotations

import math

from rich.columns import Columns
from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from mission.fleet.station import RobotView, Station

ARROWS = "↑↗→↘↓↙←↖"  # the gimbal's yaw relative to the robot's front, in eighths (front is up)
LINK_STYLE = {"up": "green", "silent": "red", "finished": "blue"}


def compass(yaw_rad: float) -> str:
    """An arrow and degrees for the gimbal's yaw (positive to the left, as the joint angles are)."""
    deg = math.degrees(yaw_rad)
    return f"{ARROWS[round(-deg / 45.0) % 8]} {deg:+.0f}°"


def robot_panel(view: RobotView, now: float) -> Panel:
    """One robot: link, pose, behaviour, window countdown, compass, holds, queued results."""
    s = view.state
    link = Text(view.link + ("" if view.present else " (token gone)"), style=LINK_STYLE.get(view.link, ""))
    lines = [Text.assemble("link ", link, f"   heard {now - view.last_heard:.1f} s ago")]
    if s is not None:
        window = f"{s.window} {s.window_left_s:.0f} s left" if s.window and s.window_left_s is not None else "-"
        lines += [Text(f"pose ({s.x:.1f}, {s.y:.1f}) yaw {math.degrees(s.yaw):.0f}°   left {s.remaining_s:.0f} s"),
                  Text(f"doing {s.behaviour or '-'}   inspecting {s.inspecting or '-'}"),
                  Text(f"window {window}   gimbal {compass(s.gimbal_yaw)}"),
                  Text(f"holds {view.holds or '-'}   queued results {s.queued_results}   dropped {s.dropped}")]
    return Panel(Group(*lines), title=view.name, width=58)


def casualty_table(station: Station) -> Table:
    """The fused casualty list: where, whose tracks, who holds it, who inspected and reported it."""
    table = Table(title="casualties", expand=False)
    for col in ("id", "x", "y", "holder", "tracks", "inspected by", "reported by", "casualty_id"):
        table.add_column(col)
    for row in station.table():
        table.add_row(str(row["casualty"]), f"{row['x']:.1f}", f"{row['y']:.1f}", row["holder"] or "-",
                      " ".join(row["tracks"]), " ".join(row["inspected_by"]) or "-", row["reported_by"] or "-",
                      str(row["casualty_id"] or "-"))
    return table


def render(station: Station) -> Group:
    """The whole view."""
    panels = [robot_panel(v, station.now) for _, v in sorted(station.robots.items())]
    footer = Text(f"t {station.now:.1f} s   reports {len(station.reports)}   dropped messages {station.drops.total}"
                  f"   duplicates {station.duplicates}")
    return Group(Columns(panels) if panels else Text("no robot yet"), casualty_table(station), footer)
