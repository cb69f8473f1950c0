"""The live site map: the geofence drawn in braille dots, each casualty as its state's symbol, the robot as an
arrow pointing along its heading, sized to the cells the panel gets.

Everything is in the odometry frame the snapshot gives (the fence is turned into it by the snapshot). A
terminal cell is about twice as tall as it is wide, so a cell covers ``scale`` metres across and twice that
down; a braille character's 2 x 4 dots then sample the fence on a square grid of ``scale / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

from rich.text import Text

from mission.casualty_view import CASUALTY_STATES

#: The robot's glyph by heading, counter-clockwise from east (odometry x) in steps of 45 degrees.
ARROWS = "→↗↑↖←↙↓↘"
_DOT_BITS = ((0x01, 0x08), (0x02, 0x10), (0x04, 0x20), (0x40, 0x80))  # braille dot (row, col) -> bit


@dataclass(frozen=True)
class MapFrame:
    """Where the map's cells lie in metres: the top-left corner, metres per cell across, and the cell counts."""

    x0: float
    y1: float
    scale: float
    cols: int
    rows: int

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """(column, row) of the cell holding point (x, y), row 0 at the top (north); clamped to the map."""
        col = math.floor((x - self.x0) / self.scale)
        row = math.floor((self.y1 - y) / (2.0 * self.scale))
        return min(max(col, 0), self.cols - 1), min(max(row, 0), self.rows - 1)

    def dot(self, x: float, y: float) -> tuple[int, int]:
        """(dot column, dot row) of a point on the braille grid (2 x 4 dots a cell), clamped to the map."""
        col = math.floor((x - self.x0) / (self.scale / 2.0))
        row = math.floor((self.y1 - y) / (self.scale / 2.0))
        return min(max(col, 0), 2 * self.cols - 1), min(max(row, 0), 4 * self.rows - 1)


def map_frame(points: Sequence[Sequence[float]], cols: int, rows: int) -> MapFrame:
    """The frame that fits every point into at most ``cols`` x ``rows`` cells, keeping the site's proportions."""
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    width, height = max(x1 - x0, 1e-6), max(y1 - y0, 1e-6)
    scale = max(width / cols, height / (2.0 * rows)) * (1.0 + 1e-9)  # points on the far edge stay inside
    return MapFrame(x0=x0, y1=y1, scale=scale, cols=min(cols, max(1, math.ceil(width / scale))),
                    rows=min(rows, max(1, math.ceil(height / (2.0 * scale)))))


def robot_glyph(yaw_deg: float) -> str:
    """The arrow nearest the robot's heading."""
    return ARROWS[round(yaw_deg / 45.0) % 8]


def site_map(snap: dict[str, Any], cols: int, rows: int) -> tuple[Text, MapFrame | None]:
    """The map for ``snap`` in at most ``cols`` x ``rows`` cells, and the frame it was drawn in."""
    if cols < 2 or rows < 2:
        return Text(""), None
    robot = snap["robot"]
    fence = [tuple(p) for p in (snap.get("site") or {}).get("fence", [])]
    casualties = [(c["odom"][0], c["odom"][1], c["state"]) for c in snap["casualties"]]
    frame = map_frame(fence + [(robot["x"], robot["y"])] + [(x, y) for x, y, _ in casualties], cols, rows)
    bits = [[0] * frame.cols for _ in range(frame.rows)]
    for (ax, ay), (bx, by) in zip(fence, fence[1:] + fence[:1]):
        steps = max(1, math.ceil(math.hypot(bx - ax, by - ay) / (frame.scale / 4.0)))
        for k in range(steps + 1):
            dc, dr = frame.dot(ax + (bx - ax) * k / steps, ay + (by - ay) * k / steps)
            bits[dr // 4][dc // 2] |= _DOT_BITS[dr % 4][dc % 2]
    glyphs: dict[tuple[int, int], tuple[str, str]] = {}
    for x, y, state in casualties:
        symbol, style, _ = CASUALTY_STATES.get(state, ("?", "", state))
        glyphs[frame.cell(x, y)] = (symbol, style)
    glyphs[frame.cell(robot["x"], robot["y"])] = (robot_glyph(robot["yaw_deg"]), "bold magenta")
    text = Text(no_wrap=True, overflow="crop")
    for r in range(frame.rows):
        run = ""  # fence dots and blanks between two glyphs, appended as one span (a redraw is 12 a second)
        for c in range(frame.cols):
            if (c, r) in glyphs:
                text.append(run, "blue")
                text.append(*glyphs[(c, r)])
                run = ""
            else:
                run += chr(0x2800 + bits[r][c]) if bits[r][c] else " "
        text.append(run + ("\n" if r < frame.rows - 1 else ""), "blue")
    return text, frame
