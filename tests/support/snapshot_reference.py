"""The tree's nodes and status changes as a full walk every tick computes them: ``mission.snapshot.TreeWatch``
must give the same."""

from __future__ import annotations

from typing import Any

import py_trees


def tree_nodes(root: py_trees.behaviour.Behaviour) -> list[list[Any]]:
    """[depth, name, status, feedback] for every node, depth first, walked now."""
    out: list[list[Any]] = []

    def walk(node: py_trees.behaviour.Behaviour, depth: int) -> None:
        out.append([depth, node.name, node.status.value, node.feedback_message])
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return out


def status_changes(previous: list[list[Any]] | None, current: list[list[Any]]) -> list[tuple[str, str, str]]:
    """(name, new status, feedback) for every node whose status changed to something other than INVALID."""
    before = {(n[0], n[1]): n[2] for n in previous or []}
    return [(n[1], n[2], n[3]) for n in current
            if before.get((n[0], n[1])) != n[2] and n[2] != py_trees.common.Status.INVALID.value]
