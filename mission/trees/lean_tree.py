"""A py_trees ``BehaviourTree`` whose tick walks the tree only as often as its visitors need.

py_trees' own ``tick()`` walks the whole tree a second time after ticking it (``root.iterate()``), for the
visitors that want every node, even when there are none: on the mission's 56-node tree at 20 Hz that walk,
a generator nested as deep as the tree, was a tenth of a simulated run's time. This tree skips it when no
visitor is ``full``; otherwise it ticks exactly as py_trees does, so behaviour and results are the same.
"""

from __future__ import annotations

import typing

import py_trees


class LeanBehaviourTree(py_trees.trees.BehaviourTree):
    """``BehaviourTree`` with the same tick, minus the full-tree walk nobody reads."""

    def tick(self, pre_tick_handler: typing.Callable[[py_trees.trees.BehaviourTree], None] | None = None,
             post_tick_handler: typing.Callable[[py_trees.trees.BehaviourTree], None] | None = None) -> None:
        """Tick once, with py_trees' handlers and visitors in py_trees' order."""
        if pre_tick_handler is not None:
            pre_tick_handler(self)
        for handler in self.pre_tick_handlers:
            handler(self)
        for visitor in self.visitors:
            visitor.initialise()
        partial = [visitor for visitor in self.visitors if not visitor.full]
        full = [visitor for visitor in self.visitors if visitor.full]
        for node in self.root.tick():
            for visitor in partial:
                node.visit(visitor)
        if full:
            for node in self.root.iterate():
                for visitor in full:
                    node.visit(visitor)
        for visitor in self.visitors:
            visitor.finalise()
        for handler in self.post_tick_handlers:
            handler(self)
        if post_tick_handler is not None:
            post_tick_handler(self)
        self.count += 1
