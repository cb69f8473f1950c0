"""The mission tree of design.md, built from py_trees composites and the mission's behaviours."""

from __future__ import annotations

import py_trees
from py_trees.common import ParallelPolicy
from py_trees.composites import Parallel, Selector, Sequence
from py_trees.decorators import FailureIsSuccess

from mission.behaviours.decorators import RepeatUntil, TimeBudget
from mission.behaviours.extra_views import extra_views
from mission.behaviours.device import Connect, DeviceCommand
from mission.behaviours.georeference import TrackGeoreference
from mission.behaviours.health import HealthGuard
from mission.behaviours.motion import Approach, Explore, TangentAlign
from mission.behaviours.perception import DetectPeople, ReadTag, SelectCasualty, UseTrackId, WatchForTag
from mission.behaviours.reporting import FlushReports, Report
from mission.behaviours.windows import (AnalyseWindow, ArmGaze, CaptureFrames, CollectAnalyses, PolygonWalk,
                                        TrackJoint, WindowTimer)
from mission.context import MissionContext
from mission.trees.lean_tree import LeanBehaviourTree

FACE_ZOOM = 3.0
CHEST_ZOOM = 2.0
MULTIVIEW_ZOOM = 1.5  # the whole body still fits at r = 2.5 m, and a tag on the ground becomes readable


def _timed_window(window: str, joint: str, zoom: float, duration_s: float, settle_s: float, fps: float,
                  fields: tuple[str, ...]) -> Sequence:
    timer = WindowTimer(f"{window.capitalize()} timer", window, settle_s + duration_s)
    capture = Parallel(f"{window.capitalize()} capture", policy=ParallelPolicy.SuccessOnSelected([timer]), children=[
        timer, TrackJoint(f"Track {joint}", joint, zoom),
        CaptureFrames(f"{window.capitalize()} frames", window, ("gimbal_camera",), fps, settle_s)])
    return Sequence(f"{window.capitalize()} window", memory=True, children=[
        capture, AnalyseWindow(f"Analyse {window}", window, fields)])


def _multiview_window(fps: float) -> Sequence:
    walk = PolygonWalk("Polygon walk")
    capture = Parallel("Multi-view capture", policy=ParallelPolicy.SuccessOnSelected([walk]), children=[
        walk, ArmGaze("Arm gaze"), TrackJoint("Track hip", "hip", MULTIVIEW_ZOOM), WatchForTag("Watch for tag"),
        CaptureFrames("Multi-view frames", "multiview", ("gimbal_camera", "hand_camera"), fps)])
    return Sequence("Multi-view window", memory=True, children=[
        capture, AnalyseWindow("Analyse multi-view", "multiview", ("trauma_upper_ext", "trauma_lower_ext"))])


def _extra_views(duration_s: float, fps: float) -> FailureIsSuccess:
    """After the multi-view window, more views of each limb it left not testable, for at most ``duration_s``."""
    timer = WindowTimer("Extra-view timer", "extra views", duration_s)
    check, children, again = extra_views(timer, ArmGaze("Extra-view gaze"), TrackJoint("Extra-view hip", "hip", MULTIVIEW_ZOOM),
                                         fps, ("gimbal_camera", "hand_camera"))
    capture = Parallel("Extra-view capture", policy=ParallelPolicy.SuccessOnOne(), children=children)
    return FailureIsSuccess("Extra views if unsure", Sequence("Extra views", memory=True, children=[check, capture, again]))


def build_mission_tree(ctx: MissionContext) -> py_trees.trees.BehaviourTree:
    """Setup, then explore and inspect until every casualty is reported or the budget is spent, then flush."""
    p, w = ctx.params, ctx.params.windows
    setup = Sequence("Setup", memory=True, children=[
        Connect("Connect"),
        DeviceCommand("Power on", lambda d: d.base.power_on()),
        DeviceCommand("Stand", lambda d: d.base.stand()),
        DeviceCommand("Gimbal home", lambda d: d.gimbal.home()),
    ])
    identify = Selector("Identify", memory=True, children=[ReadTag("Read tag"), UseTrackId("Use track id")])
    inspect_steps = Sequence("Inspect", memory=True, children=[
        Approach("Approach"), identify, TangentAlign("Tangent align"),
        _timed_window("face", "face", FACE_ZOOM, w.face_s, w.settle_s, w.capture_fps, ("hr",)),
        _timed_window("chest", "chest", CHEST_ZOOM, w.chest_s, w.settle_s, w.capture_fps, ("rr", "respiratory_distress")),
        _multiview_window(w.multiview_fps),
        _extra_views(w.extra_view_s, w.multiview_fps),
    ])
    casualty = Sequence("Next casualty", memory=True, children=[
        SelectCasualty("Select casualty"), FailureIsSuccess("Keep the report", inspect_steps),
        CollectAnalyses("Collect analyses"), Report("Report")])
    cycle = Selector("Cycle", memory=True, children=[casualty, Explore("Explore")])

    def done() -> bool:
        return (ctx.exploration_done and not ctx.registry.pending() and not ctx.registry.tentative()
                and not ctx.perception.busy and ctx.registry.settled())

    guarded = HealthGuard("Health guard", RepeatUntil("Until all reported", cycle, done))
    loop = TimeBudget("Time budget", guarded, ctx.clock, p.time_budget_s)
    triage = Parallel("Triage", policy=ParallelPolicy.SuccessOnSelected([loop]), children=[
        DetectPeople("Detect people"), TrackGeoreference("Georeference"), loop])
    root = Sequence("Mission", memory=True, children=[setup, triage, FlushReports("Flush reports")])
    return LeanBehaviourTree(root)
