"""Run a scenario in the simulator: the API scripted mission tests use, and what ``triage run`` calls."""

from __future__ import annotations

from typing import Any, Callable, Sequence

from hardware.clock import SimClock
from mission.context import Reporter
from mission.loop import Observer, SimPacing, StopRequest, run_loop
from mission.result import MissionResult, mission_result
from mission.runtime import MissionInputs, build_mission
from skills.outcome import WindowSkill

from backends.sim.backend import SimBackend
from backends.sim.scenario import Scenario
from backends.sim.truth import truth_event


def run_mission(scenario: Scenario, *, skills: dict[str, WindowSkill] | None = None,
                observers: Sequence[Observer] = (), journal: Callable[[dict[str, Any]], None] | None = None,
                grace_s: float = 120.0, wait_for_skills: bool = True, stop: StopRequest | None = None,
                reporter: Reporter | None = None,
                known_casualties: dict[int, tuple[float, float]] | None = None,
                skill_process: bool = False, keep_evidence: bool | None = None) -> MissionResult:
    """Tick the simulated mission to its end (or budget plus ``grace_s``) as fast as the machine allows.

    ``skills`` are the window skills to register (none by default; ``SimBackend.skills()`` gives the full set).
    Services run in lockstep between ticks. Window skills run on a worker while the mission goes on;
    ``wait_for_skills`` (the default) lets the mission wait for them with the clock stopped, which keeps a
    simulated run deterministic; False polls as a real robot does, so timing then depends on the machine.
    ``reporter`` replaces the in-memory inbox (an outbox); ``known_casualties`` (id -> latitude, longitude) are
    casualties an earlier run reported, which this one does not inspect again. ``skill_process`` runs the skills
    in a process of their own (same results, the simulation's GIL left free): only for skills that keep no
    state the caller reads afterwards, such as :func:`backends.sim.skills.simulated_skills`.
    ``keep_evidence`` (default: when there is a ``journal``) cuts each window's evidence for the debrief, which
    only a journal keeps; without it the skill worker skips that work and the run's results are the same.
    """
    keep = journal is not None if keep_evidence is None else keep_evidence
    journal = journal if journal is not None else (lambda e: None)
    clock = SimClock()
    backend = SimBackend(scenario, clock, lazy_close_ups=skill_process)  # rendered where the skills read them
    config = scenario.mission_config()
    inputs = MissionInputs(config=config, devices=backend.devices(), clock=clock, lockstep=True,
                           skills=dict(skills or {}), people_detector=backend.people_detector(),
                           known_grid=backend.known_grid(config.params.standoff_clearance_m),
                           wait_for_skills=wait_for_skills,
                           known_casualties=dict(known_casualties or {}), skill_process=skill_process,
                           keep_evidence=keep)
    if reporter is not None:  # an outbox to a server; the in-memory inbox otherwise
        inputs.reporter = reporter
    ctx, tree = build_mission(inputs, journal)
    journal(truth_event(scenario))
    outcome = run_loop(ctx, tree, SimPacing(clock), steppers=[backend.step], observers=observers,
                       limit_s=config.params.time_budget_s + grace_s, stop=stop)
    return mission_result(ctx, outcome, backend.truth(), config.site.origin)
