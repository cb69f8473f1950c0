"""The loop's incremental tree view gives what a full walk gives, and the lean tree ticks as py_trees does."""

from __future__ import annotations

import py_trees
from py_trees.behaviours import StatusQueue
from py_trees.common import Status
from py_trees.composites import Parallel, Selector, Sequence

from mission.snapshot import TreeWatch
from tests.support.snapshot_reference import status_changes, tree_nodes
from mission.trees.lean_tree import LeanBehaviourTree

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING


def _tree() -> py_trees.behaviour.Behaviour:
    """Statuses that change from tick to tick, feedback that changes too, and two nodes sharing (depth, name)."""
    def queue(name: str, statuses: list[Status]) -> StatusQueue:
        return StatusQueue(name, queue=statuses, eventually=S)

    twin_a = Sequence("Twin", memory=True, children=[queue("Leaf", [R, R, S]), queue("Leaf", [R, F])])
    twin_b = Sequence("Twin", memory=False, children=[queue("Leaf", [S, R, R, S])])
    root = Parallel("Root", policy=py_trees.common.ParallelPolicy.SuccessOnAll(), children=[
        Selector("Pick", memory=False, children=[twin_a, twin_b]), queue("Slow", [R, R, R, R, R, F])])
    return root


def test_watch_matches_a_full_walk_every_tick() -> None:
    tree = LeanBehaviourTree(_tree())
    watch = TreeWatch(tree.root)
    previous = None
    seen_changes = 0
    for tick in range(12):
        if tick:  # the first look is at the untouched tree: every node INVALID, nothing changed
            tree.tick()
        for i, node in enumerate(tree.root.iterate()):
            node.feedback_message = f"tick {tick} node {i}" if tick % 3 else node.feedback_message
        current = tree_nodes(tree.root)
        expected = status_changes(previous, current)
        assert watch.changes() == expected, f"tick {tick}"
        assert watch.nodes() == current, f"tick {tick}"
        seen_changes += len(expected)
        previous = current
    assert seen_changes >= 10  # the tree really changed status on the way


def test_lean_tree_ticks_like_py_trees_and_still_feeds_visitors() -> None:
    lean, plain = LeanBehaviourTree(_tree()), py_trees.trees.BehaviourTree(_tree())
    visits = {"lean": [], "plain": []}

    class Full(py_trees.visitors.VisitorBase):
        def __init__(self, log: list) -> None:
            super().__init__(full=True)
            self.log = log

        def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
            self.log.append((behaviour.name, behaviour.status))

    lean.visitors.append(Full(visits["lean"]))
    plain.visitors.append(Full(visits["plain"]))
    for _ in range(8):
        lean.tick()
        plain.tick()
        assert tree_nodes(lean.root) == tree_nodes(plain.root)
    assert visits["lean"] == visits["plain"] and len(visits["lean"]) == 8 * 8
    assert lean.count == plain.count == 8
