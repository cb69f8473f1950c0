"""Snapshots of the running mission: what the operator terminal draws and the journal stores."""

from __future__ import annotations

import math
from typing import Any

import py_trees

from mission.context import MissionContext


def tree_nodes(root: py_trees.behaviour.Behaviour) -> list[list[Any]]:
    """[depth, name, status, feedback] for every node, depth first."""
    return TreeWatch(root).nodes()


class TreeWatch:
    """The nodes of one tree and their status changes at every tick, without walking it every tick.

    The tree is flattened once (the mission's trees keep their shape while they run: nothing calls py_trees'
    insert, replace or prune on them), so a tick reads each node's status and nothing else; the rows are built
    only when a snapshot wants them. A change is a node whose status is no longer what the node of the same
    (depth, name) had the tick before, to anything but INVALID (the journal's transitions).
    """

    def __init__(self, root: py_trees.behaviour.Behaviour) -> None:
        flat: list[tuple[int, py_trees.behaviour.Behaviour]] = []

        def walk(node: py_trees.behaviour.Behaviour, depth: int) -> None:
            flat.append((depth, node))
            for child in node.children:
                walk(child, depth + 1)

        walk(root, 0)
        self._depths = [d for d, _ in flat]
        self._nodes = [n for _, n in flat]
        # nodes are keyed by (depth, name), the last node of a key winning: compare each with that one
        last: dict[tuple[int, str], int] = {}
        for i, (d, n) in enumerate(flat):
            last[(d, n.name)] = i
        self._compare_with = [last[(d, n.name)] for d, n in flat]
        self._previous: list[py_trees.common.Status] | None = None

    def nodes(self) -> list[list[Any]]:
        """[depth, name, status, feedback] for every node now, depth first."""
        return [[d, n.name, n.status._value_, n.feedback_message] for d, n in zip(self._depths, self._nodes)]

    def changes(self) -> list[tuple[str, str, str]]:
        """(name, new status, feedback) of each node that changed since the last call (at the first, every node
        that is not INVALID)."""
        now = [n.status for n in self._nodes]
        before, self._previous = self._previous, now
        invalid = py_trees.common.Status.INVALID
        if before is None:
            return [(n.name, s._value_, n.feedback_message) for n, s in zip(self._nodes, now) if s is not invalid]
        return [(n.name, s._value_, n.feedback_message) for n, s, j in zip(self._nodes, now, self._compare_with)
                if s is not before[j] and s is not invalid]


def site_fence_odom(ctx: MissionContext) -> list[list[float]]:
    """The geofence in the odometry frame the robot and the casualties are drawn in (the site map's outline)."""
    to_odom = ctx.georeference.site_from_odom
    return [[round(x, 2), round(y, 2)] for x, y in (to_odom.to_local(px, py) for px, py in ctx.site.fence)]


def take_snapshot(ctx: MissionContext, nodes: list[list[Any]]) -> dict[str, Any]:
    """Everything the operator view shows at this instant (``nodes`` from ``tree_nodes``), JSON-serialisable."""
    pose = ctx.devices.base.odom_pose()
    window = py_trees.blackboard.Blackboard.storage.get("/mission/window")
    casualties = []
    for t in ctx.registry.tracks:
        if not t.confirmed:
            continue
        rec = t.record
        casualties.append({
            "track": t.track_id, "state": t.state, "odom": [round(t.x, 2), round(t.y, 2)],
            "casualty_id": rec.casualty_id if rec else None, "id_source": rec.id_source if rec else "",
            "fields": {k: v[0] for k, v in sorted(rec.fields.items())} if rec else {},
        })
    snap = {
        "t": round(ctx.clock.now(), 3),
        "nodes": nodes,
        "window": window,
        "gimbal": {"yaw_deg": round(math.degrees(ctx.devices.gimbal.joint_angles().yaw), 1),
                   "limit_deg": round(math.degrees(ctx.devices.gimbal.yaw_limit), 1)},
        "robot": {"x": round(pose.x, 2), "y": round(pose.y, 2), "yaw_deg": round(math.degrees(pose.yaw), 1),
                  "state": ctx.devices.base.lifecycle.state},
        "casualties": casualties,
        "reports": len(ctx.registry.reports),
        "paused": ctx.paused,
        "site": {"fence": site_fence_odom(ctx)},
        "events": ctx.recent.lines() if ctx.recent is not None else [],
        "faults": sum(1 for f in ctx.faults.records if f.cleared_t is None),  # open now
    }
    queue = getattr(ctx.reporter, "queue_status", None)  # an outbox: its queue length and oldest report's age
    if queue is not None:
        snap["outbox"] = queue()
    return snap
