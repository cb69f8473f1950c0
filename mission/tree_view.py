"""The mission tree as the operator sees it: the running branch always on screen, finished and idle ones folded.

A snapshot lists every node ([depth, name, status, feedback], depth first); a 40-node tree does not fit a
terminal, and what the operator needs is what runs now. So a node that is not running is one line with its
children folded; a running node shows its children. When even that is too long, lines go by priority: the
path to the deepest running node and that node's siblings stay, then the other running nodes, then the
others (deepest first); the top of the running path is merged into one breadcrumb line if it must be.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rich.text import Text

STATUS_SYMBOL = {"RUNNING": "▶", "SUCCESS": "✓", "FAILURE": "✗", "INVALID": "○"}
STATUS_STYLE = {"RUNNING": "bold yellow", "SUCCESS": "green", "FAILURE": "bold red", "INVALID": "dim"}
#: What the symbols mean, for the tree panel's border (long form, and the one that fits a narrow panel).
TREE_LEGEND = "▶ running  ✓ done  ✗ failed  ○ not started  ▸n folded"
TREE_LEGEND_SHORT = "▶ run ✓ done ✗ failed ○ idle ▸n folded"


@dataclass
class _Node:
    index: int
    depth: int
    name: str
    status: str
    feedback: str
    parent: int | None
    children: list[int] = field(default_factory=list)


def _nodes(rows: list[list[Any]]) -> list[_Node]:
    """Parent and children links rebuilt from the depth-first list."""
    nodes: list[_Node] = []
    stack: list[int] = []
    for i, (depth, name, status, feedback) in enumerate(rows):
        while stack and nodes[stack[-1]].depth >= depth:
            stack.pop()
        parent = stack[-1] if stack else None
        nodes.append(_Node(i, depth, name, status, feedback, parent))
        if parent is not None:
            nodes[parent].children.append(i)
        stack.append(i)
    return nodes


def _descendants(nodes: list[_Node], i: int) -> int:
    return sum(1 + _descendants(nodes, c) for c in nodes[i].children)


def _visible(nodes: list[_Node]) -> list[int]:
    """The root, and the children of every visible running node (the rest is folded into its parent's line)."""
    out: list[int] = []

    def walk(i: int) -> None:
        out.append(i)
        if nodes[i].status == "RUNNING":
            for c in nodes[i].children:
                walk(c)
    if nodes:
        walk(0)
    return out


def _focus_path(nodes: list[_Node], visible: list[int]) -> list[int]:
    """Root to the deepest running node (the first of the deepest, depth first)."""
    running = [i for i in visible if nodes[i].status == "RUNNING"]
    if not running:
        return [0] if nodes else []
    leaf = max(running, key=lambda i: (nodes[i].depth, -i))
    path = [leaf]
    while nodes[path[-1]].parent is not None:
        path.append(nodes[path[-1]].parent)  # type: ignore[arg-type]
    return path[::-1]


def _under(nodes: list[_Node], i: int, ancestor: int) -> bool:
    while nodes[i].parent is not None:
        i = nodes[i].parent  # type: ignore[assignment]
        if i == ancestor:
            return True
    return False


def tree_lines(rows: list[list[Any]], height: int, width: int) -> list[Text]:
    """At most ``height`` one-line Texts (each at most ``width`` cells) drawing the tree for the operator."""
    nodes = _nodes(rows)
    if not nodes or height <= 0:
        return []
    visible = _visible(nodes)
    path = _focus_path(nodes, visible)
    leaf = path[-1]
    siblings = [c for c in nodes[nodes[leaf].parent].children if c != leaf] if nodes[leaf].parent is not None else []
    must = path + siblings
    crumb: list[int] = []
    if len(must) > height:  # merge the top of the running path into one breadcrumb line
        n = min(len(must) - height + 1, len(path) - 1)
        crumb, path = path[:n], path[n:]
        must = path + siblings
        must = must[:max(height - 1, 0)] if len(must) > height - 1 else must
    others = [i for i in visible if i not in must and i not in crumb and (not crumb or _under(nodes, i, crumb[-1]))]
    others.sort(key=lambda i: (nodes[i].status != "RUNNING", -nodes[i].depth, i))
    room = height - len(must) - bool(crumb)
    shown = set(must) | set(others[:max(room, 0)])
    base_depth = nodes[crumb[-1]].depth + 1 if crumb else 0
    deepest = max(nodes[i].depth for i in shown) - base_depth
    unit = 2 if deepest * 2 + 28 <= width else 1
    lines: list[Text] = []
    if crumb:
        parts = [nodes[i].name for i in crumb]
        while len(parts) > 1 and len(" › ".join(["…"] + parts)) > width - 2:
            parts = parts[1:]  # the top of the path goes first: the operator reads from the running end
        names = " › ".join((["…"] if len(parts) < len(crumb) else []) + parts)
        lines.append(Text("▶ " + names, STATUS_STYLE["RUNNING"], no_wrap=True, overflow="ellipsis"))
    for i in visible:
        if i not in shown:
            continue
        node = nodes[i]
        style = STATUS_STYLE.get(node.status, "")
        line = Text(" " * (unit * (node.depth - base_depth)), no_wrap=True, overflow="ellipsis")
        line.append(f"{STATUS_SYMBOL.get(node.status, '?')} {node.name}", style)
        if node.children and node.status != "RUNNING":
            line.append(f" ▸{_descendants(nodes, i)}", "dim")
        hidden = sum(1 for c in node.children if c in visible and c not in shown) if node.status == "RUNNING" else 0
        if hidden:
            line.append(f" (+{hidden} more)", "dim")
        if node.feedback and node.status != "INVALID":
            line.append(f"  {node.feedback}", "dim")
        line.truncate(width, overflow="ellipsis")
        lines.append(line)
    return lines[:height]
