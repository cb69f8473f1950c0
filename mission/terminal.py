"""The operator terminal: a rich live view of the tree, the current window, the site map, the gimbal compass,
the robot and the casualty table, drawn from snapshots and laid out for the terminal's size (80 x 24 up);
``--headless`` prints one line per status change instead."""

from __future__ import annotations

import math
import textwrap
from typing import Any, TextIO

from rich.console import Console, ConsoleOptions, RenderResult
from rich.layout import Layout
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from mission.casualty_view import CASUALTY_LEGEND, CASUALTY_LEGEND_SHORT, ID_NOTE, ODOM_NOTE, casualty_table
from mission.site_map import site_map
from mission.tree_view import TREE_LEGEND, TREE_LEGEND_SHORT, tree_lines

DIAL_W, DIAL_H = 23, 11


def headless_lines(snap: dict[str, Any]) -> list[str]:
    """The lines a headless run prints for this snapshot: one per node whose status changed."""
    return [f"{snap['t']:8.2f}s  {name:<24} {status:<8} {feedback}".rstrip() for name, status, feedback in snap.get("changes", [])]


def outbox_line(snap: dict[str, Any]) -> str:
    """The outbox's queue: how many reports are not yet delivered and how long the oldest has waited ('' without one)."""
    box = snap.get("outbox")
    if not box or box.get("queued") is None:
        return ""
    if not box["queued"]:
        return "outbox: all delivered"
    return f"outbox: {box['queued']} queued, oldest {box['oldest_s'] or 0.0:.0f} s"


class HeadlessPrinter:
    """Observer that prints ``headless_lines``, and the outbox line whenever its queue length changes."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self._queued = 0  # silent until a report is queued

    def __call__(self, snap: dict[str, Any]) -> None:
        for line in headless_lines(snap):
            print(line, file=self.stream)
        queued = (snap.get("outbox") or {}).get("queued")
        if queued is not None and queued != self._queued:
            self._queued = queued
            print(f"{snap['t']:8.2f}s  {outbox_line(snap)}", file=self.stream)


def compass(yaw_deg: float, limit_deg: float) -> Text:
    """The thesis' gimbal dial (2.5): robot front up (blue F), current yaw in red, cable-wrap limits as '|'.

    Yaw is positive to the left, so it is drawn counter-clockwise from the front.
    """
    grid = [[" "] * DIAL_W for _ in range(DIAL_H)]
    styles: dict[tuple[int, int], str] = {}
    cx, cy, rx, ry = DIAL_W // 2, DIAL_H // 2, DIAL_W // 2 - 1, DIAL_H // 2 - 1

    def put(angle_deg: float, ch: str, style: str, scale: float = 1.0) -> None:
        a = math.radians(angle_deg)
        x, y = round(cx - scale * rx * math.sin(a)), round(cy - scale * ry * math.cos(a))
        grid[y][x] = ch
        styles[(y, x)] = style

    for deg in range(0, 360, 15):
        put(deg, "·", "dim")
    for sign in (1, -1):
        put(sign * limit_deg, "|", "bold magenta")
    put(0, "F", "bold blue")
    for s in (0.35, 0.65, 1.0):
        put(yaw_deg, "●" if s == 1.0 else "•", "bold red", s)
    grid[cy][cx] = "+"
    text = Text()
    for y, row in enumerate(grid):
        for x, ch in enumerate(row):
            text.append(ch, styles.get((y, x), ""))
        text.append("\n")
    text.append(f"yaw {yaw_deg:+.0f}°  limit ±{limit_deg:.0f}°", "bold")
    return text


def gimbal_gauge(yaw_deg: float, limit_deg: float, width: int) -> Text:
    """The compass on one line, for a small screen: '|' at each cable-wrap limit, F at the robot's front, the
    yaw as '●'; yaw is positive to the left, so +limit is the left end, as on the dial."""
    n = max(width - 16, 7) | 1  # odd, so F sits in the middle
    limit = max(abs(limit_deg), 1e-6)

    def pos(angle: float) -> int:
        return round((limit - max(min(angle, limit), -limit)) / (2.0 * limit) * (n - 1))
    cells = ["·"] * n
    cells[pos(0.0)] = "F"
    text = Text("gimbal |", "bold magenta")
    yaw_at = pos(yaw_deg)
    for k, ch in enumerate(cells):
        text.append("●" if k == yaw_at else ch, "bold red" if k == yaw_at else "bold blue" if ch == "F" else "dim")
    text.append("|", "bold magenta")
    text.append(f" {yaw_deg:+.0f}°", "bold")
    return text


#: From this many rows of body on, the gimbal gets its dial; below, the one-line gauge.
DIAL_MIN_ROWS = 40
GIMBAL_LEGEND = "gimbal: F robot front, | cable-wrap limit, ● camera yaw"
EVENT_STYLE = {"fault": "bold red", "warn": "yellow", "info": "green"}


def _window_text(window: dict[str, Any] | None) -> Text:
    """The open window in three lines: its name and countdown, its progress, what the operator should see."""
    if not window:
        return Text("no capture window open", "dim")
    progress = window.get("progress", "")
    if progress == "planning":
        when, progress = "planning the walk", ""
    else:
        when = f"{'~' if window.get('estimated') else ''}{window['remaining_s']:.0f} s left"
    lines = [Text.assemble((f"{window['name'].upper()} window  ", "bold cyan"), (when, "bold"))]
    if progress:
        lines.append(Text(progress, "bold"))
    lines.append(Text(window["instruction"], "italic"))
    return Text("\n", no_wrap=True, overflow="ellipsis").join(lines)


def _status_lines(snap: dict[str, Any], rows: int, width: int, gauge: bool) -> Text:
    """The robot's state, the pause, the outbox, the gauge, then as many recent events as fit (newest last)."""
    robot = snap["robot"]
    pose = f"({robot['x']:.1f}, {robot['y']:.1f}) yaw {robot['yaw_deg']:+.0f}°"
    if width >= 44:
        lines = [Text(f"t {snap['t']:.1f} s  pose {pose}")]
        second = Text(f"base {robot['state']} · reports sent {snap['reports']} · q: stop safely")
    else:  # a small screen: the same, said shorter
        lines = [Text(f"t {snap['t']:.1f} s {pose}")]
        second = Text(f"{robot['state']} · {snap['reports']} sent · q: stop")
    lines.append(second)
    if snap.get("paused"):  # journals from before the health guard have no such field
        lines.append(Text(f"PAUSED: {snap['paused']}", "bold red"))
    if outbox_line(snap):
        lines.append(Text(outbox_line(snap), "bold yellow" if snap["outbox"]["queued"] else "green"))
    if gauge:
        lines.append(gimbal_gauge(snap["gimbal"]["yaw_deg"], snap["gimbal"]["limit_deg"], width))
    events = snap.get("events") or []
    room = rows - len(lines)
    shown: list[Text] = []
    for t, text, kind in reversed(events):  # newest first, wrapped to the width, until the panel is full
        wrapped = textwrap.wrap(f"{t:.1f} s {text}", width=max(width, 10), subsequent_indent="  ")
        if len(wrapped) > room - len(shown):
            if shown:
                break
            wrapped = wrapped[:room]
        shown = [Text(w, EVENT_STYLE.get(kind, "")) for w in wrapped] + shown
    if not events and room > 0:
        shown = [Text("no events yet", "dim")]
    lines += shown
    out = Text(no_wrap=True, overflow="ellipsis")
    for k, line in enumerate(lines[:rows]):
        line.truncate(width, overflow="ellipsis")
        out.append_text(line)
        if k < min(rows, len(lines)) - 1:
            out.append("\n")
    return out


def _footer(width: int) -> list[Text]:
    """The legend for what no header says: the odometry column, the ids without a tag, the compass' marks."""
    lines: list[str] = []
    for part in (ODOM_NOTE, ID_NOTE, GIMBAL_LEGEND):
        if lines and len(lines[-1]) + 3 + len(part) <= width:
            lines[-1] += " · " + part
        else:
            lines.append(part)
    return [Text(line, "dim", no_wrap=True, overflow="ellipsis") for line in lines]


class OperatorScreen:
    """The whole operator screen for one snapshot, laid out for the size it is drawn at (80 x 24 and up)."""

    def __init__(self, snap: dict[str, Any]) -> None:
        self.snap = snap

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        yield screen(self.snap, options.max_width, options.height or console.height)


def screen(snap: dict[str, Any], width: int, height: int) -> Layout:
    """The screen for ``snap`` at ``width`` x ``height``: tree and casualties on the left; the window, the site
    map, the gimbal and the robot's state on the right; the legend at the bottom."""
    footer = _footer(width)
    body_h = max(height - len(footer), 12)
    left_w = max(int(width * 0.58), 30)
    right_w = max(width - left_w, 20)
    dial = body_h >= DIAL_MIN_ROWS
    window_h, status_h = (5, 10) if dial else (5, 7)
    gimbal_h = DIAL_H + 3 if dial else 0
    map_h = max(body_h - window_h - status_h - gimbal_h, 4)
    casualties = snap["casualties"]
    casualty_h = min(max(len(casualties), 1) + 3, max(6, int(body_h * 0.45)))
    tree_h = body_h - casualty_h
    wide = left_w >= 70
    tree = Text("\n").join(tree_lines(snap["nodes"], tree_h - 2, left_w - 4))
    map_text, frame = site_map(snap, right_w - 4, map_h - 2)
    fenced = bool((snap.get("site") or {}).get("fence"))  # journals from before the site map have no fence
    map_note = (f"1 cell ≈ {frame.scale:.1f} m · arrow: robot" if fenced else "no geofence in this journal") if frame else ""
    right = [Layout(Panel(_window_text(snap.get("window")), title="window"), size=window_h),
             Layout(Panel(map_text, title="site map", subtitle=map_note), size=map_h)]
    if dial:
        right.append(Layout(Panel(compass(snap["gimbal"]["yaw_deg"], snap["gimbal"]["limit_deg"]), title="gimbal",
                                  subtitle="F front · | limit · ● yaw"), size=gimbal_h))
    faults = snap.get("faults") or 0
    robot_title = Text.assemble("robot", (f" · {faults} fault{'s' if faults > 1 else ''} open", "bold red") if faults else "")
    right.append(Layout(Panel(_status_lines(snap, status_h - 2, right_w - 4, gauge=not dial), title=robot_title),
                        size=status_h))
    layout = Layout()
    layout.split_column(Layout(name="body", size=body_h), Layout(Text("\n").join(footer), name="footer"))
    layout["body"].split_row(Layout(name="main", size=left_w), Layout(name="side"))
    layout["main"].split_column(
        Layout(Panel(tree, title="mission tree", subtitle=TREE_LEGEND if wide else TREE_LEGEND_SHORT), size=tree_h),
        Layout(Panel(casualty_table(casualties, casualty_h - 2, wide=wide), title=f"casualties ({len(casualties)})",
                     subtitle=CASUALTY_LEGEND if wide else CASUALTY_LEGEND_SHORT), size=casualty_h))
    layout["side"].split_column(*right)
    return layout


def render(snap: dict[str, Any]) -> OperatorScreen:
    """The whole operator screen for one snapshot."""
    return OperatorScreen(snap)


def score_table(score: dict[str, Any]) -> Table:
    """The per-casualty score table printed after a simulated run."""
    table = Table(title=f"score {score['total']} ({score['matched']} of {len(score['casualties'])} casualties matched)")
    for col in ("casualty", "id", "points", "golden", "total"):
        table.add_column(col)
    for row in score["casualties"]:
        pts = " ".join(f"{k}{v:+d}" for k, v in row["points"].items()) or "no report"
        if row.get("update"):  # an update's points beside its initial report's
            pts += " | update " + " ".join(f"{k}{v:+d}" for k, v in row["update"].items())
        golden = f"{sum(row['bonus'].values()):+d}" if row.get("bonus") else ""  # the golden-window bonus
        table.add_row(row["casualty"], str(row["casualty_id"] if row["casualty_id"] is not None else "-"), pts, golden,
                      str(row["total"]))
    return table


def print_score(score: dict[str, Any], stream: TextIO) -> None:
    """Print the score table (plain text when the stream is not a terminal)."""
    Console(file=stream, width=120).print(score_table(score))
