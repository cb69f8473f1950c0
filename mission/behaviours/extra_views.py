"""More views where a limb is unsure: after the multi-view window, walk to viewpoints aimed at each limb the
amputation skill left ``not_testable``, within ``windows.extra_view_s`` of mission time, then decide again.

``UnsureLimbs`` waits for the window's analysis and names the undecided limbs (it fails, harmlessly, when
every limb was decided); ``ExtraViewWalk`` visits viewpoints outside the body on the side of each such limb;
``KeepCapturing`` adds frames to the window's own; ``AnalyseAgain`` replaces the window's pending analysis by
one over every frame, whose diagnostics then say which limbs got extra views and what changed
(``extra_views`` in the record's multi-view window).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np
from py_trees.common import Status

from hardware.frames import CameraFrame
from mission.analysis import PendingAnalysis
from mission.behaviours.base import MissionBehaviour
from mission.behaviours.motion import MoveQueue, Plan
from mission.behaviours.windows import CaptureFrames
from skills.navigation.planning import astar
from skills.navigation.polygon_traversal import inspection_pace
from skills.outcome import SkillOutcome, WindowSkill

WINDOW = "multiview"
#: Limb -> the COCO indices of its (root, middle, end) joints, as the skill's skeleton lists them.
LIMB_JOINTS = {"left_arm": (5, 7, 9), "right_arm": (6, 8, 10), "left_leg": (11, 13, 15), "right_leg": (12, 14, 16)}
#: Viewpoints per unsure limb, spread this far either side of the limb's outward direction.
VIEWS_PER_LIMB, SPREAD_RAD = 3, math.radians(45.0)
KEEP_OUT_M = 1.2  # as the polygon walk: never cut across the casualty's body


def _pending(ctx: Any, track: int) -> PendingAnalysis | None:
    """This casualty's multi-view analysis still waiting to be filed, if any."""
    return next((p for p in ctx.analyses.get(track, []) if p.window == WINDOW), None)


class UnsureLimbs(MissionBehaviour):
    """Wait for the multi-view analysis; succeed with the limbs it left ``not_testable`` on ``unsure_limbs``."""

    READS = ("target",)
    WRITES = ("unsure_limbs",)

    def initialise(self) -> None:
        self.bb.set("unsure_limbs", None)

    def update(self) -> Status:
        pending = _pending(self.ctx, self.bb.get("target"))
        if self.ctx.params.windows.extra_view_s <= 0.0 or pending is None or pending.job is None:
            self.feedback_message = "no extra views: turned off, or no multi-view analysis"
            return Status.FAILURE
        if not (pending.job.done or self.ctx.executor.block):
            self.feedback_message = "waiting for the multi-view analysis"
            return Status.RUNNING
        try:
            outcome: SkillOutcome = pending.job.result()
        except Exception:  # the collector files the skill's error as the reason; nothing to look again at
            return Status.FAILURE
        limbs = outcome.diagnostics.get("limbs", {})
        unsure = [limb for limb, status in limbs.items() if status == "not_testable"]
        if not unsure:
            self.feedback_message = "every limb decided"
            return Status.FAILURE
        self.bb.set("unsure_limbs", {"limbs": unsure, "before": dict(limbs), "since": self.now,
                                     "skeleton": outcome.diagnostics.get("skeleton") or []})
        self.feedback_message = f"unsure: {', '.join(unsure)}"
        return Status.SUCCESS


def limb_viewpoints(centre: tuple[float, float], skeleton: Sequence[Sequence[float] | None], limbs: Sequence[str],
                    radius_m: float) -> list[tuple[float, float]]:
    """Viewpoints (odometry x, y) on a circle of ``radius_m`` round each limb's known joint, facing it from
    outside the body: ``VIEWS_PER_LIMB`` spread over ``SPREAD_RAD`` either side of the direction from the body's
    centre to the limb. A limb with no joint triangulated is looked at from the body's centre, all round."""
    known = np.array([p for p in skeleton if p is not None], dtype=float).reshape(-1, 3)
    body = known[:, :2].mean(axis=0) if len(known) else np.asarray(centre, dtype=float)
    points = []
    for limb in limbs:
        joints = [skeleton[j] for j in LIMB_JOINTS[limb] if j < len(skeleton) and skeleton[j] is not None]
        aim = np.mean(np.array(joints, dtype=float)[:, :2], axis=0) if joints else body
        outward = aim - body
        heading = math.atan2(outward[1], outward[0]) if np.linalg.norm(outward) > 0.05 else 0.0
        spread = SPREAD_RAD if joints else math.pi * (1.0 - 1.0 / VIEWS_PER_LIMB)
        for a in heading + np.linspace(-spread, spread, VIEWS_PER_LIMB):
            points.append((float(aim[0] + radius_m * math.cos(a)), float(aim[1] + radius_m * math.sin(a))))
    return points


class ExtraViewWalk(MoveQueue):
    """Walk to each unsure limb's viewpoints (those in the open, reached around the casualty), at the pace
    the gimbal tracker follows; the record says how many were reached."""

    READS = ("target", "unsure_limbs")

    def plan(self) -> Callable[[], Plan]:
        p = self.ctx.params
        track = self.ctx.registry.track(self.bb.get("target"))
        unsure = self.bb.get("unsure_limbs") or {"limbs": [], "skeleton": []}
        grid, start = self.ctx.grid, self.ctx.devices.base.odom_pose()
        pace = inspection_pace(p.radius_m, p.polygon_steps)
        self.max_speed_mps, self.max_yaw_rate_rps = pace.speed_mps, pace.yaw_rate_rps
        targets = limb_viewpoints((track.x, track.y), unsure["skeleton"], unsure["limbs"], p.radius_m)

        def compute() -> Plan:
            keep_off = grid.with_disc(track.x, track.y, KEEP_OUT_M)
            moves: list[Any] = []
            here, reached = (start.x, start.y), 0
            for goal in targets:
                if not keep_off.free(*goal):
                    continue
                path = [here, goal] if keep_off.segment_free(here, goal) else astar(keep_off, here, [goal])
                if not path:
                    continue
                moves += [tuple(xy) for xy in path[1:]]
                here, reached = goal, reached + 1
            return Plan(moves=moves, info={"planned": len(targets), "reached": reached})
        return compute

    def accept(self, plan: Plan) -> None:
        self._viewpoints = dict(plan.info)


class KeepCapturing(CaptureFrames):
    """The multi-view window's frame capture, adding to the frames it already holds instead of starting over."""

    def initialise(self) -> None:
        kept = list(self.ctx.evidence.get(self.window, []))
        super().initialise()
        self.ctx.evidence[self.window] = kept
        self.first_new = len(kept)


def analyse_again(skill: WindowSkill, frames: Sequence[CameraFrame], extra: dict[str, Any]) -> SkillOutcome:
    """The skill over every frame, its diagnostics saying which limbs got extra views and what changed."""
    outcome = skill.analyse(frames)
    after = dict(outcome.diagnostics.get("limbs", {}))
    before = extra.pop("before")
    changed = {limb: f"{before.get(limb)} -> {after.get(limb)}" for limb in after if before.get(limb) != after.get(limb)}
    diagnostics = {**outcome.diagnostics, "extra_views": {**extra, "before": before, "after": after, "changed": changed}}
    return SkillOutcome(fields=outcome.fields, confidence=outcome.confidence, reasons=outcome.reasons,
                        diagnostics=diagnostics)


class AnalyseAgain(MissionBehaviour):
    """Replace the window's pending analysis by one over the window's frames and the extra ones."""

    READS = ("target", "unsure_limbs")

    def __init__(self, name: str, walk: ExtraViewWalk, capture: KeepCapturing) -> None:
        super().__init__(name)
        self.walk, self.capture = walk, capture

    def update(self) -> Status:
        track = self.bb.get("target")
        pending = _pending(self.ctx, track)
        skill = self.ctx.skills.get(WINDOW)
        unsure = self.bb.get("unsure_limbs")
        if pending is None or skill is None or not unsure:
            return self.fail("no multi-view analysis to redo")
        frames = list(self.ctx.evidence.get(WINDOW, []))
        extra = {"limbs": unsure["limbs"], "before": unsure["before"],
                 "frames_added": len(frames) - self.capture.first_new,
                 "viewpoints": getattr(self.walk, "_viewpoints", {"planned": 0, "reached": 0}),
                 "seconds": round(self.now - unsure["since"], 1)}
        job = self.ctx.executor.submit(analyse_again, skill, frames, dict(extra))
        queue = self.ctx.analyses[track]
        queue[queue.index(pending)] = PendingAnalysis(WINDOW, pending.fields, job, len(frames),
                                                      frames[-1].stamp if frames else self.now)
        self.ctx.journal({"t": round(self.now, 3), "event": "extra_views", "track": track, "limbs": unsure["limbs"],
                          "frames_added": extra["frames_added"]})
        self.feedback_message = f"{len(frames)} frames submitted again ({extra['frames_added']} new)"
        return Status.SUCCESS


def extra_views(timer: MissionBehaviour, gaze: MissionBehaviour, track: MissionBehaviour, fps: float,
                cameras: tuple[str, ...]) -> tuple[MissionBehaviour, list[MissionBehaviour], MissionBehaviour]:
    """The pieces of the extra-views step: the check, the capture's children (walk first), the re-analysis."""
    walk = ExtraViewWalk("Extra-view walk")
    capture = KeepCapturing("Extra-view frames", WINDOW, cameras, fps)
    return UnsureLimbs("Unsure limbs"), [walk, timer, gaze, track, capture], AnalyseAgain("Decide again", walk, capture)
