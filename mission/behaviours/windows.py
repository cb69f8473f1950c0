"""Timed capture windows: a clock-driven timer, gimbal tracking, arm gaze, frame capture, then the skill.

A window is a py_trees Parallel that succeeds when its timer (or its polygon walk) does; tracking and
capture run beside it and are terminated with it. ``AnalyseWindow`` then hands the frames to the skill
registered for the window on a worker, and ``CollectAnalyses`` files its fields, or the reason there are
none, into the record before the report goes out.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
from py_trees.common import Status

from hardware.command import CommandHandle, CommandStatus
from hardware.geometry import SE2, wrap_angle
from mission.analysis import PendingAnalysis, collect
from mission.behaviours.base import MissionBehaviour
from mission.behaviours.motion import Move, MoveQueue, Plan
from mission.behaviours.perception import aim_gimbal, release_gimbal
from mission.debrief.evidence import window_evidence
from mission.debrief.record import evidence_event
from skills.outcome import SkillOutcome
from skills.navigation.gimbal_tracking import HipTracker
from skills.navigation.planning import astar
from skills.navigation.polygon_traversal import gaze_target_odom, inspection_pace, plan_polygon_walk, polygon_steps

INSTRUCTIONS = {
    "face": "zoom in and hold the face in view",
    "chest": "hold the chest in view, keep still",
    "multiview": "walk the polygon, gimbal on the hip, arm gazing at the casualty",
}


class WindowTimer(MissionBehaviour):
    """Succeeds ``duration_s`` after it starts, on the mission clock; publishes the countdown."""

    WRITES = ("window",)

    def __init__(self, name: str, window: str, duration_s: float) -> None:
        super().__init__(name)
        self.window, self.duration_s = window, duration_s

    def initialise(self) -> None:
        self._end = self.now + self.duration_s

    def update(self) -> Status:
        remaining = self._end - self.now
        self.bb.set("window", {"name": self.window, "remaining_s": round(max(remaining, 0.0), 1),
                               "instruction": INSTRUCTIONS.get(self.window, "")})
        if remaining <= 1e-9:
            self.feedback_message = f"{self.window} window closed"
            return Status.SUCCESS
        self.feedback_message = f"{remaining:.0f} s left: {INSTRUCTIONS.get(self.window, '')}"
        return Status.RUNNING

    def pause(self) -> None:
        """Stop counting down while the mission is paused."""
        self._paused_at = self.now

    def resume(self) -> None:
        """The window gets back the time the pause took."""
        self._end += self.now - self._paused_at

    def terminate(self, new_status: Status) -> None:
        self.bb.set("window", None)


class TrackJoint(MissionBehaviour):
    """Keep a body joint centred with the thesis' PD gimbal law at every tick (20 Hz); never finishes."""

    READS = ("target",)

    def __init__(self, name: str, joint: str, zoom: float = 1.0) -> None:
        super().__init__(name)
        self.joint, self.zoom = joint, zoom

    def initialise(self) -> None:
        track = self.ctx.registry.track(self.bb.get("target"))
        self._point = np.array([track.x, track.y, 0.2])
        self._tracker = HipTracker(yaw_limit_rad=self.ctx.devices.gimbal.yaw_limit)
        self.ctx.devices.gimbal_camera.set_zoom(self.zoom)

    def update(self) -> Status:
        source = aim_gimbal(self.ctx, self._tracker, self._point, self.joint)
        self.feedback_message = f"tracking {self.joint} ({source})"
        return Status.RUNNING

    def pause(self) -> None:
        """Hold the gimbal still while the mission is paused."""
        self.ctx.devices.gimbal.command_rates(0.0, 0.0, 0.0)

    def resume(self) -> None:
        """Tracking picks up at the next tick."""

    def terminate(self, new_status: Status) -> None:
        release_gimbal(self.ctx)


#: Mission seconds without a frame from a camera in a capture window (at least three frame periods) that make a
#: fault: a camera dropout that empties a window then shows in the journal, the report and the operator view.
NO_FRAMES_S = 1.0


class CaptureFrames(MissionBehaviour):
    """Keep the frames of a window (after a settling time) at ``fps``; skipped when no skill would use them.

    A camera that sends nothing for ``NO_FRAMES_S`` (or three frame periods, if longer) is a ``no_frames``
    fault in the run's fault log until its frames come back.
    """

    def __init__(self, name: str, window: str, cameras: tuple[str, ...], fps: float, settle_s: float = 0.0) -> None:
        super().__init__(name)
        self.window, self.cameras, self.fps, self.settle_s = window, cameras, fps, settle_s

    def initialise(self) -> None:
        self._start = self.now
        self._last: dict[str, float] = {}
        self._seen = {name: self.now for name in self.cameras}  # when each camera last sent a frame
        self.ctx.evidence[self.window] = []
        for name in self.cameras:
            getattr(self.ctx.devices, name).read_new(max_frames=0, consumer="capture")

    def update(self) -> Status:
        if self.window not in self.ctx.skills:
            self.feedback_message = f"no {self.window} skill registered: nothing to capture"
            return Status.RUNNING
        frames = self.ctx.evidence[self.window]
        for name in self.cameras:
            camera = getattr(self.ctx.devices, name)
            if self.fps < camera.fps:  # decimating: fetch (and so render or decode) only the frame that is due
                if self.now - self._last.get(name, -1e9) < 1.0 / self.fps - 1e-6:
                    continue
                new = camera.read_new(max_frames=1, consumer="capture")
            else:
                new = camera.read_new(consumer="capture")
            kept = [frame for frame in new if frame.stamp >= self._start + self.settle_s]
            frames.extend(kept)
            if kept:
                self._last[name] = kept[-1].stamp
                self.ctx.executor.render_ahead(kept)  # a skill process may render them while the window films
            self._watch(name, bool(new), min(self.fps, camera.fps))
        self.feedback_message = f"{len(frames)} frames"
        return Status.RUNNING

    def _watch(self, name: str, got: bool, fps: float) -> None:
        """Open a ``no_frames`` fault for a camera silent too long, close it when it sends again."""
        if got:
            self._seen[name] = self.now
            self.ctx.fault_cleared(name, "no_frames")
        elif self.now - self._seen[name] >= max(NO_FRAMES_S, 3.0 / fps) - 1e-9:
            self.ctx.fault(name, "no_frames", f"no frames for {self.now - self._seen[name]:.1f} s in the {self.window} window")


class ArmGaze(MissionBehaviour):
    """Hold the arm's gaze on the casualty, fixed in odometry, until terminated (thesis Alg. 2)."""

    READS = ("target",)

    def initialise(self) -> None:
        track = self.ctx.registry.track(self.bb.get("target"))
        pose = self.ctx.devices.base.odom_pose()
        local = pose.to_local(track.x, track.y)
        self._target = gaze_target_odom((local[0], local[1], 0.2), pose)
        self._handle: CommandHandle = self.ctx.devices.arm.gaze_at(self._target)

    def pause(self) -> None:
        """Let go of the gaze while the mission is paused."""
        self._handle.cancel()

    def resume(self) -> None:
        """Gaze at the same point again."""
        self._handle = self.ctx.devices.arm.gaze_at(self._target)

    def update(self) -> Status:
        if self._handle.status in (CommandStatus.FAILED, CommandStatus.CANCELLED):
            return self.fail(f"arm gaze {self._handle.status.value}: {self._handle.reason}")
        self.feedback_message = f"gazing {self._handle.feedback.get('gaze_error_deg', '')}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        self._handle.cancel()


class PolygonWalk(MoveQueue):
    """N sides of forward c, rotate theta (thesis 3.4), at the pace the gimbal tracker can follow.

    Viewpoints inside obstacles are skipped; the window's record says which were lost and why. The walk is
    the multi-view window's clock, so it publishes the window as the timers do: the instruction, the
    viewpoints reached and the time its remaining moves take at the walk's pace (an estimate).
    """

    READS = ("target",)
    WRITES = ("window",)
    KEEP_OUT_M = 1.2  # never cut across the casualty: a lying body reaches about 1 m from its hips

    def update(self) -> Status:
        status = super().update()
        self.bb.set("window", self._window() if status is Status.RUNNING else None)
        return status

    def terminate(self, new_status: Status) -> None:
        super().terminate(new_status)
        self.bb.set("window", None)

    def _window(self) -> dict[str, Any]:
        """The multi-view window as the operator view draws it."""
        instruction = INSTRUCTIONS["multiview"]
        if not self.moves:
            return {"name": "multiview", "remaining_s": 0.0, "instruction": instruction,
                    "progress": "planning"}
        stops = [i for i, m in enumerate(self.moves) if _is_turn(m)]  # each viewpoint ends in a turn on the spot
        reached = sum(1 for i in stops if i < self._index)
        return {"name": "multiview", "remaining_s": round(self._time_left(), 1), "instruction": instruction,
                "progress": f"viewpoint {min(reached + 1, len(stops))} of {len(stops)}", "estimated": True}

    def _time_left(self) -> float:
        """Seconds the current move's rest and the moves after it take at the walk's speed and turn rate."""
        speed, turn = self.max_speed_mps, self.max_yaw_rate_rps  # set by ``plan`` before the first update
        assert speed and turn
        pose = self.ctx.devices.base.odom_pose()
        left = 0.0
        if self._target is not None:
            left += max(math.hypot(self._target.x - pose.x, self._target.y - pose.y) / speed,
                        abs(wrap_angle(self._target.yaw - pose.yaw)) / turn)
        for move in self.moves[self._index + (self._target is not None):]:
            if isinstance(move, SE2):  # the polygon walk plans relative moves only
                left += max(math.hypot(move.x, move.y) / speed, abs(move.yaw) / turn)
        return left

    def plan(self) -> Callable[[], Plan]:
        p = self.ctx.params
        track = self.ctx.registry.track(self.bb.get("target"))
        grid, start, track_id, centre = self.ctx.grid, self.ctx.devices.base.odom_pose(), track.track_id, (track.x, track.y)
        pace = inspection_pace(p.radius_m, p.polygon_steps)
        self.max_speed_mps, self.max_yaw_rate_rps = pace.speed_mps, pace.yaw_rate_rps

        def compute() -> Plan:
            keep_off = grid.with_disc(*centre, self.KEEP_OUT_M)
            walk = plan_polygon_walk(start, p.radius_m, p.polygon_steps, p.direction, free=grid.free,
                                     segment_free=keep_off.segment_free, route=lambda a, b: astar(keep_off, a, [b]))
            return Plan(moves=list(walk.moves), info={"track": track_id, "planned": p.polygon_steps,
                                                      "visited": walk.visited, "lost": walk.lost,
                                                      "vertices": planned_vertices(start, p.radius_m,
                                                                                   p.polygon_steps, p.direction)})
        return compute

    def accept(self, plan: Plan) -> None:
        info = plan.info
        rec = self.record()
        if rec is not None:
            rec.windows["viewpoints"] = {"planned": info["planned"], "visited": info["visited"], "lost": info["lost"],
                                         "reason": "inside or behind an obstacle" if info["lost"] else ""}
        self.ctx.journal({"t": round(self.now, 3), "event": "viewpoints", "track": info["track"],
                          "vertices": info["vertices"], "visited": info["visited"], "lost": info["lost"]})
        if info["lost"]:
            self.ctx.journal({"t": round(self.now, 3), "event": "viewpoints_lost", "track": info["track"],
                              "lost": info["lost"]})


def _is_turn(move: Move) -> bool:
    """A turn on the spot: how the polygon walk ends at each viewpoint."""
    return isinstance(move, SE2) and math.hypot(move.x, move.y) < 1e-6


def planned_vertices(start: SE2, radius_m: float, steps: int, direction: str) -> list[list[float]]:
    """Where the polygon's viewpoints are planned (odometry metres), before any is moved out of an obstacle:
    viewpoint i is reached by step i, as :func:`plan_polygon_walk` numbers them."""
    pose, out = start, []
    for step in polygon_steps(radius_m, steps, direction):
        pose = pose.compose(step.forward)
        out.append([round(pose.x, 3), round(pose.y, 3)])
        pose = pose.compose(step.rotate)
    return out


class AnalyseWindow(MissionBehaviour):
    """Hand the window's frames to its skill on the worker and move on; ``CollectAnalyses`` files the outcome."""

    READS = ("target",)

    def __init__(self, name: str, window: str, fields: tuple[str, ...]) -> None:
        super().__init__(name)
        self.window, self.fields = window, fields

    def update(self) -> Status:
        frames = list(self.ctx.evidence.get(self.window, []))
        skill = self.ctx.skills.get(self.window)
        job = self.ctx.executor.submit(skill.analyse, frames) if skill is not None else None
        keep = job is not None and self.ctx.keep_evidence  # the debrief's cut, for a journal only
        evidence = self.ctx.executor.submit(window_evidence, self.window, frames) if keep else None
        track = self.bb.get("target")
        ctx, window, closed = self.ctx, self.window, self.now

        def journal(outcome: SkillOutcome, kept: dict) -> None:
            ctx.journal(evidence_event(closed, track, window, outcome, kept))

        self.ctx.analyses.setdefault(track, []).append(
            PendingAnalysis(self.window, self.fields, job, len(frames), frames[-1].stamp if frames else self.now,
                            evidence=evidence, on_filed=journal if job else None))
        self.feedback_message = f"{len(frames)} frames submitted" if job else f"no skill registered for the {self.window} window"
        return Status.SUCCESS


class CollectAnalyses(MissionBehaviour):
    """Wait for this casualty's window analyses and file their fields into its record."""

    READS = ("target",)

    def update(self) -> Status:
        track = self.bb.get("target")
        rec = self.record()
        if rec is None:
            return self.fail("no casualty selected")
        if not collect(rec, self.ctx.analyses.get(track, []), block=self.ctx.executor.block):
            self.feedback_message = "waiting for window analyses"
            return Status.RUNNING
        got = ", ".join(f"{k}={v[0]}" for k, v in sorted(rec.fields.items())) or "no value"
        self.feedback_message = got
        return Status.SUCCESS
