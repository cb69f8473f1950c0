"""The operator's casualty table: one line per casualty, the one being inspected first, as many as fit.

Each state has a symbol as well as a colour (an operator may not tell yellow from green on a sunlit screen),
the same symbol the site map draws. The columns say what they hold: ``odom`` is the casualty's position in
metres in the robot's odometry frame, and an id marked ``*`` is no tag's: 1000 + the track number.
"""

from __future__ import annotations

from typing import Any

from rich.table import Table
from rich.text import Text

#: state -> (symbol, style, what the legend calls it); the order is the table's.
CASUALTY_STATES: dict[str, tuple[str, str, str]] = {
    "inspecting": ("▶", "bold cyan", "inspecting"),
    "pending": ("○", "yellow", "waiting"),
    "reported": ("✓", "green", "reported"),
    "merged": ("≡", "dim", "merged"),
}
CASUALTY_LEGEND = "  ".join(f"{symbol} {label}" for symbol, _, label in CASUALTY_STATES.values())
CASUALTY_LEGEND_SHORT = "▶ inspect ○ wait ✓ reported ≡ merged"  # for a narrow panel's border
ID_NOTE = "id*: no tag read, 1000 + track"
ODOM_NOTE = "odom: x, y in metres, odometry frame"
_ORDER = {state: k for k, state in enumerate(CASUALTY_STATES)}


def _ordered(casualties: list[dict[str, Any]]) -> list[dict[str, Any]]:
    def key(c: dict[str, Any]) -> tuple[int, int, str]:
        track = c["track"]
        return _ORDER.get(c["state"], len(_ORDER)), track if isinstance(track, int) else 0, str(track)
    return sorted(casualties, key=key)


def casualty_table(casualties: list[dict[str, Any]], rows: int, *, wide: bool) -> Table:
    """The table in at most ``rows`` lines (header included); the last says "… N more" when some are cut."""
    table = Table(box=None, expand=True, pad_edge=False, padding=(0, 1), show_edge=False)
    table.add_column("state" if wide else "", no_wrap=True)
    table.add_column("track", no_wrap=True, justify="right")
    table.add_column("id", no_wrap=True, justify="right")
    table.add_column("odom x, y (m)" if wide else "odom m", no_wrap=True)
    table.add_column("fields", no_wrap=True, overflow="ellipsis", ratio=1)
    ordered = _ordered(casualties)
    if not ordered:
        table.add_row("", "", "", "", Text("none detected yet", "dim"))
        return table
    room = max(rows - 1, 1)  # the header takes a line
    shown = ordered if len(ordered) <= room else ordered[:room - 1]
    for c in shown:
        symbol, style, label = CASUALTY_STATES.get(c["state"], ("?", "", c["state"]))
        cid = c["casualty_id"]
        ident = "-" if cid is None else f"{cid}*" if c.get("id_source") == "track" else str(cid)
        fields = ", ".join(f"{k}={v}" for k, v in c["fields"].items())
        table.add_row(Text(f"{symbol} {label}" if wide else symbol, style), str(c["track"]), ident,
                      f"{c['odom'][0]:.1f}, {c['odom'][1]:.1f}", fields)
    cut = ordered[len(shown):]
    if cut:
        counts: dict[str, int] = {}
        for c in cut:
            counts[c["state"]] = counts.get(c["state"], 0) + 1
        detail = " ".join(f"{n}{CASUALTY_STATES.get(s, (s, '', ''))[0]}" for s, n in counts.items())
        table.add_row(Text("…", "bold"), "", "", "", Text(f"… {len(cut)} more: {detail}", "bold"))
    return table
